"""Hostile invocations, round 2 (issue 22): input files that are not files, duplicate keys
and numbers beyond float range, empty and over-long paths, devices and FIFOs as outputs,
a lock file that is a symbolic link, options a command would ignore, sweeps without a
budget, weights without the module a command runs, physics-study's output checks.

Every case runs the real ``main`` in its own forked process (``tests/cli_forker.py``: the
imports are paid once) in its own empty working folder and must: exit 2, print exactly
one line on stderr containing the case's needle, print no traceback, leave nothing in
its working folder and change nothing among the inputs (names and contents), and end
well within the forker's hang limit (a FIFO read would block forever).
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import socket
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from locoadapt.learn.weights import shipped_weights_dir
from locoadapt.tasks.course import default_course

ROOT = Path(__file__).resolve().parents[1]
ENV = {**{k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"},
       "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "COLUMNS": "100",
       "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}
BIG = "1" + "0" * 400            # a 401-digit JSON integer: no float holds it
LONG = "n" * 300                 # a path component over NAME_MAX (255 bytes)


@dataclass(frozen=True)
class Case:
    cls: str          # the class
    id: str
    argv: tuple[str, ...]
    needle: str       # must appear in the one stderr line


CLASSES = ("not-a-file", "duplicate-key", "float-range", "empty-path", "long-name",
           "device-output", "lock-link", "ignored-option", "sweep-budget", "missing-module",
           "physics-study")


def C(cls: str, id_: str, argv: str | list[str], needle: str) -> Case:
    assert cls in CLASSES
    return Case(cls, f"{cls}-{id_}", tuple(argv.split() if isinstance(argv, str) else argv), needle)


# --- inputs -----------------------------------------------------------------------------

def _layout() -> dict:
    return json.loads(json.dumps(default_course().to_json()))


def _weights() -> dict:
    return json.loads((shipped_weights_dir() / "combined.json").read_text())


def _dup(text: str, key: str, value: str) -> str:
    """``text`` (a JSON object) with ``"key": value`` inserted again at its first ``{``
    after the first occurrence of ``"key"`` 's object (i.e. a repeated key)."""
    i = text.index(f'"{key}"')
    return text[:i] + f'"{key}": {value}, ' + text[i:]


def _make_inputs(d: Path) -> None:
    layout, weights = _layout(), _weights()
    lt, wt = json.dumps(layout), json.dumps(weights)
    (d / "afile").write_text("not a folder\n")
    (d / "adir").mkdir()
    (d / "empty-dir").mkdir()
    for name in ("fifo", "fifo.json", "fifo.toml", "fifo.mp4", "fifo.png", "fifo.csv",
                 "fifo-dir"):
        os.mkfifo(d / name)
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(d / "sock.json"))
    sock.close()
    (d / "layout.json").write_text(lt)
    (d / "layout-no-steps.json").write_text(json.dumps(
        {**layout, "steps": [], "step_positions_m": []}))
    (d / "layout-no-zones.json").write_text(json.dumps({**layout, "slow_zones": []}))
    # duplicate keys
    (d / "layout-dup-top.json").write_text(_dup(lt, "max_time_s", "10"))
    (d / "layout-dup-section.json").write_text(lt.replace('"start_m": 30.0', '"start_m": 1.0, '
                                                          '"start_m": 30.0', 1))
    (d / "layout-dup-box.json").write_text(lt.replace('"name": "wall"', '"name": "w", '
                                                      '"name": "wall"', 1))
    (d / "layout-dup-version.json").write_text(_dup(lt, "version", "1"))
    (d / "weights-dup-top.json").write_text(_dup(wt, "sigma2", "0.04"))
    (d / "weights-dup-base.json").write_text(_dup(wt, "base", "[]"))
    (d / "weights-dup-robot.json").write_text(_dup(wt, "robot", '"morf"'))
    (d / "weights-dup-modules.json").write_text(wt.replace('"steer":', '"steer": [], "steer":',
                                                           1))
    sweep = {"kind": "course", "trials": 1, "grid": {"frequency_hz": [0.5]}}
    st = json.dumps(sweep)
    (d / "sweep-dup-top.json").write_text(_dup(st, "trials", "2"))
    (d / "sweep-dup-grid.json").write_text(st.replace('"frequency_hz": [0.5]',
                                                      '"frequency_hz": [0.4], '
                                                      '"frequency_hz": [0.5]'))
    (d / "sweep-dup.toml").write_text('kind = "course"\ntrials = 1\ntrials = 2\n')
    # numbers beyond float range
    for name, (target, path) in {
        "max-time": ("layout", ("max_time_s",)),
        "waypoint": ("layout", ("waypoints", 1, 0)),
        "section-end": ("layout", ("sections", 0, "end_m")),
        "zone-performance": ("layout", ("slow_zones", 0, "motor_performance")),
        "lookahead": ("layout", ("lookahead_m",)),
        "base": ("weights", ("base", 0, 0)),
        "sigma2": ("weights", ("sigma2",)),
        "n-kernels": ("weights", ("n_kernels",)),
        "seed": ("weights", ("seed",)),
        "version": ("weights", ("version",)),
    }.items():
        obj = copy.deepcopy(layout if target == "layout" else weights)
        t = obj
        for k in path[:-1]:
            t = t[k]
        t[path[-1]] = "@BIG@"
        text = json.dumps(obj)
        (d / f"{target}-big-{name}.json").write_text(text.replace('"@BIG@"', BIG))
        (d / f"{target}-inf-{name}.json").write_text(text.replace('"@BIG@"', "1e999"))
    (d / "sweep-big-trials.json").write_text(json.dumps(sweep).replace('"trials": 1',
                                                                       f'"trials": {BIG}'))
    (d / "sweep-big-grid.json").write_text(json.dumps(sweep).replace("[0.5]", f"[{BIG}]"))
    (d / "sweep-big-fixed.json").write_text(json.dumps(
        {"kind": "course", "fixed": {"seed": 0}}).replace('"seed": 0', f'"seed": {BIG}'))
    (d / "sweep-big.toml").write_text('kind = "course"\n[fixed]\nbeta = 1e999\n')
    # output folders with a planted lock file
    (d / "target.txt").write_text("precious\n")
    for name in ("lock-link", "lock-dangling", "lock-fifo", "lock-dir", "lock-link-eval",
                 "lock-link-sweep", "lock-link-learn", "lock-link-demo"):
        (d / name).mkdir()
    for name in ("lock-link", "lock-link-eval", "lock-link-sweep", "lock-link-learn",
                 "lock-link-demo"):
        (d / name / ".locoadapt.lock").symlink_to(d / "target.txt")
    (d / "lock-dangling" / ".locoadapt.lock").symlink_to(d / "planted-by-link")
    os.mkfifo(d / "lock-fifo" / ".locoadapt.lock")
    (d / "lock-dir" / ".locoadapt.lock").mkdir()
    (d / "sweep-done").mkdir()
    (d / "locked").mkdir()                  # held by the test's own OutputLock
    (d / "locked" / "results.json").write_text("{}")


