"""``locoadapt`` command line. Bad input gets one clear line on stderr and exit status 2.

This is the only module that touches argparse: each command turns its options into the
typed configuration of an experiment and calls it.
"""

from __future__ import annotations

import signal

_EARLY_INTERRUPTS: list[int] = []
_EARLY_HOLD = __name__ == "__main__" and signal.getsignal(signal.SIGINT) is \
    signal.default_int_handler
if _EARLY_HOLD:     # python -m locoadapt.cli: hold Ctrl-C from the first line (see main)
    signal.signal(signal.SIGINT, lambda signum, frame: _EARLY_INTERRUPTS.append(signum))

import argparse  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from locoadapt import budget  # noqa: E402
from locoadapt.errors import Interrupted, UserError  # noqa: E402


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


def _file_path(text: str) -> Path:
    """An output file name (a trailing slash names a folder: refused here, since a Path
    drops it)."""
    if not text or text.endswith(("/", os.sep)):
        raise argparse.ArgumentTypeError(f"expected a file name, got a folder path {text!r}")
    return Path(text)


def _fraction(text: str) -> float:
    v = _positive_float(text)
    if v > 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1], got {text}")
    return v


def build_parser() -> argparse.ArgumentParser:
    from locoadapt.sim.randomize import VARIATIONS
    from locoadapt.tasks import TASKS, learnable_tasks

    p = _Parser(prog="locoadapt", description=(
        "Adaptive CPG-based locomotion of the MORF hexapod in MuJoCo: CPG-RBF motor patterns "
        "learned with PI^BB, CPG frequency adapted online by the Dual Integral Learner "
        "(Thor, Strohmer & Manoonpong 2021)."))
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    d = sub.add_parser("demo", help="combined controller with DIL on the course (shipped weights)")
    d.add_argument("--out", type=Path, default=Path("runs/demo"))
    d.add_argument("--video", type=_file_path, default=None,
                   help="also write an MP4 of the trial")
    d.add_argument("--seed", type=_non_negative_int, default=0)

    task_names = sorted(learnable_tasks())
    lr = sub.add_parser("learn", help=f"learn a motor pattern with PI^BB ({', '.join(task_names)})")
    lr.add_argument("task", choices=task_names, metavar="TASK",
                    help=f"one of {', '.join(task_names)}")
    lr.add_argument("--iterations", type=_positive_int, default=100)
    lr.add_argument("--rollouts", type=_positive_int, default=8)
    lr.add_argument("--runs", type=_positive_int, default=5)
    lr.add_argument("--seed", type=_non_negative_int, default=0)
    lr.add_argument("--threads", type=_non_negative_int, default=0, help="0 = all cores")
    lr.add_argument("--base", type=str, default=None,
                    help="weights file/dir of the frozen base (module tasks); default shipped")
    lr.add_argument("--out", type=Path, default=None, help="default runs/learn-TASK")
    lr.add_argument("--resume", action="store_true", help="continue the run in --out")
    lr.add_argument("--no-eval", action="store_true", help="skip the evaluation afterwards")
    lr.add_argument("--backend", choices=["local", "ray"], default="local",
                    help="where the rollouts run (ray: extra locoadapt[ray]; same weights)")
    lr.add_argument("--ray", metavar="ADDRESS", default=None,
                    help="Ray runtime: auto (this machine) or a cluster address, e.g. "
                    "HOST:6379; implies --backend ray")

    ev = sub.add_parser("evaluate", help="10 seeded rollouts of learned weights, +- modules")
    ev.add_argument("task", choices=task_names, metavar="TASK")
    ev.add_argument("--weights", type=str, default=None, help="weights file/dir; default shipped")
    ev.add_argument("--rollouts", type=_positive_int, default=10)
    ev.add_argument("--seed", type=_non_negative_int, default=0)
    ev.add_argument("--threads", type=_non_negative_int, default=0)
    ev.add_argument("--variation", choices=sorted(VARIATIONS), default="default",
                    help="trial-to-trial variation of friction, servos, mass, start pose")
    ev.add_argument("--out", type=Path, default=None)

    co = sub.add_parser("course", help="the combined controller on the course (Fig. 3/4)")
    co.add_argument("--controller", choices=["dil", "fixed"], default="dil")
    co.add_argument("--frequency", type=_positive_float, default=0.30, help="Hz (fixed mode)")
    co.add_argument("--trials", type=_positive_int, default=10)
    co.add_argument("--seed", type=_non_negative_int, default=0)
    co.add_argument("--weights", type=str, default=None)
    co.add_argument("--motor-performance", type=_fraction, default=None,
                    help="motor performance in the slow zone (default: the layout's, 0.7)")
    co.add_argument("--layout", type=Path, default=None, help="course layout JSON file")
    co.add_argument("--write-layout", type=_file_path, default=None, metavar="FILE",
                    help="write the default layout (to edit into a variant) and exit")
    co.add_argument("--step-height", type=_positive_float, default=None,
                    help="height of each of the three steps (m; the default layout's 0.04)")
    co.add_argument("--step-width", type=_positive_float, default=None,
                    help="width of the steps across the path (m; the default layout's 1.6)")
    co.add_argument("--variation", choices=sorted(VARIATIONS), default="default",
                    help="trial-to-trial variation of friction, servos, mass, start pose")
    co.add_argument("--out", type=Path, default=Path("runs/course"))
    co.add_argument("--video", type=_file_path, default=None)
    co.add_argument("--threads", type=_non_negative_int, default=0)

    rp = sub.add_parser("reproduce", help="the whole paper in one command (report.md)")
    rp.add_argument("--quick", action="store_true", help="small version for CI (< 3 min)")
    rp.add_argument("--learn", action="store_true", help="relearn the weights first")
    rp.add_argument("--variation", choices=sorted(VARIATIONS), default="default",
                    help="trial-to-trial variation of friction, servos, mass, start pose")
    rp.add_argument("--seed", type=_non_negative_int, default=0, help="seed of the trials")
    rp.add_argument("--out", type=Path, default=Path("runs/reproduce"))
    rp.add_argument("--threads", type=_non_negative_int, default=0)

    vw = sub.add_parser("view", help="interactive MuJoCo viewer of a task (needs a display)")
    vw.add_argument("task", choices=sorted(TASKS), metavar="TASK")
    vw.add_argument("--video", type=_file_path, default=None,
                    help="render an MP4 headless instead")
    vw.add_argument("--weights", type=str, default=None)
    vw.add_argument("--frequency", type=_positive_float, default=0.30)
    vw.add_argument("--seconds", type=_positive_float, default=None,
                    help="length of the video / snapshot rollout (default: the task's)")
    vw.add_argument("--snapshot", type=_file_path, default=None,
                    help="write one PNG of the robot after --seconds (default 3 s) instead")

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

    em = sub.add_parser("emulate", help="an emulated Dynamixel bus on a pseudo-terminal")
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
    em.add_argument("--return-delay-time", type=_non_negative_int, default=0,
                    help="Return Delay Time(9) of every servo (2 us units; factory 250)")

    ps = sub.add_parser("physics-study", help="physics settings: speed against fidelity "
                        "(measured: about 12 min)")
    ps.add_argument("out", type=Path, help="output folder (results.json, results.md, plot)")
    ps.add_argument("--quick", action="store_true", help="three settings, short runs (< 1 min)")
    ps.add_argument("--tolerance", type=_positive_float, default=0.05,
                    help="allowed relative deviation of every fidelity figure")
    ps.add_argument("--climb-slack", type=_non_negative_int, default=0,
                    help="climb rollouts (of 10) a setting may differ by")
    ps.add_argument("--report-only", action="store_true",
                    help="rewrite the report of OUT/results.json without simulating")

    _add_sweep_parser(sub)
    sub.add_parser("bench", help="run the benchmarks (controller tick, simulation throughput)")
    return p


