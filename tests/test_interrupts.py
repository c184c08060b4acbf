"""Ctrl-C (SIGINT) in every long command, and the lock on an output folder.

Each command runs for real in a subprocess; SIGINT is sent once it is simulating (its
output folder's lock file exists, or MuJoCo is loaded and a second has passed). It must
exit 130 with one line on stderr and leave its outputs complete or absent: no temporary
files, every JSON file readable, nothing at all where nothing was finished. The cases run
at once, on a thread pool. The phases too short to hit with a signal (learn's plots and
evaluation) are interrupted in-process by a KeyboardInterrupt raised from inside them.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from locoadapt.cli import main
from locoadapt.paths import LOCK_NAME, OutputLock
from locoadapt.sim.render import rendering_available
from locoadapt.tasks.course import CourseLayout, Section

ROOT = Path(__file__).resolve().parents[1]
ENV = {**{k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"},
       "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
       "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}


@dataclass(frozen=True)
class Interrupt:
    id: str
    argv: tuple[str, ...]
    out: str | None          # the output folder (its lock file says "running"), or None
    absent: tuple[str, ...]  # paths that must not exist afterwards
    needle: str = "interrupted"
    after_s: float = 1.0     # wait this long once running


def _long_layout(path: Path) -> Path:
    layout = CourseLayout(waypoints=((0.0, 0.0), (60.0, 0.0)),
                          sections=(Section("straight", 0.0, 60.0),), slow_zones=(),
                          max_time_s=600.0)
    path.write_text(json.dumps(layout.to_json()))
    return path


CASES = [
    Interrupt("course", ("course", "--trials", "1", "--threads", "1", "--layout", "{w}/long.json",
                         "--out", "{w}/course"), "{w}/course", ("{w}/course",),
              "nothing was written"),
    Interrupt("demo", ("demo", "--out", "{w}/demo"), "{w}/demo", ("{w}/demo",)),
    Interrupt("evaluate", ("evaluate", "walk", "--rollouts", "400", "--threads", "1",
                           "--out", "{w}/eval"), "{w}/eval", ("{w}/eval",)),
    # one rollout an iteration: the signal comes after the first checkpoint, whatever its size
    Interrupt("learn", ("learn", "walk", "--iterations", "1000", "--rollouts", "1", "--runs",
                        "1", "--threads", "1", "--out", "{w}/learn"), "{w}/learn", (),
              "--resume", after_s=0.0),
    Interrupt("reproduce", ("reproduce", "--quick", "--threads", "1", "--out", "{w}/rep"),
              "{w}/rep", (), after_s=2.0),
    Interrupt("view-snapshot", ("view", "walk", "--snapshot", "{w}/s.png", "--seconds", "900"),
              None, ("{w}/s.png",)),
    Interrupt("run", ("run", "--seconds", "900", "--log", "{w}/log.csv"), None,
              ("{w}/log.csv",)),
]
if rendering_available():
    CASES.append(Interrupt("view-video", ("view", "walk", "--video", "{w}/v.mp4", "--seconds",
                                          "900"), None, ("{w}/v.mp4",), after_s=2.0))


def _mujoco_loaded(pid: int) -> bool:
    try:
        return "libmujoco" in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


# Failsafes only: on an idle 2-core machine a case is ready within 3-10 s and exits within
# 2 s of its signal. They are far above that so that a machine several times slower (other
# work on the cores) still passes; when one fires, the test says what it waited for.
READY_FAILSAFE_S = 900.0
EXIT_FAILSAFE_S = 600.0


def _ready_event(case: Interrupt, out: Path | None) -> tuple[str, object]:
    """What shows that the case is simulating: (description, predicate of the process)."""
    if case.id == "learn":
        return f"{out}/checkpoint.json (the first iteration)", \
            lambda proc: (out / "checkpoint.json").exists()
    if out is not None:
        return f"the output lock {out}/{LOCK_NAME}", lambda proc: (out / LOCK_NAME).exists()
    return "MuJoCo loaded in the process", lambda proc: _mujoco_loaded(proc.pid)


def _interrupt(case: Interrupt, work: Path):
    w = work / case.id
    w.mkdir()
    _long_layout(w / "long.json")
    argv = [a.replace("{w}", str(w)) for a in case.argv]
    proc = subprocess.Popen([sys.executable, "-m", "locoadapt.cli", *argv], cwd=w, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = None if case.out is None else Path(case.out.replace("{w}", str(w)))
    what, is_ready = _ready_event(case, out)
    t0 = time.monotonic()
    ready = False
    while time.monotonic() - t0 < READY_FAILSAFE_S and proc.poll() is None:
        if is_ready(proc):
            ready = True
            break
        time.sleep(0.05)
    waited = None if ready else f"waited {time.monotonic() - t0:.0f} s for {what}"
    try:
        time.sleep(case.after_s)
        running = proc.poll() is None
        if running and ready:
            proc.send_signal(signal.SIGINT)
        try:
            stdout, stderr = proc.communicate(timeout=EXIT_FAILSAFE_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, stderr = proc.communicate()
            waited = (f"no exit within {EXIT_FAILSAFE_S:.0f} s of SIGINT; its stderr "
                      f"ended with: {stderr[-600:]!r}")
    finally:
        if proc.poll() is None:       # never leave a 900 s run behind (a failed test)
            proc.kill()
            proc.communicate()
    return case.id, (running, waited, proc.returncode, stdout, stderr, w)


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """The cases run side by side, at most one per core: each is a whole CLI process
    loading MuJoCo, and more of them than cores only makes each one late."""
    work = tmp_path_factory.mktemp("interrupts")
    with ThreadPoolExecutor(max_workers=min(len(CASES), os.cpu_count() or 1)) as pool:
        return dict(pool.map(lambda c: _interrupt(c, work), CASES))


def _left_overs(w: Path) -> list[str]:
    """Temporary or unreadable files under ``w``."""
    bad = []
    for p in w.rglob("*"):
        if ".tmp" in p.name or p.name == LOCK_NAME or p.name.startswith(".tmp-"):
            bad.append(str(p))
        elif p.suffix == ".json" and p.is_file():
            try:
                json.loads(p.read_text())
            except ValueError:
                bad.append(f"{p} (unreadable)")
    return bad


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_ctrl_c(case, interrupted):
    running, waited, code, stdout, stderr, w = interrupted[case.id]
    assert waited is None, f"{case.id}: {waited}"
    assert running, f"it ended before the signal: {code} {stderr[-300:]}"
    err = stderr.strip()
    assert code == 130, (code, stderr, stdout[-1000:])
    assert "Traceback" not in stderr + stdout
    assert len(err.splitlines()) == 1, err
    assert "interrupted" in err and case.needle in err, err
    for p in case.absent:
        assert not Path(p.replace("{w}", str(w))).exists(), p
    assert not _left_overs(w)


def test_learn_interrupted_keeps_a_resumable_checkpoint(interrupted):
    *_, stderr, w = interrupted["learn"]
    ck = json.loads((w / "learn" / "checkpoint.json").read_text())
    assert ck["optimizers"][0]["iteration"] >= 1
    assert "--out" in stderr and str(w / "learn") in stderr


def test_second_run_into_a_locked_folder(tmp_path):
    out = tmp_path / "out"
    with OutputLock(out):
        proc = subprocess.run([sys.executable, "-m", "locoadapt.cli", "course", "--out",
                               str(out), "--trials", "1"], env=ENV, capture_output=True,
                              text=True, timeout=EXIT_FAILSAFE_S)
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]
    err = proc.stderr.strip()
    assert proc.returncode == 2 and len(err.splitlines()) == 1, err
    assert "another locoadapt run" in err and f"pid {os.getpid()}" in err
    assert not out.exists()              # the lock made the folder, and removed it again


def test_lock_of_a_dead_process_is_taken_over(tmp_path):
    """A lock file left behind (its process killed) holds no flock: the next run gets it."""
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text("999999\n")
    with OutputLock(out) as lock:
        assert lock.path.read_text().strip() == str(os.getpid())
    assert not (out / LOCK_NAME).exists() and out.exists()


def test_lock_is_exclusive_within_a_process(tmp_path):
    from locoadapt.errors import UserError

    with OutputLock(tmp_path / "x"), pytest.raises(UserError, match="another locoadapt run"):
        OutputLock(tmp_path / "x").acquire()


SHORT_WALK_S = 2.5
"""Episode length (s) of the walk task in the in-process learn test (the task's own: 6 s)."""


def test_learn_interrupted_in_plots_and_evaluation(tmp_path, monkeypatch, capsys):
    """Ctrl-C after training: while the figures are drawn, then during the evaluation.
    Both exit 130 with the resume line; weights.json is complete, no half-made figure.

    The walk task runs 2.5 s episodes here instead of 6 s (the registry's factory swapped
    for the test): the phases interrupted come after the learning episodes and do not
    depend on their length; 2.5 s keeps 1.2 s of metrics window after the robot's 1.3 s
    settling, so the rewards, the progress rows and the figures are real ones."""
    import dataclasses

    import locoadapt.experiments.evaluate as evaluate_mod
    import locoadapt.experiments.plots as plots
    from locoadapt.tasks import TASKS

    walk = TASKS["walk"]
    monkeypatch.setitem(TASKS, "walk",
                        lambda robot: dataclasses.replace(walk(robot), duration_s=SHORT_WALK_S))

    def stop(*args, **kwargs):
        raise KeyboardInterrupt

    argv = ["learn", "walk", "--iterations", "1", "--rollouts", "2", "--runs", "1",
            "--threads", "1", "--out", str(tmp_path / "run")]
    real_figures = plots.learning_figures

    def half_figures(out, *args, **kwargs):
        (Path(out) / "reward.png").write_bytes(b"\x89PNG half")
        raise KeyboardInterrupt

    monkeypatch.setattr(plots, "learning_figures", half_figures)
    assert main(argv) == 130
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--resume" in err, err
    run = tmp_path / "run"
    assert (run / "weights.json").exists() and not (run / "reward.png").exists()
    assert not _left_overs(run)
    monkeypatch.setattr(plots, "learning_figures", real_figures)
    monkeypatch.setattr(evaluate_mod, "evaluate", stop)
    assert main([*argv, "--resume"]) == 130
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "evaluation" in err, err
    assert (run / "reward.png").stat().st_size > 1000
    assert not (run / "evaluation").exists() and not _left_overs(run)
