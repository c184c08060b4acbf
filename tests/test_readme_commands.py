"""The README runs (issue 23): every command of the shell blocks of README.md,
docs/replay.md and docs/real_robot.md is executed, in the order the texts give them, and
what it writes is checked against what the text says. The commands run in independent
parts (:data:`PARTS`), each in a fresh folder, so that the suite's workers share them; a
part holds every command whose output a later command of it reads, so a command that needs
an earlier one's output finds it only if the text runs that one first.

How each command runs is :data:`PLAN`, keyed by the command as written. A command added to
a text without an entry here, or an entry whose command left the texts, fails
:func:`test_every_documented_command_has_a_plan`: a README change that breaks a command
fails CI. A plan is one of

- :class:`Run`: the command itself (``locoadapt ARGS``, also in a ``make`` recipe, is
  ``locoadapt.cli.main(ARGS)`` in this process; ``python -m`` and the benchmarks run as
  processes), with the substitution the entry names: small counts where the text's own
  would take minutes (``--trials 10`` -> ``--trials 1`` on :func:`tiny_course`, a 1 m
  straight of 20 s), never a changed meaning. Each substitution has its reason beside it.
- :class:`Elsewhere`: run by another test of the suite, named (the bus commands need the
  emulator in the real-time group; the quick reproduction and the browser have tests of
  their own), which must exist and contain the command.
- :class:`NotRun`: the three commands that cannot run inside a test (``make test`` is this
  suite; ``make test-latest`` and ``make lock`` need the package index) and the two of the
  USB adapter's kernel setting; each with its reason.

The README's ```python blocks run too (:func:`test_the_python_blocks_run`), as written.

The times the README gives for long commands are those of the commands as written
(measured on this 2-core machine and named there); this test's own time per command is
printed with ``-s`` (about 3 minutes of CPU in all, alone on an idle machine).
"""

from __future__ import annotations

import contextlib
import csv
import functools
import json
import os
import re
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from locoadapt.cli import main
from locoadapt.manifest import MANIFEST_NAME
from locoadapt.sim.render import rendering_available
from locoadapt.tasks.course import default_course

ROOT = Path(__file__).resolve().parents[1]
TEXTS = ("README.md", "docs/replay.md", "docs/real_robot.md")
TINY = "tiny-course.json"
"""The course layout file the substituted course runs use (written by the test)."""


def tiny_course():
    """The paper's course with a 1 m straight (its last 0.5 m the settled straight) and a
    20 s limit: every section exists, the robots walk the straight."""
    return default_course(straight_m=1.0, settled_m=0.5, max_time_s=20.0)


def documented(text: str) -> list[str]:
    """Every command of ``text``'s ```sh blocks, in order: continuation lines joined,
    comments dropped, a trailing ``&`` dropped, whitespace normalised."""
    out = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.S):
        pending = ""
        for raw in block.splitlines():
            line = raw.rstrip()
            if line.endswith("\\"):
                pending += line[:-1] + " "
                continue
            tokens = shlex.split(pending + line, comments=True)
            pending = ""
            if tokens and tokens[-1] == "&":
                tokens = tokens[:-1]
            if tokens:
                out.append(" ".join(tokens))
    return out


def all_documented() -> list[tuple[str, str]]:
    return [(name, cmd) for name in TEXTS for cmd in documented((ROOT / name).read_text())]


# --------------------------------------------------------------------------- the plans
@dataclass(frozen=True)
class Run:
    """Run the command with ``add`` appended and ``replace`` (old token -> new tokens)
    applied; ``why`` says why the substitution keeps the command's meaning."""

    add: tuple[str, ...] = ()
    replace: dict[str, tuple[str, ...]] = field(default_factory=dict)
    why: str = ""
    writes: tuple[str, ...] = ()
    """Paths (relative to the folder) the text says the command writes."""


@dataclass(frozen=True)
class Elsewhere:
    test: str
    """``tests/FILE.py::test_name``: the test that runs this command."""
    needle: str
    """A string of that test file that shows it runs the command."""
    why: str


@dataclass(frozen=True)
class NotRun:
    why: str


SMALL_LEARN = ("--iterations", "1", "--rollouts", "2", "--runs", "1")
ON_TINY = ("--layout", TINY)
HW = ("tests/hardware/test_hw_docs_commands.py::"
      "test_the_bus_commands_of_the_tour_and_the_replay_doc_run")