def _add_sweep_parser(sub) -> None:
    sw = sub.add_parser("sweep", help="many configurations of course trials, evaluation "
                        "rollouts or learning runs (local or Ray)")
    sw.add_argument("file", type=Path, nargs="?", default=None,
                    help="sweep file (.toml or .json); see README, section Sweeps")
    sw.add_argument("--kind", choices=["course", "evaluate", "learn"], default=None,
                    help="what a configuration runs (default: the file's, else course)")
    sw.add_argument("--param", action="append", default=[], metavar="NAME=V1,V2,...",
                    help="values of a parameter (the grid is every combination), e.g. "
                    "frequency_hz=0.3,0.6,1.0; repeatable")
    sw.add_argument("--trials", type=_positive_int, default=None,
                    help="trials per configuration (course trials, evaluation rollouts, "
                    "learning runs; default the file's, else 4)")
    sw.add_argument("--layout", type=Path, default=None, help="course layout JSON file")
    sw.add_argument("--weights", type=str, default=None,
                    help="weights file/dir (default shipped; learn: the frozen base)")
    sw.add_argument("--task", default=None, help="evaluate / learn: the task (default walk)")
    sw.add_argument("--out", type=Path, default=Path("runs/sweep"))
    sw.add_argument("--resume", action="store_true", help="continue the sweep in --out")
    sw.add_argument("--backend", choices=["local", "ray"], default="local")
    sw.add_argument("--ray", metavar="ADDRESS", default=None,
                    help="Ray runtime: auto (this machine) or a cluster address, e.g. "
                    "HOST:6379; implies --backend ray")
    sw.add_argument("--workers", type=_non_negative_int, default=0,
                    help="local: configurations side by side (0 = one per core)")
    sw.add_argument("--threads", type=_non_negative_int, default=0,
                    help="local: threads per worker (0 = the cores shared out)")
    sw.add_argument("--actors-per-node", type=_positive_int, default=1,
                    help="ray: worker actors per node (they share the node's CPUs)")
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


