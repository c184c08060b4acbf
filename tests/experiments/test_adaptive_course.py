"""``study course`` (issue 18): the adaptive controllers on the course. The rise and
slow-zone figures against a frequency trace of known shape; the study end to end on a
tiny course (2 trials per controller); a reproduce run of other settings refused as the
source of the fixed controllers."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from locoadapt.errors import UserError
from locoadapt.experiments import adaptive_course as ac
from locoadapt.experiments.reproduce import PAPER_CLAIMS
from locoadapt.experiments.stats import VERDICTS
from locoadapt.learn.weights import load_shipped
from locoadapt.tasks.course import SETTLED_STRAIGHT, default_course


class KnownRun:
    """A duck-typed course run (only the arrays trial_dynamics reads) of one trial walking
    at ``speed`` m/s: the frequency rises as 1.0 - 0.7 exp(-t / 4 s), is 1.0 Hz from then
    on, falls linearly by 0.05 Hz/s from entering the slow zone to 0.9 Hz and stays there,
    and is 0.98 Hz once past the zone."""

    def __init__(self, layout, speed=0.2, rate_hz=60.0):
        zone = layout.slow_zones[0]
        t = np.arange(0.0, (zone.end_m + 3.0) / speed, 1.0 / rate_hz)
        s = speed * t
        f = 1.0 - 0.7 * np.exp(-t / 4.0)
        inside = (s >= zone.start_m) & (s < zone.end_m)
        f[inside] = np.maximum(1.0 - 0.05 * (t[inside] - zone.start_m / speed), 0.9)
        f[s >= zone.end_m] = 0.98
        self.layout = layout
        self.config = SimpleNamespace(trials=1)
        self.end_tick = np.array([t.size])
        self.result = SimpleNamespace(unstable=np.array([False]))
        self.arrays = {"time_s": t[None], "frequency_hz": f[None], "progress_m": s[None]}

    def __getitem__(self, key):
        return self.arrays[key]


def test_rise_and_slow_zone_figures_of_a_known_trace():
    layout = default_course()
    d = ac.trial_dynamics(KnownRun(layout))
    # within 5 % of 1.0 once 0.7 exp(-t/4) <= 0.05 (the settled mean is 1.0 to 1e-9)
    assert d["rise_time_s"][0] == pytest.approx(4.0 * np.log(0.7 / 0.05), abs=0.02)
    assert d["settled_std_hz"][0] < 1e-6
    # 2 % below 1.0 after 0.02 / 0.05 = 0.4 s in the zone
    assert d["zone_delay_s"][0] == pytest.approx(0.4, abs=1 / 60 + 1e-9)
    zone = layout.slow_zones[0]
    expected_zone_mean = np.mean(np.maximum(1.0 - 0.05 * np.arange(0, (zone.end_m - zone.start_m)
                                                                   / 0.2, 1 / 60), 0.9))
    assert d["zone_drop_hz"][0] == pytest.approx(expected_zone_mean - 1.0, abs=2e-3)
    assert d["zone_recovery_hz"][0] == pytest.approx(0.98 - expected_zone_mean, abs=2e-3)


def test_a_trace_still_rising_on_the_settled_straight_has_no_rise_time():
    layout = default_course()
    run = KnownRun(layout)
    lo, hi = next((x.start_m, x.end_m) for x in layout.sections if x.name == SETTLED_STRAIGHT)
    s = run.arrays["progress_m"][0]
    on = s >= lo
    run.arrays["frequency_hz"][0, on] += 0.2 * (s[on] - lo) / (hi - lo)    # a 20 % ramp
    assert ac.trial_dynamics(run)["rise_time_s"] == [None]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("ac") / "study"
    layout = default_course(straight_m=1.0, settled_m=0.5, max_time_s=20.0)
    return out, layout, ac.course_study(out, load_shipped(), layout, trials=2, threads=1,
                                        progress=False, course_name="tiny")


def test_study_on_a_tiny_course(tiny):
    out, _, result = tiny
    labels = [c.label for c in ac.ADAPTIVE_CONTROLLERS]
    assert result["controllers"] == labels == ["DIL", "DIL boost", "AFO"]
    for lab in labels:
        assert set(result["claims"][lab]) == {c.key for c in PAPER_CLAIMS}
        assert set(result["claims"][lab].values()) <= set(VERDICTS)
    # every alternative x phase x metric, against the DIL, Holm over the family
    assert len(result["vs_dil"]) == 2 * len(ac.VS_PHASES) * len(ac.VS_METRICS)
    assert {r["versus_dil"] for r in result["vs_dil"]} <= {
        "lower", "higher", "slightly lower", "slightly higher", "equivalent",
        "indistinguishable", "not testable"}
    # the boost rule rises within the 1 m straight; the DIL does not (about 100 s)
    assert result["dynamics"]["DIL boost"]["rise_time_s"]["n"] == 2
    assert result["dynamics"]["DIL"]["rise_time_s"]["n"] == 0
    assert set(result["fixed_summaries"]) == {"0.30 Hz", "1.60 Hz"}     # kept for a rejudge
    assert json.loads((out / "course.json").read_text()) == result
    md = (out / "course.md").read_text()
    assert "DIL boost" in md and "AFO" in md and "Holm" in md
    assert (out / "frequency.png").stat().st_size > 10_000


def test_fixed_trials_only_from_a_reproduce_run_of_the_same_settings(tiny, tmp_path):
    _, layout, _ = tiny
    weights = load_shipped()
    key = {"variant": {"name": "base"}, "trials": 2, "seed": 0, "layout": layout.to_json()}
    (tmp_path / "data.json").write_text(json.dumps({"key": key, "data": {}}))
    with pytest.raises(UserError, match="other trials, seed"):
        ac.fixed_from_reproduce(tmp_path, 2, 0, layout, ac.DEFAULT_VARIATION, weights)
    with pytest.raises(UserError, match="data.json"):
        ac.fixed_from_reproduce(tmp_path / "none", 2, 0, layout, ac.DEFAULT_VARIATION, weights)


def test_against_the_dil_a_consistent_difference_of_10_pairs_is_found():
    """Holm within one controller and phase (6 metrics): 10 pairs all in one direction
    (exact p 0.00195, x 6 = 0.0117) is a difference; the whole 48-test family could not
    find one (0.00195 x 48 > 0.05)."""
    def summary(shift):
        vals = {m: {"values": [1.0 + shift + 0.01 * i for i in range(10)]}
                for m in ("speed_mps", *ac.VS_METRICS)}
        return {p: vals for p in ac.VS_PHASES}

    rows = ac.vs_dil({"DIL": summary(0.0), "DIL boost": summary(0.5), "AFO": summary(0.0)})
    boost = [r for r in rows if r["controller"] == "DIL boost"]
    assert len(rows) == 2 * len(ac.VS_PHASES) * len(ac.VS_METRICS)
    assert {r["versus_dil"] for r in boost} == {"higher"}
    assert all(r["p_holm"] == pytest.approx(6 * 2 / 2 ** 10) for r in boost)
    assert {r["versus_dil"] for r in rows if r["controller"] == "AFO"} == {"equivalent"}
