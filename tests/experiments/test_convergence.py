"""The convergence study on a short run (issue 16): one figure, the walking speed at
1.1 Hz, converges between 1/960 and 1/1920 s within its noise floor; the noise floor is
a real spread (not 0, not the size of the figure); a figure with a made-up timestep trend
is judged not converged; the table and files are written."""

import json

import numpy as np
import pytest

from locoadapt.experiments.convergence import (
    ConvergenceConfig,
    adoption,
    converged,
    judge,
    run_study,
    write_study,
)
from locoadapt.learn.weights import load_shipped


@pytest.fixture(scope="module")
def short_study():
    cfg = ConvergenceConfig(timesteps_s=(1 / 960, 1 / 1920), frequencies_hz=(1.1,),
                            rollouts=4, seconds=4.0, threads=1)
    return run_study(cfg, load_shipped(), progress=False)


def test_speed_converges_within_its_noise_floor(short_study):
    assert converged(short_study, "speed_mps", 1.1) is True
    rows = short_study["figures"]["speed_mps"]["1.1"]["rows"]
    coarse, ref = rows
    assert ref["timestep_s"] == pytest.approx(1 / 1920) and ref["error"] == 0.0
    assert 0 < coarse["noise_floor"] < 0.1 * ref["mean"]        # a real, small spread
    assert abs(coarse["error"]) <= coarse["noise_floor"]
    assert coarse["substeps_per_tick"] == 16 and ref["substeps_per_tick"] == 32


def test_a_trend_larger_than_the_noise_is_not_converged():
    rng = np.random.default_rng(0)
    base = 1.0 + 0.01 * rng.normal(size=8)
    j = judge({1 / 480: base + 0.05, 1 / 960: base + 0.03, 1 / 1920: base})
    assert j["converged"] is False
    assert judge({1 / 960: base + 0.001, 1 / 1920: base})["converged"] is True


def test_outputs(short_study, tmp_path):
    write_study(tmp_path, short_study)
    data = json.loads((tmp_path / "results.json").read_text())
    assert set(data["figures"]) >= {"slippage", "slip_distance_m",
                                    "cost_of_transport_electrical_no_standby"}
    table = (tmp_path / "results.md").read_text()
    assert "| speed_mps | 1.1 |" in table


def test_adoption_takes_the_cheapest_timestep_within_5_percent_or_the_noise():
    """Synthetic figures (8 paired rollouts): "a" is 3% off at 1/240 s and 8% off at
    1/120 s; "b" is noisy (floor above 5%) and 6% off at both: 1/240 s is adopted, the
    cheaper 1/120 s fails on "a" alone."""
    rng = np.random.default_rng(1)
    a = 1.0 + 0.002 * rng.normal(size=8)
    b = 1.0 + 0.3 * rng.normal(size=8)
    steps = (1 / 120, 1 / 240, 1 / 480, 1 / 1920)
    result = {"config": {"timesteps_s": list(steps)},
              "figures": {"a": {"1.1": judge({1 / 120: a * 1.08, 1 / 240: a * 1.03,
                                              1 / 480: a * 1.01, 1 / 1920: a})},
                          "b": {"1.1": judge({1 / 120: b + 0.06, 1 / 240: b + 0.06,
                                              1 / 480: b, 1 / 1920: b})}},
              "wall_by_run_s": {"1.1 Hz, 1/120 s": 1.0, "1.1 Hz, 1/240 s": 2.0,
                                "1.1 Hz, 1/480 s": 4.0, "1.1 Hz, 1/1920 s": 16.0,
                                "DIL, 1/480 s": 4.0, "DIL, 1/240 s": 2.0}}
    adopt = adoption(result, 1 / 480)
    rows = {round(1 / r["timestep_s"]): r for r in adopt["rows"]}
    assert not rows[120]["passes"] and len(rows[120]["failed"]) == 1
    assert rows[120]["failed"][0].startswith("a @ 1.1")
    assert rows[240]["passes"] and rows[480]["passes"]
    assert adopt["adopted_timestep_s"] == 1 / 240 and adopt["current_passes"] is True
    assert rows[240]["speedup_vs_current"] == 2.0       # (4 + 4) / (2 + 2)


def test_cycles_make_every_frequency_walk_as_many_gait_cycles():
    cfg = ConvergenceConfig(seconds=10.0, cycles=12)
    assert cfg.walk_seconds(0.3, 1.3) == pytest.approx(1.3 + 40.0)
    assert cfg.walk_seconds(1.6, 1.3) == 10.0                   # the least duration
    assert ConvergenceConfig(seconds=10.0).walk_seconds(0.3, 1.3) == 10.0
    with pytest.raises(ValueError, match="cycles"):
        ConvergenceConfig(cycles=0)


def test_a_study_in_cycles_records_each_frequencys_duration():
    cfg = ConvergenceConfig(timesteps_s=(1 / 480, 1 / 960), frequencies_hz=(1.6,),
                            rollouts=2, seconds=2.0, cycles=2, threads=1)
    result = run_study(cfg, load_shipped(), progress=False)
    assert result["config"]["seconds_by_frequency"] == {"1.6": pytest.approx(1.3 + 2 / 1.6)}
    from locoadapt.experiments.convergence import render_table

    assert "2 gait cycles after the metrics start (2.55 s at 1.6 Hz)" in render_table(result)


def test_a_solver_variant_is_judged_against_the_same_reference():
    from locoadapt.experiments.convergence import PhysicsVariant, render_adoption, render_table

    var = PhysicsVariant(1 / 480, cone="pyramidal", impratio=1.0)
    assert var.name == "1/480 s, cone=pyramidal, impratio=1"
    cfg = ConvergenceConfig(timesteps_s=(1 / 480, 1 / 960), frequencies_hz=(1.1,),
                            rollouts=3, seconds=3.0, threads=1, variants=(var,))
    result = run_study(cfg, load_shipped(), progress=False)
    row = result["variants"][var.name]["figures"]["speed_mps"]["1.1"]
    plain = result["figures"]["speed_mps"]["1.1"]["rows"][0]       # 1/480 s, MJCF options
    assert row["n"] == 3 and row["substeps_per_tick"] == 8
    assert row["error"] != plain["error"]            # the options really changed the physics
    assert row["noise_floor"] == plain["noise_floor"]                # the same reference
    adopt = result["adoption"]
    assert [r["setting"] for r in adopt["rows"]] == ["1/480 s", var.name]
    assert adopt["rows"][1]["wall_s"] > 0
    assert var.name in render_adoption(adopt) and "Solver variants" in render_table(result)


@pytest.mark.parametrize("text, words", [
    ("1/480,cone=round", "cone"), ("1/480,impratio=-1", "impratio"),
    ("1/480,iterations=x", "iterations"), ("1/480,speed=2", "NAME"), ("1/480", "option"),
])
def test_bad_variants_are_refused_naming_the_field(text, words):
    from locoadapt.experiments.convergence import parse_variant

    with pytest.raises(ValueError, match=words):
        parse_variant(text)
