"""Sensors a robot may lack (issue 19): a robot without the front range sensor, registered
in this test file alone, walks (no range reading, no obstacle); the climbing module, which
declares that it reads the sensor, is refused for it with one clear line."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from locoadapt.cli import main
from locoadapt.errors import UserError
from locoadapt.learn.weights import WeightSet
from locoadapt.robots import get_robot, register_robot, unregister_robot
from locoadapt.robots.legged_mjcf import legged_xml
from locoadapt.robots.quadruped import generate
from locoadapt.robots.spec import SensorNames
from locoadapt.sim.simulation import BatchSimulation
from locoadapt.tasks import CLIMB, STEER, get_task
from locoadapt.tasks.modules import PathwaySet


@pytest.fixture
def blind(tmp_path):
    """The quadruped without its rangefinder, as robot "blind"."""
    mjcf = tmp_path / "blind.xml"
    mjcf.write_text(legged_xml(dataclasses.replace(generate.design(), front_range=False)))
    assert "rangefinder" not in mjcf.read_text()
    spec = dataclasses.replace(get_robot("quadruped"), name="blind", mjcf_path=mjcf,
                               sensors=SensorNames(front_range=None), weights_dir=None)
    register_robot("blind", lambda: spec)
    try:
        yield spec
    finally:
        unregister_robot("blind")


def test_a_robot_without_a_range_sensor_walks_and_sees_no_obstacle(blind):
    assert not blind.has_sensor("front_range") and blind.has_sensor("gyro")
    assert get_robot("quadruped").has_sensor("front_range")
    task = get_task("walk", blind)
    sim = BatchSimulation(task.build_model(), 2, blind)
    sim.reset()
    for _ in range(70):
        obs = sim.step(np.tile(blind.standing_pose_rad, (2, 1)))
    assert np.all(obs.range_m == -1.0) and not obs.obstacle.any()
    assert np.all(np.isfinite(obs.gyro)) and not sim.unstable.any()


def test_a_module_reading_a_missing_sensor_is_refused(blind, tmp_path, capsys):
    assert CLIMB.sensors == ("front_range",) and STEER.sensors == ()
    PathwaySet(1, blind, (STEER, CLIMB), (STEER,))          # steering needs no range
    with pytest.raises(UserError, match="module 'climb' reads the front_range sensor, "
                                        "which robot 'blind' does not have"):
        PathwaySet(1, blind, (STEER, CLIMB), (CLIMB,))
    sets = PathwaySet(1, blind, (STEER, CLIMB), ())
    with pytest.raises(UserError, match="front_range"):
        sets.switch("climb", True)                        # nor switched on while running
    weights = tmp_path / "w.json"
    zeros = np.zeros((20, 3))
    WeightSet(zeros, {"steer": zeros, "climb": zeros}, robot=blind).save(weights)
    assert main(["evaluate", "climb", "--robot", "blind", "--weights", str(weights),
                 "--rollouts", "1"]) == 2
    err = capsys.readouterr().err
    assert "module 'climb' reads the front_range sensor" in err and "Traceback" not in err