def main(argv: list[str] | None = None) -> int:
    """Run one command. Exit status: 0 done, 1 the run itself failed (e.g. every trial
    went unstable), 2 bad input (one line on stderr), 130 interrupted by Ctrl-C (one line
    on stderr saying what was kept)."""
    try:
        if _EARLY_HOLD:         # the hold from the module's first line ends here
            signal.signal(signal.SIGINT, signal.default_int_handler)
        if _EARLY_INTERRUPTS:
            raise KeyboardInterrupt
        from locoadapt.io import deferred_interrupts

        with deferred_interrupts():     # Ctrl-C while MuJoCo's extensions initialise breaks
            parser = build_parser()     # their import: held back until they are loaded
        args = parser.parse_args(argv)
        _quiet_mujoco()
        return COMMANDS[args.command](args)
    except UserError as err:
        print(f"locoadapt: error: {err}", file=sys.stderr)
        return 2
    except Interrupted as err:
        _ignore_further_interrupts()
        print(f"locoadapt: interrupted (Ctrl-C): {err}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        return _interrupted()
    except ImportError as err:          # an extension whose import Ctrl-C broke
        if not _caused_by_interrupt(err):
            raise
        return _interrupted()


def _interrupted() -> int:
    _ignore_further_interrupts()
    print("locoadapt: interrupted (Ctrl-C); every file written so far is complete, none "
          "was left half-written", file=sys.stderr)
    return 130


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
    the process exits with 130 even where the KeyboardInterrupt passed through a C
    extension that leaves CPython's "unhandled KeyboardInterrupt" mark (which would make
    the interpreter kill itself with SIGINT at exit, status -2): the exit handlers run
    and the streams are flushed first."""
    code = main()
    if code == 130:
        import atexit

        atexit._run_exitfuncs()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(130)
    raise SystemExit(code)


def _ignore_further_interrupts() -> None:
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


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


def _locked(out: Path | None):
    """The output folder's lock (a no-op context without a folder)."""
    import contextlib

    from locoadapt.paths import OutputLock

    return contextlib.nullcontext() if out is None else OutputLock(out)


def _check_frequency(frequency_hz: float, with_dil: bool, what: str = "") -> None:
    """``--frequency``: the SO(2) CPG needs 0 < phi < pi rad/tick, i.e. below half the
    control rate; a controller that runs the DIL (adapting, or observing the error) also
    needs phi in the DIL's [phi_min, phi_max]."""
    from locoadapt.control.cpg import phi_to_hz
    from locoadapt.robots.morf import MORF

    rate = MORF.control_rate_hz
    if with_dil:
        lo, hi = float(phi_to_hz(MORF.dil.phi_min, rate)), float(phi_to_hz(MORF.dil.phi_max,
                                                                              rate))
        if not lo <= frequency_hz <= hi:
            raise UserError(
                f"--frequency {frequency_hz:g}: expected {lo:.4g} to {hi:.4g} Hz (the DIL's "
                f"phi bounds {MORF.dil.phi_min:g} to {MORF.dil.phi_max:.4g} rad/tick at "
                f"{rate:g} Hz control{what})")
    elif not frequency_hz < rate / 2:
        raise UserError(f"--frequency {frequency_hz:g}: expected a frequency above 0 and below "
                        f"{rate / 2:g} Hz (the SO(2) CPG needs 0 < phi < pi rad/tick at "
                        f"{rate:g} Hz control)")


