"""The verdict code on synthetic course data of known structure (identical samples, a large
paired effect, a small effect within the margin, all-zero counts), the pairing check, the
robustness count, and the report's and the claim table's sections."""

import json

import numpy as np
import pytest

from locoadapt.errors import UserError
from locoadapt.experiments import stats as st
from locoadapt.experiments.course import DIL, FIXED_HIGH, FIXED_LOW, MATCHED_LABEL
from locoadapt.experiments.reproduce import (
    PAPER_CLAIMS,
    README_BEGIN,
    README_END,
    ReproduceConfig,
    Variant,
    check_paired,
    claims_table,
    judge,
    read_claims,
    readme_table,
    render_report,
    render_table,
    robustness,
    update_readme,
)

PHASES = ("course", "settled straight", "steering", "steps")
METRICS = ("cost_of_transport", "cost_of_transport_electrical", "tracking_error",
           "tracking_error_delayed", "heading_error", "roll", "tilt", "slippage",
           "slip_distance_m", "speed_mps",
           "mean_power_w", "mean_electrical_power_w", "mean_frequency_hz",
           "frequency_straight_hz", "rise_time_s")
N = 10


def entry(v):
    v = np.asarray(v, dtype=float)
    return {"mean": float(v.mean()), "std": float(v.std()), "values": v.tolist()}


def fake_data(values_by_label, stuck=None, windows=None, variation=None):
    """Every metric of every phase takes the controller's per-trial values; ``stuck``:
    label -> stuck risers per trial (of 3); the DIL's frequency ``windows``."""
    summary = {}
    for label, vals in values_by_label.items():
        metrics = {k: entry(vals) for k in METRICS}
        s = np.zeros(len(vals)) if stuck is None else np.asarray(stuck[label], dtype=float)
        counts = {"stuck_risers": entry(s), "stuck_rate": entry(s / 3),
                  "risers": entry([3.0] * len(vals))}
        summary[label] = {p: {**metrics, **(counts if p in ("course", "steps") else {})}
                          for p in PHASES}
        summary[label]["variation"] = variation
    return {"trials": len(next(iter(values_by_label.values()))), "seed": 0,
            "summary": summary, "windows": windows or {}, "matched_hz": [1.1] * N}


def rows_by_key(j):
    return {r.key: r for c in j.claims for r in c.rows}


def claim(j, key):
    return next(c for c in j.claims if c.claim.key == key)


BASE = 1.0 + 0.01 * np.arange(N)           # 10 different robots


def test_identical_samples():
    """Every controller gives the same value on every trial: no ordering of the paper holds
    (the difference is 0, inside the margin: not reproduced), "DIL ~ 1.6 Hz" does."""
    labels = (FIXED_LOW.label, DIL.label, FIXED_HIGH.label, MATCHED_LABEL)
    j = judge(fake_data({lab: BASE for lab in labels}))
    for r in rows_by_key(j).values():
        if r.claim == "lowering":
            continue
        assert r.t.diff == 0 and r.t.p == 1.0
        assert r.verdict == (st.REPRODUCED if r.relation == "~" else st.NOT_REPRODUCED), r.key
    assert claim(j, "tracking").verdict == st.NOT_REPRODUCED
    assert claim(j, "slippage").verdict == st.NOT_REPRODUCED      # its orderings fail
    assert claim(j, "frequency").verdict == st.CALIBRATED
    assert all(r.t.equivalent and not r.t.significant for r in j.matched
               if r.claim != "stuck")


def test_large_paired_effect():
    """0.30 Hz < DIL < 1.6 Hz by 6 and 12 in every trial, on top of a trial-to-trial
    spread 2.5x larger: reproduced where the paper orders them so, opposite where it orders
    them the other way (CoT: DIL lowest), and the paired test finds what the unpaired one
    misses."""
    rng = np.random.default_rng(0)
    low = 40.0 + 15.0 * rng.standard_normal(N)          # large trial-to-trial variation
    data = fake_data({FIXED_LOW.label: low, DIL.label: low + 6.0,
                      FIXED_HIGH.label: low + 12.0, MATCHED_LABEL: low + 6.0})
    j = judge(data)
    by = rows_by_key(j)
    r = by["tracking | course | 0.30 Hz < DIL"]
    assert r.verdict == st.REPRODUCED
    assert r.t.p == pytest.approx(st.signed_rank_floor(N)) and r.t.p_mann_whitney > 0.05
    assert r.t.diff == pytest.approx(-6.0) and r.t.ci[1] < 0
    assert r.t.effect_r == -1.0
    assert claim(j, "tracking").verdict == st.REPRODUCED
    assert by["cot | course | DIL < 0.30 Hz"].verdict == st.OPPOSITE
    assert claim(j, "cot").verdict == st.OPPOSITE
    # "DIL ~ 1.6 Hz" (slippage): a difference beyond the 10% margin, significant
    assert by["slippage | course | DIL ~ 1.60 Hz"].verdict == st.NOT_REPRODUCED
    assert all(c.p_adjusted >= c.p for c in (x.t for x in by.values()) if np.isfinite(c.p))


