"""Divergence contained per simulation (issue 10, class 3) and metrics that cannot be
computed: null with a reason, never 0 or inf.

The diverging trial is provoked deterministically: a slow zone of motor performance
1e-320 (a damping of 1e320 x nominal: infinite) over the first 5 mm of the path. With
seed 1 the course's start-pose variation puts trial 0 at x = -0.020 m (progress 0: in the
zone) and trial 1 at x = +0.014 m (past it, walking away): trial 0 diverges at the first
tick, trial 1 walks its 3 s.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from locoadapt.experiments.course import ControllerSpec, CourseConfig, run_course, summarize
from locoadapt.learn.weights import WeightSet
from locoadapt.robots.morf import MORF
from locoadapt.sim.randomize import DEFAULT_VARIATION
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks import get_task
from locoadapt.tasks.course import CourseLayout, Section, Zone

ROOT = Path(__file__).resolve().parents[2]
ENV = {**{k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"},
       "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}


def trap(zone_end_m: float) -> CourseLayout:
    return CourseLayout(waypoints=((0.0, 0.0), (3.0, 0.0)),
                        sections=(Section("straight", 0.0, 3.0),),
                        slow_zones=(Zone("trap", 0.0, zone_end_m, 1e-320),), max_time_s=3.0)


def course(tmp_path: Path, layout: CourseLayout) -> tuple[subprocess.CompletedProcess, Path]:
    path = tmp_path / "trap.json"
    path.write_text(json.dumps(layout.to_json()))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "locoadapt.cli", "course", "--trials", "2",
                           "--seed", "1", "--threads", "1", "--layout", str(path), "--out",
                           str(out)], cwd=tmp_path, env=ENV, capture_output=True, text=True,
                          timeout=600)   # failsafe; ~5 s idle
    return proc, out


def test_the_trap_catches_only_trial_0():
    """The premise of the tests below: seed 1's start offsets (course trials draw them
    from SeedSequence([seed, 11]))."""
    rng = np.random.default_rng(np.random.SeedSequence([1, 11]))
    x = DEFAULT_VARIATION.draw(2, MORF.n_joints, rng).start_offset[:, 0]
    assert x[0] < 0 < 0.005 + 0.005 < x[1]


def test_course_with_one_diverging_trial(tmp_path):
    """Acceptance test: one line naming the unstable trial, exit 0, summary.json with trial
    0 flagged (null metrics, the reason) and trial 1's metrics intact."""
    proc, out = course(tmp_path, trap(0.005))
    err = proc.stderr.strip()
    assert proc.returncode == 0, err
    assert "Traceback" not in proc.stderr + proc.stdout
    assert len(err.splitlines()) == 1, err
    assert "1 of 2 trials went unstable" in err and "trial 0" in err, err
    assert "MuJoCo warning" in err                  # the reason, in the line
    summary = json.loads((out / "summary.json").read_text())["DIL"]
    status = summary["trials"]
    # the contract: flagged unstable, with the simulator's warning in the reason, whichever
    # bad-state warning this MuJoCo release raises first (4.0 says qacc, 4.1 qpos)
    assert status[0]["status"] == "unstable"
    assert re.search(r"MuJoCo warning: bad (qpos|qvel|qacc|ctrl)", status[0]["reason"]), status[0]
    assert status[1]["status"] == "unfinished"      # 3 s: walking, not at the finish
    speed = summary["course"]["speed_mps"]
    assert speed["values"][0] is None and "unstable" in speed["null"]["0"]
    assert speed["values"][1] > 0.03                # trial 1 walked
    for key in ("cost_of_transport", "tracking_error", "roll", "slippage"):
        v = summary["course"][key]["values"]
        assert v[0] is None and v[1] is not None and np.isfinite(v[1]), key
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert sum(r.startswith("DIL,1,") for r in rows) == 180    # trial 1's every tick
    assert (out / "fig3_dil.png").stat().st_size > 10_000
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_course_where_every_trial_diverges(tmp_path):
    proc, out = course(tmp_path, trap(1.0))
    err = proc.stderr.strip()
    assert proc.returncode == 1, err
    assert len(err.splitlines()) == 1 and "all 2 trials went unstable" in err, err
    summary = json.loads((out / "summary.json").read_text())["DIL"]
    assert [t["status"] for t in summary["trials"]] == ["unstable", "unstable"]