def _check_sim_budget(options: str, n_sims: int, seconds: float, record_bytes: float,
                      threads: int = 0, batches: float = 1, kept: float = 1,
                      extra_bytes: float = 0.0, extra_s: float = 0.0, hint: str = "") -> None:
    from locoadapt.robots.morf import MORF

    budget.check_threads(threads)
    est = budget.simulation(n_sims, seconds * MORF.control_rate_hz, record_bytes, threads,
                            batches, kept)
    budget.check(options, budget.Estimate(est.bytes + extra_bytes, est.seconds + extra_s), hint)


def _weights(spec: str | None):
    from locoadapt.learn.weights import load_shipped, load_weights

    return load_shipped() if spec is None else load_weights(spec)


def _learn(args: argparse.Namespace) -> int:
    from rich.console import Console

    from locoadapt.experiments.evaluate import EvaluateConfig, evaluate
    from locoadapt.experiments.learn import LearnConfig, run_learning
    from locoadapt.learn.checkpoint import CHECKPOINT_NAME, has_checkpoint
    from locoadapt.tasks import get_task

    out = _out_dir(args.out or Path("runs") / f"learn-{args.task}")
    task = get_task(args.task)
    if args.base is not None and task.learns is None:
        raise UserError(f"--base: only for module tasks (steer, climb); {args.task} learns the "
                        "base pattern itself")
    if args.base is not None:
        _weights(args.base)         # a bad base file: its one line now, not after a lock
    if args.resume and not has_checkpoint(out):
        raise UserError(f"--resume: {out} holds no learning run to resume (no "
                        f"{CHECKPOINT_NAME}); leave out --resume to start one there")
    sims = args.runs * args.rollouts
    _check_sim_budget(f"--runs {args.runs} x --rollouts {args.rollouts} x --iterations "
                      f"{args.iterations}", sims, task.duration_s, budget.RECORD_ALL_BYTES_PER_TICK,
                      args.threads, batches=args.iterations,
                      extra_bytes=args.runs * args.iterations * budget.LEARN_ROW_BYTES)
    cfg = LearnConfig(task=args.task, iterations=args.iterations, rollouts=args.rollouts,
                      runs=args.runs, seed=args.seed, base=args.base)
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
                                  f"{out / 'evaluation'}") from None
            _print_eval(console, rep)
            _warn_unstable_rollouts(rep)
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from rich.console import Console

    from locoadapt.experiments.evaluate import EvaluateConfig, evaluate
    from locoadapt.sim.randomize import VARIATIONS
    from locoadapt.tasks import get_task

    out = _out_dir(args.out)
    task = get_task(args.task)
    runs = 1 + len(task.uses_modules)
    _check_sim_budget(f"--rollouts {args.rollouts}", args.rollouts, task.duration_s,
                      budget.RECORD_ALL_BYTES_PER_TICK, args.threads, batches=runs, kept=runs)
    weights = _weights(args.weights)
    cfg = EvaluateConfig(task=args.task, rollouts=args.rollouts, seed=args.seed,
                         threads=args.threads, variation=VARIATIONS[args.variation])
    with _locked(out):
        rep = evaluate(cfg, weights, out)
    _print_eval(Console(), rep)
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
            "heading_error_last5s_rad", "on_plate", "fell"]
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
    from locoadapt.experiments.course import (
        ControllerSpec,
        CourseConfig,
        print_summary,
        summarize,
        write_outputs,
    )
    from locoadapt.io import json_text, write_text_atomic
    from locoadapt.sim.randomize import VARIATIONS
    from locoadapt.tasks.course import CourseLayout, default_course

    if args.write_layout is not None:
        if args.video is not None:
            raise UserError("--video: --write-layout only writes the layout and runs nothing")
        _out_file(args.write_layout, "--write-layout")
    else:
        _out_dir(args.out)
        _out_file(args.video, "--video", ".mp4")
        _check_frequency(args.frequency, True, "; the course runs the DIL with either "
                         "--controller, adapting or observing")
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
    weights = _weights(args.weights)
    controller = ControllerSpec(adaptive=args.controller == "dil", frequency_hz=args.frequency)
    cfg = CourseConfig(controller=controller, trials=args.trials, seed=args.seed,
                       motor_performance=args.motor_performance,
                       variation=VARIATIONS[args.variation], threads=args.threads)
    if controller.adaptive and args.frequency != 0.30:
        print("note: --frequency sets the DIL's start frequency")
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
    from locoadapt.learn.weights import load_shipped, shipped_weights_dir
    from locoadapt.tasks.course import default_course

    _out_dir(args.out)
    _out_file(args.video, "--video", ".mp4")
    print(f"demo: DIL controller on the course, shipped weights from {shipped_weights_dir()}")
    cfg = CourseConfig(controller=DIL, trials=1, seed=args.seed)
    with _locked(args.out):
        try:
            run = _run_course_with_video(cfg, load_shipped(), default_course(), args.video)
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
    from locoadapt.experiments.reproduce import ReproduceConfig, reproduce
    from locoadapt.sim.randomize import VARIATIONS

    with _locked(args.out):
        path = reproduce(ReproduceConfig(out=args.out, quick=args.quick, learn=args.learn,
                                         variation=VARIATIONS[args.variation], seed=args.seed,
                                         threads=args.threads))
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
    seconds = args.seconds or (3.0 if args.snapshot is not None else
                               get_task(args.task).duration_s)
    frames = 0.0 if args.video is None else seconds * 30
    _check_sim_budget(f"--seconds {seconds:g}", 1, seconds, budget.RECORD_VIEW_BYTES_PER_TICK, 1,
                      extra_s=frames * budget.SECONDS_PER_FRAME
                      + (seconds if args.video is None and args.snapshot is None else 0))
    weights = None if args.weights is None else _weights(args.weights)
    if args.snapshot is not None:
        cfg = ViewConfig(task=args.task, seconds=args.seconds or 3.0, frequency_hz=args.frequency)
        snapshot(cfg, args.snapshot, weights)
        print(f"snapshot written to {args.snapshot}")
        return 0
    cfg = ViewConfig(task=args.task, seconds=args.seconds, frequency_hz=args.frequency)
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

    if args.backend != "dynamixel":
        for option, value in (("--port", args.port), ("--calibration", args.calibration),
                              ("--latency-timer-ms", args.latency_timer_ms),
                              ("--baud", args.baud),
                              ("--start-pose", None if args.start_pose == "stand" else 1),
                              ("--fix", args.fix or None)):
            if value is not None:
                raise UserError(f"{option}: only with --backend dynamixel (the {args.backend} "
                                "backend has no bus)")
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
                    start_pose=args.start_pose, fix=args.fix)
    summary = _hardware_fault(lambda: run_robot(cfg, _weights(args.weights)))
    if isinstance(summary, int):
        return summary
    for k, v in summary.items():
        print(f"{k}: {v}")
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