def test_small_effect_within_the_margin():
    """DIL and 1.6 Hz differ by +-0.2% of the mean, alternating in sign, with a margin of
    10%: an ordering is absent (not reproduced), a "no difference" is reproduced."""
    wiggle = 0.002 * np.array([1, -1, 2, -2, 1, -1, 3, -2, 1, -1.5])
    data = fake_data({FIXED_LOW.label: BASE * 0.5, DIL.label: BASE * (1 + wiggle),
                      FIXED_HIGH.label: BASE, MATCHED_LABEL: BASE})
    by = rows_by_key(judge(data))
    same = by["slippage | course | DIL ~ 1.60 Hz"]
    assert not same.t.significant and same.t.equivalent
    assert same.verdict == st.REPRODUCED
    order = by["roll | course | DIL < 1.60 Hz"]
    assert order.verdict == st.NOT_REPRODUCED
    assert by["roll | course | 0.30 Hz < DIL"].verdict == st.REPRODUCED


def test_inconclusive_when_neither_different_nor_equivalent():
    rng = np.random.default_rng(5)
    data = fake_data({FIXED_LOW.label: BASE, DIL.label: BASE * (1 + 0.5 * rng.standard_normal(N)),
                      FIXED_HIGH.label: BASE * (1 + 0.5 * rng.standard_normal(N))})
    r = rows_by_key(judge(data))["roll | course | DIL < 1.60 Hz"]
    assert not r.t.significant and not r.t.equivalent
    assert r.verdict == st.INCONCLUSIVE


def test_all_zero_counts():
    """Nobody gets stuck: "never with the DIL / 0.30 Hz" is reproduced, the paper's 66.7% at
    1.6 Hz is not (0 of 10 trials excludes it), the orderings are absent; none is dropped."""
    labels = (FIXED_LOW.label, DIL.label, FIXED_HIGH.label)
    j = judge(fake_data({lab: BASE for lab in labels}))
    c = claim(j, "stuck")
    assert {r.controller: r.verdict for r in c.rates} == {
        FIXED_HIGH.label: st.NOT_REPRODUCED, DIL.label: st.REPRODUCED,
        FIXED_LOW.label: st.REPRODUCED}
    assert [r.verdict for r in c.rows] == [st.NOT_REPRODUCED, st.NOT_REPRODUCED]
    assert c.verdict == st.NOT_REPRODUCED
    assert j.stuck_trials[FIXED_HIGH.label] == (0, N)
    # the paper's result: 1.6 Hz stuck in 2 of 3 climbs of every trial, the others never
    j2 = judge(fake_data({lab: BASE for lab in labels},
                         stuck={FIXED_LOW.label: [0] * N, DIL.label: [0] * N,
                                FIXED_HIGH.label: [2] * N}))
    assert claim(j2, "stuck").verdict == st.REPRODUCED
    assert j2.fisher[f"{DIL.label} vs {FIXED_HIGH.label}"] < 1e-4


def test_frequency_drops_within_trials():
    settled = 1.08 + 0.01 * np.arange(N)
    windows = {"settled straight": settled, "steering": settled - 0.04,
               "before slow zone": settled, "slow zone": settled - 0.1,
               "after slow zone": settled, "approach": settled,
               "steps": settled + 0.001 * np.array([1, -1] * 5), "finish": settled}
    data = fake_data({FIXED_LOW.label: BASE, DIL.label: BASE, FIXED_HIGH.label: BASE},
                     windows={k: list(v) for k, v in windows.items()})
    j = judge(data)
    c = claim(j, "lowering")
    v = {r.phase: r.verdict for r in c.rows}
    assert v["steering vs settled straight"] == st.REPRODUCED
    assert v["slow zone vs the 1.5 m before it"] == st.REPRODUCED
    assert v["steps vs approach"] == st.NOT_REPRODUCED            # +-0.001 Hz: absent
    assert c.verdict == st.NOT_REPRODUCED
    rec = next(r for r in j.drops if r.phase.startswith("1.5 m after"))
    assert rec.verdict is None and rec.t.diff == pytest.approx(0.1)


def test_pairing_is_checked():
    data = fake_data({FIXED_LOW.label: BASE, DIL.label: BASE})
    data["summary"][DIL.label]["variation"] = {"friction": [1.0] * N}
    with pytest.raises(ValueError, match="not the same robot"):
        check_paired(data["summary"])
    data = fake_data({FIXED_LOW.label: BASE, DIL.label: BASE[:5]})
    with pytest.raises(ValueError, match="not paired"):
        check_paired(data["summary"])


