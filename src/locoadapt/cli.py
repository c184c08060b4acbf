"""``locoadapt`` command line. Bad input gets one clear line on stderr and exit status 2.

This is the only module that touches argparse: each command turns its options into the
typed configuration of an experiment and calls it.
"""

from __future__ import annotations

import signal

_EARLY_INTERRUPTS: list[int] = []
_EARLY_HOLD = __name__ == "__main__" and signal.getsignal(signal.SIGINT) is \
    signal.default_int_handler
if _EARLY_HOLD:     # python -m locoadapt.cli: hold Ctrl-C, SIGTERM, SIGHUP from the first line
    for _sig in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)):
        if _sig is not None and signal.getsignal(_sig) is not signal.SIG_IGN:
            signal.signal(_sig, lambda signum, frame: _EARLY_INTERRUPTS.append(signum))

import argparse  # noqa: E402
import contextlib  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from locoadapt import budget, signals  # noqa: E402
from locoadapt.errors import Interrupted, OutputError, UserError  # noqa: E402
from locoadapt.hardware.transport import TRANSPORTS  # noqa: E402


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, status 2, no usage dump
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _int_at_least(minimum: int):
    what = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"expected {what}, got {v}")
        return v

    return parse


_positive_int = _int_at_least(1)
_non_negative_int = _int_at_least(0)


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not v > 0 or v != v or v == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return v


def _physics_timestep(text: str) -> float:
    """A MuJoCo timestep: ``1/1920`` or ``0.000520833``, a whole number of substeps per
    control tick of the robot (MORF: 60 Hz)."""
    from locoadapt.robots import get_robot

    rate = get_robot().control_rate_hz   # the simulation checks it against --robot's again

    expected = (f"expected a timestep in s that divides the {rate:g} Hz "
                f"control tick, as 1/N (1/240, 1/480, 1/960, 1/1920)")
    try:
        num, _, den = text.partition("/")
        v = float(num) / float(den) if den else float(num)
    except (ValueError, ZeroDivisionError):
        raise argparse.ArgumentTypeError(f"{expected}, got {text!r}") from None
    if not (v > 0 and v != float("inf")):
        raise argparse.ArgumentTypeError(f"{expected}, got {text}")
    substeps = 1.0 / (rate * v)
    if round(substeps) < 1 or abs(substeps - round(substeps)) > 1e-6 or substeps > 10000:
        raise argparse.ArgumentTypeError(f"{expected} (at most 10000 substeps), got {text}")
    return 1.0 / (rate * round(substeps))


def _timestep_list(text: str) -> tuple[float, ...]:
    """Comma-separated timesteps, each as ``--physics-timestep`` takes it."""
    return tuple(_physics_timestep(part.strip()) for part in text.split(","))


def _physics_variant(text: str):
    """``1/480,cone=pyramidal,impratio=1``: a timestep (as ``--physics-timestep``) and
    solver options (:func:`locoadapt.experiments.convergence.parse_variant`)."""
    from locoadapt.experiments.convergence import parse_variant

    _physics_timestep(text.split(",", 1)[0].strip())
    try:
        return parse_variant(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err).removeprefix(f"--variant {text!r}: ")
                                         ) from None


def _frequency_list(text: str) -> tuple[float, ...]:
    """Comma-separated positive frequencies (Hz)."""
    return tuple(_positive_float(part.strip()) for part in text.split(","))


def _file_path(text: str) -> Path:
    """An output file name (a trailing slash names a folder: refused here, since a Path
    drops it)."""
    if not text or text.endswith(("/", os.sep)):
        raise argparse.ArgumentTypeError(f"expected a file name, got a folder path {text!r}")
    return Path(text)


def _dir_path(text: str) -> Path:
    """An output folder (an empty path would mean the current folder: refused)."""
    if not text:
        raise argparse.ArgumentTypeError("expected a folder, got an empty path")
    return Path(text)


def _input_path(text: str) -> Path:
    """An input file (an empty path would name the current folder: refused)."""
    if not text:
        raise argparse.ArgumentTypeError("expected a file, got an empty path")
    return Path(text)


def _input_spec(text: str) -> str:
    """A weights file or folder (not empty: that would be the current folder)."""
    if not text:
        raise argparse.ArgumentTypeError("expected a weights file or folder, got an empty "
                                         "path")
    return text


def _gains(text: str) -> tuple[float, ...]:
    """Comma-separated finite gains >= 0 (the boost beta rule's k)."""
    try:
        gains = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}"
                                         ) from None
    if not gains or not all(math.isfinite(k) and k >= 0 for k in gains):
        raise argparse.ArgumentTypeError(f"expected finite numbers >= 0, got {text!r}")
    return gains


def _fraction(text: str) -> float:
    v = _positive_float(text)
    if v > 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text}")
    return v


def _add_robot(parser: argparse.ArgumentParser) -> None:
    """``--robot NAME``: a registered robot (``locoadapt robots``; default the paper's)."""
    from locoadapt.robots import DEFAULT_ROBOT, robot_names

    names = robot_names()
    parser.add_argument("--robot", choices=names, default=DEFAULT_ROBOT, metavar="NAME",
                        help=f"the robot: {', '.join(names)} (default {DEFAULT_ROBOT}; "
                        "locoadapt robots lists them)")


def _robot(args: argparse.Namespace):
    """The spec of ``--robot``."""
    from locoadapt.robots import get_robot

    return get_robot(args.robot)


