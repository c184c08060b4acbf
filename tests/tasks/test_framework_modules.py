"""The authors' framework's modules (obstacle, tilt, low; issue 19 item 3) on the real
simulator: their pathways' signals, their suite, their course and their learning."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from locoadapt.assembly import assemble
from locoadapt.cli import main
from locoadapt.control.controller import ControllerConfig
from locoadapt.errors import UserError
from locoadapt.learn.weights import load_shipped, load_weights
from locoadapt.robots import get_robot
from locoadapt.sim.scene import Box, build_model, ground_height, ramp_box
from locoadapt.sim.sensors import Observation
from locoadapt.tasks import (
    FRAMEWORK,
    LOW,
    OBSTACLE,
    TILT,
    get_task,
    learning_order,
    registered_modules,
    suite_modules,
)
from locoadapt.tasks.course import CourseLayout, advanced_course, default_course
from locoadapt.tasks.modules import PathwaySet
from locoadapt.tasks.obstacle import bar_boxes
from locoadapt.tasks.tilt import TiltPathway

MORF = get_robot("morf")


def _signals(task, seconds: float, module):
    """The recorded signals of ``module`` (n, T, L) walking ``task`` with the shipped
    base (module weights zero: the signal, not its effect)."""
    ws = load_shipped(MORF)
    exp = assemble(task, 1, ws, ControllerConfig(), enabled=())
    res = exp.run(np.random.default_rng(0), n_ticks=int(seconds * MORF.control_rate_hz))
    index = [m.name for m in registered_modules()].index(module.name)
    return res.recording["signals"][:, :, index], res.recording


def test_the_obstacle_reflex_fires_on_the_leg_that_hits_a_bar_and_not_on_flat_ground():
    walk = get_task("walk", MORF)
    flat = replace(walk, uses_modules=(OBSTACLE,))
    s_flat, _ = _signals(flat, 6.0, OBSTACLE)
    # the servos take the standing pose in the start-up hold (before the 1 s release) with
    # more than the threshold; walking on flat ground never fires it again: it only decays
    k = int(1.5 * MORF.control_rate_hz)
    assert np.all(np.diff(s_flat[0, k:], axis=0) <= 0) and s_flat[0, -1].max() < 1e-6
    bar = replace(flat, boxes=bar_boxes(xs_m=(0.30,)))
    s_bar, rec = _signals(bar, 6.0, OBSTACLE)
    assert s_bar.max() > 0.5
    fired = (s_bar > 0).any(axis=1)[0]
    assert 0 < fired.sum() < MORF.n_legs                  # per leg, not all at once


def test_the_tilt_pathway_feeds_the_hind_legs_nose_up_and_the_front_legs_nose_down():
    p = TiltPathway(2, MORF)
    n, L = 2, MORF.n_legs
    z, j = np.zeros(n), np.zeros((n, MORF.n_joints))
    obs = Observation(time_s=z, joint_pos=j, joint_vel=j, joint_torque=j, applied_command=j,
                      roll=z, pitch=np.array([-0.2, 0.2]), yaw=z, gyro=np.zeros((n, 3)),
                      foot_contact=np.zeros((n, L), bool), foot_speed=np.zeros((n, L)),
                      range_m=z, obstacle=z.astype(bool), body_pos=np.zeros((n, 3)),
                      body_vel=np.zeros((n, 3)))
    for _ in range(200):
        s = p(obs, np.zeros(n))
    hind = np.array([leg[1] == "h" for leg in MORF.legs])
    assert np.all(s[0, hind] > 0.9) and np.all(s[0, ~hind] == 0)         # nose up
    assert np.all(s[1, MORF.front_legs] > 0.9) and np.all(s[1, ~MORF.front_legs] == 0)


def test_the_tilt_signal_grows_on_the_ramp_from_near_zero_on_flat_ground():
    s, rec = _signals(get_task("tilt", MORF), 9.0, TILT)
    flat = rec["body_pos"][0, :, 0] < 0.1
    assert np.abs(s[0, flat]).max() < 0.1
    assert s[0, ~flat].max() > 0.3


def test_the_low_cue_comes_from_the_top_rangefinder_seeing_a_bar():
    assert MORF.has_sensor("top_range") and not get_robot("quadruped").has_sensor("top_range")
    s, rec = _signals(get_task("low", MORF), 3.0, LOW)
    assert np.all(rec["top_range_m"][0] > 0) and s[0, -1].min() > 0.5
    flat = replace(get_task("low", MORF), boxes=())
    s, rec = _signals(flat, 3.0, LOW)
    assert np.all(rec["top_range_m"] == -1) and np.all(s == 0)


def test_the_low_module_is_refused_on_a_robot_without_the_rangefinder():
    with pytest.raises(UserError, match="top_range"):
        PathwaySet(1, get_robot("quadruped"), registered_modules(), (LOW,))


def test_a_pathway_may_give_one_signal_per_leg():
    from locoadapt.sim.simulation import BatchSimulation

    task = get_task("walk", MORF)
    sim = BatchSimulation(build_model(MORF.mjcf_path, bar_boxes()), 2, MORF)
    sim_obs = sim.reset(np.random.default_rng(0), 0.0)
    ps = PathwaySet(2, task.robot, registered_modules(), (OBSTACLE, TILT))
    s = ps(sim_obs, np.zeros(2))
    assert s.shape == (2, len(registered_modules()), MORF.n_legs)


def test_ramps_are_pitched_boxes_whose_top_the_ground_height_follows():
    up = ramp_box("r", 1.0, 0.3, 0.05, 1.0)
    x = np.array([[1.0, 0.0], [1.15, 0.0], [1.29, 0.0], [0.9, 0.0]])
    assert np.allclose(ground_height((up,), x), [0.0, 0.025, 0.05 * 0.29 / 0.3, 0.0], atol=1e-9)
    down = ramp_box("d", 2.0, 0.3, -0.05, 1.0)
    at = np.array([[2.0, 0.0], [2.29, 0.0]])
    assert np.allclose(ground_height((down,), at), [0.05, 0.05 / 30], atol=1e-9)
    level = Box("b", (0, 0, 0.1), (0.1, 0.1, 0.1), yaw_rad=0.3)
    assert level.quat() == [np.cos(0.15), 0, 0, np.sin(0.15)]


def test_the_paper_keeps_its_suite_and_the_framework_has_its_own():
    assert [t.name for t in learning_order()][:3] == ["walk", "steer", "climb"]
    assert [t.name for t in learning_order(suite=FRAMEWORK)] == ["obstacle", "tilt", "low"]
    assert [m.name for m in suite_modules(FRAMEWORK)] == ["obstacle", "tilt", "low"]
    assert [m.name for m in get_task("course").uses_modules] == ["steer", "climb"]
    assert "modules" not in default_course().to_json()


def test_the_advanced_course_runs_every_registered_module_and_round_trips():
    layout = advanced_course()
    assert layout.course_modules() == registered_modules()
    back = CourseLayout.from_json(json.loads(json.dumps(layout.to_json())))
    assert back == layout
    d = json.loads(json.dumps(layout.to_json()))
    d["modules"] = ["steer", "fly"]
    with pytest.raises(UserError, match=r"modules\[1\]"):
        CourseLayout.from_json(d)


def test_the_obstacle_module_learns_and_evaluates_with_and_without(tmp_path, capsys):
    out = tmp_path / "obstacle"
    assert main(["learn", "obstacle", "--runs", "1", "--iterations", "1", "--rollouts", "2",
                 "--threads", "1", "--no-eval", "--out", str(out)]) == 0
    ws = load_weights(out)
    assert np.any(ws.module("obstacle") != 0)
    assert np.array_equal(ws.base, load_shipped(MORF).base)
    capsys.readouterr()
    assert main(["evaluate", "obstacle", "--weights", str(out), "--rollouts", "2",
                 "--threads", "1"]) == 0
    printed = capsys.readouterr().out
    assert "without_obstacle" in printed and "bars_crossed" in printed
