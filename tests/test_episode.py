"""The episode runner: true state recorded with the controller's view noisy, the course as
a task, finish handling, and a third module added from this file alone."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from locoadapt.angles import wrap_angle
from locoadapt.experiments.course import (
    DIL,
    ControllerSpec,
    CourseConfig,
    course_task,
    run_course,
)
from locoadapt.experiments.learn import LearnConfig, Learner
from locoadapt.learn.weights import WeightSet, load_shipped, load_weights
from locoadapt.robots.morf import MORF
from locoadapt.sim.randomize import NO_VARIATION
from locoadapt.sim.sensors import SensorNoise, quat_to_rpy
from locoadapt.tasks import (
    SubBehaviour,
    Task,
    get_task,
    learning_order,
    register_task,
    registered,
    registered_modules,
    unregister_task,
)
from locoadapt.tasks.course import CourseLayout, Section, advanced_course, default_course
from locoadapt.tasks.modules import PAPER, suite_modules
from locoadapt.tasks.walk import WALK_WEIGHTS

LOW = ControllerSpec(adaptive=False, frequency_hz=0.30)


def straight(length_m: float = 60.0, seconds: float = 40.0) -> CourseLayout:
    return CourseLayout(waypoints=((0.0, 0.0), (length_m, 0.0)),
                        sections=(Section("straight", 0.0, length_m),), slow_zones=(),
                        max_time_s=seconds)


@pytest.fixture(scope="module")
def weights():
    return load_shipped()


def test_recorded_yaw_is_the_true_yaw_and_noise_does_not_inflate_heading_error(weights):
    """A 40 s straight at 0.30 Hz, 3 trials: with the course's sensor noise the recorded yaw
    is the simulator's own (from the base quaternion, not the noisy copy the controller
    reads), and the heading error of the noisy run exceeds a noise-free run's by a small
    part of what the noise itself would add to it (the mean |noise|, 0.0080 rad): the
    steering's response to the noise, not the noise. (Measured with the weights learned
    at 1/960 s: 0.0027 against 0.0015 rad; computed from the noisy yaw the error would be
    about 0.008 rad.)"""
    true_yaw = []

    def grab(sim, obs):
        quat = sim.qpos[:, 3:7]
        true_yaw.append(quat_to_rpy(quat)[2])

    layout = straight()
    noisy = run_course(CourseConfig(controller=LOW, trials=3, threads=1,
                                    variation=NO_VARIATION), weights, layout,
                       progress=False, callbacks=(grab,))
    assert course_task(layout, MORF, noisy.config).noise.yaw_std_rad > 0
    yaw = np.array(true_yaw[1:]).T                          # after each tick
    assert np.allclose(wrap_angle(noisy["yaw"] - yaw), 0.0, atol=1e-12)
    clean = run_course(CourseConfig(controller=LOW, trials=3, threads=1, noise=SensorNoise(),
                                    variation=NO_VARIATION), weights, layout, progress=False)
    h_noisy = noisy.trial_metrics["course"]["heading_error"].mean()
    h_clean = clean.trial_metrics["course"]["heading_error"].mean()
    yaw_std = course_task(layout, MORF, noisy.config).noise.yaw_std_rad
    assert abs(h_noisy - h_clean) < 0.25 * yaw_std * math.sqrt(2 / math.pi), (h_noisy, h_clean)


def test_course_task_sets_motor_performance_and_finishes(weights):
    """The course task's hook sets the slow zone's motor performance from the true
    position; a trial that reaches the finish line stops the batch."""
    layout = default_course(straight_m=0.6, max_time_s=10.0)
    layout = replace(layout, waypoints=((0.0, 0.0), (0.5, 0.0)),
                     sections=(Section("straight", 0.0, 0.5),),
                     slow_zones=(replace(layout.slow_zones[0], start_m=0.05, end_m=1.0),),
                     walls=(), steps=(), step_positions_m=())
    run = run_course(CourseConfig(controller=ControllerSpec(False, 1.2), trials=2, threads=1),
                     weights, layout, progress=False)
    assert np.any(run["motor_performance"] == 0.7)
    assert np.all(np.isfinite(run.result.finished_at_s))           # 0.2 m in < 10 s
    assert run.result.recording.n_recorded == run.end_tick.max() < 600


# --- a third module, added from this test file alone -----------------------------------

class RollPathway:
    """A dummy sensory pathway: the body roll, doubled (one scalar per simulation)."""

    def __init__(self, n_sims: int):
        self.n_sims = n_sims

    def __call__(self, obs, desired_heading):
        return 2.0 * np.asarray(obs.roll)


WOBBLE = SubBehaviour(name="wobble", pathway=RollPathway,
                      legs=lambda robot: np.where(robot.leg_side > 0, 1.0, 0.0),
                      description="a test module on the left legs")


def make_wobble_task(robot) -> Task:
    return Task(name="wobble", robot=robot, duration_s=2.0, reward_weights=WALK_WEIGHTS,
                uses_modules=(WOBBLE,), learns=WOBBLE)


@pytest.fixture
def wobble():
    with registered(WOBBLE):
        register_task("wobble", make_wobble_task)
        try:
            yield WOBBLE
        finally:
            unregister_task("wobble")


def test_a_third_module_learns_and_runs_on_the_course(wobble, tmp_path, weights):
    # the third module of the paper's suite (the framework's obstacle, tilt and low come
    # before it in the registry; the paper's course runs the paper's suite)
    assert registered_modules()[-1] is wobble and len(suite_modules(PAPER)) == 3
    cfg = LearnConfig(task="wobble", iterations=1, rollouts=4, runs=1)
    learner = Learner(cfg, tmp_path / "learn", threads=1)
    learner.step()
    ws = learner.finish()
    assert np.any(ws.module("wobble") != 0)
    back = load_weights(tmp_path / "learn" / "weights.json")
    assert np.array_equal(back.module("wobble"), ws.module("wobble"))
    layout = straight(length_m=3.0, seconds=4.0)
    with_module = run_course(CourseConfig(controller=DIL, trials=1, threads=1), back, layout,
                             progress=False)
    without = run_course(CourseConfig(controller=DIL, trials=1, threads=1),
                         WeightSet(back.base, {k: v for k, v in back.modules.items()
                                               if k != "wobble"}), layout, progress=False)
    assert np.all(np.isfinite(with_module.trial_metrics["course"]["tracking_error"]))
    assert not np.array_equal(with_module["body_pos"], without["body_pos"])
    assert get_task("course").uses_modules[-1] is wobble
    assert advanced_course().course_modules()[-1] is wobble      # every registered one


def test_a_third_module_joins_the_learning_order_and_the_shipped_weights(wobble, tmp_path):
    """``make weights`` / ``reproduce --learn`` learn and merge every registered module: the
    new one follows walk, steer and climb, and ship() puts its weights in combined.json."""
    import shutil

    from locoadapt.experiments.ship import ship
    from locoadapt.learn.weights import shipped_weights_dir

    assert [t.name for t in learning_order()] == ["walk", "steer", "climb", "wobble"]
    runs = tmp_path / "runs"
    for name in ("walk", "steer", "climb"):
        (runs / name).mkdir(parents=True)
        for src, dst in ((f"{name}.json", "weights.json"), (f"{name}_config.json", "config.json"),
                         (f"{name}_progress.csv", "progress.csv")):
            shutil.copyfile(shipped_weights_dir() / src, runs / name / dst)
    learner = Learner(LearnConfig(task="wobble", iterations=1, rollouts=4, runs=1),
                      runs / "wobble", threads=1)
    learner.step()
    learned = learner.finish()
    combined = load_weights(ship(runs, tmp_path / "package"))
    assert np.array_equal(combined.module("wobble"), learned.module("wobble"))
    assert np.array_equal(combined.module("steer"), load_weights(runs / "steer" / "weights.json")
                          .module("steer"))
    assert np.array_equal(combined.base, load_weights(runs / "walk" / "weights.json").base)
