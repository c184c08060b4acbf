"""Learning pipeline: a short seeded run improves and is deterministic; resume equals an
uninterrupted run; weights files are validated."""

import json

import numpy as np
import pytest

from locoadapt.cli import main
from locoadapt.errors import UserError
from locoadapt.experiments.learn import LearnConfig, Learner
from locoadapt.learn.weights import WeightSet, load_weights


def short_run(tmp_path, name, iterations, cfg=None):
    cfg = cfg or LearnConfig(task="walk", iterations=iterations, rollouts=8, runs=1, seed=3)
    learner = Learner(cfg, tmp_path / name, threads=1)
    while learner.iteration < iterations:
        learner.step()
    return learner


def test_short_learning_improves_and_is_deterministic(tmp_path):
    """5 iterations of 6 rollouts of the full 6 s walk (seed 3). Measured: the mean reward
    of iterations 2-4 beats that of 0-1 by 0.37 (seeds 0, 1, 2: 0.29, 0.13, 0.17), so the
    0.05 margin still needs learning, not luck. A second run of the same seed repeats the
    first 2 iterations bit for bit (rows and mean): unseeded randomness in the sampling,
    the episode or the update shows from the first iteration on."""
    cfg = LearnConfig(task="walk", iterations=5, rollouts=6, runs=1, seed=3)
    a = Learner(cfg, tmp_path / "a", threads=1)
    means = []
    while a.iteration < cfg.iterations:
        a.step()
        means.append(a.opts[0].mean.copy())
    b = short_run(tmp_path, "b", 2, cfg)
    assert a.rows[:2] == b.rows                               # same seed, same result
    assert np.array_equal(means[1], b.opts[0].mean)
    ra = [r["reward_mean"] for r in a.rows]
    assert np.mean(ra[-3:]) > np.mean(ra[:2]) + 0.05          # it learns to move forward


def test_resume_equals_uninterrupted(tmp_path, short_walk):
    """2 iterations of the short walk, "killed" after the first: the resumed run continues
    from restored optimizer, RNG and progress state, as after 2 of 3 iterations."""
    cfg = LearnConfig(task=short_walk, iterations=2, rollouts=4, runs=2, seed=1)
    full = short_run(tmp_path, "full", 2, cfg)
    w_full = full.finish()
    part = Learner(cfg, tmp_path / "part", threads=1)
    part.step()
    del part                                                  # "killed" after iteration 1
    with pytest.raises(UserError, match="--resume"):
        Learner(cfg, tmp_path / "part", threads=1)
    resumed = Learner(cfg, tmp_path / "part", threads=1, resume=True)
    assert resumed.iteration == 1
    resumed.step()
    w_res = resumed.finish()
    assert np.array_equal(w_full.base, w_res.base)
    assert (tmp_path / "part" / "progress.csv").read_text() == \
        (tmp_path / "full" / "progress.csv").read_text()


def test_weights_learned_at_another_cpg_frequency_load_back(tmp_path, short_walk):
    """The weights file records the network's RBF settings, not the CPG's run frequency, so
    a run at 0.6 Hz (a sweep over frequency_hz) writes weights that load again."""
    cfg = LearnConfig(task=short_walk, iterations=1, rollouts=2, runs=1, seed=1, frequency_hz=0.6)
    short_run(tmp_path, "f", 1, cfg).finish()
    ws = load_weights(tmp_path / "f" / "weights.json")
    assert ws.meta["learning_frequency_hz"] == pytest.approx(0.30)


def test_resume_with_other_settings_is_refused(tmp_path, short_walk):
    cfg = LearnConfig(task=short_walk, iterations=2, rollouts=4, runs=1, seed=1)
    Learner(cfg, tmp_path / "x", threads=1).step()
    other = LearnConfig(task=short_walk, iterations=2, rollouts=4, runs=1, seed=2)
    with pytest.raises(UserError, match="seed"):
        Learner(other, tmp_path / "x", threads=1, resume=True)


def test_weights_roundtrip_and_bad_files(tmp_path):
    ws = WeightSet(np.arange(60.0).reshape(20, 3) / 100, {"steer": np.ones((20, 3))})
    ws.save(tmp_path / "w.json")
    back = load_weights(tmp_path / "w.json")
    assert np.array_equal(back.base, ws.base) and np.all(back.module("steer") == 1)
    assert np.all(back.module("climb") == 0)
    d = json.loads((tmp_path / "w.json").read_text())
    cases = {
        "version": ({**d, "version": 9}, "version"),
        "shape": ({**d, "base": [[0.0] * 3] * 19}, "base"),
        "module": ({**d, "modules": {"fly": d["base"]}}, "modules"),
        "format": ({**d, "format": "x"}, "format"),
    }
    for name, (content, field) in cases.items():
        p = tmp_path / f"{name}.json"
        p.write_text(json.dumps(content))
        with pytest.raises(UserError, match=field):
            load_weights(p)
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(UserError, match="broken.json"):
        load_weights(tmp_path / "broken.json")
    with pytest.raises(UserError, match="missing.json"):
        load_weights(tmp_path / "missing.json")


@pytest.mark.parametrize("argv,needle", [
    (["learn", "walk", "--iterations", "0"], "--iterations"),
    (["learn", "walk", "--rollouts", "-3"], "--rollouts"),
    (["learn", "fly"], "invalid choice"),
    (["course", "--motor-performance", "1.5"], "--motor-performance"),
    (["nosuchcommand"], "invalid choice"),
])
def test_cli_bad_options_one_line_exit_2(argv, needle, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_cli_bad_weights_file_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "w.json"
    bad.write_text("[1, 2]")
    assert main(["evaluate", "walk", "--weights", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "w.json" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("task", ["walk", "steer", pytest.param("climb", marks=pytest.mark.xfail(
    strict=True, reason="known defect (issue 16, README 'Known defects'): on the base gait "
    "learned at 1/960 s, 6 of 16 climbing rollouts at iteration 10's exploration noise sit "
    "at the instability cap, and in the shipped climb run every rollout did for its first "
    "20 iterations"))])
def test_instability_is_informative_in_learning_rollouts(task, tmp_path):
    """Rollouts as PI^BB draws them after iteration 10 (the learned weights of the shipped
    run plus the exploration noise of iteration 10, 16 rollouts) stay below the instability
    cap (fewer than 10% at it), differ from each other, and the weighted term is not
    negligible against the reward. The earlier deg^2 definition sat at the cap in every
    steer and climb rollout of its progress logs."""
    from locoadapt import metrics
    from locoadapt.learn.weights import load_shipped

    cfg = LearnConfig(task=task, iterations=1, rollouts=16, runs=1, seed=0)
    learner = Learner(cfg, tmp_path / task, threads=1)
    shipped = load_shipped()
    learns = learner.engine.task.learns
    mean = (shipped.base if learns is None else shipped.module(learns.name)).reshape(-1)
    rng = np.random.default_rng(0)
    samples = mean + rng.normal(0.0, cfg.pibb.std_at(10), (16, mean.size))
    res = learner.engine.evaluate(samples, rng)
    gamma = res.terms["instability"]
    assert np.mean(gamma >= metrics.INSTABILITY_CAP) < 0.1, gamma
    assert np.std(gamma) > 0.01 * np.mean(gamma)
    weighted = abs(learner.engine.task.reward_weights["instability"]) * np.mean(gamma)
    assert weighted > 0.05 * np.mean(np.abs(res.rewards)), (weighted, np.mean(res.rewards))
