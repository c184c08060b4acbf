"""CMA-ES baseline (pycma behind the PI^BB interface) and the learner's options
``--optimizer`` and ``--frequency-adaptation``: both optimizers resume bit for bit after
an interrupt; CMA-ES state round-trips exactly and refuses a tampered pickle."""

import base64
import json
import pickle

import numpy as np
import pytest

from locoadapt.cli import main
from locoadapt.errors import Interrupted
from locoadapt.experiments import learn as learn_mod
from locoadapt.experiments.learn import LearnConfig, Learner, make_engine, run_learning
from locoadapt.learn.cmaes import CMAES, CMAESConfig
from locoadapt.learn.pibb import PIBB


def _reward(x):
    return -float(np.sum((x - 0.3) ** 2))


def test_cmaes_maximises_and_state_round_trips_bit_for_bit():
    a = CMAES(np.zeros(12), CMAESConfig(n_rollouts=8), 3)
    start = _reward(a.mean)
    saved = None
    for i in range(40):
        x = a.ask()
        a.tell(x, [_reward(s) for s in x])
        if i == 9:
            saved = json.loads(json.dumps(a.state_dict()))
    assert _reward(a.mean) > 0.1 * start                        # 90 % of the error gone
    b = CMAES.from_state_dict(saved)
    assert b.iteration == 10
    for _ in range(30):
        x = b.ask()
        b.tell(x, [_reward(s) for s in x])
    np.testing.assert_array_equal(a.mean, b.mean)
    assert a.std == b.std and a.best_reward == b.best_reward


def test_cmaes_seeds_and_failed_rollouts():
    x1 = CMAES(np.zeros(4), seed=1).ask()
    np.testing.assert_array_equal(x1, CMAES(np.zeros(4), seed=1).ask())
    assert not np.array_equal(x1, CMAES(np.zeros(4), seed=2).ask())
    es = CMAES(np.zeros(4), CMAESConfig(n_rollouts=4), 0)
    x = es.ask()
    es.tell(x, [np.nan, 1.0, -np.inf, 0.5])                     # worst finite, no crash
    assert es.best_reward == 1.0 and np.all(np.isfinite(es.mean))
    with pytest.raises(ValueError, match="n_rollouts"):
        CMAESConfig(n_rollouts=1)


class _Evil:
    def __reduce__(self):
        import os
        return (os.getcwd, ())


def test_cmaes_state_refuses_foreign_pickles():
    d = CMAES(np.zeros(4), seed=0).state_dict()
    d["es"] = base64.b64encode(pickle.dumps(_Evil())).decode("ascii")
    with pytest.raises(ValueError, match="refused to load"):
        CMAES.from_state_dict(d)
    d["es"] = "not base64!"
    with pytest.raises(ValueError, match="'es'"):
        CMAES.from_state_dict(d)