def _cases() -> list[Case]:
    i = "{inputs}"
    ex = "--out {work}/o"        # an output folder inside the case's own working folder
    cases: list[Case] = []
    # not a file: FIFO, /dev/zero, /dev/urandom, a socket, a folder, as every input
    for kind, path, needle in (("fifo", f"{i}/fifo.json", "FIFO"),
                               ("zero", "/dev/zero", "character device"),
                               ("urandom", "/dev/urandom", "character device"),
                               ("socket", f"{i}/sock.json", "socket"),
                               ("null", "/dev/null", "character device")):
        cases += [
            C("not-a-file", f"course-layout-{kind}", f"course --layout {path}", needle),
            C("not-a-file", f"evaluate-weights-{kind}", f"evaluate walk --weights {path}",
              needle),
            C("not-a-file", f"course-weights-{kind}", f"course --weights {path}", needle),
            C("not-a-file", f"view-weights-{kind}", f"view walk --snapshot s.png --weights "
              f"{path}", needle),
            C("not-a-file", f"learn-base-{kind}", f"learn steer --base {path} {ex}", needle),
            C("not-a-file", f"sweep-layout-{kind}", f"sweep --layout {path} {ex}", needle),
            C("not-a-file", f"sweep-weights-{kind}", f"sweep --weights {path} {ex}", needle),
        ]
    cases += [
        C("not-a-file", "sweep-file-fifo-json", f"sweep {i}/fifo.json {ex}", "FIFO"),
        C("not-a-file", "sweep-file-fifo-toml", f"sweep {i}/fifo.toml {ex}", "FIFO"),
        C("not-a-file", "sweep-file-folder", f"sweep {i}/adir {ex}", ".json or .toml"),
        C("not-a-file", "layout-folder", f"course --layout {i}/adir", "folder"),
        C("not-a-file", "weights-fifo-no-suffix", f"evaluate walk --weights {i}/fifo",
          "FIFO"),
        C("not-a-file", "run-weights-fifo", f"run --weights {i}/fifo.json --seconds 3",
          "FIFO"),
        C("not-a-file", "calibration-fifo", f"run --backend dynamixel --port /dev/null "
          f"--calibration {i}/fifo.json --seconds 3", "FIFO"),
        C("not-a-file", "calibration-dev-zero", "run --backend dynamixel --port /dev/null "
          "--calibration /dev/zero --seconds 3", "character device"),
        C("not-a-file", "calibration-socket", f"run --backend dynamixel --port /dev/null "
          f"--calibration {i}/sock.json --seconds 3", "socket"),
        C("long-name", "calibration", ["run", "--backend", "dynamixel", "--port", "/dev/null",
                                       "--calibration", f"{{work}}/{LONG}.json"], "255"),
        C("not-a-file", "weights-dir-without-weights", f"evaluate walk --weights "
          f"{i}/empty-dir", "not found"),
    ]
    # duplicate keys
    cases += [
        C("duplicate-key", "layout-top", f"course --layout {i}/layout-dup-top.json",
          "'max_time_s': given twice"),
        C("duplicate-key", "layout-section", f"course --layout {i}/layout-dup-section.json",
          "'sections[1].start_m': given twice"),
        C("duplicate-key", "layout-box", f"course --layout {i}/layout-dup-box.json",
          "'sections[3].name': given twice"),
        C("duplicate-key", "layout-version", f"course --layout {i}/layout-dup-version.json",
          "'version': given twice"),
        C("duplicate-key", "layout-write", f"course --layout {i}/layout-dup-top.json "
          "--write-layout {work}/x.json", "given twice"),
        C("duplicate-key", "sweep-layout", f"sweep --layout {i}/layout-dup-top.json {ex}",
          "given twice"),
        C("duplicate-key", "weights-top", f"evaluate walk --weights {i}/weights-dup-top.json",
          "'sigma2': given twice"),
        C("duplicate-key", "weights-base", f"evaluate walk --weights "
          f"{i}/weights-dup-base.json", "'base': given twice"),
        C("duplicate-key", "weights-robot", f"course --weights {i}/weights-dup-robot.json",
          "'robot': given twice"),
        C("duplicate-key", "weights-modules", f"evaluate steer --weights "
          f"{i}/weights-dup-modules.json", "'modules.steer': given twice"),
        C("duplicate-key", "learn-base", f"learn steer --base {i}/weights-dup-top.json {ex}",
          "given twice"),
        C("duplicate-key", "sweep-top", f"sweep {i}/sweep-dup-top.json {ex}",
          "'trials': given twice"),
        C("duplicate-key", "sweep-grid", f"sweep {i}/sweep-dup-grid.json {ex}",
          "'grid.frequency_hz': given twice"),
        C("duplicate-key", "sweep-toml", f"sweep {i}/sweep-dup.toml {ex}", "not valid TOML"),
    ]
    # numbers beyond float range (401 digits, 1e999)
    for name, field in (("max-time", "max_time_s"), ("waypoint", "waypoints[1][0]"),
                        ("section-end", "sections[0].end_m"),
                        ("zone-performance", "slow_zones[0].motor_performance"),
                        ("lookahead", "lookahead_m")):
        for big in ("big", "inf"):
            cases.append(C("float-range", f"layout-{big}-{name}",
                           f"course --layout {i}/layout-{big}-{name}.json", field))
    for name, field in (("base", "base[0][0]"), ("sigma2", "sigma2"),
                        ("n-kernels", "n_kernels"), ("seed", "seed"), ("version", "version")):
        for big in ("big", "inf"):
            cases.append(C("float-range", f"weights-{big}-{name}",
                           f"evaluate walk --weights {i}/weights-{big}-{name}.json", field))
    cases += [
        C("float-range", "sweep-trials", f"sweep {i}/sweep-big-trials.json {ex}", "trials"),
        C("float-range", "sweep-grid", f"sweep {i}/sweep-big-grid.json {ex}",
          "grid.frequency_hz[0]"),
        C("float-range", "sweep-fixed", f"sweep {i}/sweep-big-fixed.json {ex}", "fixed.seed"),
        C("float-range", "sweep-toml", f"sweep {i}/sweep-big.toml {ex}", "fixed.beta"),
        C("float-range", "sweep-param-huge", f"sweep --param frequency_hz=1e999 {ex}",
          "frequency_hz"),
        C("float-range", "sweep-param-big-int", f"sweep --param seed={BIG} {ex}", "seed"),
    ]
    # empty paths
    cases += [C("empty-path", f"{cmd.split()[0]}-out", [*cmd.split(), "--out", ""], "--out")
              for cmd in ("course", "demo", "learn walk", "evaluate walk", "reproduce --quick",
                          "sweep")]
    cases += [
        C("empty-path", "physics-study-out", ["physics-study", ""], "empty path"),
        C("empty-path", "weights-evaluate", ["evaluate", "walk", "--weights", ""], "--weights"),
        C("empty-path", "weights-course", ["course", "--weights", ""], "--weights"),
        C("empty-path", "weights-view", ["view", "walk", "--weights", ""], "--weights"),
        C("empty-path", "weights-sweep", ["sweep", "--weights", ""], "--weights"),
        C("empty-path", "weights-run", ["run", "--weights", "", "--seconds", "3"],
          "--weights"),
        C("empty-path", "base", ["learn", "steer", "--base", ""], "--base"),
        C("empty-path", "layout", ["course", "--layout", ""], "--layout"),
        C("empty-path", "sweep-layout", ["sweep", "--layout", ""], "--layout"),
        C("empty-path", "sweep-file", ["sweep", ""], "file"),
        C("empty-path", "write-layout", ["course", "--write-layout", ""], "--write-layout"),
        C("empty-path", "video", ["course", "--video", ""], "--video"),
        C("empty-path", "snapshot", ["view", "walk", "--snapshot", ""], "--snapshot"),
        C("empty-path", "log", ["run", "--log", ""], "--log"),
    ]
    # over-long names and paths
    deep = "/".join(["d" * 200] * 22)            # 4400 bytes: over PATH_MAX
    for cmd in ("course", "demo", "learn walk", "evaluate walk", "reproduce --quick", "sweep"):
        cases.append(C("long-name", f"{cmd.split()[0]}-component",
                       [*cmd.split(), "--out", f"{{work}}/{LONG}"], "255"))
        cases.append(C("long-name", f"{cmd.split()[0]}-path",
                       [*cmd.split(), "--out", f"{{work}}/{deep}"], "4095"))
    cases += [
        C("long-name", "physics-study", ["physics-study", f"{{work}}/{LONG}"], "255"),
        C("long-name", "write-layout", ["course", "--write-layout", f"{{work}}/{LONG}.json"],
          "255"),
        C("long-name", "write-layout-path", ["course", "--write-layout", f"{{work}}/{deep}.json"],
          "4095"),
        C("long-name", "video", ["course", "--video", f"{{work}}/{LONG}.mp4"], "255"),
        C("long-name", "snapshot", ["view", "walk", "--snapshot", f"{{work}}/{LONG}.png"],
          "255"),
        C("long-name", "log", ["run", "--log", f"{{work}}/{LONG}.csv"], "255"),
        C("long-name", "layout-input", ["course", "--layout", f"{{work}}/{LONG}.json"],
          "255"),
        C("long-name", "weights-input", ["evaluate", "walk", "--weights",
                                         f"{{work}}/{LONG}.json"], "255"),
        C("long-name", "sweep-file-input", ["sweep", f"{{work}}/{LONG}.json"], "255"),
    ]
    # devices and FIFOs as outputs
    cases += [
        C("device-output", "write-layout-dev-null", "course --write-layout /dev/null",
          "character device"),
        C("device-output", "write-layout-fifo", f"course --write-layout {i}/fifo.json", "FIFO"),
        C("device-output", "log-dev-null", "run --log /dev/null --seconds 3",
          "character device"),
        C("device-output", "log-fifo", f"run --log {i}/fifo.csv --seconds 3", "FIFO"),
        C("device-output", "video-fifo", f"course --video {i}/fifo.mp4", "FIFO"),
        C("device-output", "snapshot-fifo", f"view walk --snapshot {i}/fifo.png", "FIFO"),
        C("device-output", "out-fifo", f"course --out {i}/fifo-dir", "FIFO"),
        C("device-output", "out-dev-null", "course --out /dev/null", "character device"),
        C("device-output", "sweep-out-fifo", f"sweep --out {i}/fifo-dir", "FIFO"),
        C("device-output", "out-socket", f"evaluate walk --out {i}/sock.json", "socket"),
    ]
    # a planted lock file
    cases += [
        C("lock-link", "course", f"course --trials 1 --out {i}/lock-link", "symbolic link"),
        C("lock-link", "dangling", f"course --trials 1 --out {i}/lock-dangling",
          "symbolic link"),
        C("lock-link", "fifo", f"course --trials 1 --out {i}/lock-fifo", "not a regular file"),
        C("lock-link", "dir", f"course --trials 1 --out {i}/lock-dir", "lock file"),
        C("lock-link", "evaluate", f"evaluate walk --out {i}/lock-link-eval", "symbolic link"),
        C("lock-link", "sweep", f"sweep --param frequency_hz=0.5 --trials 1 --out "
          f"{i}/lock-link-sweep", "symbolic link"),
        C("lock-link", "learn", f"learn walk --out {i}/lock-link-learn", "symbolic link"),
        C("lock-link", "demo", f"demo --out {i}/lock-link-demo", "symbolic link"),
    ]
    # options that would be ignored, or conflict
    wl = "course --write-layout {work}/l.json"
    cases += [C("ignored-option", f"write-layout-{opt.strip('-')}", f"{wl} {opt} {val}".split(),
                opt)
              for opt, val in (("--trials", "3"), ("--seed", "2"), ("--out", "{work}/o"),
                               ("--controller", "fixed"), ("--frequency", "1.0"),
                               ("--weights", f"{i}/afile"), ("--variation", "none"),
                               ("--threads", "2"))]
    cases += [
        C("ignored-option", "run-baud", "run --baud 57600", "--baud"),
        C("ignored-option", "run-latency", "run --latency-timer-ms 1", "--latency-timer-ms"),
        C("ignored-option", "run-baud-servo-model", "run --backend servo-model --baud 57600",
          "--baud"),
        C("ignored-option", "run-realtime-servo-model", "run --backend servo-model --realtime",
          "--realtime"),
        C("ignored-option", "learn-ray-local", "learn walk --ray auto --backend local",
          "--ray"),
        C("ignored-option", "sweep-ray-local", f"sweep --ray auto --backend local {ex}",
          "--ray"),
        C("ignored-option", "sweep-workers-ray", f"sweep --backend ray --workers 2 {ex}",
          "--workers"),
        C("ignored-option", "sweep-threads-ray", f"sweep --ray auto --threads 2 {ex}",
          "--threads"),
        C("ignored-option", "sweep-actors-local", f"sweep --actors-per-node 2 {ex}",
          "--actors-per-node"),
        C("ignored-option", "physics-quick-report", "physics-study {work}/p --quick "
          "--report-only", "--quick"),
    ]
    # sweeps: budget, values the configuration cannot use, resume
    grid = ",".join(str(0.3 + k / 1000) for k in range(1000))
    cases += [
        C("sweep-budget", "million-points", f"sweep --param frequency_hz={grid} --param "
          f"seed={','.join(str(k) for k in range(1000))} {ex}", "1000000 configurations"),
        C("sweep-budget", "learn-iterations", f"sweep --kind learn --param "
          f"iterations=1000000000 {ex}", "sweep: 1 configurations"),
        C("sweep-budget", "trials-1e9", f"sweep --trials 1000000000 {ex}", "memory"),
        C("sweep-budget", "max-time-1e6", f"sweep --param max_time_s=1000000 --trials 8 {ex}",
          "sweep:"),
        C("sweep-budget", "evaluate-duration", f"sweep --kind evaluate --param "
          f"duration_s=1e9 {ex}", "sweep:"),
        C("sweep-budget", "threads-2000", f"sweep --threads 2000 {ex}", "--threads"),
        C("sweep-budget", "workers-5000", f"sweep --workers 5000 {ex}", "--workers"),
        C("sweep-budget", "step-height-no-steps", f"sweep --layout {i}/layout-no-steps.json "
          f"--param step_height_m=0.05 {ex}", "has no steps"),
        C("sweep-budget", "step-height-5", f"sweep --param step_height_m=5 {ex}",
          "step_height_m"),
        C("sweep-budget", "straight-1e9", f"sweep --param straight_m=1e9 {ex}", "straight_m"),
        C("sweep-budget", "straight-with-layout", f"sweep --layout {i}/layout.json --param "
          f"straight_m=20 {ex}", "default course only"),
        C("sweep-budget", "motor-performance-no-zones", f"sweep --layout "
          f"{i}/layout-no-zones.json --param motor_performance=0.5 {ex}", "no slow zones"),
        C("sweep-budget", "frequency-20-course", f"sweep --param frequency_hz=20 {ex}",
          "frequency_hz"),
        C("sweep-budget", "frequency-40-evaluate", f"sweep --kind evaluate --param "
          f"frequency_hz=40 {ex}", "frequency_hz"),
        C("sweep-budget", "resume-empty", f"sweep --resume --out {i}/sweep-done", "--resume"),
        C("sweep-budget", "resume-missing", f"sweep --resume {ex}", "--resume"),
    ]
    # weights without the module the command runs
    walk = str(shipped_weights_dir() / "walk.json")
    steer = str(shipped_weights_dir() / "steer.json")
    cases += [
        C("missing-module", "evaluate-climb", f"evaluate climb --weights {walk}", "climb"),
        C("missing-module", "evaluate-steer", f"evaluate steer --weights {walk}", "steer"),
        C("missing-module", "evaluate-climb-steer-weights", f"evaluate climb --weights {steer}",
          "climb"),
        C("missing-module", "course", f"course --weights {walk}", "module"),
        C("missing-module", "sweep-evaluate", f"sweep --kind evaluate --task climb --weights "
          f"{walk} {ex}", "climb"),
        C("missing-module", "sweep-course", f"sweep --weights {walk} {ex}", "module"),
    ]
    # physics-study: the same output checks and lock as every command
    cases += [
        C("physics-study", "out-is-file", f"physics-study {i}/afile", "is a file"),
        C("physics-study", "out-below-file", f"physics-study {i}/afile/x", "afile"),
        C("physics-study", "out-proc", "physics-study /proc/locoadapt-study", "/proc"),
        C("physics-study", "report-only-missing", f"physics-study {i}/adir --report-only",
          "not found"),
        C("physics-study", "report-only-fifo", f"physics-study {i}/lock-fifo --report-only",
          "not found"),
        C("physics-study", "lock-link", f"physics-study {i}/lock-link --report-only",
          "not found"),
        C("physics-study", "locked", f"physics-study {i}/locked --quick", "another locoadapt run"),
        C("physics-study", "locked-report-only", f"physics-study {i}/locked --report-only",
          "another locoadapt run"),
        C("lock-link", "course-locked", f"course --trials 1 --out {i}/locked",
          "another locoadapt run"),
    ]
    return cases


