"""Every writer on a full disk: a small tmpfs, mounted by the test (as root, or in a user
and mount namespace where the kernel allows one), filled to the last byte by a filler
file. Each command then fails at its first write: exit status 1, one stderr line naming
the file and "No space left on device", no traceback, no temporary file, and every file
that is there complete (its JSON readable; nothing half-written). ``learn`` and ``sweep``
get the disk filled mid-run (once their first checkpoint / configuration is on it);
after the filler is removed, ``--resume`` ends with exactly the results of a run that
never saw a full disk. ``course --video``: the encoder's failure is an error and the MP4
is absent.

Where no file system can be mounted, the same first-write cases run with the file size
limit (RLIMIT_FSIZE) at 0 bytes instead: every write fails with EFBIG at the write call.
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from locoadapt.paths import LOCK_NAME
from locoadapt.sim.render import rendering_available
from locoadapt.tasks.course import CourseLayout, Section

ROOT = Path(__file__).resolve().parents[1]
ENV = {**{k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"},
       "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
       "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}
FAILSAFE_S = 300.0
"""A command that runs longer than this is a failure (idle: a few seconds)."""
FS_BYTES = 8 << 20


def _short_layout(path: Path) -> Path:
    layout = CourseLayout(waypoints=((0.0, 0.0), (10.0, 0.0)),
                          sections=(Section("straight", 0.0, 10.0),), slow_zones=(),
                          max_time_s=2.0)
    path.write_text(json.dumps(layout.to_json()))
    return path


def _mount(target: Path) -> bool:
    if os.geteuid() != 0:
        return False
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={FS_BYTES},mode=0755",
                           "tmpfs", str(target)], capture_output=True)
    return proc.returncode == 0


class SmallDisk:
    """A mounted tmpfs of :data:`FS_BYTES` and a filler file that takes its free space."""

    def __init__(self, root: Path):
        self.root = root
        self.filler = root / "filler"

    def fill(self) -> None:
        with open(self.filler, "ab") as f:
            chunk = b"\0" * (1 << 16)
            with contextlib.suppress(OSError):
                while True:
                    f.write(chunk)
                    f.flush()
            with contextlib.suppress(OSError):
                f.close()
        with open(self.filler, "ab", buffering=0) as f:      # the last partial chunk
            with contextlib.suppress(OSError):
                while f.write(b"\0" * 512):
                    pass
        assert shutil.disk_usage(self.root).free < 4096

    def free(self) -> None:
        self.filler.unlink(missing_ok=True)


@pytest.fixture(scope="module")
def disk(tmp_path_factory):
    mnt = tmp_path_factory.mktemp("small-disk")
    if not _mount(mnt):
        pytest.skip("cannot mount a tmpfs here (not root): see the RLIMIT_FSIZE cases")
    try:
        yield SmallDisk(mnt)
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def _run(argv, cwd: Path, limit_fsize: bool = False) -> subprocess.CompletedProcess:
    def no_writes():
        resource.setrlimit(resource.RLIMIT_FSIZE, (0, resource.RLIM_INFINITY))

    return subprocess.run([sys.executable, "-m", "locoadapt.cli", *argv], cwd=cwd, env=ENV,
                          capture_output=True, text=True, timeout=FAILSAFE_S,
                          preexec_fn=no_writes if limit_fsize else None)


def _left_overs(w: Path) -> list[str]:
    """Temporary, lock or unreadable files under ``w``."""
    bad = []
    for p in w.rglob("*"):
        if ".tmp" in p.name or p.name == LOCK_NAME or p.name.startswith((".tmp-",
                                                                           ".locoadapt-")):
            bad.append(str(p))
        elif p.suffix == ".json" and p.is_file():
            try:
                json.loads(p.read_text())
            except ValueError:
                bad.append(f"{p} (unreadable)")
        elif p.suffix == ".png" and p.is_file() and not p.read_bytes().endswith(
                b"IEND\xaeB`\x82"):
            bad.append(f"{p} (cut)")
    return bad


def _first_write_cases(w: Path, inputs: Path) -> dict[str, list[str]]:
    layout = str(inputs / "short.json")
    return {
        "course": ["course", "--trials", "1", "--threads", "1", "--layout", layout, "--out",
                   f"{w}/course"],
        "write-layout": ["course", "--write-layout", f"{w}/layout.json"],
        "evaluate": ["evaluate", "walk", "--rollouts", "1", "--threads", "1", "--out",
                     f"{w}/eval"],
        "run-log": ["run", "--seconds", "3", "--log", f"{w}/log.csv"],
        "learn": ["learn", "walk", "--iterations", "1", "--rollouts", "2", "--runs", "1",
                  "--threads", "1", "--no-eval", "--out", f"{w}/learn"],
        "sweep": ["sweep", "--layout", layout, "--param", "frequency_hz=0.5", "--trials", "1",
                  "--workers", "1", "--threads", "1", "--out", f"{w}/sweep"],
        **({"snapshot": ["view", "walk", "--snapshot", f"{w}/s.png", "--seconds", "1.5"]}
           if rendering_available() else {}),
    }


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("full-disk-inputs")
    _short_layout(d / "short.json")
    return d


def _check_failed(proc, w: Path, needle: str) -> None:
    err = proc.stderr.strip()
    assert proc.returncode == 1, (proc.returncode, err[-2000:], proc.stdout[-500:])
    assert "Traceback" not in proc.stderr + proc.stdout
    assert len(err.splitlines()) == 1, err
    assert needle in err and "cannot write" in err, err
    assert not _left_overs(w), _left_overs(w)


def test_every_writer_on_a_full_disk(disk, inputs):
    w = disk.root / "first-write"
    w.mkdir()
    disk.fill()
    try:
        cases = _first_write_cases(w, inputs)
        with ThreadPoolExecutor(max_workers=2) as pool:
            procs = dict(zip(cases, pool.map(lambda argv: _run(argv, inputs),
                                             cases.values()), strict=True))
        for name, proc in procs.items():
            assert proc.returncode == 1, (name, proc.stderr[-1000:])
            _check_failed(proc, w, "No space left on device")
    finally:
        disk.free()


def _can_mount() -> bool:
    return os.geteuid() == 0 and shutil.which("mount") is not None


@pytest.mark.parametrize("name", ["course", "sweep"] if _can_mount() else
                         ["course", "write-layout", "evaluate", "run-log", "learn", "sweep"])
def test_every_writer_with_no_file_size_allowed(name, tmp_path, inputs):
    """The same first writes, failing at the write call (RLIMIT_FSIZE 0: EFBIG); every
    writer where no tmpfs can be mounted, two of them (as a regression check of the
    errno-independent path) where one can."""
    argv = _first_write_cases(tmp_path, inputs)[name]
    proc = _run(argv, inputs, limit_fsize=True)
    _check_failed(proc, tmp_path, "File too large")


def _wait_for(predicate, proc: subprocess.Popen, what: str) -> None:
    deadline = time.monotonic() + FAILSAFE_S
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"ended ({proc.returncode}) before {what}: "
                                 f"{proc.stderr.read()[-1000:]}")
        if time.monotonic() > deadline:
            raise AssertionError(f"no {what} within {FAILSAFE_S} s")
        time.sleep(0.02)


def _fill_mid_run(disk: SmallDisk, argv: list[str], ready) -> subprocess.CompletedProcess:
    proc = subprocess.Popen([sys.executable, "-m", "locoadapt.cli", *argv], env=ENV,
                            cwd=disk.root, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        _wait_for(ready, proc, "the first output")
        disk.fill()
        out, err = proc.communicate(timeout=FAILSAFE_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return subprocess.CompletedProcess(argv, proc.returncode, out, err)


def test_learn_fails_cleanly_mid_run_and_resumes_identically(disk, tmp_path):
    """2 iterations: the disk fills once iteration 1's checkpoint is there, so iteration 2's
    writes fail; the resume redoes iteration 2. The reference (a run that never saw a full
    disk) runs in this process, with the settings the command line gives ``learn``."""
    from locoadapt.experiments.learn import LearnConfig, run_learning

    cmd = ["learn", "walk", "--iterations", "2", "--rollouts", "2", "--runs", "1",
           "--threads", "1", "--no-eval"]
    run_learning(LearnConfig(task="walk", iterations=2, rollouts=2, runs=1, seed=0),
                 tmp_path / "ref", threads=1, progress=False, plots=False)
    out = disk.root / "learn"
    proc = _fill_mid_run(disk, [*cmd, "--out", str(out)],
                         lambda: (out / "checkpoint.json").exists())
    try:
        _check_failed(proc, disk.root, "No space left on device")
        assert not (out / "weights.json").exists()
    finally:
        disk.free()
    resumed = _run([*cmd, "--out", str(out), "--resume"], tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    a = json.loads((tmp_path / "ref" / "weights.json").read_text())
    b = json.loads((out / "weights.json").read_text())
    assert a["base"] == b["base"] and a["final_reward_per_run"] == b["final_reward_per_run"]


def test_sweep_fails_cleanly_mid_run_and_resumes_identically(disk, tmp_path, inputs):
    cmd = ["sweep", "--layout", str(inputs / "short.json"), "--param",
           "frequency_hz=0.5,0.6,0.7", "--trials", "1", "--workers", "1", "--threads",
           "1", "--no-plots"]
    ref = _run([*cmd, "--out", str(tmp_path / "ref")], tmp_path)
    assert ref.returncode == 0, ref.stderr
    out = disk.root / "sweep"
    log = out / "results.jsonl"
    proc = _fill_mid_run(disk, [*cmd, "--out", str(out)],
                         lambda: log.exists() and log.read_bytes().count(b"\n") >= 1)
    try:
        _check_failed(proc, disk.root, "No space left on device")
        assert log.read_bytes().endswith(b"\n")         # no partial line kept
    finally:
        disk.free()
    resumed = _run([*cmd, "--out", str(out), "--resume"], tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert (out / "results.csv").read_bytes() == (tmp_path / "ref" / "results.csv").read_bytes()


@pytest.mark.skipif(not rendering_available(), reason="no OpenGL context for rendering")
def test_video_encoder_failure_is_an_error(disk, inputs):
    """ffmpeg on a full disk cannot write the file (its header here; its trailer where a
    little space is left, see the next test): the course must not exit 0 with an
    unplayable MP4: one line, exit 1, no MP4, no temporary file."""
    w = disk.root / "video"
    w.mkdir()
    disk.fill()
    try:
        proc = _run(["course", "--trials", "1", "--threads", "1", "--layout",
                     str(inputs / "short.json"), "--out", str(w / "out"), "--video",
                     str(w / "v.mp4")], inputs)
        _check_failed(proc, w, "v.mp4")
        assert not (w / "v.mp4").exists()
        assert not [p for p in w.rglob("*.mp4")]
    finally:
        disk.free()


def test_an_mp4_without_its_index_is_refused(tmp_path):
    """What ffmpeg leaves when it fails to write its trailer ("Error writing trailer", exit
    status not reported by imageio): the boxes before the ``moov`` index. Refused; a
    complete box sequence passes."""
    from locoadapt.errors import OutputError
    from locoadapt.sim.render import _check_video_file

    def box(kind: bytes, payload: bytes) -> bytes:
        return (8 + len(payload)).to_bytes(4, "big") + kind + payload

    complete = box(b"ftyp", b"isom" * 4) + box(b"mdat", b"x" * 1000) + box(b"moov", b"y" * 50)
    f = tmp_path / "v.mp4"
    f.write_bytes(complete)
    _check_video_file(f, f)
    for cut in (complete[: len(complete) - 50 - 8], complete[: len(complete) - 20],
                complete[:30]):
        f.write_bytes(cut)
        with pytest.raises(OutputError, match="did not finish"):
            _check_video_file(f, f)