def build_parser() -> argparse.ArgumentParser:
    from locoadapt.sim.randomize import VARIATIONS
    from locoadapt.tasks import TASKS, learnable_tasks
    from locoadapt.tasks.course import NAMED_COURSES

    p = _Parser(prog="locoadapt", description=(
        "Adaptive CPG-based locomotion of the MORF hexapod in MuJoCo: CPG-RBF motor patterns "
        "learned with PI^BB, CPG frequency adapted online by the Dual Integral Learner "
        "(Thor, Strohmer & Manoonpong 2021)."))
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    d = sub.add_parser("demo", help="combined controller with DIL on the course (shipped weights)")
    d.add_argument("--out", type=_dir_path, default=Path("runs/demo"))
    d.add_argument("--video", type=_file_path, default=None,
                   help="also write an MP4 of the trial")
    d.add_argument("--seed", type=_non_negative_int, default=0)
    _add_robot(d)

    task_names = sorted(learnable_tasks())
    lr = sub.add_parser("learn", help=f"learn a motor pattern with PI^BB ({', '.join(task_names)})")
    lr.add_argument("task", choices=task_names, metavar="TASK",
                    help=f"one of {', '.join(task_names)}")
    lr.add_argument("--iterations", type=_positive_int, default=100)
    lr.add_argument("--rollouts", type=_positive_int, default=8)
    lr.add_argument("--runs", type=_positive_int, default=5)
    lr.add_argument("--seed", type=_non_negative_int, default=0)
    lr.add_argument("--threads", type=_non_negative_int, default=0, help="0 = all cores")
    lr.add_argument("--base", type=_input_spec, default=None,
                    help="weights file/dir of the frozen base (module tasks); default shipped")
    lr.add_argument("--out", type=_dir_path, default=None, help="default runs/learn-TASK")
    lr.add_argument("--resume", action="store_true", help="continue the run in --out")
    lr.add_argument("--optimizer", choices=["pibb", "cmaes"], default="pibb",
                    help="pibb (the paper) or cmaes (pycma baseline; same rollout budget)")
    lr.add_argument("--frequency-adaptation", choices=["fixed", "dil"], default="fixed",
                    help="fixed: the CPG at 0.30 Hz (the paper); dil: the DIL adapts it "
                         "during every rollout")
    lr.add_argument("--no-eval", action="store_true", help="skip the evaluation afterwards")
    lr.add_argument("--backend", choices=["local", "ray"], default="local",
                    help="where the rollouts run (ray: extra locoadapt[ray]; same weights)")
    lr.add_argument("--ray", metavar="ADDRESS", default=None,
                    help="Ray runtime: auto (this machine) or a cluster address, e.g. "
                    "HOST:6379; implies --backend ray")
    _add_robot(lr)

    ev = sub.add_parser("evaluate", help="10 seeded rollouts of learned weights, +- modules")
    ev.add_argument("task", choices=task_names, metavar="TASK")
    ev.add_argument("--weights", type=_input_spec, default=None,
                    help="weights file/dir; default shipped")
    ev.add_argument("--rollouts", type=_positive_int, default=10)
    ev.add_argument("--seed", type=_non_negative_int, default=0)
    ev.add_argument("--threads", type=_non_negative_int, default=0)
    ev.add_argument("--variation", choices=sorted(VARIATIONS), default="default",
                    help="trial-to-trial variation of friction, servos, mass, start pose")
    ev.add_argument("--out", type=_dir_path, default=None)
    ev.add_argument("--physics-timestep", type=_physics_timestep, default=None, metavar="DT",
                    help="MuJoCo timestep in s, e.g. 1/1920 (default: the robot's, 1/960)")
    _add_robot(ev)

    co = sub.add_parser("course", help="the combined controller on the course (Fig. 3/4)")
    co.add_argument("--controller", choices=["dil", "fixed", "afo"], default="dil",
                    help="dil (adapting), fixed (--frequency), afo (Hopf adaptive frequency "
                         "oscillator baseline)")
    co.add_argument("--beta-rule", choices=["fixed", "boost"], default="fixed",
                    help="the DIL's beta adaptation rule (--controller dil; see "
                         "locoadapt.control.dil.BETA_RULES)")
    co.add_argument("--frequency", type=_positive_float, default=0.30, help="Hz (fixed mode)")
    co.add_argument("--trials", type=_positive_int, default=10)
    co.add_argument("--seed", type=_non_negative_int, default=0)
    co.add_argument("--weights", type=_input_spec, default=None)
    co.add_argument("--motor-performance", type=_fraction, default=None,
                    help="motor performance in the slow zone (default: the layout's, 0.7)")
    co.add_argument("--layout", type=_input_path, default=None, help="course layout JSON file")
    co.add_argument("--write-layout", type=_file_path, default=None, metavar="FILE",
                    help="write the default layout (to edit into a variant) and exit")
    co.add_argument("--step-height", type=_positive_float, default=None,
                    help="height of each of the three steps (m; the default layout's 0.04)")
    co.add_argument("--step-width", type=_positive_float, default=None,
                    help="width of the steps across the path (m; the default layout's 1.6)")
    co.add_argument("--variation", choices=sorted(VARIATIONS), default="default",
                    help="trial-to-trial variation of friction, servos, mass, start pose")
    co.add_argument("--out", type=_dir_path, default=None,
                    help="default runs/course-CONTROLLER[-SETTINGS] (runs/course-dil, "
                    "runs/course-1p60hz, runs/course-dil-boost-seed2): runs of other "
                    "settings never share one")
    co.add_argument("--video", type=_file_path, default=None)
    co.add_argument("--threads", type=_non_negative_int, default=0)
    co.add_argument("--physics-timestep", type=_physics_timestep, default=None, metavar="DT",
                    help="MuJoCo timestep in s, e.g. 1/1920 (default: the robot's, 1/960)")
    _add_robot(co)

    rp = sub.add_parser("reproduce", help="the whole paper in one command (report.md)")
    rp.add_argument("--quick", action="store_true", help="small version for CI (< 3 min)")
    rp.add_argument("--learn", action="store_true", help="relearn the weights first")
    rp.add_argument("--variation", choices=sorted(VARIATIONS), default="default",
                    help="trial-to-trial variation of friction, servos, mass, start pose")
    rp.add_argument("--seed", type=_non_negative_int, default=0, help="seed of the trials")
    rp.add_argument("--out", type=_dir_path, default=Path("runs/reproduce"))
    rp.add_argument("--threads", type=_non_negative_int, default=0)
    rp.add_argument("--physics-timestep", type=_physics_timestep, default=None, metavar="DT",
                    help="MuJoCo timestep of the course trials, e.g. 1/1920 (default: the "
                    "robot's, 1/960; not with --learn)")

    rp.add_argument("--trials", type=_positive_int, default=None,
                    help="course trials per controller (default 10, --quick 2)")
    rp.add_argument("--layout", type=_input_path, default=None,
                    help="course layout JSON file (default: the paper's course, or with "
                    "--quick its 3 m version)")
    rp.add_argument("--weights", type=_input_spec, default=None,
                    help="weights file or folder the controllers run (default the shipped "
                    "ones; not with --learn), e.g. one of `study combine`'s")
    rp.add_argument("--sensitivity", action="store_true",
                    help="also rerun the claim table with the model's uncertain constants "
                         "changed (7 variants, 40-90 min on 2 cores): the robustness column")
    rp.add_argument("--variants", default=None, metavar="NAMES",
                    help="with --sensitivity: only these variants, comma-separated names "
                    "or slugs (e.g. 'seed +1,friction x0.7'; default all 7)")
    rp.add_argument("--update-readme", type=_file_path, default=None, metavar="README",
                    help="only render OUT/claims.json into README's claim table (no run)")

    rl = sub.add_parser("replay", help="an offline HTML page replaying course, reproduce or "
                        "run outputs: 3D robot and scene, plots on one time cursor")
    rl.add_argument("run_dir", type=Path, metavar="RUN_DIR",
                    help="a course or reproduce output folder, its recording.npz, or a "
                    "locoadapt run --log CSV")
    rl.add_argument("--trial", type=_non_negative_int, nargs="+", default=None, metavar="N",
                    help="trial(s) N of each controller (default: each one's first)")
    rl.add_argument("--out", type=_file_path, default=None, metavar="FILE.html",
                    help="default: replay.html beside the recording (LOG.html beside a log)")
    from locoadapt.robots import DEFAULT_ROBOT, robot_names

    rl.add_argument("--robot", choices=robot_names(), default=None, metavar="NAME",
                    help="the robot of a run log (default: the one a recording names, "
                    f"else {DEFAULT_ROBOT})")

    vw = sub.add_parser("view", help="interactive MuJoCo viewer of a task (needs a display)")
    vw.add_argument("task", choices=sorted(TASKS), metavar="TASK")
    vw.add_argument("--video", type=_file_path, default=None,
                    help="render an MP4 headless instead")
    vw.add_argument("--weights", type=_input_spec, default=None)
    vw.add_argument("--frequency", type=_positive_float, default=0.30)
    vw.add_argument("--seconds", type=_positive_float, default=None,
                    help="length of the video / snapshot rollout (default: the task's)")
    vw.add_argument("--snapshot", type=_file_path, default=None,
                    help="write one PNG of the robot after --seconds (default 3 s) instead")
    _add_robot(vw)

    sv = sub.add_parser("servo", help="Dynamixel bus tools (extra: hardware)")
    svsub = sv.add_subparsers(dest="servo_command", metavar="SUBCOMMAND", parser_class=_Parser)
    svsub.required = True
    sc = svsub.add_parser("scan", help="list the servos on a bus: ID, model, firmware, errors")
    sc.add_argument("--port", required=True, help="serial port, e.g. /dev/ttyUSB0")
    sc.add_argument("--baud", type=_positive_int, default=1_000_000)
    sc.add_argument("--ids", type=_ids, default=None, help="IDs to ping, e.g. 1-18 "
                    "(default: a broadcast ping)")
    sc.add_argument("--all-bauds", action="store_true",
                    help="try every baud rate (new servos ship at 57,600)")
    for name, text in (("read", "present position of every joint, through the calibration"),
                       ("check", "preflight: operating mode, return delay time, limits, baud, "
                                 "USB latency timer (--fix writes the right values)"),
                       ("calibrate", "walk through the zero pose, write a calibration file"),
                       ("reboot", "reboot servos (clears a hardware error; torque stays off)")):
        sp = svsub.add_parser(name, help=text)
        sp.add_argument("--port", required=True, help="serial port, e.g. /dev/ttyUSB0")
        sp.add_argument("--baud", type=_positive_int, default=1_000_000)
        if name in ("read", "check"):
            sp.add_argument("--calibration", type=_file_path, default=None,
                            help="calibration JSON (default: IDs 1..18, +1, 0)")
        if name == "check":
            sp.add_argument("--fix", action="store_true",
                            help="write the right values (EEPROM; torque goes off)")
        if name == "calibrate":
            sp.add_argument("--out", type=_file_path, required=True,
                            help="calibration JSON to write")
            sp.add_argument("--ids", type=_ids, default=None,
                            help="the 18 servo IDs in joint order (default 1-18)")
        if name == "reboot":
            sp.add_argument("--ids", type=_ids, required=True, help="servos to reboot")

    rn = sub.add_parser("run", help="walk one robot: simulation, servo model or Dynamixel bus")
    rn.add_argument("--backend", choices=["sim", "servo-model", "dynamixel"], default="sim")
    rn.add_argument("--port", default=None, help="serial port of the bus (dynamixel)")
    rn.add_argument("--baud", type=_positive_int, default=None,
                    help="bus baud rate (dynamixel; default 1,000,000)")
    rn.add_argument("--calibration", type=Path, default=None,
                    help="robot calibration JSON (joint -> servo ID, direction, zero offset)")
    rn.add_argument("--latency-timer-ms", type=_non_negative_float, default=None,
                    help="the USB adapter's latency timer where sysfs has none (default "
                    "16 ms; set it to 1 ms, see README)")
    rn.add_argument("--max-failed-ticks", type=_positive_int, default=None,
                    help="consecutive ticks without every servo's reply before the run "
                    "holds and ends (dynamixel; default 3)")
    rn.add_argument("--watchdog-s", type=_positive_float, default=None,
                    help="the servos' Bus Watchdog: a servo that hears nothing for this "
                    "long stops (dynamixel; 0.02-2.54 s, default 0.24)")
    rn.add_argument("--no-sit", action="store_true", help="torque off where the legs are "
                    "at the end (legs-in-the-air bench test), instead of sitting down")
    rn.add_argument("--start-pose", choices=["stand", "rest", "any"], default="stand",
                    help="the pose the connect check expects (dynamixel; 0.1 rad tolerance)")
    rn.add_argument("--fix", action="store_true",
                    help="write the right servo settings where a preflight check fails")
    rn.add_argument("--weights", type=str, default=None, help="weights file/dir; default shipped")
    rn.add_argument("--controller", choices=["dil", "fixed"], default="dil")
    rn.add_argument("--frequency", type=_positive_float, default=0.30,
                    help="Hz (fixed mode; the DIL's start frequency)")
    rn.add_argument("--seconds", type=_positive_float, default=10.0)
    rn.add_argument("--realtime", action="store_true", help="pace the sim backend in real time")
    rn.add_argument("--log", type=_file_path, default=None, help="per-tick CSV log")
    rn.add_argument("--body-pose-file", type=Path, default=None,
                    help="log the body pose from this pose file (hardware backends; e.g. "
                    "written by `emulate --mode mujoco --pose-file`)")
    _add_robot(rn)

    em = sub.add_parser("emulate", help="an emulated Dynamixel bus on a pseudo-terminal "
                        "(or a socket)")
    em.add_argument("--mode", choices=["servo", "mujoco"], default="servo",
                    help="joints moved by the servo model, or by the MuJoCo MORF (real time)")
    em.add_argument("--ids", type=_ids, default=None, help="servo IDs, default 1-18")
    em.add_argument("--baud", type=_positive_int, default=1_000_000)
    em.add_argument("--time-scale", type=_positive_float, default=1.0,
                    help="emulated seconds per wall second")
    em.add_argument("--wire-timing", action="store_true",
                    help="delay replies by their transmission time at --baud")
    em.add_argument("--drop", type=_probability, default=0.0, help="status drop probability")
    em.add_argument("--corrupt", type=_probability, default=0.0, help="bad-CRC probability")
    em.add_argument("--delay-ms", type=_non_negative_float, default=0.0, help="reply delay")
    em.add_argument("--fault-ids", type=_ids, default=None,
                    help="IDs --drop/--corrupt/--delay-ms apply to (default all)")
    em.add_argument("--silent", type=_silent, action="append", default=[], metavar="ID[@S]",
                    help="servo ID stops answering (after S emulated seconds)")
    em.add_argument("--hw-error", type=_hw_error, action="append", default=[],
                    metavar="ID:NAME[@S]", help="hardware error bits NAME (overload, "
                    "overheating, voltage, shock, encoder; joined by +) on servo ID")
    em.add_argument("--seed", type=_non_negative_int, default=0)
    em.add_argument("--transport", choices=sorted(TRANSPORTS), default="pty",
                    help="pty: a serial port for any program; socket: a Unix socket that "
                    "locoadapt's commands open, no kernel worker thread in the replies' path")
    em.add_argument("--return-delay-time", type=_non_negative_int, default=0,
                    help="Return Delay Time(9) of every servo (2 us units; factory 250)")
    em.add_argument("--pose-file", type=_file_path, default=None,
                    help="mujoco mode: publish the simulated body pose to this file "
                    "(for `run --body-pose-file`)")

    ps = sub.add_parser("physics-study", help="physics settings: speed against fidelity "
                        "(measured: about 12 min)")
    ps.add_argument("out", type=_dir_path, help="output folder (results.json, results.md, plot)")
    ps.add_argument("--quick", action="store_true", help="three settings, short runs (< 1 min)")
    ps.add_argument("--tolerance", type=_positive_float, default=0.05,
                    help="allowed relative deviation of every fidelity figure")
    ps.add_argument("--climb-slack", type=_non_negative_int, default=0,
                    help="climb rollouts (of 10) a setting may differ by")
    ps.add_argument("--report-only", action="store_true",
                    help="rewrite the report of OUT/results.json without simulating")

    cs = sub.add_parser("convergence-study", help="every walking figure at several physics "
                        "timesteps and frequencies, with noise floors (README: 4 min)")
    cs.add_argument("out", type=Path, help="output folder (results.json, results.md)")
    cs.add_argument("--timesteps", type=_timestep_list, default=(1 / 240, 1 / 480, 1 / 960,
                                                                 1 / 1920),
                    help="comma-separated, e.g. 1/240,1/480,1/960,1/1920 (the finest is "
                    "the reference)")
    cs.add_argument("--frequencies", type=_frequency_list, default=(0.30, 1.10, 1.60),
                    help="CPG frequencies (Hz), comma-separated")
    cs.add_argument("--rollouts", type=_positive_int, default=8)
    cs.add_argument("--seconds", type=_positive_float, default=10.0, help="per walk")
    cs.add_argument("--cycles", type=_positive_float, default=None,
                    help="walks long enough for this many gait cycles at each frequency "
                    "(--seconds is then the least duration); e.g. 12")
    cs.add_argument("--variant", type=_physics_variant, action="append", default=[],
                    help="a solver variant judged against the same reference, e.g. "
                    "1/480,cone=pyramidal,impratio=1 (options: cone, impratio, solver, "
                    "iterations, ls_iterations, tolerance); repeatable")
    cs.add_argument("--seed", type=_non_negative_int, default=0)
    cs.add_argument("--threads", type=_non_negative_int, default=0)
    cs.add_argument("--weights", type=str, default=None)
    cs.add_argument("--dil-trials", type=_non_negative_int, default=3,
                    help="DIL trials per timestep for its settled frequency and rise time "
                    "(0: none)")
    cs.add_argument("--dil-seconds", type=_positive_float, default=130.0)

    cf = sub.add_parser("cot-frequency", help="cost of transport against CPG frequency, "
                        "the DIL's settled frequency marked")
    cf.add_argument("out", type=Path, help="output folder (cot_frequency.json/.md/.png)")
    cf.add_argument("--frequencies", type=_frequency_list, default=None,
                    help="comma-separated (Hz; default 0.3 to 1.6 by 0.1)")
    cf.add_argument("--rollouts", type=_positive_int, default=4)
    cf.add_argument("--seconds", type=_positive_float, default=10.0, help="per walk")
    cf.add_argument("--dil-trials", type=_non_negative_int, default=2,
                    help="DIL trials for its settled frequency (0: none)")
    cf.add_argument("--dil-seconds", type=_positive_float, default=150.0)
    cf.add_argument("--course-trials", type=_non_negative_int, default=0,
                    help="also the whole course: trials per controller at 0.3, 0.6, 0.9, "
                    "1.2, 1.6 Hz and the DIL (0: none; a 0.30 Hz trial is 900 s walked)")
    cf.add_argument("--course-frequencies", type=_frequency_list, default=None,
                    help="comma-separated (Hz) for --course-trials")
    cf.add_argument("--seed", type=_non_negative_int, default=0)
    cf.add_argument("--threads", type=_non_negative_int, default=0)
    cf.add_argument("--weights", type=str, default=None)
    cf.add_argument("--physics-timestep", type=_physics_timestep, default=None, metavar="DT")
    _add_robot(cf)

    sd = sub.add_parser("servo-delay", help="the system delay measured from the servos' "
                        "sine and step responses (delay.json/.md, servo_response.png)")
    sd.add_argument("out", type=Path, help="output folder")
    sd.add_argument("--physics-timestep", type=_physics_timestep, default=None, metavar="DT")
    _add_robot(sd)

    sub.add_parser("robots", help="list the registered robots (--robot NAME) with their "
                   "legs, servos, mass and shipped weights")
    _add_sweep_parser(sub)
    sub.add_parser("bench", help="run the benchmarks (controller tick, simulation throughput)")
    st = sub.add_parser("study", help="the paper's future work (issue 18): frequency rise, "
                        "learners")
    st_sub = st.add_subparsers(dest="study", required=True)
    sr = st_sub.add_parser("rise", help="frequency rise: DIL, DIL with the boost beta rule, AFO")
    sr.add_argument("--out", type=Path, default=Path("runs/fw-rise"))
    sr.add_argument("--seconds", type=_positive_float, default=120.0)
    sr.add_argument("--trials", type=_positive_int, default=1)
    sr.add_argument("--threads", type=_non_negative_int, default=0)
    sr.add_argument("--boost-gains", type=_gains, default=(), metavar="K1,K2,...",
                    help="also the boost beta rule with these gains k (default only its 10)")
    sl = st_sub.add_parser("learning", help="PI^BB / CMA-ES / PI^BB with the DIL")
    sl.add_argument("--task", choices=task_names, default="walk")
    sl.add_argument("--out", type=Path, default=None, help="default runs/fw-learn-TASK")
    sl.add_argument("--runs", type=_positive_int, default=5)
    sl.add_argument("--iterations", type=_positive_int, default=100)
    sl.add_argument("--rollouts", type=_positive_int, default=8)
    sl.add_argument("--seed", type=_non_negative_int, default=0)
    sl.add_argument("--base", type=str, default=None,
                    help="the frozen base (a weights file or learn run), or a walk learning "
                    "study's folder: each variant then starts from its own walk")
    sl.add_argument("--variants", default=None, metavar="NAMES",
                    help="comma-separated subset of pibb-fixed,cmaes-fixed,pibb-dil "
                    "(default all)")
    sl.add_argument("--no-eval", action="store_true",
                    help="skip the evaluation of each variant's final weights")
    sl.add_argument("--threads", type=_non_negative_int, default=0)
    so = st_sub.add_parser("course", help="DIL, DIL boost and AFO on the course against the "
                           "fixed 0.30 and 1.6 Hz: the claims, rise, slow-zone drop")
    so.add_argument("--course", choices=sorted(NAMED_COURSES), default="paper",
                    help="paper (45 m straight) or short (the paper's proportions, 6 m)")
    so.add_argument("--layout", type=_input_path, default=None,
                    help="course layout JSON file instead of --course")
    so.add_argument("--trials", type=_positive_int, default=10)
    so.add_argument("--seed", type=_non_negative_int, default=0)
    so.add_argument("--variation", choices=sorted(VARIATIONS), default="default")
    so.add_argument("--weights", type=_input_spec, default=None)
    so.add_argument("--fixed-from", type=_input_path, default=None, metavar="REPRODUCE_DIR",
                    help="take the fixed controllers' trials from a reproduce run of the same "
                    "settings (its data.json) instead of running them")
    so.add_argument("--out", type=Path, default=None, help="default runs/fw-course-COURSE")
    so.add_argument("--threads", type=_non_negative_int, default=0)
    sc = st_sub.add_parser("combine", help="one combined weights file per learning variant "
                           "(walk study + module studies), for --weights")
    sc.add_argument("walk", type=_input_path, help="the walk learning study's folder")
    sc.add_argument("modules", type=_input_path, nargs="+",
                    help="the module learning studies' folders (steer, climb)")
    sc.add_argument("--out", type=Path, default=Path("runs/fw-weights"))
    sb = st_sub.add_parser("robots", help="every robot walking straight with its shipped "
                           "weights: speed, CoT, tracking error, the DIL's settled frequency")
    sb.add_argument("--out", type=Path, default=Path("runs/robots"))
    sb.add_argument("--robots", default=None, metavar="NAMES",
                    help="comma-separated robot names (default: every robot that ships "
                    "walk weights)")
    sb.add_argument("--trials", type=_positive_int, default=5)
    sb.add_argument("--seconds", type=_positive_float, default=300.0,
                    help="trial length (the DIL rises for about 100-250 s)")
    sb.add_argument("--window-s", type=_positive_float, default=30.0,
                    help="the figures' window at the end of each trial (s)")
    sb.add_argument("--seed", type=_non_negative_int, default=0)
    sb.add_argument("--threads", type=_non_negative_int, default=0)
    sm = st_sub.add_parser("modules", help="a module switched on and off while the robot "
                           "runs: the other module's heading error and speed")
    sm.add_argument("--out", type=Path, default=Path("runs/modules"))
    sm.add_argument("--trials", type=_positive_int, default=10)
    sm.add_argument("--seconds", type=_positive_float, default=14.0)
    sm.add_argument("--switch-s", type=_positive_float, default=6.0,
                    help="when the module is switched (simulated s)")
    sm.add_argument("--seed", type=_non_negative_int, default=0)
    sm.add_argument("--threads", type=_non_negative_int, default=0)
    sm.add_argument("--weights", type=_input_spec, default=None)
    _add_robot(sm)
    return p