def _emulate(args: argparse.Namespace) -> int:
    from locoadapt.hardware.cli import emulate

    return emulate(args.mode, args.ids, baud=args.baud, time_scale=args.time_scale,
                   wire_timing=args.wire_timing, drop=args.drop, corrupt=args.corrupt,
                   delay_ms=args.delay_ms, fault_ids=args.fault_ids, silent=args.silent,
                   hw_errors=args.hw_error, seed=args.seed,
                   return_delay_time=args.return_delay_time)


def _physics_study(args: argparse.Namespace) -> int:
    from locoadapt.experiments import physics_study

    if args.report_only:
        physics_study.report_only(args.out, args.tolerance, args.climb_slack)
    else:
        physics_study.run_study(args.out, quick=args.quick, tolerance=args.tolerance,
                                climb_slack=args.climb_slack)
    return 0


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
        load_sweep_file,
        parse_cli_params,
        run_sweep,
        with_cli,
    )
    from locoadapt.parallel import make_backend

    spec = load_sweep_file(args.file) if args.file else SweepSpec(kind=args.kind or "course")
    if args.kind is not None and args.kind != spec.kind:
        raise UserError(f"--kind {args.kind}: the sweep file {args.file} is a {spec.kind} sweep")
    spec = with_cli(spec, parse_cli_params(args.param, spec.kind), trials=args.trials,
                    layout=None if args.layout is None else str(args.layout),
                    weights=args.weights, task=args.task)
    out = _out_dir(args.out)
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
            "sweep": _sweep}


if __name__ == "__main__":
    entry()