NETWORK = "needs the package index (PyPI), which a test may not reach"

PLAN: dict[str, Run | Elsewhere | NotRun] = {
    "make demo": Run(why="the recipe as written, with the paper's course replaced by the "
                     "tiny one (ON_TINY_COURSE: a full trial takes 24 s here)",
                     writes=("runs/demo/fig3_dil.png", "runs/demo/summary.json")),
    "make test": NotRun("this suite itself"),
    "make test-latest": NotRun(NETWORK + "; it installs the newest releases into "
                               ".venv-latest"),
    "make lock": NotRun(NETWORK),
    ".venv/bin/locoadapt --help": Run(),
    ".venv/bin/locoadapt learn walk": Run(
        add=(*SMALL_LEARN, "--no-eval"), why="1 run x 1 iteration x 2 rollouts, not "
        "5 x 100 x 8 (4-6 min), and no evaluation",
        writes=("runs/learn-walk/weights.json", "runs/learn-walk/checkpoint.json")),
    ".venv/bin/locoadapt learn steer --base runs/learn-walk": Run(
        add=(*SMALL_LEARN, "--no-eval"), why="as learn walk",
        writes=("runs/learn-steer/weights.json",)),
    ".venv/bin/locoadapt evaluate climb": Run(add=("--rollouts", "2"),
                                              why="2 rollouts, not 10"),
    ".venv/bin/locoadapt course --controller dil --trials 10": Run(
        replace={"10": ("6",)}, add=ON_TINY,
        why="6 trials (the Replay section replays trials 2 and 5) of the tiny course",
        writes=("runs/course-dil-layout-tiny-course/summary.json",)),
    ".venv/bin/locoadapt course --controller fixed --frequency 1.6": Run(
        add=("--trials", "1", *ON_TINY), why="1 trial, not 10, of the tiny course",
        writes=("runs/course-1p60hz-layout-tiny-course/fig3_1p60hz.png",)),
    ".venv/bin/locoadapt reproduce": Run(
        add=("--trials", "2", *ON_TINY), why="2 trials, not 10, of the tiny course",
        writes=("runs/reproduce/report.md", "runs/reproduce/claims.json",
                "runs/reproduce/course/replay.html", "runs/reproduce/fig4.png")),
    ".venv/bin/locoadapt reproduce --quick --out runs/quick": Elsewhere(
        "tests/experiments/test_reproduce_quick.py::test_reproduce_quick",
        '"reproduce", "--quick"', "the same command at 1/480 s physics, its report checked"),
    ".venv/bin/locoadapt view walk --video runs/walk.mp4": Run(
        add=("--seconds", "1"), why="1 s of video", writes=("runs/walk.mp4",)),
    ".venv/bin/locoadapt replay runs/reproduce": Run(
        writes=("runs/reproduce/course/replay.html",)),
    ".venv/bin/locoadapt reproduce --seed 1 --variation none": Run(
        add=("--trials", "2", *ON_TINY), why="as reproduce",
        writes=("runs/reproduce/report.md",)),
    ".venv/bin/locoadapt sweep --param frequency_hz=0.3,0.6,1.0 --out runs/sweep-tour": Run(
        add=("--trials", "1", "--workers", "1", *ON_TINY),
        why="1 trial per configuration on the tiny course, in one worker process",
        writes=("runs/sweep-tour/results.csv", "runs/sweep-tour/summary.csv")),
    ".venv/bin/locoadapt run --backend sim --seconds 20": Run(
        replace={"20": ("2",)}, why="2 s of robot time"),
    ".venv/bin/locoadapt emulate --mode mujoco": Elsewhere(
        HW, "README.md", "the emulator's commands run there (it serves until Ctrl-C)"),
    ".venv/bin/locoadapt servo scan --port /dev/ttyUSB0": Elsewhere(
        HW, "/dev/ttyUSB0", "scans an emulated bus, in the real-time test group"),
    ".venv/bin/locoadapt physics-study runs/physics": Run(
        add=("--quick",), why="--quick, with the smaller sizes of SMOKE_PHYSICS (the "
        "study as written takes 12 min, --quick 68 s)",
        writes=("runs/physics/results.md", "runs/physics/results.json")),
    ".venv/bin/locoadapt convergence-study runs/conv --cycles 12 --rollouts 16": Run(
        replace={"12": ("2",), "16": ("2",)},
        add=("--timesteps", "1/240,1/480", "--frequencies", "1.0", "--dil-trials", "0"),
        why="2 cycles x 2 rollouts at two timesteps and one frequency, no DIL trials",
        writes=("runs/conv/results.json", "runs/conv/results.md")),
    ".venv/bin/locoadapt cot-frequency runs/cot": Run(
        add=("--frequencies", "0.5,1.0", "--rollouts", "1", "--seconds", "4",
             "--dil-trials", "0"),
        why="two frequencies, 1 rollout of 4 s, no DIL trials"),
    ".venv/bin/locoadapt servo-delay runs/delay": Run(
        writes=("runs/delay/delay.json",)),
    ".venv/bin/locoadapt course --physics-timestep 1/1920": Run(
        add=("--trials", "1", *ON_TINY), why="1 trial of the tiny course",
        writes=("runs/course-dil-dt1920-layout-tiny-course/summary.json",)),
    "make bench": Run(why="the recipe's benchmarks/run_all.py with one benchmark named "
                      "(bench_controller), not all six (5.4 min)"),
    "make weights": Run(why="each learn line of the recipe with 1 run x 1 iteration x 2 "
                        "rollouts, then the recipe's ship step into the test's folder "
                        "(not into the package)",
                        writes=("runs/weights/walk/weights.json",)),
    ".venv/bin/python -m locoadapt.experiments.robot_report": Run(),
    (".venv/bin/locoadapt sweep --param frequency_hz=0.6,1.0,1.4 --param adaptive=false "
     "--param motor_performance=0.5,0.7 --param straight_m=3 --param max_time_s=90 "
     "--trials 4 --out runs/sweep"): Run(
        replace={"4": ("1",), "max_time_s=90": ("max_time_s=8",)}, add=("--workers", "1"),
        why="1 trial per configuration, not 4, of 8 s, not 90, in one worker process; the "
        "text's numbers are checked on the 1.4 Hz configurations at 90 s (_check_sweep)",
        writes=("runs/sweep/results.csv", "runs/sweep/summary.csv",
                "runs/sweep/plots/frequency_hz.png", "runs/sweep/plots/motor_performance.png",
                "runs/sweep/results.jsonl", "runs/sweep/sweep.json",
                "runs/sweep/timing.csv")),
    ".venv/bin/locoadapt replay runs/course-dil --trial 2 5": Run(
        replace={"runs/course-dil": ("runs/course-dil-layout-tiny-course",)},
        why="the tiny course's folder of the tour's DIL run",
        writes=("runs/course-dil-layout-tiny-course/replay.html",)),
    ".venv/bin/locoadapt replay first.csv": Run(writes=("first.html",)),
    "locoadapt study rise --seconds 120 --out runs/fw-rise": Run(
        replace={"120": ("12",)}, add=("--trials", "1"), why="12 s, 1 trial"),
    "locoadapt study learning --task walk --out runs/fw-walk": Run(
        add=("--runs", "1", "--iterations", "1", "--rollouts", "2", "--no-eval"),
        why="1 run x 1 iteration x 2 rollouts per optimizer, no evaluation of the variants "
        "(tests/experiments/test_future_work.py evaluates them)",
        writes=("runs/fw-walk/learning.csv", "runs/fw-walk/learning.png")),
    "locoadapt study learning --task steer --base runs/fw-walk --out runs/fw-steer": Run(
        add=("--runs", "1", "--iterations", "1", "--rollouts", "2", "--no-eval"),
        why="as walk", writes=("runs/fw-steer/learn-pibb-dil/weights.json",)),
    ("locoadapt study learning --task climb --base runs/fw-walk --variants "
     "pibb-fixed,pibb-dil --out runs/fw-climb"): Run(
        add=("--runs", "1", "--iterations", "1", "--rollouts", "2", "--no-eval"),
        why="as walk", writes=("runs/fw-climb/learning.csv",)),
    "locoadapt study combine runs/fw-walk runs/fw-steer runs/fw-climb --out runs/fw-weights": Run(
        writes=("runs/fw-weights/pibb-dil/combined.json",
                "runs/fw-weights/pibb-fixed/combined.json")),
    "locoadapt reproduce --weights runs/fw-weights/pibb-dil --out runs/fw-reproduce-dil": Run(
        add=("--trials", "2", *ON_TINY, "--physics-timestep", "1/480"),
        why="2 trials, not 10, of the tiny course, at 1/480 s (the weights given are the "
        "subject, not the physics: half the cost)",
        writes=("runs/fw-reproduce-dil/report.md",)),
    "locoadapt study course --fixed-from runs/reproduce --out runs/fw-course-paper": Run(
        add=("--trials", "2", "--seed", "1", "--variation", "none", *ON_TINY),
        why="the settings of the part's last reproduce run into runs/reproduce (2 trials, "
        "seed 1, no variation, the tiny course), whose fixed trials it reuses",
        writes=("runs/fw-course-paper/course.md", "runs/fw-course-paper/frequency.png")),
    "locoadapt study course --course short --out runs/fw-course-short": Run(
        replace={"--course": ("--layout",), "short": (TINY,)}, add=("--trials", "1"),
        why="1 trial of the tiny course instead of 10 of the short one (which the 0.30 Hz "
        "controller walks for 10 min)", writes=("runs/fw-course-short/course.json",)),
    "locoadapt course --controller afo --trials 10": Run(
        replace={"10": ("1",)}, add=ON_TINY, why="1 trial of the tiny course"),
    "locoadapt course --beta-rule boost --trials 10": Run(
        replace={"10": ("1",)}, add=ON_TINY, why="1 trial of the tiny course",
        writes=("runs/course-dil-boost-layout-tiny-course/summary.json",)),
    "locoadapt robots": Run(),
    "locoadapt learn walk --robot quadruped": Run(
        add=(*SMALL_LEARN, "--no-eval"), why="1 run x 1 iteration x 2 rollouts, not "
        "5 x 100 x 8, and no evaluation",
        writes=("runs/learn-walk-quadruped/weights.json",)),
    "locoadapt course --robot quadruped --trials 10": Run(
        replace={"10": ("1",)}, add=ON_TINY, why="1 trial of the tiny course",
        writes=("runs/course-dil-quadruped-layout-tiny-course/summary.json",)),
    "locoadapt study robots --out runs/robots": Run(
        add=("--robots", "quadruped", "--trials", "1", "--seconds", "26", "--window-s", "10"),
        why="the quadruped (tests/experiments/test_robots_study.py runs both), 1 trial of "
        "26 s (figures over its last 10 s), not 5 of 300 s (last 30 s)",
        writes=("runs/robots/robots.md", "runs/robots/robots.json")),
    "locoadapt study modules --out runs/modules": Run(
        add=("--trials", "2", "--seconds", "8", "--switch-s", "2.5"),
        why="2 trials of 8 s, switched at 2.5 s, not 10 of 14 s at 6 s",
        writes=("runs/modules/modules.png", "runs/modules/modules.md")),
    # docs/replay.md
    "locoadapt course --controller dil --trials 1 --out runs/dil": Run(
        add=ON_TINY, why="the tiny course", writes=("runs/dil/replay.html",)),
    "locoadapt replay runs/reproduce": Run(),
    "locoadapt replay runs/reproduce --trial 3 7 --out cmp.html": Run(
        replace={"3": ("0",), "7": ("1",)}, why="trials 0 and 1 (the substituted "
        "reproduce ran 2)", writes=("cmp.html",)),
    "locoadapt replay first.csv": Run(writes=("first.html",)),
    "locoadapt evaluate steer --out runs/ev": Run(
        add=("--rollouts", "4"), why="4 rollouts (the next command replays rollout 3)",
        writes=("runs/ev/replay.html",)),
    "locoadapt replay runs/ev --trial 3": Run(),
    "python -m locoadapt.replay.browser runs/dil/replay.html": Elsewhere(
        "tests/replay/test_browser.py::test_page_loads_offline_without_console_errors",
        "open_replay", "needs Chromium, which the browser tests install and drive"),
    "locoadapt emulate --mode mujoco --pose-file /tmp/pose.bin": Elsewhere(
        HW, "docs/replay.md", "the bus replay's commands run there"),
    ("locoadapt run --backend dynamixel --port /dev/pts/N --body-pose-file /tmp/pose.bin "
     "--seconds 10 --log bus.csv"): Elsewhere(HW, "docs/replay.md", "as emulate"),
    "locoadapt replay bus.csv": Elsewhere(HW, "docs/replay.md", "as emulate"),
    # docs/real_robot.md
    "cat /sys/bus/usb-serial/devices/ttyUSB0/latency_timer": NotRun(
        "reads a USB serial adapter's kernel setting; there is no adapter here"),
    "echo 1 | sudo tee /sys/bus/usb-serial/devices/ttyUSB0/latency_timer": NotRun(
        "sets a USB serial adapter's kernel setting; there is no adapter here"),
}