def _add_sweep_parser(sub) -> None:
    sw = sub.add_parser("sweep", help="many configurations of course trials, evaluation "
                        "rollouts or learning runs (local or Ray)")
    sw.add_argument("file", type=_input_path, nargs="?", default=None,
                    help="sweep file (.toml or .json); see README, section Sweeps")
    sw.add_argument("--kind", choices=["course", "evaluate", "learn"], default=None,
                    help="what a configuration runs (default: the file's, else course)")
    sw.add_argument("--param", action="append", default=[], metavar="NAME=V1,V2,...",
                    help="values of a parameter (the grid is every combination), e.g. "
                    "frequency_hz=0.3,0.6,1.0; repeatable")
    sw.add_argument("--trials", type=_positive_int, default=None,
                    help="trials per configuration (course trials, evaluation rollouts, "
                    "learning runs; default the file's, else 4)")
    sw.add_argument("--layout", type=_input_path, default=None, help="course layout JSON file")
    sw.add_argument("--weights", type=_input_spec, default=None,
                    help="weights file/dir (default shipped; learn: the frozen base)")
    sw.add_argument("--task", default=None, help="evaluate / learn: the task (default walk)")
    from locoadapt.robots import DEFAULT_ROBOT, robot_names

    sw.add_argument("--robot", choices=robot_names(), default=None, metavar="NAME",
                    help=f"the robot: {', '.join(robot_names())} (default the sweep file's, "
                    f"else {DEFAULT_ROBOT})")
    sw.add_argument("--out", type=_dir_path, default=Path("runs/sweep"))
    sw.add_argument("--resume", action="store_true", help="continue the sweep in --out")
    sw.add_argument("--backend", choices=["local", "ray"], default="local")
    sw.add_argument("--ray", metavar="ADDRESS", default=None,
                    help="Ray runtime: auto (this machine) or a cluster address, e.g. "
                    "HOST:6379; implies --backend ray")
    sw.add_argument("--workers", type=_non_negative_int, default=0,
                    help="local: configurations side by side (0 = one per core)")
    sw.add_argument("--threads", type=_non_negative_int, default=0,
                    help="local: threads per worker (0 = the cores shared out)")
    sw.add_argument("--actors-per-node", type=_non_negative_int, default=0,
                    help="ray: worker actors per node, sharing its CPUs (0 = one per CPU, "
                    "as the local back end's one worker per core)")
    sw.add_argument("--no-plots", action="store_true", help="skip plots/")