@pytest.mark.parametrize("optimizer, cls", [("pibb", PIBB), ("cmaes", CMAES)])
def test_resume_after_an_interrupt_is_bit_identical(optimizer, cls, tmp_path, monkeypatch,
                                                    short_walk):
    """2 iterations of the short walk (2 runs of 4 rollouts), interrupted after the first:
    the second iteration runs from the restored state (mean, step size, covariance and
    paths, RNG), which is all an interrupt after iteration 2 of 3 tested too."""
    cfg = LearnConfig(task=short_walk, iterations=2, rollouts=4, runs=2, seed=1,
                      optimizer=optimizer)
    full = run_learning(cfg, tmp_path / "full", threads=1, progress=False, plots=False)
    step = Learner.step

    def interrupted_step(self):
        if self.iteration == 1:
            raise KeyboardInterrupt
        return step(self)

    monkeypatch.setattr(Learner, "step", interrupted_step)
    with pytest.raises(Interrupted, match="--resume"):
        run_learning(cfg, tmp_path / "part", threads=1, progress=False, plots=False)
    monkeypatch.setattr(Learner, "step", step)
    state = json.loads((tmp_path / "part" / "checkpoint.json").read_text())
    assert state["optimizers"][0]["kind"] == cls.__name__.upper()
    assert state["optimizers"][0]["iteration"] == 1
    resumed = run_learning(cfg, tmp_path / "part", threads=1, resume=True, progress=False,
                           plots=False)
    np.testing.assert_array_equal(full.base, resumed.base)
    assert (tmp_path / "part" / "progress.csv").read_text() == \
        (tmp_path / "full" / "progress.csv").read_text()
    a, b = (json.loads((tmp_path / d / "checkpoint.json").read_text()) for d in ("full", "part"))
    if optimizer == "cmaes":  # the pickle also holds pycma's wall-clock timers
        for sa, sb in zip(a["optimizers"], b["optimizers"], strict=True):
            ea, eb = CMAES.from_state_dict(sa)._es, CMAES.from_state_dict(sb)._es
            for get in (lambda e: e.mean, lambda e: e.sigma, lambda e: e.sm.C,
                        lambda e: e.pc, lambda e: e.adapt_sigma.ps,
                        lambda e: e.opts["randn"].rng.bit_generator.state["state"]["state"]):
                np.testing.assert_array_equal(get(ea), get(eb))
            sa.pop("es")
            sb.pop("es")
    assert a == b


def test_optimizers_differ_with_the_same_seeds_and_budget(tmp_path, short_walk):
    runs = {}
    for name in ("pibb", "cmaes"):
        cfg = LearnConfig(task=short_walk, iterations=1, rollouts=4, runs=1, seed=1, optimizer=name)
        learner = Learner(cfg, tmp_path / name, threads=1)
        learner.step()
        runs[name] = learner
    assert len(runs["pibb"].rows) == len(runs["cmaes"].rows) == 1     # same budget
    assert not np.array_equal(runs["pibb"].opts[0].mean, runs["cmaes"].opts[0].mean)


def test_run_config_fields_and_old_files():
    cfg = LearnConfig(task="walk", optimizer="cmaes", frequency_adaptation="dil")
    d = cfg.to_json()
    assert d["optimizer"] == "cmaes" and d["frequency_adaptation"] == "dil"
    assert LearnConfig.from_json(d, "x") == cfg
    old = LearnConfig(task="walk").to_json()           # the paper's protocol: as before
    assert "optimizer" not in old and "frequency_adaptation" not in old
    assert LearnConfig.from_json(old, "x") == LearnConfig(task="walk")
    from locoadapt.errors import UserError
    with pytest.raises(UserError, match="optimizer"):
        LearnConfig.from_json({**d, "optimizer": "adam"}, "run config file c.json")
    assert "--optimizer cmaes --frequency-adaptation dil" in learn_mod._command_line(cfg)


def test_frequency_adaptation_dil_adapts_the_cpg_during_rollouts():
    fixed = make_engine(LearnConfig(task="walk"))
    dil = make_engine(LearnConfig(task="walk", frequency_adaptation="dil"))
    assert not fixed.controller.adapt_frequency
    assert dil.controller.adapt_frequency and dil.controller.dil == dil.task.robot.dil
    assert dil.controller.frequency_hz == fixed.controller.frequency_hz == 0.30


@pytest.mark.parametrize("argv, needle", [
    (["learn", "walk", "--optimizer", "adam"], "--optimizer"),
    (["learn", "walk", "--frequency-adaptation", "afo"], "--frequency-adaptation"),
    (["learn", "walk", "--optimizer", "cmaes", "--rollouts", "1"], "--rollouts"),
])
def test_cli_bad_options(argv, needle, capsys, tmp_path):
    code = None
    try:
        code = main([*argv, "--out", str(tmp_path / "o")])
    except SystemExit as exc:       # argparse's own refusal
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o").exists()
