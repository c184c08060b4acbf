"""The robot registry: names to specs, the one default, and a robot added in a test file
alone (no edit elsewhere) that learns, is saved and loaded, and walks through the CLI."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from locoadapt.cli import main
from locoadapt.errors import UserError
from locoadapt.learn.weights import WeightSet, load_shipped, load_weights
from locoadapt.robots import (
    DEFAULT_ROBOT,
    get_robot,
    register_robot,
    resolve_robot,
    robot_names,
    unregister_robot,
)
from locoadapt.robots.listing import robots_table
from locoadapt.tasks import get_task


def test_registered_robots_and_the_default():
    assert robot_names()[:2] == ("morf", "quadruped")
    assert DEFAULT_ROBOT == "morf"
    assert resolve_robot(None) is get_robot("morf")
    morf, quad = get_robot("morf"), get_robot("quadruped")
    assert (morf.n_legs, morf.n_joints) == (6, 18)
    assert (quad.n_legs, quad.n_joints) == (4, 12)
    assert resolve_robot("quadruped") is quad and resolve_robot(quad) is quad


def test_unknown_robot_is_one_clear_error():
    with pytest.raises(UserError, match=r"unknown robot 'hexbot'; expected one of morf, "
                                        r"quadruped"):
        get_robot("hexbot")


def test_tasks_take_the_robot_by_name():
    assert get_task("walk", "quadruped").robot is get_robot("quadruped")
    assert get_task("walk").robot is get_robot(DEFAULT_ROBOT)


def test_listing_names_every_robot(capsys):
    table = robots_table()
    assert "| morf | 6 x 3" in table and "| quadruped | 4 x 3" in table
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    assert "morf" in out and "quadruped" in out and "lf+lh+rm / lm+rf+rh" in out


def test_weights_name_their_robot(tmp_path):
    quad = get_robot("quadruped")
    path = WeightSet.zeros(robot=quad).save(tmp_path / "w.json")
    assert load_weights(path).robot is quad                 # the file names its robot
    with pytest.raises(UserError, match=r"w.json: field 'robot': expected \"morf\" \(these "
                                        r"weights are the quadruped's: pass --robot "
                                        r"quadruped\), got 'quadruped'"):
        load_weights(path, "morf")
    d = json.loads(path.read_text())
    d["robot"] = "hexbot"
    path.write_text(json.dumps(d))
    with pytest.raises(UserError, match=r"'robot': expected a registered robot"):
        load_weights(path)


def test_shipped_weights_are_per_robot():
    assert load_shipped().robot is get_robot("morf")
    assert load_shipped("morf").base.shape == (20, 3)


@pytest.fixture
def testbot():
    """A robot registered here only: the quadruped's model under another name."""
    spec = dataclasses.replace(get_robot("quadruped"), name="testbot", weights_dir=None)
    register_robot("testbot", lambda: spec)
    try:
        yield spec
    finally:
        unregister_robot("testbot")


def test_a_robot_added_in_a_test_file_learns_and_walks(testbot, tmp_path, capsys):
    assert "testbot" in robot_names()
    out = tmp_path / "learn"
    assert main(["learn", "walk", "--robot", "testbot", "--runs", "1", "--iterations", "1",
                 "--rollouts", "2", "--no-eval", "--out", str(out)]) == 0
    ws = load_weights(out)
    assert ws.robot is testbot and ws.base.shape == (20, 3)
    assert json.loads((out / "config.json").read_text())["robot"] == "testbot"
    log = tmp_path / "run.csv"
    assert main(["run", "--robot", "testbot", "--weights", str(out), "--seconds", "2",
                 "--log", str(log)]) == 0
    assert "speed_mps" in capsys.readouterr().out
    header = log.read_text().splitlines()[0]
    assert "lf_tc" in header and "lm_tc" not in header          # its 12 joints, not MORF's
    # it ships no weights: the shipped ones are not silently MORF's
    assert main(["run", "--robot", "testbot", "--seconds", "2"]) == 2
    assert "ships no weights" in capsys.readouterr().err


def test_morf_config_files_do_not_name_the_default_robot(tmp_path):
    """A MORF learning run's config.json is what it was before robots were a registry."""
    out = tmp_path / "learn"
    assert main(["learn", "walk", "--runs", "1", "--iterations", "1", "--rollouts", "2",
                 "--no-eval", "--out", str(out)]) == 0
    assert "robot" not in json.loads((out / "config.json").read_text())
    assert np.all(np.isfinite(load_weights(out).base))