ON_TINY_COURSE = ("make demo",)
"""Commands without a ``--layout`` option run with the paper's course replaced by
:func:`tiny_course` (``locoadapt.tasks.course.default_course`` patched for them)."""

SETUP = {".venv/bin/locoadapt replay first.csv": (
    "run", "--backend", "sim", "--seconds", "2", "--log", "first.csv")}
"""Commands the texts assume were run before (the Replay section's "a `run --log` CSV")."""

SMOKE_PHYSICS = {"walk_n": 2, "track_n": 1, "track_s": 4.0, "climb_n": 1, "dil_n": 1,
                 "dil_s": 6.0, "dil_window_s": 2.0, "rounds": 1, "raw_s": 1.0, "loop_n": 1,
                 "slip_n": (1, 1), "slip_s": (4.0, 4.0)}
"""The physics study's sizes for this test (``physics-study --quick`` with these)."""


def bus_commands() -> list[str]:
    """The commands :data:`HW` runs (its file's extraction, the same as this one's)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "_hw_docs_commands", ROOT / "tests" / "hardware" / "test_hw_docs_commands.py")
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except pytest.skip.Exception:        # dynamixel-sdk not installed: nothing runs there
        return []
    return module.bus_commands_of_the_texts()


def test_every_documented_command_has_a_plan():
    commands = [cmd for _, cmd in all_documented()]
    missing = [c for c in commands if c not in PLAN]
    assert not missing, f"commands of the texts without a plan in this file: {missing}"
    stale = [c for c in PLAN if c not in commands]
    assert not stale, f"plans of commands no text has: {stale}"
    for cmd, plan in PLAN.items():
        if isinstance(plan, Elsewhere):
            path, name = plan.test.split("::")
            source = (ROOT / path).read_text()
            assert f"def {name}(" in source and plan.needle in source, (cmd, plan.test)
            if plan.test == HW:
                assert cmd in bus_commands(), (cmd, "not among the bus test's commands")
        if isinstance(plan, Run) and (plan.add or plan.replace):
            assert plan.why, f"{cmd}: a substitution needs its reason"


# --------------------------------------------------------------------------- running
def _substituted(cmd: str, plan: Run) -> list[str]:
    tokens = []
    for tok in shlex.split(cmd):
        tokens.extend(plan.replace.get(tok, (tok,)))
    return tokens + list(plan.add)


def _process(argv: list[str], cwd: Path, what: str, env: dict[str, str] | None = None
             ) -> str:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), **(env or {})}
    proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, (what, proc.returncode, proc.stderr[-2000:])
    return proc.stdout


def _make_recipe(target: str) -> list[list[str]]:
    """The command lines of a Makefile target's recipe, with the venv's paths as the
    Makefile defines them and leading ``VAR=value`` assignments dropped."""
    text = (ROOT / "Makefile").read_text()
    # the variables a recipe uses, at their defaults (MORF's weights in runs/weights)
    assert "\nROBOT ?= morf\n" in text and "WEIGHTS_RUNS := runs/weights$(if" in text
    m = re.search(rf"^{re.escape(target)}:[^\n]*\n((?:\t[^\n]*\n)+)", text, re.M)
    assert m, f"Makefile has no recipe for {target}"
    lines = []
    for raw in m.group(1).splitlines():
        line = (raw.strip().replace("$(VENV)/bin/locoadapt", "locoadapt")
                .replace("$(VENV)/bin/python", "python").replace("$(PY)", "python")
                .replace("$(WEIGHTS_RUNS)", "runs/weights").replace("$(ROBOT)", "morf"))
        tokens = shlex.split(line)
        while tokens and re.match(r"^\w+=", tokens[0]):
            tokens = tokens[1:]
        lines.append(tokens)
    return lines


def _run_make(target: str, cwd: Path) -> None:
    for tokens in _make_recipe(target):
        if tokens[0] == "locoadapt":
            args = tokens[1:]
            if target == "weights" and args[0] == "learn":
                args = [*args, *SMALL_LEARN, "--no-eval"]
            assert main(args) == 0, (target, tokens)
        elif tokens[:2] == ["python", "benchmarks/run_all.py"]:
            out = _process([sys.executable, str(ROOT / tokens[1]), "controller"], ROOT,
                           "make bench", {"LOCOADAPT_BENCH_DURATIONS": str(cwd / "d.json")})
            assert "bench_controller" in out, out[-2000:]
        elif tokens[:3] == ["python", "-m", "locoadapt.experiments.ship"]:
            # into the test's folder: the recipe's ship replaces the package's weights
            from locoadapt.experiments.ship import ship

            combined = ship(Path(tokens[3]), dest=cwd / "shipped", robot=tokens[4])
            assert combined.exists(), "make weights: ship wrote no combined.json"
        else:
            raise AssertionError(f"make {target}: a recipe line this test cannot run: "
                                 f"{tokens}")


def _package_weights() -> dict[str, bytes]:
    from locoadapt.learn.weights import shipped_weights_dir

    return {p.name: p.read_bytes() for p in sorted(shipped_weights_dir().iterdir())
            if p.is_file()}


def _check_writes(cwd: Path, cmd: str, plan: Run) -> None:
    for rel in plan.writes:
        path = cwd / rel
        assert path.exists() and path.stat().st_size > 0, f"{cmd}: {rel} not written"
        if rel.startswith("runs/") and path.suffix != ".mp4":   # a folder's output
            assert any((d / MANIFEST_NAME).exists() for d in path.parents
                       if cwd in d.parents), f"{cmd}: no manifest for {rel}"


def _the_given(layout, **_):
    return layout


def _run_one(source: str, cmd: str, tokens: list[str], cwd: Path, capsys) -> None:
    if tokens[0] == "make":
        _run_make(tokens[1], cwd)
    elif tokens[0] in (".venv/bin/python", "python"):
        _process([sys.executable, *tokens[1:]], cwd, cmd)
    else:
        assert tokens[0] in (".venv/bin/locoadapt", "locoadapt"), tokens
        try:
            code = main(tokens[1:])
        except SystemExit as exc:        # --help
            code = exc.code
        assert code == 0, (source, cmd, tokens, capsys.readouterr().err[-2000:])


PARTS = {
    "demo": ("make demo",),
    "learning": (".venv/bin/locoadapt learn walk",
                 ".venv/bin/locoadapt learn steer --base runs/learn-walk", "make weights",
                 "locoadapt study learning --task walk --out runs/fw-walk",
                 "locoadapt study learning --task steer --base runs/fw-walk --out runs/fw-steer",
                 "locoadapt study learning --task climb --base runs/fw-walk --variants "
                 "pibb-fixed,pibb-dil --out runs/fw-climb",
                 "locoadapt study combine runs/fw-walk runs/fw-steer runs/fw-climb --out "
                 "runs/fw-weights",
                 "locoadapt reproduce --weights runs/fw-weights/pibb-dil --out "
                 "runs/fw-reproduce-dil"),
    "reproduce": (".venv/bin/locoadapt reproduce", ".venv/bin/locoadapt replay runs/reproduce",
                  ".venv/bin/locoadapt reproduce --seed 1 --variation none",
                  "locoadapt study course --fixed-from runs/reproduce --out runs/fw-course-paper",
                  "locoadapt replay runs/reproduce",
                  "locoadapt replay runs/reproduce --trial 3 7 --out cmp.html"),
    "courses": (".venv/bin/locoadapt course --controller dil --trials 10",
                ".venv/bin/locoadapt course --controller fixed --frequency 1.6",
                ".venv/bin/locoadapt course --physics-timestep 1/1920",
                ".venv/bin/locoadapt replay runs/course-dil --trial 2 5",
                "locoadapt study rise --seconds 120 --out runs/fw-rise",
                "locoadapt course --controller afo --trials 10",
                "locoadapt course --beta-rule boost --trials 10",
                "locoadapt course --controller dil --trials 1 --out runs/dil",
                "locoadapt study course --course short --out runs/fw-course-short"),
    "sweeps": tuple(c for c in PLAN if " sweep " in c),
}
"""The :class:`Run` commands in independent parts, each run in its own folder (so the
suite's workers share them); a part holds every command whose output a later one of it
reads. The rest are the part "tools"."""


def _part(cmd: str) -> str:
    return next((name for name, cmds in PARTS.items() if cmd in cmds), "tools")


def test_the_parts_are_whole():
    named = [c for cmds in PARTS.values() for c in cmds]
    assert len(named) == len(set(named)) and all(isinstance(PLAN[c], Run) for c in named)


SWEEP_NUMBERS = ["sweep", "--param", "frequency_hz=1.4", "--param", "adaptive=false",
                 "--param", "motor_performance=0.5,0.7", "--param", "straight_m=3",
                 "--param", "max_time_s=90", "--trials", "1", "--workers", "1",
                 "--out", "runs/sweep-1p4hz"]
"""The Sweeps example's 1.4 Hz configurations as written (90 s), trial 0 (the same bits in
any batch): the ones whose numbers the text quotes that finish in 90 s. The 0.6 and 1.0 Hz
configurations run 90 s without finishing (4 x 90 s more); their numbers ("from 0.12",
"none at 1.0 Hz or 0.6 Hz") are the hand-run sweep's, not checked here."""