def _non_negative_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text}")
    return v


def _probability(text: str) -> float:
    v = _non_negative_float(text)
    if v > 1:
        raise argparse.ArgumentTypeError(f"expected a probability in [0, 1], got {text}")
    return v


def _ids(text: str) -> tuple[int, ...]:
    from locoadapt.hardware.emulator import parse_ids

    try:
        ids = parse_ids(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected IDs like 1-18 or 1,2,5-7, got {text!r}"
                                         ) from None
    if not ids or not all(0 <= i <= 252 for i in ids):
        raise argparse.ArgumentTypeError(f"expected IDs in 0..252, got {text!r}")
    return ids


def _silent(text: str) -> tuple[int, float]:
    dxl_id, _, after = text.partition("@")
    try:
        return int(dxl_id), _non_negative_float(after or "0")
    except (ValueError, argparse.ArgumentTypeError):
        raise argparse.ArgumentTypeError(f"expected ID or ID@SECONDS, got {text!r}") from None


def _hw_error(text: str) -> tuple[int, str, float]:
    head, _, after = text.partition("@")
    dxl_id, _, names = head.partition(":")
    try:
        return int(dxl_id), names or "overload", _non_negative_float(after or "0")
    except (ValueError, argparse.ArgumentTypeError):
        raise argparse.ArgumentTypeError(f"expected ID:NAME or ID:NAME@SECONDS, got {text!r}"
                                         ) from None


_IN_ENTRY: list[bool] = []
"""Set by :func:`entry`: the process ends with this command (its stop signals stay
ignored to the end); otherwise :func:`main` puts its caller's handlers back."""


def main(argv: list[str] | None = None) -> int:
    """Run one command. Exit status: 0 done, 1 the run itself failed (e.g. every trial
    went unstable) or an output could not be written (a full disk: one line), 2 bad input
    (one line on stderr), 128 + the signal's number when stopped by Ctrl-C (130), SIGTERM
    (143) or SIGHUP (129): one line on stderr saying what was kept. Called in-process
    (a test, a notebook), it returns with the caller's signal handlers in place."""
    saved = {} if _IN_ENTRY else signals.handlers()
    try:
        return _main(argv)
    finally:
        signals.restore(saved)


def _main(argv: list[str] | None) -> int:
    try:
        signals.install()       # the hold from the module's first line ends here
        if _EARLY_INTERRUPTS:
            signals.note(_EARLY_INTERRUPTS[0])
            raise KeyboardInterrupt
        from locoadapt.io import deferred_interrupts

        with deferred_interrupts():     # Ctrl-C while MuJoCo's extensions initialise breaks
            parser = build_parser()     # their import: held back until they are loaded
        args = parser.parse_args(argv)
        _INVOCATION.clear()
        _INVOCATION.update(argv=list(sys.argv[1:] if argv is None else argv),
                           options=args)
        _refuse_ignored_options(parser, args, sys.argv[1:] if argv is None else argv)
        _check_input_files(args)
        _quiet_mujoco()
        return COMMANDS[args.command](args)
    except UserError as err:
        print(f"locoadapt: error: {err}", file=sys.stderr)
        return 2
    except OutputError as err:
        signals.ignore_further()
        print(f"locoadapt: error: {err}; the files written before it are complete, none was "
              "left half-written", file=sys.stderr)
        return 1
    except Interrupted as err:
        signals.ignore_further()
        print(f"locoadapt: interrupted ({signals.name(signals.received())}): {err}",
              file=sys.stderr)
        return signals.exit_status()
    except KeyboardInterrupt as exc:
        _note_signal_of(exc)
        return _interrupted()
    except ImportError as err:          # an extension whose import Ctrl-C broke
        if not _caused_by_interrupt(err):
            raise
        return _interrupted()
    except BrokenPipeError:             # stdout piped into `head` (which has quit)
        return _closed_pipe()
    except OSError as err:              # a failed read or write outside the writers
        signals.ignore_further()
        where = f" ({err.filename})" if err.filename else ""
        print(f"locoadapt: error: {err.strerror or err}{where}; the files written before "
              "it are complete, none was left half-written", file=sys.stderr)
        return 1


def _note_signal_of(exc: KeyboardInterrupt) -> None:
    """A KeyboardInterrupt raised by a handler that says ``signal N`` (the hardware
    plant's own SIGTERM/SIGHUP handlers) records N, unless one was recorded already."""
    text = str(exc.args[0]) if exc.args else ""
    if text.startswith("signal ") and text[7:].isdigit() and not signals.recorded():
        signals.note(int(text[7:]))


def _interrupted() -> int:
    signals.ignore_further()
    print(f"locoadapt: interrupted ({signals.name(signals.received())}); every file written "
          "so far is complete, none was left half-written", file=sys.stderr)
    return signals.exit_status()


SIGPIPE_EXIT = 141
"""Exit status after the reader of stdout went away (128 + SIGPIPE, what the shell shows
for a program ended by a closed pipe)."""


def _closed_pipe() -> int:
    """The reader of stdout has gone (``locoadapt run | head``): end quietly, with no
    traceback and no "Exception ignored" at exit (stdout goes to /dev/null from here)."""
    signals.ignore_further()
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return SIGPIPE_EXIT


def _caused_by_interrupt(err: BaseException) -> bool:
    seen = set()
    e: BaseException | None = err
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


def entry() -> None:
    """The ``locoadapt`` program: :func:`main`, then exit with its status. After Ctrl-C
    (or SIGTERM, SIGHUP) the process exits with 128 + the signal's number even where the
    KeyboardInterrupt passed through a C extension that leaves CPython's "unhandled
    KeyboardInterrupt" mark (which would make the interpreter kill itself with SIGINT at
    exit, status -2): the exit handlers run and the streams are flushed first."""
    _IN_ENTRY.append(True)
    try:
        code = main()
    except SystemExit as exc:           # argparse's --help and --version
        if not isinstance(exc.code, (int, type(None))):
            raise
        code = exc.code or 0
    try:
        sys.stdout.flush()              # what is still buffered, while a closed pipe is
    except BrokenPipeError:             # an error this process can still report quietly
        code = _closed_pipe()
    except (OSError, ValueError):
        pass
    if code > 128:
        import atexit

        atexit._run_exitfuncs()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code)
    raise SystemExit(code)


def _quiet_mujoco() -> None:
    """MuJoCo prints each warning (e.g. "Nan, Inf or huge value in QACC") to stderr, many
    times per diverging simulation; the simulation counts them and flags the simulation
    unstable (with the reason), so the command line drops the print."""
    if os.environ.get("LOCOADAPT_MUJOCO_WARNINGS"):
        return
    import mujoco

    mujoco.set_mju_user_warning(lambda message: None)


# --- checks before any work (output paths, counts, option conflicts) -------------------

def _out_dir(path: Path | None, option: str = "--out") -> Path | None:
    from locoadapt.paths import check_output_dir

    return None if path is None else check_output_dir(path, option)


def _out_file(path: Path | None, option: str, *suffixes: str) -> Path | None:
    from locoadapt.paths import check_output_file

    if path is None:
        return None
    check_output_file(path, option, suffixes)
    if suffixes and suffixes[0] in (".mp4", ".png"):     # a video or an image: needs GL
        from locoadapt.sim.render import _imageio, require_rendering

        require_rendering(option)
        if suffixes[0] == ".mp4":
            _imageio()
    return path


_INVOCATION: dict[str, Any] = {}
"""The running command: its command line and parsed options (set by :func:`_main`), for the
output folder's manifest."""


class _RunFolder:
    """The output folder's lock for a ``with`` block; a block that ends without an error
    also leaves the folder's manifest (:mod:`locoadapt.manifest`), if it wrote anything."""

    def __init__(self, out: Path, option: str):
        from locoadapt.paths import OutputLock

        self.out = out
        self.lock = OutputLock(out, option)

    def __enter__(self):
        return self.lock.acquire()

    def __exit__(self, exc_type, exc, tb) -> None:
        from locoadapt.manifest import MANIFEST_NAME, write_manifest
        from locoadapt.paths import LOCK_NAME

        try:
            if exc_type is None and any(p.name not in (LOCK_NAME, MANIFEST_NAME)
                                        for p in self.out.iterdir()):
                write_manifest(self.out, _INVOCATION.get("argv", []),
                               vars(_INVOCATION.get("options", argparse.Namespace())))
        finally:
            self.lock.release()


def _locked(out: Path | None, option: str = "--out"):
    """The output folder's lock (a no-op context without a folder); a command that ends
    well leaves its manifest there."""
    return contextlib.nullcontext() if out is None else _RunFolder(out, option)


def _course_run_name(args: argparse.Namespace) -> str:
    """The default ``--out`` of ``course``: ``course-`` and the controller's slug
    (``course-dil``, ``course-1p60hz``), then whatever else of this run differs from the
    defaults (robot, beta rule, physics timestep, seed, variation, layout file, motor
    performance, step size),
    so that runs of other settings never replace each other's outputs:
    ``course-dil-boost``, ``course-dil-dt1920``, ``course-dil-seed3-layout-short``,
    ``course-dil-quadruped``."""
    from locoadapt.experiments.course import COURSE_CONTROLLERS
    from locoadapt.robots import DEFAULT_ROBOT

    parts = [COURSE_CONTROLLERS[args.controller](args.frequency).slug]
    if args.robot != DEFAULT_ROBOT:
        parts.append(args.robot)
    if args.beta_rule != "fixed":
        parts.append(args.beta_rule)
    if args.physics_timestep is not None:
        parts.append(f"dt{1.0 / args.physics_timestep:.4g}".replace(".", "p"))
    if args.seed:
        parts.append(f"seed{args.seed}")
    if args.variation != "default":
        parts.append(f"variation-{args.variation}")
    if args.layout is not None:
        parts.append(f"layout-{Path(args.layout).stem}")
    if args.motor_performance is not None:
        parts.append(f"motor{args.motor_performance:g}".replace(".", "p"))
    for name, value in (("step", args.step_height), ("width", args.step_width)):
        if value is not None:
            parts.append(f"{name}{value:g}".replace(".", "p"))
    return "course-" + "-".join(parts)


