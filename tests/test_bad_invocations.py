"""Bad and hostile invocations of the real command line, each in its own process: exit
status 2 (130 for Ctrl-C), exactly one line on stderr, no traceback, and nothing left
behind (no new file, no half-written one).

The classes follow issue 10: 1 output paths, 2 course layouts, 4 Ctrl-C, 5 the output
lock, 6 huge counts, 7 checkpoints, 8 weights files, 9 conflicting options and silently
wrong results, plus 0 plain option parsing. (Class 3, diverging simulations, exits 0 and
is tested in ``tests/experiments/test_divergence.py``; class 10, the Gymnasium env, in
``tests/envs``; classes 4 and 5 in ``tests/test_interrupts.py``.) All the cases run in one
session fixture (each fails before simulating anything). Most run the real ``main`` in a
process forked from one that imported the CLI once (``tests/cli_forker.py``: ~0.1 s a
case instead of an interpreter start importing MuJoCo and numpy, ~1-2 s); a few are real
``python -m locoadapt.cli`` starts: the ``no_gl`` ones (they need another ``MUJOCO_GL``
at import) and one case of each of classes 0, 1 and 8, so that the module entry point
itself (its exit status, its one stderr line) stays covered.
"""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from locoadapt.learn.weights import shipped_weights_dir
from locoadapt.tasks.course import default_course