def test_non_finite_command_flags_only_its_simulation():
    task = get_task("walk")
    sim = BatchSimulation(task.build_model(), 2, task.robot, SimulationConfig(n_threads=1))
    cmd = np.tile(task.robot.standing_pose_rad, (2, 1))
    sim.step(cmd)
    cmd[0, 3] = np.nan
    sim.step(cmd)
    assert sim.unstable.tolist() == [True, False]
    assert sim.unstable_reason[0] == "non-finite joint command" and sim.unstable_reason[1] is None
    cmd[0, 3] = 0.0
    for _ in range(5):
        sim.step(cmd)
    assert np.isfinite(sim.qpos[1]).all() and sim.unstable.tolist() == [True, False]


def test_learning_gives_a_diverging_rollout_the_worst_reward():
    """Rollout 0 of a learning batch diverges (its motor performance set to 1e-320 after
    the reset): the worst reward of every term, NaN metrics; rollout 1 is scored."""
    from locoadapt import metrics
    from locoadapt.episode import make_controller, run_episode
    from locoadapt.learn.rollout import MujocoBatchEngine, score

    task = get_task("walk")
    engine = MujocoBatchEngine(task=task, sim=SimulationConfig(n_threads=1))
    sim = engine.simulation(2)
    base, modules = engine.weights_for(np.zeros((2, 60)))
    ctrl = make_controller(task.robot, 2, base, modules, engine.controller)

    def trap(sim, obs):
        if sim.tick == 0:
            sim.set_motor_performance(np.array([1e-320, 1.0]))

    res = score(task, run_episode(task, sim, ctrl, np.random.default_rng(0),
                                  callbacks=(trap,)))
    assert res.unstable.tolist() == [True, False]
    assert res.rewards[0] == pytest.approx(task.reward(
        {k: np.array([metrics.WORST[k]]) for k in res.terms})[0])
    assert res.rewards[0] < res.rewards[1]
    assert np.isnan(res.metrics["speed_mps"][0]) and np.isfinite(res.metrics["speed_mps"][1])


def test_no_motion_gives_null_cost_of_transport_with_a_reason():
    layout = CourseLayout(waypoints=((0.0, 0.0), (3.0, 0.0)),
                          sections=(Section("straight", 0.0, 3.0),), slow_zones=(),
                          max_time_s=3.0)
    run = run_course(CourseConfig(controller=ControllerSpec(False, 0.3), trials=1, threads=1),
                     WeightSet.zeros(), layout, progress=False)      # zero weights: stands
    cot = summarize(run)["course"]["cost_of_transport"]
    assert cot["values"] == [None] and cot["mean"] is None
    assert "no forward motion" in cot["null"]["0"]


@pytest.mark.parametrize("frequency", ["0.1", "15.5", "30"])
def test_course_frequency_out_of_the_dil_range(frequency, capsys):
    from locoadapt.cli import main

    assert main(["course", "--controller", "fixed", "--frequency", frequency]) == 2
    err = capsys.readouterr().err.strip()
    assert f"--frequency {frequency}" in err and "0.2865 to 15 Hz" in err, err


def test_step_height_applies_to_a_loaded_layout(tmp_path):
    from locoadapt.cli import main
    from locoadapt.tasks.course import default_course

    src = tmp_path / "in.json"
    src.write_text(json.dumps(default_course().to_json()))
    dst = tmp_path / "out.json"
    assert main(["course", "--layout", str(src), "--step-height", "0.06", "--write-layout",
                 str(dst)]) == 0
    steps = CourseLayout.load(dst).steps
    assert [round(2 * b.half_size[2], 6) for b in steps] == [0.06, 0.12, 0.18]
    assert main(["course", "--layout", str(src), "--step-width", "3", "--write-layout",
                 str(dst)]) == 0
    wide = CourseLayout.load(dst).steps
    assert [round(2 * b.half_size[1], 6) for b in wide] == [3.0, 3.0, 3.0]
    assert [b.pos for b in wide] == [b.pos for b in default_course().steps]