def _check_frequency(frequency_hz: float, with_dil: bool, what: str = "",
                     robot=None) -> None:
    """``--frequency``: the SO(2) CPG needs 0 < phi < pi rad/tick, i.e. below half the
    control rate; a controller that runs the DIL (adapting, or observing the error) also
    needs phi in the DIL's [phi_min, phi_max] (``robot``'s; None: the default robot)."""
    from locoadapt.control.cpg import phi_to_hz
    from locoadapt.robots import resolve_robot

    robot = resolve_robot(robot)
    rate = robot.control_rate_hz
    if with_dil:
        lo, hi = float(phi_to_hz(robot.dil.phi_min, rate)), float(phi_to_hz(robot.dil.phi_max,
                                                                                rate))
        if not lo <= frequency_hz <= hi:
            raise UserError(
                f"--frequency {frequency_hz:g}: expected {lo:.4g} to {hi:.4g} Hz (the DIL's "
                f"phi bounds {robot.dil.phi_min:g} to {robot.dil.phi_max:.4g} rad/tick at "
                f"{rate:g} Hz control{what})")
    elif not frequency_hz < rate / 2:
        raise UserError(f"--frequency {frequency_hz:g}: expected a frequency above 0 and below "
                        f"{rate / 2:g} Hz (the SO(2) CPG needs 0 < phi < pi rad/tick at "
                        f"{rate:g} Hz control)")


def _check_sim_budget(options: str, n_sims: int, seconds: float, record_bytes: float,
                      threads: int = 0, batches: float = 1, kept: float = 1,
                      extra_bytes: float = 0.0, extra_s: float = 0.0, hint: str = "") -> None:
    from locoadapt.robots import get_robot

    budget.check_threads(threads)
    rate = get_robot().control_rate_hz     # an estimate (the default robot's control rate)
    est = budget.simulation(n_sims, seconds * rate, record_bytes, threads,
                            batches, kept)
    budget.check(options, budget.Estimate(est.bytes + extra_bytes, est.seconds + extra_s), hint)


def _weights(spec: str | None, option: str = "--weights", modules: tuple = (), robot=None):
    """The weights of ``option`` for ``robot`` (None: the default robot; the robot's
    shipped weights if ``spec`` is None); ``modules``: the sub-behaviour modules the command
    runs, which the weights must have (a run that used the untrained zero pattern of a
    missing module would report "with" and "without" it identical)."""
    from locoadapt.learn.weights import load_shipped, load_weights
    from locoadapt.robots import DEFAULT_ROBOT

    if spec == "":
        raise UserError(f"{option}: expected a weights file or folder, got an empty path")
    if spec is not None:
        from locoadapt.paths import check_name_lengths

        check_name_lengths(spec, option)
    with _reading(option):
        ws = load_shipped(robot, modules) if spec is None else load_weights(spec, robot)
    missing = [m.name for m in modules if m.name not in ws.modules]
    if missing:
        have = ", ".join(sorted(ws.modules)) or "none"
        what = f"{option} {spec}" if spec is not None else f"the shipped weights of {ws.robot.name}"
        flag = "" if ws.robot.name == DEFAULT_ROBOT else f" --robot {ws.robot.name}"
        raise UserError(f"{what}: the weights have no {' or '.join(missing)} module "
                        f"(they have: {have}); learn it with locoadapt learn {missing[0]}{flag} "
                        f"or pass weights that have it")
    return ws


@contextlib.contextmanager
def _reading(option: str):
    """An input file's UserError, with the option that named the file in front."""
    try:
        yield
    except UserError as err:
        text = str(err)
        if text.startswith(option):
            raise
        raise UserError(f"{option}: {text}") from None


@dataclass(frozen=True)
class _Ignored:
    """An option that a command would ignore (or that conflicts with another) in a given
    situation: refused with ``option: why``, before any work."""

    command: str
    options: tuple[str, ...]
    when: Callable[[argparse.Namespace, set[str]], bool]
    why: str


_IGNORED = (
    _Ignored("course", ("trials", "seed", "out", "controller", "frequency", "weights",
                        "variation", "video", "threads"),
             lambda a, given: a.write_layout is not None,
             "--write-layout only writes the layout and runs nothing"),
    _Ignored("run", ("port", "calibration", "baud", "latency_timer_ms", "max_failed_ticks",
                     "watchdog_s"),
             lambda a, given: a.backend != "dynamixel",
             "only with --backend dynamixel (the {backend} backend has no bus)"),
    _Ignored("run", ("realtime",), lambda a, given: a.backend != "sim",
             "only with --backend sim (the {backend} backend always runs in real time)"),
    _Ignored("learn", ("ray",), lambda a, given: "backend" in given and a.backend == "local",
             "conflicts with --backend local (--ray implies --backend ray)"),
    _Ignored("sweep", ("ray",), lambda a, given: "backend" in given and a.backend == "local",
             "conflicts with --backend local (--ray implies --backend ray)"),
    _Ignored("sweep", ("workers", "threads"),
             lambda a, given: a.backend == "ray" or a.ray is not None,
             "only with --backend local (Ray gives each node's actors its CPUs)"),
    _Ignored("sweep", ("actors_per_node",),
             lambda a, given: a.backend == "local" and a.ray is None,
             "only with --backend ray"),
    _Ignored("study", ("course",), lambda a, given: "layout" in given,
             "conflicts with --layout (the course is the layout file's)"),
    _Ignored("physics-study", ("quick",),
             lambda a, given: a.report_only,
             "--report-only rewrites the report of OUT/results.json and simulates nothing"),
)
"""The one table of options refused because they would be ignored (see
:func:`_refuse_ignored_options`)."""


_INPUT_FILE_OPTIONS = {"layout": "--layout", "calibration": "--calibration",
                       "weights": "--weights", "base": "--base", "file": "FILE"}
"""The options that name an input file (or, for weights, a folder)."""


def _check_input_files(args: argparse.Namespace) -> None:
    """Every input file option names a regular file (weights: or a folder), before any
    command reads it: a FIFO would block the read forever, a device never end it (each
    format's reader also reads through :func:`locoadapt.io.read_input`; this covers the
    readers outside it, e.g. the calibration's)."""
    from locoadapt.io import file_kind
    from locoadapt.paths import check_name_lengths

    for dest, option in _INPUT_FILE_OPTIONS.items():
        value = getattr(args, dest, None)
        if not isinstance(value, str | Path) or str(value) == "":
            continue
        check_name_lengths(value, option)
        try:
            mode = os.stat(value).st_mode
        except OSError:
            continue                    # missing: the reader's own "not found" line
        kind = file_kind(mode)
        if kind == "a folder" and dest in ("weights", "base"):
            continue
        if kind not in ("a regular file", "a folder"):
            raise UserError(f"{option} {value}: is {kind}, expected a regular file")


def _given_options(parser: argparse.ArgumentParser, argv: list[str]) -> set[str]:
    """The ``dest`` of every option given on the command line ``argv`` (not left at its
    default): ``argv`` parsed again with every default suppressed."""
    saved: list[tuple[argparse.Action, object]] = []
    parsers: list[tuple[argparse.ArgumentParser, dict]] = []

    def suppress(p: argparse.ArgumentParser) -> None:
        parsers.append((p, p._defaults))
        p._defaults = {}
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub in action.choices.values():
                    suppress(sub)
            elif not action.required:
                saved.append((action, action.default))
                action.default = argparse.SUPPRESS

    suppress(parser)
    try:
        return set(vars(parser.parse_args(argv)))
    finally:
        for action, default in saved:
            action.default = default
        for p, defaults in parsers:
            p._defaults = defaults


def _refuse_ignored_options(parser: argparse.ArgumentParser, args: argparse.Namespace,
                            argv: list[str]) -> None:
    """Every option the command would ignore, or that conflicts with another (the table
    :data:`_IGNORED`), is refused: one line naming it, exit status 2."""
    rules = [r for r in _IGNORED if r.command == args.command]
    if not rules:
        return
    given = _given_options(parser, list(argv))
    for rule in rules:
        hit = [o for o in rule.options if o in given]
        if hit and rule.when(args, given):
            option = "--" + hit[0].replace("_", "-")
            raise UserError(f"{option}: " + rule.why.format(**vars(args)))


def _learn(args: argparse.Namespace) -> int:
    from rich.console import Console

    from locoadapt.experiments.evaluate import EvaluateConfig, evaluate
    from locoadapt.experiments.learn import LearnConfig, run_learning
    from locoadapt.learn.checkpoint import CHECKPOINT_NAME, has_checkpoint
    from locoadapt.robots import DEFAULT_ROBOT
    from locoadapt.tasks import get_task

    robot = _robot(args)
    out = _out_dir(args.out or Path("runs") / (f"learn-{args.task}" if args.robot == DEFAULT_ROBOT
                                               else f"learn-{args.task}-{args.robot}"))
    task = get_task(args.task, robot)
    if args.base is not None and task.learns is None:
        raise UserError(f"--base: only for module tasks (steer, climb); {args.task} learns the "
                        "base pattern itself")
    if args.base is not None:
        _weights(args.base, "--base", robot=robot)   # a bad file: its one line now, not later
    if args.resume and not has_checkpoint(out):
        raise UserError(f"--resume: {out} holds no learning run to resume (no "
                        f"{CHECKPOINT_NAME}); leave out --resume to start one there")
    sims = args.runs * args.rollouts
    _check_sim_budget(f"--runs {args.runs} x --rollouts {args.rollouts} x --iterations "
                      f"{args.iterations}", sims, task.duration_s, budget.RECORD_ALL_BYTES_PER_TICK,
                      args.threads, batches=args.iterations,
                      extra_bytes=args.runs * args.iterations * budget.LEARN_ROW_BYTES)
    cfg = LearnConfig(task=args.task, iterations=args.iterations, rollouts=args.rollouts,
                      runs=args.runs, seed=args.seed, base=args.base, optimizer=args.optimizer,
                      frequency_adaptation=args.frequency_adaptation, robot=args.robot)
    with _locked(out):
        backend = None
        if args.backend == "ray" or args.ray is not None:
            from locoadapt.parallel import make_backend

            backend = make_backend("ray", ray_address=args.ray)
        try:
            ws = run_learning(cfg, out, threads=args.threads, resume=args.resume,
                              engine=None if backend is None else backend.rollout_engine)
        finally:
            if backend is not None:
                backend.close()
        console = Console()
        console.print(f"weights written to {out / 'weights.json'}")
        if not args.no_eval:
            try:
                rep = evaluate(EvaluateConfig(task=args.task, seed=args.seed,
                                              threads=args.threads), ws, out / "evaluation")
            except KeyboardInterrupt:
                raise Interrupted(f"during the evaluation; {out / 'weights.json'} is complete, "
                                  f"{out / 'evaluation'} was not written; redo it with: "
                                  f"locoadapt evaluate {args.task} --weights {out} --out "
                                  f"{out / 'evaluation'} --robot {args.robot}") from None
            _print_eval(console, rep)
            _warn_unstable_rollouts(rep)
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from rich.console import Console

    from locoadapt.experiments.evaluate import EvaluateConfig, evaluate
    from locoadapt.sim.randomize import VARIATIONS
    from locoadapt.tasks import get_task

    out = _out_dir(args.out)
    robot = _robot(args)
    task = get_task(args.task, robot)
    runs = 1 + len(task.uses_modules)
    _check_sim_budget(f"--rollouts {args.rollouts}", args.rollouts, task.duration_s,
                      budget.RECORD_ALL_BYTES_PER_TICK, args.threads, batches=runs, kept=runs)
    weights = _weights(args.weights, modules=task.uses_modules, robot=robot)
    cfg = EvaluateConfig(task=args.task, rollouts=args.rollouts, seed=args.seed,
                         threads=args.threads, variation=VARIATIONS[args.variation],
                         physics_timestep_s=args.physics_timestep)
    with _locked(out):
        rep = evaluate(cfg, weights, out)
    _print_eval(Console(), rep)
    if out is None:
        print("nothing was saved: --out DIR keeps evaluation.json, the figures and the "
              "replay (recording.npz, replay.html)")
    else:
        print(f"outputs in {out}")
    return _warn_unstable_rollouts(rep)