ROOT = Path(__file__).resolve().parents[1]
ENV = {**{k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"},
       "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "COLUMNS": "100",
       "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}


@dataclass(frozen=True)
class Case:
    cls: int           # the class (0: plain option parsing)
    id: str
    argv: tuple[str, ...]
    needle: str        # must appear in the one stderr line
    no_gl: bool = False  # run without an OpenGL context (GLX without a display)

    @property
    def interpreter(self) -> bool:
        """Run as a real ``python -m locoadapt.cli`` start (not forked)."""
        return self.no_gl or self.id in ENTRY_CASES


QUAD_WALK = ROOT / "src" / "locoadapt" / "robots" / "quadruped" / "weights" / "walk.json"
"""The quadruped's shipped walk: weights of another robot than the default."""

ENTRY_CASES = frozenset({"unknown-command", "course-out-is-file", "weights-nan"})
"""Besides the ``no_gl`` cases, these run as real interpreter starts: argparse's exit (0),
an output-path check (1) and a weights-file check (8) through ``python -m``."""


def C(cls: int, id_: str, argv: str | list[str], needle: str, no_gl: bool = False) -> Case:
    return Case(cls, id_, tuple(argv.split() if isinstance(argv, str) else argv), needle,
                no_gl)


# --- shared input files (made once; the cases only read them) ---------------------------

def _layout_json() -> dict:
    return json.loads(json.dumps(default_course().to_json()))


def _weights_json() -> dict:
    return json.loads((shipped_weights_dir() / "combined.json").read_text())


def _set(d: dict, path: tuple, value) -> dict:
    d = copy.deepcopy(d)
    target = d
    for key in path[:-1]:
        target = target[key]
    if value is _DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return d


_DELETE = object()

LAYOUT_MUTATIONS: dict[str, tuple[tuple, object, str]] = {
    # name: (path, new value, needle)
    "box-size-negative": (("walls", 0, "half_size"), [0.75, -0.05, 0.15], "walls[0].half_size[1]"),
    "box-size-zero": (("steps", 1, "half_size"), [1.0, 0.8, 0.0], "steps[1].half_size[2]"),
    "box-pos-2d": (("walls", 0, "pos"), [1.0, 2.0], "walls[0].pos"),
    "box-rgba-2": (("steps", 0, "rgba"), [0.5, 0.5], "steps[0].rgba"),
    "box-rgba-range": (("steps", 0, "rgba"), [0.5, 0.5, 2.0, 1.0], "steps[0].rgba[2]"),
    "box-name-floor": (("walls", 0, "name"), "floor", "walls[0].name"),
    "box-name-hold": (("steps", 2, "name"), "hold", "steps[2].name"),
    "box-name-robot-geom": (("walls", 0, "name"), "base", "walls[0].name"),
    "box-name-repeated": (("walls", 0, "name"), "step1", "steps[1].name"),
    "box-name-empty": (("walls", 0, "name"), "", "walls[0].name"),
    "box-unknown-key": (("walls", 0, "colour"), "red", "walls[0].colour"),
    "waypoint-3d": (("waypoints", 2), [1.0, 0.0, 0.5], "waypoints[2]"),
    "waypoint-repeated": (("waypoints", 1), [0.0, 0.0], "waypoints[1]"),
    "waypoint-string": (("waypoints", 0, 0), "0", "waypoints[0][0]"),
    "waypoints-one": (("waypoints",), [[0.0, 0.0]], "waypoints"),
    "max-time-zero": (("max_time_s",), 0, "max_time_s"),
    "max-time-true": (("max_time_s",), True, "max_time_s"),
    "max-time-huge": (("max_time_s",), 1e300, "max_time_s"),
    "lookahead-negative": (("lookahead_m",), -0.5, "lookahead_m"),
    "sections-empty": (("sections",), [], "sections"),
    "section-end-before-start": (("sections", 2, "end_m"), 1.0, "sections[2].end_m"),
    "section-negative-start": (("sections", 0, "start_m"), -5.0, "sections[0].start_m"),
    "sections-overlap": (("sections", 3, "start_m"), 10.0, "sections[3].start_m"),
    "section-name-repeated": (("sections", 4, "name"), "wall", "sections[4].name"),
    "section-unknown-key": (("sections", 0, "colour"), "red", "sections[0].colour"),
    "zone-no-performance": (("slow_zones", 0, "motor_performance"), _DELETE,
                            "slow_zones[0].motor_performance"),
    "zone-performance-zero": (("slow_zones", 0, "motor_performance"), 0.0,
                              "slow_zones[0].motor_performance"),
    "zone-performance-above-1": (("slow_zones", 0, "motor_performance"), 1.5,
                                 "slow_zones[0].motor_performance"),
    "zone-performance-true": (("slow_zones", 0, "motor_performance"), True,
                              "slow_zones[0].motor_performance"),
    "zone-end-before-start": (("slow_zones", 0, "end_m"), 0.0, "slow_zones[0].end_m"),
    "step-positions-unordered": (("step_positions_m",), [60.0, 59.0, 61.0], "step_positions_m[1]"),
    "step-position-negative": (("step_positions_m", 0), -1.0, "step_positions_m[0]"),
    "version-true": (("version",), True, "version"),
    "format-wrong": (("format",), "locoadapt-weights", "format"),
    "top-unknown-key": (("extra",), 1, "extra"),
    "modules-unknown": (("modules",), ["steer", "fly"], "modules[1]"),
    "modules-repeated": (("modules",), ["steer", "steer"], "modules[1]"),
    "modules-not-a-list": (("modules",), "steer", "modules"),
}

WEIGHT_MUTATIONS: dict[str, tuple[tuple, object, str]] = {
    "weight-true": (("base", 0, 0), True, "base[0][0]"),
    "weight-string": (("base", 0, 1), "0.1", "base[0][1]"),
    "weight-huge": (("base", 3, 2), 1e300, "base[3][2]"),
    "weights-19-rows": (("base",), [[0.0] * 3] * 19, "base"),
    "weights-row-of-2": (("base", 5), [0.0, 0.0], "base[5]"),
    "n-kernels-true": (("n_kernels",), True, "n_kernels"),
    "n-kernels-10": (("n_kernels",), 10, "n_kernels"),
    "version-true": (("version",), True, "version"),
    "robot-other": (("robot",), "atlas", "robot"),
    "module-unknown": (("modules", "fly"), [[0.0] * 3] * 20, "modules.fly"),
    "sigma2-other": (("sigma2",), 0.1, "sigma2"),
    "unknown-key": (("colour",), "red", "colour"),
    "seed-float": (("seed",), 1.5, "seed"),
}


@pytest.fixture(scope="session")
def inputs(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("inputs")
    (d / "afile").write_text("not a folder\n")
    (d / "adir").mkdir()
    (d / "readonly").mkdir(mode=0o555)
    (d / "dangling").symlink_to(d / "nowhere")
    layout, weights = _layout_json(), _weights_json()
    (d / "layout.json").write_text(json.dumps(layout))
    for name, (path, value, _) in LAYOUT_MUTATIONS.items():
        (d / f"layout-{name}.json").write_text(json.dumps(_set(layout, path, value)))
    for name, (path, value, _) in WEIGHT_MUTATIONS.items():
        (d / f"weights-{name}.json").write_text(json.dumps(_set(weights, path, value)))
    no_steps = _set(layout, ("steps",), [])
    (d / "layout-no-steps.json").write_text(json.dumps({**no_steps, "step_positions_m": []}))
    text = json.dumps(weights)
    (d / "weights-truncated.json").write_text(text[: len(text) // 2])
    (d / "weights-nested.json").write_text('{"base": ' + "[" * 50_000 + "]" * 50_000 + "}")
    (d / "weights-nan.json").write_text(text.replace('"sigma2": 0.04', '"sigma2": NaN'))
    (d / "weights-1e999.json").write_text(text.replace('"sigma2": 0.04', '"sigma2": 1e999'))
    (d / "weights-list.json").write_text("[1, 2, 3]")
    (d / "weights-empty.json").write_text("")
    (d / "weights-latin1.json").write_bytes('{"task": "caf\xe9"}'.encode("latin-1"))
    (d / "weights-empty-dir").mkdir()
    (d / "study-part" / "learn-pibb-fixed").mkdir(parents=True)   # a study with one variant
    (d / "study-part" / "learn-pibb-fixed" / "weights.json").write_text(text)
    _checkpoints(d)
    return d


def _checkpoints(d: Path) -> None:
    """A real 1-iteration learning run (learn walk --iterations 2 --rollouts 1 --runs 1:
    one episode, the least that writes a real checkpoint), then copies of it with a broken
    checkpoint."""
    from locoadapt.experiments.learn import LearnConfig, Learner

    good = d / "run-good"
    learner = Learner(LearnConfig(task="walk", iterations=2, rollouts=1, runs=1), good,
                      threads=1)
    learner.step()
    state = json.loads((good / "checkpoint.json").read_text())
    (good / "checkpoint.prev.json").unlink(missing_ok=True)
    broken = {
        "missing-key": {k: v for k, v in state.items() if k != "episode_rng"},
        "bad-rng": {**state, "episode_rng": {**state["episode_rng"], "state": "zero"}},
        "rng-wrong-generator": {**state, "episode_rng": {**state["episode_rng"],
                                                         "bit_generator": "MT19937"}},
        "rows-not-list": {**state, "rows": {"0": 1}},
        "rows-wrong-count": {**state, "rows": state["rows"] * 3},
        "optimizers-two": {**state, "optimizers": state["optimizers"] * 2},
        "mean-short": {**state, "optimizers": [{**state["optimizers"][0], "mean": [0.0] * 5}]},
        "iteration-true": {**state, "optimizers": [{**state["optimizers"][0],
                                                     "iteration": True}]},
        "format-version-2": {**state, "format_version": 2},
        "config-other-seed": {**state, "config": {**state["config"], "seed": 5}},
        "config-bool-runs": {**state, "config": {**state["config"], "runs": True}},
    }
    for name, content in broken.items():
        run = d / f"run-{name}"
        run.mkdir()
        (run / "checkpoint.json").write_text(json.dumps(content))
    run = d / "run-truncated"
    run.mkdir()
    text = (good / "checkpoint.json").read_text()
    (run / "checkpoint.json").write_text(text[: len(text) // 3])
    run = d / "run-config-mismatch"
    run.mkdir()
    (run / "checkpoint.json").write_text(text)
    (run / "config.json").write_text(json.dumps({**state["config"], "seed": 9}))


# --- the cases --------------------------------------------------------------------------

LEARN = "learn walk --iterations 2 --rollouts 1 --runs 1 --threads 1 --no-eval"


def _cases() -> list[Case]:
    i = "{inputs}"
    cases = [
        # 0: plain option parsing
        C(0, "trials-zero", "course --trials 0", "--trials"),
        C(0, "trials-text", "course --trials many", "--trials"),
        C(0, "seed-negative", "learn walk --seed -1", "--seed"),
        C(0, "mp-zero", "course --motor-performance 0", "--motor-performance"),
        C(0, "mp-nan", "course --motor-performance nan", "--motor-performance"),
        C(0, "frequency-inf", "course --frequency inf", "--frequency"),
        C(0, "unknown-command", "fly", "invalid choice"),
        C(0, "unknown-option", "course --trails 3", "unrecognized"),
        C(0, "unknown-task", "learn fly", "invalid choice"),
        C(0, "missing-task", "evaluate", "required"),
        # 1: output paths
        C(1, "demo-out-below-file", f"demo --out {i}/afile/x", "afile"),
        C(1, "demo-out-is-file", f"demo --out {i}/afile", "is a file"),
        C(1, "course-out-is-file", f"course --out {i}/afile --trials 1", "is a file"),
        C(1, "course-out-below-file", f"course --out {i}/afile/deep/er", "afile"),
        C(1, "learn-out-is-file", f"{LEARN} --out {i}/afile", "is a file"),
        C(1, "evaluate-out-is-file", f"evaluate walk --out {i}/afile", "is a file"),
        C(1, "reproduce-out-is-file", f"reproduce --quick --out {i}/afile", "is a file"),
        C(1, "reproduce-variants-without-sensitivity", "reproduce --quick --variants seed__1",
          "only with --sensitivity"),
        C(1, "reproduce-unknown-variant", ["reproduce", "--quick", "--sensitivity",
                                           "--variants", "seed +3"], "'seed +3'"),
        C(1, "out-not-writable", "course --out /proc/locoadapt-out", "/proc"),
        C(1, "write-layout-is-folder", f"course --write-layout {i}/adir", "is a folder"),
        C(1, "write-layout-slash", f"course --write-layout {i}/newdir/", "folder path"),
        C(1, "video-slash", f"demo --video {i}/newdir/", "folder path"),
        C(1, "write-layout-missing-parent", f"course --write-layout {i}/nope/x.json",
          "does not exist"),
        C(1, "write-layout-below-file", f"course --write-layout {i}/afile/x.json", "afile"),
        C(1, "video-is-folder", f"course --video {i}/adir", "is a folder"),
        C(1, "video-below-file", f"demo --video {i}/afile/v.mp4", "afile"),
        C(1, "video-not-mp4", f"view walk --video {i}/v.avi", ".mp4"),
        C(1, "snapshot-is-folder", f"view walk --snapshot {i}/adir", "is a folder"),
        C(1, "snapshot-not-png", f"view walk --snapshot {i}/s.jpg", ".png"),
        C(1, "log-is-folder", f"run --log {i}/adir", "is a folder"),
        C(1, "log-missing-parent", f"run --log {i}/nope/log.csv", "does not exist"),
        C(1, "snapshot-without-gl", "view walk --snapshot s.png --seconds 600", "--snapshot",
          no_gl=True),
        C(1, "demo-video-without-gl", "demo --video v.mp4", "--video", no_gl=True),
    ]
    if os.geteuid() != 0:
        cases.append(C(1, "out-read-only", f"course --out {i}/readonly/x", "cannot"))
    # 2: course layouts
    cases += [C(2, f"layout-{name}", f"course --layout {i}/layout-{name}.json", needle)
              for name, (_, _, needle) in LAYOUT_MUTATIONS.items()]
    cases += [
        C(2, "layout-missing", f"course --layout {i}/missing.json", "not found"),
        C(2, "layout-is-folder", f"course --layout {i}/adir", "is a folder"),
        C(2, "layout-not-json", f"course --layout {i}/afile", "not valid JSON"),
        C(2, "reproduce-layout-missing", f"reproduce --layout {i}/missing.json", "not found"),
        C(2, "reproduce-layout-bad", f"reproduce --layout {i}/layout-"
          f"{next(iter(LAYOUT_MUTATIONS))}.json", next(iter(LAYOUT_MUTATIONS.values()))[2]),
    ]
    # 6: counts
    big = "1000000000000"
    cases += [
        C(6, "course-trials-huge", f"course --trials {big}", "--trials"),
        C(6, "course-trials-1e7", "course --trials 10000000", "memory"),
        C(6, "learn-runs-huge", f"learn walk --runs {big}", "--runs"),
        C(6, "learn-rollouts-huge", f"learn walk --rollouts {big}", "--rollouts"),
        C(6, "learn-iterations-huge", f"learn walk --iterations {big}", "--iterations"),
        C(6, "learn-iterations-1e7", "learn walk --iterations 10000000", "--iterations"),
        C(6, "learn-threads-huge", f"learn walk --threads {big}", "--threads"),
        C(6, "evaluate-rollouts-huge", f"evaluate walk --rollouts {big}", "--rollouts"),
        C(6, "course-threads-huge", f"course --threads {big}", "--threads"),
        C(6, "reproduce-threads-huge", f"reproduce --quick --threads {big}", "--threads"),
        C(6, "view-seconds-huge", f"view walk --snapshot {i}/s.png --seconds 1e12", "--seconds"),
        C(6, "view-video-seconds-huge", f"view walk --video {i}/v.mp4 --seconds 1e9",
          "--seconds"),
        C(6, "run-seconds-huge", "run --seconds 1e12", "--seconds"),
    ]
    # 7: checkpoints
    cases += [C(7, f"resume-{name}", f"{LEARN} --resume --out {i}/run-{name}", needle)
              for name, needle in (
                  ("missing-key", "episode_rng"), ("bad-rng", "episode_rng"),
                  ("rng-wrong-generator", "episode_rng.bit_generator"),
                  ("rows-not-list", "rows"), ("rows-wrong-count", "rows"),
                  ("optimizers-two", "optimizers"), ("mean-short", "optimizers[0]"),
                  ("iteration-true", "optimizers[0]"), ("format-version-2", "format_version"),
                  ("config-other-seed", "seed"), ("config-bool-runs", "config.runs"),
                  ("truncated", "not valid JSON"), ("config-mismatch", "config.json"))]
    cases += [
        C(7, "resume-missing-folder", f"{LEARN} --resume --out {i}/no-such-run", "--resume"),
        C(7, "resume-empty-folder", f"{LEARN} --resume --out {i}/adir", "--resume"),
        C(7, "no-resume-existing-run", f"{LEARN} --out {i}/run-good", "--resume"),
    ]
    # 8: weights files
    cases += [C(8, f"weights-{name}", f"evaluate walk --weights {i}/weights-{name}.json", needle)
              for name, (_, _, needle) in WEIGHT_MUTATIONS.items()]
    cases += [
        C(8, "weights-truncated", f"evaluate walk --weights {i}/weights-truncated.json",
          "not valid JSON"),
        C(8, "weights-nested", f"evaluate walk --weights {i}/weights-nested.json", "nested"),
        C(8, "weights-nan", f"evaluate walk --weights {i}/weights-nan.json", "NaN"),
        C(8, "weights-1e999", f"evaluate walk --weights {i}/weights-1e999.json", "sigma2"),
        C(8, "weights-list", f"evaluate walk --weights {i}/weights-list.json", "JSON object"),
        C(8, "weights-empty", f"evaluate walk --weights {i}/weights-empty.json",
          "not valid JSON"),
        C(8, "weights-latin1", f"evaluate walk --weights {i}/weights-latin1.json", "UTF-8"),
        C(8, "weights-empty-dir", f"evaluate walk --weights {i}/weights-empty-dir", "not found"),
        C(8, "course-weights-true", f"course --weights {i}/weights-weight-true.json",
          "base[0][0]"),
        C(8, "learn-base-bad", f"learn steer --base {i}/weights-n-kernels-10.json --out "
          f"{i}/learn-steer-out --iterations 1 --runs 1 --rollouts 1", "n_kernels"),
    ]
    # 9: conflicting options, silently wrong results
    cases += [
        C(9, "frequency-30", "course --controller fixed --frequency 30", "--frequency 30"),
        C(9, "frequency-below-dil", "course --frequency 0.1", "0.2865"),
        C(9, "view-frequency-30", "view walk --snapshot s.png --frequency 30", "30 Hz"),
        C(9, "run-frequency-20", "run --frequency 20", "--frequency 20"),
        C(9, "step-height-no-steps", f"course --layout {i}/layout-no-steps.json --step-height "
          "0.05", "--step-height"),
        C(9, "step-height-huge", f"course --write-layout {i}/l.json --step-height 100",
          "--step-height"),
        C(9, "step-width-no-steps", f"course --layout {i}/layout-no-steps.json --step-width "
          "3", "--step-width"),
        C(9, "step-width-huge", f"course --write-layout {i}/l.json --step-width 100",
          "--step-width"),
        C(1, "out-broken-link", f"course --out {i}/dangling", "broken symbolic link"),
        C(9, "write-layout-with-video", f"course --write-layout {i}/l.json --video v.mp4",
          "--video"),
        C(9, "snapshot-and-video", "view walk --snapshot s.png --video v.mp4", "--snapshot"),
        C(9, "run-port-with-sim", "run --port /dev/ttyUSB0", "--port"),
        C(9, "run-calibration-with-sim", f"run --calibration {i}/afile", "--calibration"),
        C(9, "learn-walk-with-base", "learn walk --base runs/x", "--base"),
        C(9, "reproduce-weights-with-learn", f"reproduce --learn --weights {i}/adir",
          "not with --learn"),
        C(8, "reproduce-weights-nan", f"reproduce --quick --weights {i}/weights-nan.json",
          "NaN"),
        C(0, "study-boost-gains-negative", "study rise --boost-gains 10,-1", "--boost-gains"),
        C(0, "study-boost-gains-text", "study rise --boost-gains ten", "--boost-gains"),
        C(0, "study-unknown-variant", "study learning --variants pibb-dil,sgd-fixed",
          "--variants"),
        C(1, "study-base-study-lacks-a-variant", f"study learning --task steer --base "
          f"{i}/study-part --out {i}/adir/s", "learn-cmaes-fixed"),
        C(1, "study-combine-nothing", f"study combine {i}/adir {i}/study-part --out "
          f"{i}/adir/c", "no learning variant"),
        C(9, "study-course-and-layout", f"study course --course short --layout "
          f"{i}/layout.json", "--course"),
        C(1, "study-fixed-from-not-reproduce", f"study course --fixed-from {i}/adir --out "
          f"{i}/adir/f", "data.json"),
        # issue 19: robots and the module studies
        C(0, "robot-unknown", "learn walk --robot hexbot", "--robot"),
        C(0, "sweep-robot-unknown", "sweep --robot hexbot", "--robot"),
        C(8, "weights-of-another-robot", f"evaluate walk --weights {QUAD_WALK}",
          "pass --robot quadruped"),
        C(9, "run-quadruped-on-the-servo-model", "run --backend servo-model --robot quadruped",
          "--robot quadruped"),
        C(9, "study-robots-unknown", f"study robots --robots hexbot --out {i}/adir/r",
          "hexbot"),
        C(9, "study-robots-too-short", f"study robots --seconds 10 --out {i}/adir/r",
          "--seconds"),
        C(9, "study-modules-one-trial", f"study modules --trials 1 --out {i}/adir/m",
          "--trials"),
        C(9, "study-modules-switch-late", f"study modules --switch-s 20 --out {i}/adir/m",
          "--switch-s"),
    ]
    return cases


CASES = _cases()


NO_GL = {**{k: v for k, v in ENV.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")},
         "MUJOCO_GL": "glx"}


FAILSAFE_S = 600.0
"""A bad invocation is refused in 1-3 s on an idle machine; this only stops a hang."""


def _run(argv: list[str], cwd: Path, timeout: float = FAILSAFE_S,
         no_gl: bool = False) -> tuple[subprocess.CompletedProcess, float]:
    """The invocation's result and the CPU seconds its process used (user + system, from
    its own rusage: unlike wall time, not stretched by other work on the machine)."""
    proc = subprocess.Popen([sys.executable, "-m", "locoadapt.cli", *argv], cwd=cwd,
                            env=NO_GL if no_gl else ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    out: dict[str, str] = {}
    readers = [threading.Thread(target=lambda k=k, f=f: out.__setitem__(k, f.read()))
               for k, f in (("stdout", proc.stdout), ("stderr", proc.stderr))]
    for r in readers:
        r.start()
    deadline = time.monotonic() + timeout
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if time.monotonic() > deadline:
            proc.kill()
            pid, status, usage = os.wait4(proc.pid, 0)
            out["stderr"] = f"(killed: no exit within the {timeout:.0f} s failsafe)"
            break
        time.sleep(0.02)
    for r in readers:
        r.join()
    proc.stdout.close()
    proc.stderr.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    done = subprocess.CompletedProcess(proc.args, proc.returncode, out.get("stdout", ""),
                                       out.get("stderr", ""))
    return done, usage.ru_utime + usage.ru_stime


def _tree(path: Path) -> set[str]:
    return {str(p.relative_to(path)) for p in path.rglob("*")}


@dataclass(frozen=True)
class Result:
    code: int | str    # exit status ("timeout": killed as a hang)
    stdout: str
    stderr: str
    left: set[str]     # what the case left in its (empty) working folder
    cpu_s: float       # CPU seconds of the case's own process (user + system, rusage)


def _forked(cases: list[Case], inputs: Path, work: Path, runs: Path) -> dict[str, Result]:
    """``cases`` run by ``tests/cli_forker.py`` (one imported CLI, one fork per case)."""
    specs = [{"id": c.id, "argv": [a.replace("{inputs}", str(inputs)) for a in c.argv],
              "cwd": str(work / c.id)} for c in cases]
    (runs / "cases.json").write_text(json.dumps(specs))
    proc = subprocess.run([sys.executable, str(ROOT / "tests" / "cli_forker.py"),
                           str(runs / "cases.json"), str(runs / "results.json")],
                          env=ENV, capture_output=True, text=True, timeout=FAILSAFE_S)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads((runs / "results.json").read_text())
    return {c.id: Result(res[c.id]["code"], res[c.id]["stdout"], res[c.id]["stderr"],
                         _tree(work / c.id), res[c.id]["cpu_s"]) for c in cases}


def _started(case: Case, inputs: Path, work: Path) -> Result:
    """``case`` run as ``python -m locoadapt.cli`` (a whole interpreter start)."""
    argv = [a.replace("{inputs}", str(inputs)) for a in case.argv]
    proc, cpu_s = _run(argv, work / case.id, no_gl=case.no_gl)
    return Result(proc.returncode, proc.stdout, proc.stderr, _tree(work / case.id), cpu_s)


@pytest.fixture(scope="session")
def results(inputs, tmp_path_factory):
    """Every case run once, each in its own empty working folder: the interpreter starts
    one at a time beside the forker (which runs 2 forked cases at once)."""
    before = _tree(inputs)
    work = tmp_path_factory.mktemp("work")
    runs = tmp_path_factory.mktemp("runs")
    for case in CASES:
        (work / case.id).mkdir()
    forked = [c for c in CASES if not c.interpreter]
    started = [c for c in CASES if c.interpreter]
    with ThreadPoolExecutor(max_workers=1) as pool:
        real = pool.map(lambda c: (c.id, _started(c, inputs, work)), started)
        out = _forked(forked, inputs, work, runs)
        out.update(real)
    slow = sorted(((r.cpu_s, k) for k, r in out.items()), reverse=True)[:8]
    print(f"CPU s: {len(forked)} forked {sum(out[c.id].cpu_s for c in forked):.1f}, "
          f"{len(started)} started {sum(out[c.id].cpu_s for c in started):.1f}; slowest:",
          ", ".join(f"{k} {t:.2f}" for t, k in slow))
    return out, _tree(inputs) ^ before


@pytest.mark.parametrize("case", CASES, ids=[f"{c.cls}-{c.id}" for c in CASES])
def test_bad_invocation(case, results):
    r = results[0][case.id]
    err = r.stderr.strip()
    assert r.code == 2, (r.code, err, r.stdout[-500:])
    assert "Traceback" not in r.stderr + r.stdout
    assert len(err.splitlines()) == 1, err
    assert case.needle in err, err
    assert not r.left, f"left behind: {sorted(r.left)}"
    # CPU seconds: refused before any simulation (idle: forked ~0.1 s, a start 1-3 s)
    assert r.cpu_s < 30


def test_inputs_untouched(results):
    """No case wrote into (or next to) the files it was given."""
    assert not results[1]


def test_suite_is_large_enough():
    assert len(CASES) >= 100
    assert {c.cls for c in CASES} >= {0, 1, 2, 6, 7, 8, 9}
    assert len({c.id for c in CASES}) == len(CASES)


def test_entry_cases_exist():
    """Every name in ENTRY_CASES is a case (a renamed case must not drop the coverage of
    ``python -m locoadapt.cli``), and each of the no-GL cases runs as a real start."""
    ids = {c.id for c in CASES}
    assert ENTRY_CASES <= ids, ENTRY_CASES - ids
    assert any(c.no_gl for c in CASES) and all(c.interpreter for c in CASES if c.no_gl)