def _check_sweep(tmp_path: Path) -> None:
    with (tmp_path / "runs/sweep/summary.csv").open() as f:
        summary = list(csv.DictReader(f))
    assert len(summary) == 6                          # "runs 6 configurations"
    assert {(r["frequency_hz"], r["motor_performance"]) for r in summary} == {
        (f, m) for f in ("0.6", "1.0", "1.4") for m in ("0.5", "0.7")}
    assert all(r["status"] == "ok" for r in summary)
    assert main(SWEEP_NUMBERS) == 0
    with (tmp_path / "runs/sweep-1p4hz/summary.csv").open() as f:
        cell = {r["motor_performance"]: r for r in csv.DictReader(f)}

    def mean(m, metric):
        return float(cell[m][f"course.{metric}.mean"])

    # "speed rises ... to 0.25 m/s"; "every 1.4 Hz trial finishes within 90 s (at 73 s
    # with motor performance 0.7, 75 s with 0.5)"
    assert round(max(mean(m, "speed_mps") for m in cell), 2) == 0.25
    assert mean("0.7", "completed") == mean("0.5", "completed") == 1.0
    assert abs(mean("0.7", "time_to_finish_s") - 73) <= 1
    assert abs(mean("0.5", "time_to_finish_s") - 75) <= 1
    # "the delayed tracking error is higher with the weaker motors"
    assert mean("0.5", "tracking_error_delayed") > mean("0.7", "tracking_error_delayed")