def _warn_unstable_rollouts(rep: dict) -> int:
    """One line naming the unstable rollouts of an evaluation; status 1 if all were."""
    bad = {k: v["unstable"] for k, v in rep.items()
           if isinstance(v, dict) and v.get("unstable")}
    if not bad:
        return 0
    parts = "; ".join(f"{k}: " + ", ".join(f"rollout {u['rollout']} ({u['reason']})"
                                           for u in us) for k, us in bad.items())
    print(f"locoadapt: warning: unstable rollouts (their metrics are null in "
          f"evaluation.json): {parts}", file=sys.stderr)
    return 1 if all(len(us) == rep["n"] for us in bad.values()) else 0


def _print_eval(console, rep: dict) -> None:
    from rich.table import Table

    table = Table(title=f"evaluation of {rep['task']} ({rep['n']} seeded rollouts)")
    cols = [k for k in rep if k == "with" or k.startswith("without_")]
    table.add_column("metric")
    for c in cols:
        table.add_column(c)
    keys = ["reward", "speed_mps", "tracking_error", "roll", "tilt", "slippage",
            *rep["with"].get("success_measures", ()), "fell"]
    for k in keys:
        if k not in rep["with"]:
            continue
        cells = []
        for c in cols:
            v = rep[c][k]
            cells.append(("-" if v["mean"] is None else f"{v['mean']:.3f} +- {v['std']:.3f}")
                         if isinstance(v, dict) else str(v))
        table.add_row(k, *cells)
    console.print(table)


def _course(args: argparse.Namespace) -> int:
    import dataclasses

    from locoadapt.experiments.course import (
        COURSE_CONTROLLERS,
        CourseConfig,
        print_summary,
        summarize,
        write_outputs,
    )
    from locoadapt.io import json_text, write_text_atomic
    from locoadapt.sim.randomize import VARIATIONS
    from locoadapt.tasks.course import CourseLayout, default_course

    if args.beta_rule != "fixed" and args.controller != "dil":
        raise UserError(f"--beta-rule {args.beta_rule}: only with --controller dil (the "
                        f"{args.controller} controller does not use beta)")
    if args.out is None and args.write_layout is None:
        args.out = Path("runs") / _course_run_name(args)
    if args.write_layout is not None:
        if args.video is not None:
            raise UserError("--video: --write-layout only writes the layout and runs nothing")
        _out_file(args.write_layout, "--write-layout")
    else:
        _out_dir(args.out)
        _out_file(args.video, "--video", ".mp4")
        _check_frequency(args.frequency, True, "; the course runs the DIL with either "
                         "--controller, adapting or observing", robot=_robot(args))
    with _reading("--layout"):
        layout = CourseLayout.load(args.layout) if args.layout else default_course()
    for option, value, most, why, change in (
            ("--step-height", args.step_height, 1.0, " (MORF's legs are 0.2 m long)",
             CourseLayout.with_step_height),
            ("--step-width", args.step_width, 20.0, "", CourseLayout.with_step_width)):
        if value is None:
            continue
        if value > most:
            raise UserError(f"{option} {value:g}: expected at most {most:g} m{why}")
        if not layout.steps:
            raise UserError(f"{option}: the layout {args.layout} has no steps")
        layout = change(layout, value)
    if args.motor_performance is not None and args.layout and not layout.slow_zones:
        raise UserError(f"--motor-performance: the layout {args.layout} has no slow zones")
    if args.write_layout is not None:
        if args.motor_performance is not None:
            layout = layout.with_slow_performance(args.motor_performance)
        write_text_atomic(args.write_layout, json_text(layout.to_json()))
        print(f"course layout written to {args.write_layout}")
        return 0
    _check_sim_budget(f"--trials {args.trials}", args.trials, layout.max_time_s,
                      budget.RECORD_COURSE_BYTES_PER_TICK, args.threads,
                      hint=f"the layout's max_time_s is {layout.max_time_s:g} s")

    robot = _robot(args)
    weights = _weights(args.weights, modules=layout.course_modules(), robot=robot)
    controller = COURSE_CONTROLLERS[args.controller](args.frequency)
    if args.beta_rule != "fixed":
        controller = dataclasses.replace(controller, beta_rule=args.beta_rule)
    cfg = CourseConfig(controller=controller, trials=args.trials, seed=args.seed,
                       motor_performance=args.motor_performance,
                       variation=VARIATIONS[args.variation], threads=args.threads,
                       physics_timestep_s=args.physics_timestep)
    if controller.adaptive and args.frequency != 0.30:
        print(f"note: --frequency sets the {controller.label}'s start frequency")
    with _locked(args.out):
        try:
            run = _run_course_with_video(cfg, weights, layout, args.video)
        except KeyboardInterrupt:
            raise Interrupted(f"during the trials; nothing was written to {args.out}") from None
        write_outputs(args.out, {controller.label: run}, run.layout)
    print_summary({controller.label: summarize(run)})
    print(f"outputs in {args.out}")
    return _warn_unstable_trials(run, args.out)


def _warn_unstable_trials(run, out: Path) -> int:
    """One line naming the trials that went unstable; status 1 if all of them did."""
    from locoadapt.experiments.course import unstable_trials

    bad = unstable_trials(run)
    if not bad:
        return 0
    n = run.config.trials
    what = "; ".join(f"trial {i}: {run.result.instability(i)}" for i in bad[:5])
    more = f"; and {len(bad) - 5} more" if len(bad) > 5 else ""
    if len(bad) == n:
        print(f"locoadapt: error: all {n} trials went unstable ({what}{more}); "
              f"{out / 'summary.json'} flags them, with null metrics", file=sys.stderr)
        return 1
    print(f"locoadapt: warning: {len(bad)} of {n} trials went unstable ({what}{more}); their "
          f"metrics are null in {out / 'summary.json'}, the other trials' are complete",
          file=sys.stderr)
    return 0


def _run_course_with_video(cfg, weights, layout, video: Path | None):
    from locoadapt.experiments.course import run_course
    from locoadapt.experiments.view import VideoCapture

    if video is None:
        return run_course(cfg, weights, layout)
    # time-lapse: 4 frames per simulated second, played at 30 fps (7.5x)
    with VideoCapture(video, every=15, fps=30) as capture:
        return run_course(cfg, weights, layout, callbacks=(capture,))


def _demo(args: argparse.Namespace) -> int:
    from locoadapt.experiments.course import DIL, CourseConfig, print_demo, write_outputs
    from locoadapt.learn.weights import shipped_weights_dir
    from locoadapt.tasks import get_task
    from locoadapt.tasks.course import default_course

    _out_dir(args.out)
    _out_file(args.video, "--video", ".mp4")
    robot = _robot(args)
    weights = _weights(None, modules=get_task("course", robot).uses_modules, robot=robot)
    print(f"demo: DIL controller on the course, shipped weights from "
          f"{shipped_weights_dir(robot)}")
    cfg = CourseConfig(controller=DIL, trials=1, seed=args.seed)
    with _locked(args.out):
        try:
            run = _run_course_with_video(cfg, weights, default_course(), args.video)
        except KeyboardInterrupt:
            raise Interrupted(f"during the trial; nothing was written to {args.out}") from None
        write_outputs(args.out, {DIL.label: run}, run.layout)
    if not run.result.unstable.all():
        print_demo(run)
    print(f"figure: {args.out / f'fig3_{DIL.slug}.png'}")
    return _warn_unstable_trials(run, args.out)


