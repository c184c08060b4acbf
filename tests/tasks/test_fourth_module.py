"""A fourth sub-behaviour module and its task, defined in this test file alone (issue 19):
registered here, it is learned with PI^BB and evaluated through the command line, its
success measure is printed, and nothing outside this file names it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from locoadapt import metrics
from locoadapt.cli import main
from locoadapt.learn.weights import load_weights
from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.sensors import Observation
from locoadapt.tasks import Task, register_task, unregister_task
from locoadapt.tasks.modules import SubBehaviour, module_names, registered


class LevelPathway:
    """The body's pitch (rad, nose down > 0) as the module's signal."""

    def __init__(self, n_sims: int):
        self.n_sims = n_sims

    def __call__(self, obs: Observation, desired_heading: np.ndarray) -> np.ndarray:
        return np.asarray(obs.pitch, dtype=float)


def _front_minus_hind(robot: RobotSpec) -> np.ndarray:
    """+1 on front legs, -1 on hind legs, 0 in between (leg names: side, position)."""
    return np.array([{"f": 1.0, "h": -1.0}.get(leg[1], 0.0) for leg in robot.legs])


LEVEL = SubBehaviour(name="level", pathway=LevelPathway, legs=_front_minus_hind,
                     description="body levelling from pitch (a test module)")


@dataclass(frozen=True)
class LevelTask(Task):
    def success(self, w, episode):
        return {"mean_abs_pitch_rad": metrics.mean_abs(w["pitch"])}


def make_level_task(robot: RobotSpec) -> Task:
    return LevelTask(name="level", robot=robot, duration_s=2.5,
                     reward_weights={"distance": 1.0, "instability": -1.0,
                                     "height_error": -1.0, "slippage": -0.5},
                     uses_modules=(LEVEL,), learns=LEVEL)


@pytest.fixture
def level_module():
    with registered(LEVEL):
        register_task("level", make_level_task)
        try:
            yield LEVEL
        finally:
            unregister_task("level")


@pytest.mark.parametrize("robot", ["morf", "quadruped"])
def test_a_fourth_module_learns_and_evaluates_from_its_file_alone(level_module, robot,
                                                                   tmp_path, capsys):
    assert module_names()[-1] == "level"
    base = tmp_path / "base"
    assert main(["learn", "walk", "--robot", robot, "--runs", "1", "--iterations", "1",
                 "--rollouts", "2", "--no-eval", "--out", str(base)]) == 0
    out = tmp_path / "level"
    assert main(["learn", "level", "--robot", robot, "--base", str(base), "--runs", "1",
                 "--iterations", "2", "--rollouts", "2", "--no-eval", "--out", str(out)]) == 0
    ws = load_weights(out)
    assert "level" in ws.modules and ws.modules["level"].shape == (20, 3)
    assert np.any(ws.modules["level"] != 0)                 # it learned something
    capsys.readouterr()
    assert main(["evaluate", "level", "--robot", robot, "--weights", str(out),
                 "--rollouts", "2"]) == 0
    printed = capsys.readouterr().out
    assert "without_level" in printed and "mean_abs_pitch_rad" in printed
