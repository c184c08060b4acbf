"""The frequency-matched fixed controller and the sensitivity variants on a tiny course
(real MuJoCo): trial i holds its own frequency, the variants change the model, a variant
already run is reused."""

import json

import numpy as np
import pytest

from locoadapt.control.cpg import hz_to_phi, phi_to_hz
from locoadapt.experiments.course import (
    DIL,
    MATCHED_LABEL,
    ControllerSpec,
    CourseConfig,
    matched_to,
    run_course,
)
from locoadapt.experiments.reproduce import (
    ReproduceConfig,
    Variant,
    judge,
    robustness,
    run_controllers,
    sensitivity,
    variant_model,
)
from locoadapt.learn.weights import load_shipped
from locoadapt.sim.randomize import DEFAULT_VARIATION
from locoadapt.tasks.course import default_course, make_course_task

TINY = default_course(straight_m=2.0, settled_m=1.0, max_time_s=6.0)


@pytest.fixture(scope="module")
def tiny_runs():
    """The four controllers on TINY, 2 trials, seed 1: run once, shared by the test of the
    runs themselves and as the base run of the sensitivity test."""
    return run_controllers(load_shipped(), TINY, 2, 1, DEFAULT_VARIATION, 0, progress=False)


def test_matched_controller_holds_each_trials_frequency():
    weights = load_shipped()
    hz = (0.5, 0.9)
    spec = ControllerSpec(adaptive=False, frequency_hz=0.7, trial_frequencies_hz=hz)
    assert spec.label == MATCHED_LABEL
    run = run_course(CourseConfig(controller=spec, trials=2, seed=3), weights, TINY,
                     progress=False)
    f = run["frequency_hz"]
    for i, target in enumerate(hz):
        expect = phi_to_hz(hz_to_phi(target, 60.0), 60.0)
        np.testing.assert_allclose(f[i, : int(run.end_tick[i])], expect, rtol=1e-12)
    with pytest.raises(ValueError, match="2 per-simulation frequencies for 3 simulations"):
        run_course(CourseConfig(controller=spec, trials=3), weights, TINY, progress=False)
    with pytest.raises(ValueError, match="fixed frequency"):
        ControllerSpec(adaptive=True, trial_frequencies_hz=hz)


def test_four_controllers_share_the_robot_and_matched_follows_the_dil(tiny_runs):
    runs = tiny_runs
    assert list(runs) == ["0.30 Hz", "DIL", "1.60 Hz", MATCHED_LABEL]
    draws = [r.result.variation.summary() for r in runs.values()]
    assert all(d == draws[0] for d in draws)
    settled = runs[DIL.label].trial_metrics["course"]["frequency_straight_hz"]
    np.testing.assert_allclose(runs[MATCHED_LABEL].config.controller.trial_frequencies_hz,
                               settled)
    assert matched_to(runs[DIL.label]) == runs[MATCHED_LABEL].config.controller


def test_variant_model_scales_gain_and_friction():
    weights = load_shipped()
    task = make_course_task(weights.robot, TINY)
    nominal = task.build_model()
    m = variant_model(task, Variant("x", full_pwm_error_rad=0.11, friction_scale=0.5), 0.22)
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], 2 * nominal.actuator_gainprm[:, 0])
    np.testing.assert_allclose(m.actuator_biasprm[:, 1], 2 * nominal.actuator_biasprm[:, 1])
    np.testing.assert_allclose(m.geom_friction[:, 0], 0.5 * nominal.geom_friction[:, 0])


def test_sensitivity_sweep_tiny(tmp_path, monkeypatch, tiny_runs):
    """Two variants on the tiny course: each judged, saved, and reused by a rerun (the base
    run, seed 1, is the module's shared one)."""
    import locoadapt.experiments.reproduce as rep

    monkeypatch.setattr(rep, "default_course", lambda: TINY)
    weights = load_shipped()
    variants = (Variant("servo error 0.26 rad", full_pwm_error_rad=0.26),
                Variant("friction x1.3", friction_scale=1.3))
    cfg = ReproduceConfig(out=tmp_path, trials=2, seed=1, sensitivity=True, variants=variants)
    base = judge(rep.collect(tiny_runs))
    sens = sensitivity(cfg, weights, TINY, tmp_path)
    assert [v for v, _ in sens] == list(variants)
    files = sorted(p.name for p in (tmp_path / "sensitivity").iterdir())
    assert files == ["friction_x1_3.json", "servo_error_0_26_rad.json"]
    saved = json.loads((tmp_path / "sensitivity" / "friction_x1_3.json").read_text())
    assert saved["key"]["variant"]["friction_scale"] == 1.3
    rob = robustness(base, sens)
    assert rob["claim:frequency"] == (2, 2)          # calibrated in every variant
    assert all(0 <= k <= n == 2 for k, n in rob.values())
    # a rerun reuses the saved variants: nothing is simulated
    monkeypatch.setattr(rep, "run_controllers", lambda *a, **k: pytest.fail("reran a variant"))
    again = sensitivity(cfg, weights, TINY, tmp_path)
    assert [vj.verdicts() for _, vj in again] == [vj.verdicts() for _, vj in sens]