def _check_reproduce(tmp_path: Path) -> None:
    manifest = json.loads((tmp_path / "runs/reproduce" / MANIFEST_NAME).read_text())
    assert manifest["command"][:2] == ["locoadapt", "reproduce"]
    assert manifest["options"]["seed"] == 1            # the later reproduce's
    assert manifest["versions"]["mujoco"]




def _check_learning(tmp_path: Path) -> None:
    """The Future work section's pipelines: steer and climb learned from each variant's own
    walk, and each variant's combined weights made of exactly those runs."""
    from locoadapt.learn.weights import load_weights

    runs = tmp_path / "runs"
    for name in ("pibb-fixed", "pibb-dil"):
        for task in ("steer", "climb"):
            cfg = json.loads((runs / f"fw-{task}" / f"learn-{name}" / "config.json").read_text())
            assert cfg["base"] == str(Path("runs/fw-walk") / f"learn-{name}"), (task, cfg)
        combined = load_weights(runs / "fw-weights" / name / "combined.json")
        np.testing.assert_array_equal(combined.base,
                                      load_weights(runs / "fw-walk" / f"learn-{name}").base)
        for task in ("steer", "climb"):
            learned = load_weights(runs / f"fw-{task}" / f"learn-{name}")
            np.testing.assert_array_equal(combined.module(task), learned.module(task))
    assert not (runs / "fw-weights" / "cmaes-fixed").exists()     # no climb study of it