CASES = _cases()


def _snapshot(path: Path) -> dict[str, str]:
    """Every entry under ``path``: its kind, and a regular file's content hash."""
    out = {}
    for p in sorted(path.rglob("*")):
        rel = str(p.relative_to(path))
        if p.is_symlink():
            out[rel] = "link:" + os.readlink(p)
        elif p.is_fifo() or p.is_socket():
            out[rel] = "special"
        elif p.is_dir():
            out[rel] = "dir"
        else:
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    from locoadapt.paths import OutputLock

    inputs = tmp_path_factory.mktemp("hostile-inputs")
    _make_inputs(inputs)
    lock = OutputLock(inputs / "locked").acquire()   # another live run's folder
    before = _snapshot(inputs)
    work = tmp_path_factory.mktemp("hostile-work")
    runs = tmp_path_factory.mktemp("hostile-runs")
    specs = []
    for case in CASES:
        cwd = work / case.id
        cwd.mkdir()
        argv = [a.replace("{inputs}", str(inputs)).replace("{work}", str(cwd))
                for a in case.argv]
        specs.append({"id": case.id, "argv": argv, "cwd": str(cwd)})
    (runs / "cases.json").write_text(json.dumps(specs))
    proc = subprocess.run([sys.executable, str(ROOT / "tests" / "cli_forker.py"),
                           str(runs / "cases.json"), str(runs / "results.json")],
                          env=ENV, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads((runs / "results.json").read_text())
    left = {case.id: sorted(str(p.relative_to(work / case.id))
                            for p in (work / case.id).rglob("*")) for case in CASES}
    after = _snapshot(inputs)
    lock.release()
    return res, left, after, before, inputs


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile_invocation(case, results):
    res, left, *_ = results
    r = res[case.id]
    err = r["stderr"].strip()
    assert r["code"] == 2, (r["code"], err[-2000:], r["stdout"][-500:])
    assert "Traceback" not in r["stderr"] + r["stdout"]
    assert len(err.splitlines()) == 1, err
    assert case.needle in err, err
    assert not left[case.id], f"left behind: {left[case.id]}"


def test_inputs_untouched(results):
    """No case wrote into, replaced or created anything among the inputs (the planted
    lock links' target keeps its content, the dangling one's target is not created)."""
    _, _, after, before, inputs = results
    assert after == before
    assert (inputs / "target.txt").read_text() == "precious\n"
    assert not (inputs / "planted-by-link").exists()


def test_suite_counts():
    """At least 150 cases, over every class of the issue."""
    counts = {cls: sum(c.cls == cls for c in CASES) for cls in CLASSES}
    print("cases by class:", counts, "total", len(CASES))
    assert len(CASES) >= 150 and all(counts.values()), counts
    assert len({c.id for c in CASES}) == len(CASES)
