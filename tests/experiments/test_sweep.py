"""``locoadapt sweep`` on the local back end: sweep files read strictly, one results table
with every parameter and metric, a summary and plots, resuming a killed sweep without
lost or repeated rows, failed configurations recorded with their reason, the same numbers
as ``locoadapt course`` / ``evaluate``, and a killed worker process replaced."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
import pytest

from locoadapt.cli import main
from locoadapt.errors import UserError
from locoadapt.experiments.course import DIL, CourseConfig, run_course
from locoadapt.experiments.evaluate import rollouts
from locoadapt.experiments.sweep import (
    SweepSpec,
    load_sweep_file,
    parse_cli_params,
    read_table,
    run_sweep,
)
from locoadapt.learn.weights import load_shipped
from locoadapt.parallel.local import LocalBackend
from locoadapt.sim.randomize import DEFAULT_VARIATION
from locoadapt.tasks import get_task, register_task, unregister_task
from locoadapt.tasks.base import Task
from locoadapt.tasks.course import CourseLayout, Section, Zone

SRC = Path(__file__).resolve().parents[2] / "src"


def short_layout(seconds: float = 3.0) -> CourseLayout:
    """3 m straight, slow motors over its second half, ``seconds`` per trial."""
    return CourseLayout(waypoints=((0.0, 0.0), (3.0, 0.0)),
                        sections=(Section("straight", 0.0, 1.5), Section("slow", 1.5, 3.0)),
                        slow_zones=(Zone("slow motors", 1.0, 3.0, 0.7),), max_time_s=seconds)


@pytest.fixture(scope="module")
def layout_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("layout") / "short.json"
    path.write_text(json.dumps(short_layout().to_json()))
    return path


def _error_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    return err


# ------------------------------------------------------------------ sweep files
def test_toml_and_json_sweep_files_give_the_same_configurations(tmp_path):
    (tmp_path / "s.toml").write_text(
        'kind = "course"\ntrials = 3\nlayout = "short.json"\n'
        '[fixed]\nadaptive = false\n'
        '[grid]\nfrequency_hz = [0.3, 1]\nmotor_performance = [0.5, 0.7]\n'
        '[[points]]\nseed = 1\n[[points]]\nseed = 2\n')
    (tmp_path / "s.json").write_text(json.dumps({
        "kind": "course", "trials": 3, "layout": "short.json", "fixed": {"adaptive": False},
        "grid": {"frequency_hz": [0.3, 1.0], "motor_performance": [0.5, 0.7]},
        "points": [{"seed": 1}, {"seed": 2}]}))
    a, b = load_sweep_file(tmp_path / "s.toml"), load_sweep_file(tmp_path / "s.json")
    assert a == b and a.layout == str(tmp_path / "short.json")
    points = a.expand()
    assert len(points) == 8
    assert [(p["seed"], p["frequency_hz"], p["motor_performance"]) for p in points[:3]] == [
        (1, 0.3, 0.5), (1, 0.3, 0.7), (1, 1.0, 0.5)]
    assert all(p["adaptive"] is False and p["beta"] == 0.02 for p in points)
    assert isinstance(points[2]["frequency_hz"], float)          # 1 in TOML is a number
    assert a.swept() == ["frequency_hz", "motor_performance", "seed"]


@pytest.mark.parametrize(("text", "field"), [
    ('trials = 0\n', "'trials'"),
    ('kind = "race"\n', "'kind'"),
    ('colour = 1\n', "unknown field 'colour'"),
    ('[grid]\nfrequncy_hz = [0.3]\n', "'grid.frequncy_hz': unknown parameter"),
    ('[grid]\nfrequency_hz = []\n', "'grid.frequency_hz': expected a non-empty list"),
    ('[grid]\nfrequency_hz = [0.3, "fast"]\n', "'grid.frequency_hz[1]': expected a finite"),
    ('[grid]\nfrequency_hz = [0.3, 0.3]\n', "'grid.frequency_hz': a value is listed twice"),
    ('[grid]\nadaptive = [1, 0]\n', "'grid.adaptive[0]': expected true or false"),
    ('[grid]\nseed = [1.5]\n', "'grid.seed[0]': expected an integer"),
    ('[grid]\nvariation = ["lots"]\n', "'grid.variation[0]': expected one of"),
    ('[fixed]\nseed = 1\n[grid]\nseed = [2, 3]\n', "'grid.seed': seed is also set in 'fixed'"),
    ('task = "walk"\n', "'task': course sweeps run the course task"),
    ('kind = "learn"\nlayout = "x.json"\n', "'layout': only course sweeps"),
    ('kind = "evaluate"\n[grid]\nbeta = [0.02]\n', "'grid.beta': unknown parameter"),
    ('[[points]]\n', "'points[0]': expected a non-empty object"),
    ('[grid\n', "is not valid TOML"),
])
def test_bad_sweep_file_is_one_line_naming_file_and_field(tmp_path, capsys, text, field):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = _error_line(capsys)
    assert f"sweep file {path}" in err and field in err, err


@pytest.mark.parametrize(("option", "message"), [
    ("colour=red", "--param colour: unknown parameter for course sweeps"),
    ("frequency_hz=0.3,fast", "--param frequency_hz: expected a finite number, got 'fast'"),
    ("adaptive=maybe", "--param adaptive: expected true or false"),
    ("frequency_hz", "expected NAME=VALUE"),
    ("variation=lots", "expected one of 'default', 'none'"),
])
def test_bad_param_option_is_one_line(tmp_path, capsys, option, message):
    assert main(["sweep", "--param", option, "--out", str(tmp_path / "out")]) == 2
    assert message in _error_line(capsys)


def test_cli_params_make_a_grid_over_the_file():
    grid = parse_cli_params(["frequency_hz=0.3,0.6,1.0", "adaptive=true,false"], "course")
    assert grid == {"frequency_hz": [0.3, 0.6, 1.0], "adaptive": [True, False]}
    with pytest.raises(UserError, match="given twice"):
        parse_cli_params(["seed=1", "seed=2"], "course")


# ------------------------------------------------------------------ running
def _run_cli(tmp_path, layout_file, out, *extra):
    return main(["sweep", "--layout", str(layout_file), "--param", "frequency_hz=0.5,1.0",
                 "--param", "motor_performance=0.5,1.5", "--param", "adaptive=false",
                 "--trials", "2", "--out", str(out), "--workers", "1", *extra])


def test_sweep_outputs_failed_configurations_and_resume(tmp_path, layout_file, capsys):
    out = tmp_path / "sweep"
    assert _run_cli(tmp_path, layout_file, out) == 0
    rows = read_table(out / "results.csv")
    assert len(rows) == 8 and [(r["point"], r["trial"]) for r in rows] == [
        (str(p), str(t)) for p in range(4) for t in range(2)]
    assert {"frequency_hz", "motor_performance", "beta", "seed", "course.speed_mps",
            "course.tracking_error", "straight.speed_mps"} <= set(rows[0])
    bad = [r for r in rows if r["motor_performance"] == "1.5"]
    assert len(bad) == 4 and all(r["status"] == "failed" for r in bad)
    assert all("bad value" in r["reason"] and "motor_performance" in r["reason"] for r in bad)
    good = [r for r in rows if r["motor_performance"] == "0.5"]
    assert all(r["status"] == "ok" and float(r["course.speed_mps"]) > 0 for r in good)
    summary = read_table(out / "summary.csv")
    assert [s["status"] for s in summary] == ["ok", "failed", "ok", "failed"]
    s0 = summary[0]
    speeds = [float(r["course.speed_mps"]) for r in rows if r["point"] == "0"]
    assert float(s0["course.speed_mps.mean"]) == pytest.approx(np.mean(speeds), rel=1e-12)
    assert float(s0["course.speed_mps.std"]) == pytest.approx(np.std(speeds), rel=1e-12)
    assert {p.name for p in (out / "plots").iterdir()} == {"frequency_hz.png",
                                                           "motor_performance.png"}
    table = (out / "results.csv").read_bytes()
    capsys.readouterr()

    # the same --out again without --resume: refused, nothing touched
    assert _run_cli(tmp_path, layout_file, out) == 2
    assert "--resume" in _error_line(capsys)
    # another sweep cannot resume this one
    assert main(["sweep", "--layout", str(layout_file), "--param", "frequency_hz=0.7",
                 "--trials", "2", "--out", str(out), "--resume"]) == 2
    assert "sweep.json" in _error_line(capsys)

    # a sweep killed while writing its third configuration: two lines and a torn one
    log = out / "results.jsonl"
    lines = log.read_bytes().splitlines(keepends=True)
    assert len(lines) == 4
    log.write_bytes(lines[0] + lines[1] + lines[2][: len(lines[2]) // 2])
    (out / "results.csv").unlink()
    (out / "timing.csv").write_text("point,worker,attempts,wall_s\n")
    # (--no-plots: the figures were checked above and are the slow part, ~2/3 of a run)
    assert _run_cli(tmp_path, layout_file, out, "--resume", "--no-plots") == 0
    assert (out / "results.csv").read_bytes() == table          # same rows, none twice
    assert len(log.read_bytes().splitlines()) == 4
    assert len(read_table(out / "timing.csv")) == 2               # only the missing two ran


def test_course_sweep_gives_what_the_course_command_gives(layout_file, tmp_path):
    """A sweep configuration runs its trials like ``run_course`` (same seeds, metrics)."""
    spec = SweepSpec(kind="course", trials=2, layout=str(layout_file),
                     fixed={"adaptive": True, "frequency_hz": 0.6, "seed": 3,
                            "motor_performance": 0.6})
    run_sweep(spec, tmp_path / "s", LocalBackend(workers=1), plots=False, progress=False)
    rows = read_table(tmp_path / "s" / "results.csv")
    cfg = CourseConfig(controller=replace(DIL, frequency_hz=0.6), trials=2, seed=3,
                       motor_performance=0.6, threads=1)
    run = run_course(cfg, load_shipped(), CourseLayout.load(layout_file), progress=False)
    for k, v in run.trial_metrics["course"].items():
        got = [float(r[f"course.{k}"]) if r[f"course.{k}"] else np.nan for r in rows]
        assert np.array_equal(got, v, equal_nan=True), k


@dataclass(frozen=True)
class KickTask(Task):
    """The walking task, with rollout 1 blown up by a huge joint velocity at 1.5 s."""

    def before_tick(self, episode, sim, obs) -> None:
        if sim.tick == 90 and sim.n_sims > 1:
            sim.qvel[1, :] = 1e9


def make_kick_task(robot) -> KickTask:
    walk = get_task("walk", robot)
    return KickTask(**{**{f.name: getattr(walk, f.name) for f in fields(walk)},
                       "name": "kick"})


@pytest.fixture
def kick_task():
    register_task("kick", make_kick_task)
    yield "kick"
    unregister_task("kick")


def test_evaluate_sweep_matches_rollouts_and_records_a_diverged_rollout(tmp_path, kick_task):
    spec = SweepSpec(kind="evaluate", trials=3, task="walk",
                     fixed={"duration_s": 2.5, "seed": 4})
    run_sweep(spec, tmp_path / "walk", LocalBackend(workers=1), plots=False, progress=False)
    rows = read_table(tmp_path / "walk" / "results.csv")
    task = replace(get_task("walk"), variation=DEFAULT_VARIATION, duration_s=2.5)
    ref = rollouts(task, load_shipped(), 3, 4, task.uses_modules, threads=1)
    assert [float(r["reward"]) for r in rows] == ref.rewards.tolist()
    assert [float(r["speed_mps"]) for r in rows] == ref.metrics["speed_mps"].tolist()

    spec = replace(spec, task=kick_task)
    run_sweep(spec, tmp_path / "kick", LocalBackend(workers=1), plots=False, progress=False)
    rows = read_table(tmp_path / "kick" / "results.csv")
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert rows[1]["reason"].startswith("diverged") and rows[1]["speed_mps"] == ""
    assert read_table(tmp_path / "kick" / "summary.csv")[0]["status"] == "partial"


def test_worker_processes_give_the_same_table_and_survive_a_killed_worker(tmp_path,
                                                                          layout_file):
    # trials of 1.5 s and 3 s: when the first (short) configuration is done, the second is
    # still running in the other worker
    spec = SweepSpec(kind="course", trials=2, layout=str(layout_file),
                     grid={"frequency_hz": [0.5, 1.0], "max_time_s": [1.5, 3.0]},
                     fixed={"adaptive": False})
    run_sweep(spec, tmp_path / "one", LocalBackend(workers=1), plots=False, progress=False)
    killed = []

    def kill_a_worker(done: int, total: int) -> None:
        children = multiprocessing.active_children()
        if not killed and children:
            killed.append(children[0].pid)
            os.kill(children[0].pid, signal.SIGKILL)

    run_sweep(spec, tmp_path / "two", LocalBackend(workers=2, threads=1), plots=False,
              progress=False, on_point=kill_a_worker)
    assert killed
    a = (tmp_path / "one" / "results.csv").read_bytes()
    assert (tmp_path / "two" / "results.csv").read_bytes() == a
    timing = read_table(tmp_path / "two" / "timing.csv")
    assert sorted(int(t["point"]) for t in timing) == [0, 1, 2, 3]
    assert max(int(t["attempts"]) for t in timing) == 2          # what was running reran


def test_ray_option_without_ray_installed_is_one_line(tmp_path):
    """Importing locoadapt does not import Ray; --ray without it: one line, exit 2."""
    code = ("import sys; sys.modules['ray'] = None\n"
            "import locoadapt, locoadapt.cli, locoadapt.parallel, locoadapt.parallel.local\n"
            "import locoadapt.experiments.sweep\n"
            "from locoadapt.cli import main\n"
            f"rc1 = main(['sweep', '--ray', 'auto', '--out', {str(tmp_path / 'a')!r}])\n"
            f"rc2 = main(['learn', 'walk', '--backend', 'ray', '--out', "
            f"{str(tmp_path / 'b')!r}])\n"
            "sys.exit(10 * rc1 + rc2)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(SRC)}, timeout=120)
    assert proc.returncode == 22, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 2 and all("Ray is not installed" in ln and "install -e" in ln
                                   and f"{SRC.parent}[ray]" in ln
                                   for ln in lines), proc.stderr


@pytest.mark.parametrize(("address", "message"), [
    ("127.0.0.1:1", "no Ray head answers there"),
    ("nonsense", "expected auto or HOST:PORT"),
])
def test_bad_ray_address_is_one_line_without_waiting(address, message):
    """Ray itself retries a wrong address for minutes; the back end checks it first."""
    from locoadapt.parallel.ray_backend import _check_reachable

    with pytest.raises(UserError, match=message):
        _check_reachable(address)