def test_robustness_counts_variants_that_keep_the_verdict():
    labels = (FIXED_LOW.label, DIL.label, FIXED_HIGH.label, MATCHED_LABEL)
    base = judge(fake_data({lab: BASE for lab in labels}))
    flipped = judge(fake_data({FIXED_LOW.label: BASE, DIL.label: BASE + 1,
                               FIXED_HIGH.label: BASE + 2, MATCHED_LABEL: BASE + 1}))
    rob = robustness(base, [(Variant("a"), base), (Variant("b"), flipped)])
    assert rob["claim:tracking"] == (1, 2)
    assert rob["claim:frequency"] == (2, 2)
    assert robustness(base, None) == {}


def test_report_and_claim_table(tmp_path):
    labels = (FIXED_LOW.label, DIL.label, FIXED_HIGH.label, MATCHED_LABEL)
    data = fake_data({lab: BASE * (k + 1) for k, lab in enumerate(labels)})
    j = judge(data)
    cfg = ReproduceConfig(quick=True)
    table = claims_table(data, j, {}, cfg, None)
    assert [r["key"] for r in table["claims"]] == [c.key for c in PAPER_CLAIMS]
    assert all(r["verdict"] in st.VERDICTS for r in table["claims"])
    text = render_report(data, j, "shipped", 1.0, [], cfg, 35.0, table=table)
    for needle in ("Quick run", "stated before the numbers", "Wilcoxon signed-rank",
                   "Holm's, within each family", "p (Mann-Whitney)", "p (TOST)",
                   "trials with a stuck riser", "frequency-matched", "One sentence per claim",
                   "Power: trials needed", "locoadapt reproduce --sensitivity", "35 s",
                   "Health of the measurement", render_table(table)):
        assert needle in text, needle
    # the README's table is rendered from claims.json, between the markers
    claims = tmp_path / "claims.json"
    claims.write_text(json.dumps(table))
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n{README_BEGIN}\nold\n{README_END}\n\nrest\n")
    update_readme(claims, readme)
    assert readme_table(readme.read_text()) == render_table(table)
    assert readme.read_text().endswith("\n\nrest\n")
    assert json.loads((tmp_path / "docs" / "reproduce_claims.json").read_text()) == table


def test_claims_file_errors(tmp_path):
    with pytest.raises(UserError, match="not found"):
        read_claims(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "locoadapt-claims-1", "claims": [{"claim": "x", "here": "y", '
                   '"verdict": "partly", "beyond_matched": "", "robustness": ""}]}')
    with pytest.raises(UserError, match="verdict"):
        read_claims(bad)
    with pytest.raises(UserError, match="markers"):
        readme_table("no table here")


def test_what_adaptation_adds_sentence():
    """DIL below its matched controller by 20% on every phase: adaptation adds; equal to
    it while beating both fixed frequencies: the advantage is only against those."""
    from locoadapt.experiments.reproduce import adaptation_sentence

    data = fake_data({FIXED_LOW.label: BASE * 2, DIL.label: BASE * 0.8,
                      FIXED_HIGH.label: BASE * 3, MATCHED_LABEL: BASE})
    j = judge(data)
    sentence, short = adaptation_sentence(j, claim(j, "heading"))
    assert short == "lower on settled straight, steering, steps"
    assert "beyond its settled frequency" in sentence and "whole course" in sentence
    data = fake_data({FIXED_LOW.label: BASE * 2, DIL.label: BASE,
                      FIXED_HIGH.label: BASE * 3, MATCHED_LABEL: BASE})
    j = judge(data)
    assert claim(j, "heading").verdict == st.REPRODUCED
    sentence, short = adaptation_sentence(j, claim(j, "heading"))
    assert short == "none (only vs the far-away fixed ones)"
    assert "only against the two far-away fixed frequencies" in sentence


def test_slippage_is_judged_on_the_slip_distance_with_the_literal_figure_beside():
    """The slip distance per stance orders 0.30 Hz < DIL ~ 1.6 Hz; the paper's literal
    slippage says the opposite (0.30 Hz highest): the verdict follows the slip distance,
    and the claim table shows both."""
    labels = (FIXED_LOW.label, DIL.label, FIXED_HIGH.label, MATCHED_LABEL)
    scale = {FIXED_LOW.label: 1.0, DIL.label: 2.0, FIXED_HIGH.label: 2.0, MATCHED_LABEL: 2.0}
    data = fake_data({lab: BASE * scale[lab] for lab in labels})
    for lab in labels:                                  # the literal figure reversed
        data["summary"][lab]["course"]["slippage"] = entry(BASE * (3.0 - scale[lab]))
    j = judge(data)
    c = claim(j, "slippage")
    assert c.claim.metric == "slip_distance_m" and c.claim.beside == "slippage"
    assert {r.metric for r in c.rows} == {"slip_distance_m"}
    assert c.verdict == st.REPRODUCED
    table = claims_table(data, j, {}, ReproduceConfig(quick=True), None)
    here = next(r["here"] for r in table["claims"] if r["key"] == "slippage")
    assert here.startswith("course, slip_distance_m: 0.30 Hz 1.04, DIL 2.09")
    assert "the paper's slippage (not judged): 0.30 Hz 2.09, DIL 1.04" in here