def _run_part(part: str, tmp_path: Path, capsys, times: list) -> None:
    """Every :class:`Run` plan of ``part``, in the texts' order; ``times`` gets each one's
    wall-clock time."""
    for source, cmd in all_documented():
        plan = PLAN[cmd]
        if not isinstance(plan, Run) or _part(cmd) != part:
            continue
        t0 = time.perf_counter()
        if cmd in SETUP:
            assert main(list(SETUP[cmd])) == 0, (cmd, "setup")
        tokens = _substituted(cmd, plan)
        with pytest.MonkeyPatch.context() as patch:
            if cmd in ON_TINY_COURSE:
                patch.setattr("locoadapt.tasks.course.default_course",
                              functools.partial(_the_given, tiny_course()))
            _run_one(source, cmd, tokens, tmp_path, capsys)
        _check_writes(tmp_path, cmd, plan)
        times.append((time.perf_counter() - t0, cmd))


CHECKS = {"sweeps": _check_sweep, "reproduce": _check_reproduce, "learning": _check_learning}
"""What the texts say of a part's outputs, checked after it ran."""

HARNESS_TIMESTEP_S = 1 / 480
"""The physics timestep every robot defaults to while a part runs, except the parts of
:data:`AT_THE_ROBOTS_TIMESTEP`: this test checks that the texts' commands run and write what
the texts say, not the physics (whose figures have tests of their own:
tests/test_physics_timestep.py, tests/experiments/test_convergence.py), and at half the
robot's 1/960 s the simulation costs half (the CPU time of the five parts, measured
in one session on this 2-core machine with ``pytest -n 2``: 158.5 s at 1/960 s, 137.4 s
at 1/480 s; plotting, reports and start-up are the rest). Every
command sees the one default (the robot's spec itself is changed for the part, so folder
names, manifests and reports agree with the physics that ran); a command that names its
timestep (``--physics-timestep 1/1920``) runs at that one."""

