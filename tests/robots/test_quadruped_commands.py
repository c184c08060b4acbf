"""The commands with ``--robot quadruped`` and its shipped weights (issue 19): course, run
on the simulation, view, sweep and evaluate; and the shipped walk goes at least 0.05 m/s
with the DIL."""

from __future__ import annotations

import csv
import json

import pytest

from locoadapt.cli import main
from locoadapt.learn.weights import load_shipped
from locoadapt.robots import get_robot
from locoadapt.robots.listing import shipped_tasks
from locoadapt.sim.render import rendering_available
from locoadapt.tasks.course import default_course

QUAD = ("--robot", "quadruped")


def test_the_quadruped_ships_walk_steer_and_climb():
    robot = get_robot("quadruped")
    assert shipped_tasks(robot) == ("climb", "steer", "walk")
    ws = load_shipped("quadruped")
    assert ws.robot is robot and set(ws.modules) == {"steer", "climb"}


def test_course_on_a_tiny_layout(tmp_path, capsys):
    layout = tmp_path / "tiny.json"
    layout.write_text(json.dumps(default_course(straight_m=1.0, settled_m=0.5,
                                                max_time_s=12.0).to_json()))
    out = tmp_path / "course"
    assert main(["course", *QUAD, "--trials", "1", "--layout", str(layout),
                 "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["DIL"]["trials"][0]["status"] != "unstable"
    assert (out / "recording.npz").exists()


def test_run_on_the_simulation_reaches_the_issue_speed_with_the_dil(capsys):
    assert main(["run", *QUAD, "--backend", "sim", "--seconds", "40"]) == 0
    lines = dict(line.split(": ", 1) for line in capsys.readouterr().out.splitlines()
                 if ": " in line)
    assert lines["controller"] == "DIL"
    assert float(lines["frequency_end_hz"]) > 0.5         # the DIL raised the frequency
    assert float(lines["speed_mps"]) >= 0.05               # issue 19's criterion


@pytest.mark.skipif(not rendering_available(), reason="a snapshot needs EGL or OSMesa")
def test_view_snapshot(tmp_path):
    png = tmp_path / "q.png"
    assert main(["view", "walk", *QUAD, "--snapshot", str(png), "--seconds", "2"]) == 0
    assert png.stat().st_size > 1000


def test_sweep_and_evaluate(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "--kind", "evaluate", *QUAD, "--param", "frequency_hz=0.3,0.6",
                 "--trials", "2", "--workers", "1", "--no-plots", "--out", str(out)]) == 0
    with (out / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)
    assert json.loads((out / "sweep.json").read_text())["robot"] == "quadruped"
    assert main(["evaluate", "walk", *QUAD, "--rollouts", "2"]) == 0
    assert "evaluation of walk" in capsys.readouterr().out