def _reproduce(args: argparse.Namespace) -> int:
    _out_dir(args.out)
    budget.check_threads(args.threads)
    if args.learn and args.physics_timestep is not None:
        raise UserError("--physics-timestep: not with --learn (learning runs at the robot's "
                        "timestep; relearn with `make weights` after changing it)")
    from locoadapt.experiments.reproduce import ReproduceConfig, reproduce
    from locoadapt.sim.randomize import VARIATIONS

    if args.update_readme is not None:
        from locoadapt.experiments.reproduce import update_readme

        if not args.update_readme.is_file():
            raise UserError(f"--update-readme {args.update_readme}: not a file (expected the "
                            f"README with the claim table's markers)")
        written = update_readme(args.out / "claims.json", args.update_readme)
        print(f"claim table written to {written}")
        return 0
    from locoadapt.experiments.reproduce import SENSITIVITY_VARIANTS, quick_course
    from locoadapt.tasks import get_task
    from locoadapt.tasks.course import CourseLayout, default_course

    if args.weights is not None:
        if args.learn:
            raise UserError("--weights: not with --learn (which learns the weights it runs)")
        _weights(args.weights, modules=get_task("course").uses_modules)

    trials = args.trials or (2 if args.quick else 10)
    with _reading("--layout"):
        given = CourseLayout.load(args.layout) if args.layout else None
    layout = given or (quick_course() if args.quick else default_course())
    variants = SENSITIVITY_VARIANTS
    if args.variants is not None:
        if not args.sensitivity:
            raise UserError("--variants: only with --sensitivity")
        known = {k: v for v in SENSITIVITY_VARIANTS for k in (v.name, v.slug)}
        wanted = [w.strip() for w in args.variants.split(",") if w.strip()]
        bad = [w for w in wanted if w not in known]
        if bad or not wanted:
            raise UserError(f"--variants: expected names of the sensitivity variants ("
                            f"{', '.join(v.name for v in SENSITIVITY_VARIANTS)}), got "
                            f"{', '.join(map(repr, bad)) or 'none'}")
        variants = tuple(dict.fromkeys(known[w] for w in wanted))
    runs = 4 * (1 + (len(variants) if args.sensitivity else 0))
    _check_sim_budget(f"--trials {trials}", trials, layout.max_time_s,
                      budget.RECORD_COURSE_BYTES_PER_TICK, args.threads, batches=runs, kept=4,
                      hint="four controllers per run")
    with _locked(args.out):
        path = reproduce(ReproduceConfig(out=args.out, quick=args.quick, learn=args.learn,
                                         variation=VARIATIONS[args.variation], seed=args.seed,
                                         threads=args.threads, trials=args.trials,
                                         sensitivity=args.sensitivity, variants=variants,
                                         physics_timestep_s=args.physics_timestep,
                                         layout=given, weights=args.weights))
    print(f"report written to {path}")
    return 0


def _view(args: argparse.Namespace) -> int:
    from locoadapt.experiments.view import ViewConfig, record_video, snapshot, view
    from locoadapt.tasks import get_task

    if args.snapshot is not None and args.video is not None:
        raise UserError("--snapshot and --video: choose one (a PNG of the last frame, or an "
                        "MP4 of the rollout)")
    _out_file(args.snapshot, "--snapshot", ".png")
    _out_file(args.video, "--video", ".mp4")
    _check_frequency(args.frequency, False)
    robot = _robot(args)
    seconds = args.seconds or (3.0 if args.snapshot is not None else
                               get_task(args.task, robot).duration_s)
    frames = 0.0 if args.video is None else seconds * 30
    _check_sim_budget(f"--seconds {seconds:g}", 1, seconds, budget.RECORD_VIEW_BYTES_PER_TICK, 1,
                      extra_s=frames * budget.SECONDS_PER_FRAME
                      + (seconds if args.video is None and args.snapshot is None else 0))
    weights = None if args.weights is None else _weights(args.weights, robot=robot)
    if args.snapshot is not None:
        cfg = ViewConfig(task=args.task, seconds=args.seconds or 3.0, frequency_hz=args.frequency,
                         robot=args.robot)
        snapshot(cfg, args.snapshot, weights)
        print(f"snapshot written to {args.snapshot}")
        return 0
    cfg = ViewConfig(task=args.task, seconds=args.seconds, frequency_hz=args.frequency,
                     robot=args.robot)
    if args.video is not None:
        record_video(cfg, args.video, weights, progress=True)
        print(f"video written to {args.video}")
        return 0
    view(cfg, weights)
    return 0


def _hardware_fault(run):
    """Run ``run()``; a hardware fault is one line and its own exit status (3)."""
    from locoadapt.hardware.safety import HARDWARE_FAULT_EXIT, HardwareFault

    try:
        return run()
    except HardwareFault as err:
        print(f"locoadapt: hardware fault: {err}", file=sys.stderr)
        return HARDWARE_FAULT_EXIT


def _servo(args: argparse.Namespace) -> int:
    from locoadapt.hardware import cli as hw

    commands = {
        "scan": lambda: hw.servo_scan(args.port, args.baud, args.ids,
                                      all_bauds=args.all_bauds),
        "read": lambda: hw.servo_read(args.port, args.baud, args.calibration),
        "check": lambda: hw.servo_check(args.port, args.baud, args.calibration, args.fix),
        "calibrate": lambda: hw.servo_calibrate(args.port, args.out, args.baud, args.ids),
        "reboot": lambda: hw.servo_reboot(args.port, args.ids, args.baud),
    }
    if args.servo_command == "calibrate":
        _out_file(args.out, "--out", ".json")
    if args.servo_command in ("read", "check") and args.calibration is not None:
        from locoadapt.hardware.calibration import Calibration

        Calibration.load(args.calibration)        # validated before the bus is opened
    return _hardware_fault(commands[args.servo_command])


def _run(args: argparse.Namespace) -> int:
    from locoadapt.experiments.course import ControllerSpec
    from locoadapt.experiments.run_robot import RunConfig, run_robot
    from locoadapt.robots import DEFAULT_ROBOT

    if args.backend != "dynamixel":
        for option, value in (("--port", args.port), ("--calibration", args.calibration),
                              ("--latency-timer-ms", args.latency_timer_ms),
                              ("--max-failed-ticks", args.max_failed_ticks),
                              ("--watchdog-s", args.watchdog_s),
                              ("--baud", args.baud),
                              ("--start-pose", None if args.start_pose == "stand" else 1),
                              ("--fix", args.fix or None)):
            if value is not None:
                raise UserError(f"{option}: only with --backend dynamixel (the {args.backend} "
                                "backend has no bus)")
    if args.backend != "sim" and args.robot != DEFAULT_ROBOT:
        raise UserError(f"--robot {args.robot}: only with --backend sim (the {args.backend} "
                        "backend drives MORF's servos)")
    if args.backend == "sim" and args.no_sit:
        raise UserError("--no-sit: only with a hardware backend (the sim backend has no "
                        "sit-down)")
    _out_file(args.log, "--log", ".csv")
    _check_frequency(args.frequency, True, "; the controller runs the DIL in both modes")
    realtime = args.realtime or args.backend != "sim"
    ticks_s = args.seconds + (0 if args.backend == "sim" else 2.0)
    _check_sim_budget(f"--seconds {args.seconds:g}", 1, ticks_s, budget.RUN_LOG_BYTES_PER_TICK,
                      1, extra_s=ticks_s if realtime else 0.0)
    cfg = RunConfig(backend=args.backend,
                    controller=ControllerSpec(args.controller == "dil", args.frequency),
                    seconds=args.seconds, port=args.port,
                    baud=1_000_000 if args.baud is None else args.baud,
                    calibration=args.calibration, latency_timer_ms=args.latency_timer_ms,
                    realtime=args.realtime, log=args.log, sit=not args.no_sit,
                    start_pose=args.start_pose, fix=args.fix,
                    body_pose_file=args.body_pose_file, max_failed_ticks=args.max_failed_ticks,
                    **({} if args.watchdog_s is None else {"watchdog_s": args.watchdog_s}))
    weights = _weights(args.weights, robot=_robot(args))
    summary = _hardware_fault(lambda: run_robot(cfg, weights))
    if isinstance(summary, int):
        return summary
    for k, v in summary.items():
        print(f"{k}: {_human(v)}")
    print(f"log written to {args.log}" if args.log is not None else
          "nothing was saved: --log FILE.csv keeps the run's log (every tick's commands, "
          "angles, frequency and body pose)")
    timing = summary.get("timing")
    if timing and timing["warning"]:
        print(f"locoadapt: warning: {timing['late_ticks']} of {timing['ticks']} ticks were "
              f"late by more than half a tick (p99 {timing['lateness_p99_ms']:g} ms, max "
              f"{timing['lateness_max_ms']:g} ms, {timing['skipped_ticks']} skipped): the "
              f"computer cannot keep 60 Hz (see docs/real_robot.md, Loop timing)",
              file=sys.stderr)
    if "fault" in summary:
        from locoadapt.hardware.safety import HARDWARE_FAULT_EXIT

        print(f"locoadapt: hardware fault: {summary['fault']}; torque is off",
              file=sys.stderr)
        return HARDWARE_FAULT_EXIT
    return 0 if summary["safe_state"] == "ok" else 1


def _human(value: Any) -> str:
    """A summary value as a person reads it: floats to 4 significant digits, a dict as
    ``key value, ...`` (the unit is in each key's name), lists comma-separated."""
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_human(v)}" for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return ", ".join(_human(v) for v in value)
    return str(value)


def _replay(args: argparse.Namespace) -> int:
    from locoadapt.replay import replay

    _out_file(args.out, "--out", ".html")
    path = replay(args.run_dir, args.out, args.trial, args.robot)
    print(f"replay written to {path} (open it in a browser; it needs no server or network)")
    return 0


def _emulate(args: argparse.Namespace) -> int:
    from locoadapt.hardware.cli import emulate

    return emulate(args.mode, args.ids, baud=args.baud, time_scale=args.time_scale,
                   wire_timing=args.wire_timing, drop=args.drop, corrupt=args.corrupt,
                   delay_ms=args.delay_ms, fault_ids=args.fault_ids, silent=args.silent,
                   hw_errors=args.hw_error, seed=args.seed,
                   return_delay_time=args.return_delay_time, transport=args.transport,
                   pose_file=None if args.pose_file is None else str(args.pose_file))


def _physics_study(args: argparse.Namespace) -> int:
    from locoadapt.experiments import physics_study

    out = _out_dir(args.out, "OUT")
    if args.report_only:
        with _reading("OUT"):
            from locoadapt.io import read_input

            read_input(out / "results.json", "physics-study results")
    with _locked(out, "OUT"):
        try:
            if args.report_only:
                physics_study.report_only(out, args.tolerance, args.climb_slack)
            else:
                physics_study.run_study(out, quick=args.quick, tolerance=args.tolerance,
                                        climb_slack=args.climb_slack)
        except KeyboardInterrupt:
            raise Interrupted(f"the study's outputs in {out} (results.json, results.md, the "
                              "plot, log.txt) are written only when it finishes; none of "
                              "this run's is there") from None
    return 0