AT_THE_ROBOTS_TIMESTEP = ("sweeps",)
"""Parts run at the robots' own timestep: the sweeps part checks numbers the text quotes
(measured at 1/960 s), and its worker processes start from a fresh interpreter, which
would not see the changed default."""


@contextlib.contextmanager
def robots_at_timestep(timestep_s: float):
    """Every registered robot's default physics timestep is ``timestep_s`` inside the block
    (its frozen spec changed in place and restored)."""
    from locoadapt.robots import get_robot, robot_names

    specs = [get_robot(name) for name in robot_names()]
    saved = [spec.physics_timestep_s for spec in specs]
    for spec in specs:
        object.__setattr__(spec, "physics_timestep_s", timestep_s)
    try:
        yield
    finally:
        for spec, value in zip(specs, saved, strict=True):
            object.__setattr__(spec, "physics_timestep_s", value)


@pytest.mark.skipif(not rendering_available(), reason="the tour's video needs EGL or OSMesa")
@pytest.mark.parametrize("part", [*PARTS, "tools"])
def test_the_texts_run(part, tmp_path, monkeypatch, capsys):
    """Every :class:`Run` plan of ``part`` in the texts' order, in one folder; then what
    the texts say of its outputs (:data:`CHECKS`)."""
    from locoadapt.experiments import physics_study

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))
    monkeypatch.setattr(physics_study, "QUICK", physics_study.Sizes(
        **{**vars(physics_study.QUICK), **SMOKE_PHYSICS}))
    (tmp_path / TINY).write_text(json.dumps(tiny_course().to_json()))
    (tmp_path / "runs").mkdir()     # made by the tour's first commands, in another part
    shipped = _package_weights()
    times = []
    physics = (contextlib.nullcontext() if part in AT_THE_ROBOTS_TIMESTEP
               else robots_at_timestep(HARNESS_TIMESTEP_S))
    with physics:
        _run_part(part, tmp_path, capsys, times)
    assert times, f"part {part} ran no command"
    with capsys.disabled():
        for dt, cmd in times:
            print(f"  {dt:6.1f} s  {cmd}")
    assert _package_weights() == shipped, "a command changed the package's shipped weights"
    if part in CHECKS:
        CHECKS[part](tmp_path)


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, re.S)


@pytest.mark.skipif(not rendering_available(), reason="the env's rendering needs EGL or OSMesa")
def test_the_python_blocks_run(tmp_path, monkeypatch, capsys):
    """Each ```python block of the README, as written, in a fresh namespace (the Gymnasium
    env with rendering: its ``print`` shows the shapes the comments give)."""
    pytest.importorskip("gymnasium")
    monkeypatch.chdir(tmp_path)
    blocks = python_blocks((ROOT / "README.md").read_text())
    assert blocks, "the README has no python block (the Gymnasium env's was there)"
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {"__name__": "__readme__"})
    assert "(480, 640, 3)" in capsys.readouterr().out
