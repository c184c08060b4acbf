"""The future-work studies at a tiny size (the commands work and write their tables and
figures; the real sizes are in the README): rise (DIL, DIL boost, AFO on a 12 s straight)
and learning (PI^BB, CMA-ES, PI^BB with the DIL: 2 runs x 2 iterations x 2 rollouts, each
variant's weights evaluated on 2 rollouts); the per-variant pipeline (steer and climb from
each variant's own walk, combined) in tests/test_readme_commands.py."""

import json

import numpy as np
import pytest

from locoadapt.cli import main
from locoadapt.errors import UserError
from locoadapt.experiments.future_work import (
    LEARNING_VARIANTS,
    RISE_CONTROLLERS,
    combinable,
    iterations_to_fraction,
    learning_study,
    paired_p,
    parse_variants,
    rise_metrics,
    rise_study,
    variant_bases,
)


def test_rise_metrics_on_a_known_curve():
    t = np.arange(0, 60, 1 / 60)
    f = 1.0 - 0.7 * np.exp(-t / 5.0)     # within 5 % of 1.0 once 0.7 e^(-t/5) <= 0.05
    m = rise_metrics(t, f)
    assert m["rise_time_s"] == pytest.approx(5.0 * np.log(0.7 / 0.05 * m["settled_hz"]),
                                             abs=0.05)
    assert m["settled_hz"] == pytest.approx(1.0, abs=1e-3)
    assert m["peak_hz"] <= 1.0
    assert np.isnan(rise_metrics(t, 0.3 + t / 100)["rise_time_s"])    # still rising


def test_learning_statistics():
    assert iterations_to_fraction(np.array([0.0, 0.5, 0.95, 1.0])) == 2
    assert iterations_to_fraction(np.array([0.0, 0.0, 1.0])) == 2
    assert np.isnan(paired_p(np.ones(5), np.ones(5)))
    # 5 pairs, all in one direction: the smallest two-sided p, 2 / 2^5
    assert paired_p(np.arange(5) + 1.0, np.zeros(5)) == pytest.approx(0.0625)


def test_learning_study_writes_its_table_and_figure(tmp_path):
    rows = learning_study(tmp_path / "learn", runs=2, iterations=2, rollouts=2, threads=1,
                          eval_rollouts=2)
    assert [(r["optimizer"], r["frequency_adaptation"]) for r in rows] == [
        ("pibb", "fixed"), ("cmaes", "fixed"), ("pibb", "dil")]
    assert all(np.isfinite(r["final_reward_mean"]) for r in rows)
    assert (tmp_path / "learn" / "learning.png").stat().st_size > 10_000
    cfg = json.loads((tmp_path / "learn" / "learn-cmaes-fixed" / "config.json").read_text())
    assert cfg["optimizer"] == "cmaes"
    again = learning_study(tmp_path / "learn", runs=2, iterations=2, rollouts=2, threads=1,
                           eval_rollouts=2)
    assert [r["final_reward_mean"] for r in again] == [r["final_reward_mean"] for r in rows]
    # each variant's final weights evaluated like `locoadapt evaluate walk` (kept, reused)
    ev = json.loads((tmp_path / "learn" / "learn-pibb-dil" / "evaluation.json").read_text())
    assert ev["n"] == 2 and ev["task"] == "walk"
    assert all(np.isfinite(r["eval_speed_mps_mean"]) and r["eval_n"] == 2 for r in rows)
    assert "| pibb-dil |" in (tmp_path / "learn" / "learning.md").read_text()
    # the per-variant pipeline (steer from each variant's walk, combine) runs as the
    # README's commands: tests/test_readme_commands.py, part "learning" (_check_learning)


def test_variant_names_and_study_bases(tmp_path):
    assert parse_variants(None) == tuple(LEARNING_VARIANTS)
    assert parse_variants("pibb-dil, pibb-fixed") == (("pibb", "fixed"), ("pibb", "dil"))
    for bad in ("", "sgd-fixed", "pibb-dil,pibb"):
        with pytest.raises(UserError, match="--variants"):
            parse_variants(bad)
    assert variant_bases(None, LEARNING_VARIANTS) == {v: None for v in LEARNING_VARIANTS}
    assert set(variant_bases("w.json", LEARNING_VARIANTS).values()) == {"w.json"}
    (tmp_path / "learn-pibb-fixed").mkdir()
    (tmp_path / "learn-pibb-fixed" / "weights.json").write_text("{}")
    assert variant_bases(str(tmp_path), [("pibb", "fixed")]) == {
        ("pibb", "fixed"): str(tmp_path / "learn-pibb-fixed")}
    with pytest.raises(UserError, match="learn-cmaes-fixed"):
        variant_bases(str(tmp_path), LEARNING_VARIANTS)
    with pytest.raises(UserError, match="no learning variant"):
        combinable(tmp_path, [tmp_path / "none"])


def test_bad_input_is_one_line_exit_2(tmp_path, capsys):
    assert main(["study", "rise", "--seconds", "5", "--out", str(tmp_path / "r")]) == 2
    assert "--seconds" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["study", "learning", "--task", "fly", "--out", str(tmp_path / "l")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--task" in err[0]
    assert not (tmp_path / "r").exists() and not (tmp_path / "l").exists()


def test_rise_study_command_writes_its_table_and_figure(tmp_path, capsys, monkeypatch):
    """``locoadapt study rise`` at 12 s, 1 trial (one run of the study serves both the
    command's output and the study's table and figure)."""
    import locoadapt.experiments.future_work as fw

    returned = []

    def keep(*args, **kw):
        returned.append(rise_study(*args, **kw))
        return returned[-1]

    monkeypatch.setattr(fw, "rise_study", keep)
    out = tmp_path / "rise"
    assert main(["study", "rise", "--seconds", "12", "--out", str(out), "--threads", "1"]) == 0
    printed = capsys.readouterr().out
    assert printed.count('"controller"') == len(RISE_CONTROLLERS) and "null" in printed
    [rows] = returned
    assert [r["controller"] for r in rows] == list(RISE_CONTROLLERS)
    assert all(r["peak_hz"] > 0.35 for r in rows)       # every one rose from 0.30 Hz
    saved = json.loads((out / "rise.json").read_text())["rows"]
    assert saved[0]["rise_time_s"] is None               # fixed beta: no rise within 12 s
    assert (out / "rise.png").stat().st_size > 10_000
    assert len((out / "rise.csv").read_text().splitlines()) == 1 + len(rows)


def test_a_boost_gain_names_its_controller_and_reaches_the_dil():
    from locoadapt.experiments.course import ControllerSpec
    from locoadapt.robots.morf import MORF

    spec = ControllerSpec(adaptive=True, beta_rule="boost", beta_rule_gain=20.0)
    assert spec.label == "DIL boost k20"
    assert spec.config(MORF).dil.beta_rule_gain == 20.0
    assert ControllerSpec(adaptive=True, beta_rule="boost").config(MORF).dil.beta_rule_gain \
        == MORF.dil.beta_rule_gain