def _convergence_study(args: argparse.Namespace) -> int:
    from locoadapt.experiments import convergence

    out = _out_dir(args.out, "OUT")
    if len(set(args.timesteps)) < 2:
        raise UserError("--timesteps: expected at least two different timesteps")
    if args.rollouts < 2:
        raise UserError("--rollouts: expected at least 2 (a noise floor needs a spread)")
    if not args.seconds > 1.5:
        raise UserError("--seconds: expected more than 1.5 (metrics start at 1.3 s)")
    if args.dil_trials and not args.dil_seconds > 60.0:
        raise UserError("--dil-seconds: expected more than 60 (the DIL rises for about "
                        "100 s; its settled frequency is the mean of the last 30 s)")
    weights = _weights(args.weights)
    cfg = convergence.ConvergenceConfig(
        timesteps_s=tuple(sorted(set(args.timesteps), reverse=True)),
        frequencies_hz=args.frequencies, rollouts=args.rollouts, seconds=args.seconds,
        seed=args.seed, threads=args.threads, dil_trials=args.dil_trials,
        dil_seconds=args.dil_seconds, cycles=args.cycles, variants=tuple(args.variant))
    with _locked(out):
        result = convergence.run_study(cfg, weights)
        convergence.write_study(out, result)
    print(convergence.render_table(result))
    if "adoption" in result:
        print(convergence.render_adoption(result["adoption"]))
    print(f"outputs in {out}")
    return 0


def _cot_frequency(args: argparse.Namespace) -> int:
    from locoadapt.experiments import cot_frequency

    out = _out_dir(args.out, "OUT")
    if args.dil_trials and not args.dil_seconds > 30.0:
        raise UserError("--dil-seconds: expected more than 30 (the settled window)")
    weights = _weights(args.weights, robot=_robot(args))
    kw = {} if args.frequencies is None else {"frequencies_hz": args.frequencies}
    if args.course_frequencies is not None:
        if not args.course_trials:
            raise UserError("--course-frequencies: only with --course-trials N")
        kw["course_frequencies_hz"] = tuple(args.course_frequencies)
    cfg = cot_frequency.CotFrequencyConfig(
        rollouts=args.rollouts, seconds=args.seconds, dil_trials=args.dil_trials,
        dil_seconds=args.dil_seconds, seed=args.seed, threads=args.threads,
        physics_timestep_s=args.physics_timestep, course_trials=args.course_trials, **kw)
    with _locked(out):
        result = cot_frequency.run(cfg, weights)
        cot_frequency.write(out, result)
    print(cot_frequency.render(result))
    print(f"outputs in {out}")
    return 0


def _servo_delay(args: argparse.Namespace) -> int:
    from locoadapt.experiments import delay

    out = _out_dir(args.out, "OUT")
    with _locked(out):
        result = delay.measure(_robot(args),
                               delay.DelayConfig(physics_timestep_s=args.physics_timestep))
        delay.write(out, result)
    print(delay.render(result))
    print(f"outputs in {out}")
    return 0


def _robots(args: argparse.Namespace) -> int:
    from locoadapt.robots import DEFAULT_ROBOT
    from locoadapt.robots.listing import robots_table

    print(robots_table())
    print(f"(--robot NAME on the commands; default {DEFAULT_ROBOT})")
    return 0


def _print_rows(rows, out: Path) -> int:
    import json

    from locoadapt.experiments.future_work import json_rows

    for row in json_rows(rows):
        print(json.dumps(row))
    print(f"outputs in {out}")
    return 0


def _study_rise(args: argparse.Namespace) -> int:
    from locoadapt.experiments import future_work as fw

    if not args.seconds > fw.SETTLED_WINDOW_S + 1.0:
        raise UserError(f"--seconds: expected more than {fw.SETTLED_WINDOW_S + 1:g} s, "
                        f"got {args.seconds:g}")
    out = _out_dir(args.out)
    with _locked(out):
        rows = fw.rise_study(out, args.seconds, args.trials, args.threads,
                             boost_gains=args.boost_gains)
    return _print_rows(rows, out)


def _study_learning(args: argparse.Namespace) -> int:
    from locoadapt.experiments import future_work as fw

    out = _out_dir(args.out or Path("runs") / f"fw-learn-{args.task}")
    variants = fw.parse_variants(args.variants)
    bases = fw.variant_bases(args.base, variants)
    for base in {b for b in bases.values() if b is not None}:
        _weights(base)
    with _locked(out):
        rows = fw.learning_study(out, args.task, args.runs, args.iterations, args.rollouts,
                                 args.seed, args.base, args.threads, variants=variants,
                                 evaluate=not args.no_eval)
    return _print_rows(rows, out)


def _study_course(args: argparse.Namespace) -> int:
    from locoadapt.experiments import adaptive_course as ac
    from locoadapt.sim.randomize import VARIATIONS
    from locoadapt.tasks import get_task
    from locoadapt.tasks.course import NAMED_COURSES, CourseLayout

    name = args.course if args.layout is None else args.layout.stem
    out = _out_dir(args.out or Path("runs") / f"fw-course-{name}")
    budget.check_threads(args.threads)
    weights = _weights(args.weights, modules=get_task("course").uses_modules)
    with _reading("--layout"):
        layout = (NAMED_COURSES[args.course]() if args.layout is None
                  else CourseLayout.load(args.layout))
    variation = VARIATIONS[args.variation]
    if args.fixed_from is not None:
        ac.fixed_from_reproduce(args.fixed_from, args.trials, args.seed, layout, variation,
                                weights)
    runs = len(ac.ADAPTIVE_CONTROLLERS) + (0 if args.fixed_from else 2)
    _check_sim_budget(f"--trials {args.trials}", args.trials, layout.max_time_s,
                      budget.RECORD_COURSE_BYTES_PER_TICK, args.threads, batches=runs,
                      kept=1, hint="one controller at a time")
    with _locked(out):
        result = ac.course_study(out, weights, layout, args.trials, args.seed, variation,
                                 args.threads, args.fixed_from, course_name=name)
    print((out / "course.md").read_text())
    print(f"outputs in {out} ({len(result['controllers'])} adaptive controllers)")
    return 0


def _study_combine(args: argparse.Namespace) -> int:
    from locoadapt.experiments import future_work as fw

    out = _out_dir(args.out)
    fw.combinable(args.walk, args.modules)
    with _locked(out):
        made = fw.combine_study(args.walk, args.modules, out)
    for name, path in made.items():
        print(f"{name}: {path}")
    print(f"outputs in {out}")
    return 0


def _study_robots(args: argparse.Namespace) -> int:
    from locoadapt.experiments import robots_study as rs

    out = _out_dir(args.out)
    names = () if args.robots is None else tuple(n.strip() for n in args.robots.split(","))
    cfg = rs.RobotsStudyConfig(robots=names, trials=args.trials, seconds=args.seconds,
                               settled_window_s=args.window_s, seed=args.seed,
                               threads=args.threads)
    rs.compared_robots(cfg)
    with _locked(out):
        result = rs.run(cfg)
        rs.write(out, result)
    print(rs.render(result))
    print(f"outputs in {out}")
    return 0


def _study_modules(args: argparse.Namespace) -> int:
    from locoadapt.experiments import module_switch as ms
    from locoadapt.tasks import get_module

    out = _out_dir(args.out)
    cfg = ms.ModuleSwitchConfig(trials=args.trials, seconds=args.seconds,
                                switch_s=args.switch_s, seed=args.seed, threads=args.threads,
                                robot=args.robot)
    weights = _weights(args.weights, modules=(get_module(cfg.kept), get_module(cfg.switched)),
                       robot=_robot(args))
    with _locked(out):
        result = ms.run(cfg, weights)
        ms.write(out, result)
    print(ms.render(result))
    print(f"outputs in {out}")
    return 0


_STUDIES = {"rise": _study_rise, "learning": _study_learning, "course": _study_course,
            "combine": _study_combine, "robots": _study_robots, "modules": _study_modules}
"""``locoadapt study NAME``: the future-work studies (issue 18)."""


def _study(args: argparse.Namespace) -> int:
    return _STUDIES[args.study](args)


def _bench(args: argparse.Namespace) -> int:
    import runpy

    script = Path(__file__).resolve().parents[2] / "benchmarks" / "run_all.py"
    if not script.exists():
        raise UserError("benchmarks/ not found: run `locoadapt bench` from a source checkout")
    sys.argv = [str(script)]
    os.chdir(script.parents[1])
    runpy.run_path(str(script), run_name="__main__")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from locoadapt.experiments.sweep import (
        SweepSpec,
        check_sweep,
        load_sweep_file,
        parse_cli_params,
        run_sweep,
        with_cli,
    )
    from locoadapt.parallel import make_backend

    with _reading("FILE"):
        spec = load_sweep_file(args.file) if args.file else SweepSpec(kind=args.kind or "course")
    if args.kind is not None and args.kind != spec.kind:
        raise UserError(f"--kind {args.kind}: the sweep file {args.file} is a {spec.kind} sweep")
    spec = with_cli(spec, parse_cli_params(args.param, spec.kind), trials=args.trials,
                    layout=None if args.layout is None else str(args.layout),
                    weights=args.weights, task=args.task, robot=args.robot)
    out = _out_dir(args.out)
    budget.check_threads(args.threads)
    if args.workers > budget.MAX_THREADS:
        raise UserError(f"--workers {args.workers}: expected 0 (one per core) to "
                        f"{budget.MAX_THREADS}")
    if args.resume and not (out / "sweep.json").exists():
        raise UserError(f"--resume: {out} holds no sweep to resume (no sweep.json); leave out "
                        "--resume to start one there")
    if spec.layout is not None:
        with _reading("--layout"):
            from locoadapt.tasks.course import CourseLayout

            CourseLayout.load(Path(spec.layout))
    if spec.weights is not None:
        from locoadapt.tasks import get_task

        modules = () if spec.kind == "learn" else get_task(
            "course" if spec.kind == "course" else spec.task or "walk").uses_modules
        _weights(spec.weights, modules=modules)
    check_sweep(spec, workers=args.workers or (os.cpu_count() or 1), threads=args.threads)
    with _locked(out):
        backend = make_backend("ray" if args.ray else args.backend, ray_address=args.ray,
                               workers=args.workers, threads=args.threads,
                               actors_per_node=args.actors_per_node)
        try:
            res = run_sweep(spec, out, backend, resume=args.resume, plots=not args.no_plots)
        finally:
            backend.close()
    total = res.ran + res.resumed
    print(f"{total} configurations ({res.resumed} from before), {res.failed} with failed "
          f"trials, in {res.wall_s:.1f} s on {backend.name}")
    print(f"outputs in {out}: results.csv, summary.csv" + ("" if args.no_plots else ", plots/"))
    return 1 if total and res.failed == total else 0


COMMANDS = {"demo": _demo, "learn": _learn, "evaluate": _evaluate, "course": _course,
            "reproduce": _reproduce, "view": _view, "servo": _servo, "run": _run,
            "emulate": _emulate, "physics-study": _physics_study, "bench": _bench,
            "robots": _robots,
            "convergence-study": _convergence_study, "cot-frequency": _cot_frequency,
            "servo-delay": _servo_delay, "sweep": _sweep, "replay": _replay, "study": _study}


if __name__ == "__main__":
    entry()
