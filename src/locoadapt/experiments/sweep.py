"""``locoadapt sweep``: many configurations of course trials, evaluation rollouts or
learning runs, on the ``local`` or ``ray`` back end (:mod:`locoadapt.parallel`).

A sweep (:class:`SweepSpec`, from the command line or a JSON/TOML sweep file) names a
kind, the trials per configuration and parameter values: ``fixed`` ones, a ``grid``
(every combination) and/or a list of ``points`` (each crossed with the grid). Each
configuration's trials run batched in one simulation on one worker; configurations run
side by side. Outputs in ``--out``:

- ``sweep.json``: the sweep (a resumed sweep must match it);
- ``results.jsonl``: the log, one line per finished configuration (all its trials), each
  line appended with one write and fsync'ed: a killed sweep loses at most the line being
  written, which resuming drops and runs again;
- ``results.csv``: the results table, a row per trial (point, trial, status, reason, every
  parameter, every metric), sorted by point and trial, rewritten atomically as
  configurations finish and at the end;
- ``summary.csv``: a row per configuration: its parameters, status (ok / partial /
  failed), the first failure reason, and mean and std over its ok trials of every metric;
- ``timing.csv``: per configuration, the worker that ran it, its attempts and run time;
- ``plots/PARAM.png``: each metric (course: the whole-course ones) against each swept
  parameter, mean +- std over trials, a line per combination of the other swept ones.

Numbers in the CSV files are written with Python's shortest round-trip repr, so a table
read back gives exactly the floats that were computed.
"""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import json
import math
import os
import time
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.errors import Interrupted, UserError, output_error
from locoadapt.experiments.sweep_jobs import (
    FAILED,
    FIXED_COLUMNS,
    OK,
    SweepJob,
    failed_rows,
    run_job,
    run_learning_point,
)
from locoadapt.io import (
    check_json_values,
    load_json,
    read_input,
    save_json_atomic,
    write_text_atomic,
)
from locoadapt.robots import get_robot, robot_names

KINDS = ("course", "evaluate", "learn")
VARIATION_NAMES = ("default", "none")


@dataclass(frozen=True)
class Param:
    """A sweepable parameter: name, value type, the sweep kinds it applies to, its default
    (None: the layout's / the task's), the allowed strings, and a one-line help."""

    name: str
    type: type
    kinds: tuple[str, ...]
    default: Any
    help: str
    choices: tuple[str, ...] = ()


PARAMS: dict[str, Param] = {p.name: p for p in (
    Param("adaptive", bool, ("course",), True,
          "DIL adaptation on (true) or a fixed frequency (false)"),
    Param("frequency_hz", float, KINDS, 0.30,
          "CPG frequency (Hz): the DIL's start or the fixed one; learn: learning frequency"),
    Param("beta", float, ("course",), None,
          "the DIL's error bias robot.dil.beta (rad; default the robot's, 0.02 on MORF)"),
    Param("motor_performance", float, ("course",), None,
          "motor performance in the slow zones (1 nominal; default the layout's)"),
    Param("step_height_m", float, ("course",), None,
          "height of each step of the course (m; default the layout's)"),
    Param("straight_m", float, ("course",), None,
          "length of the default course's first straight (m; default 45)"),
    Param("max_time_s", float, ("course",), None,
          "trial time limit (s; default the layout's)"),
    Param("friction_scale", float, ("course", "evaluate"), 1.0,
          "factor on every geom's sliding friction"),
    Param("friction_variation", float, ("course", "evaluate"), None,
          "half width of the per-trial friction factor (default the variation's)"),
    Param("variation", str, ("course", "evaluate"), "default",
          "trial-to-trial variation of the physical setup", VARIATION_NAMES),
    Param("duration_s", float, ("evaluate",), None,
          "rollout length (s; default the task's)"),
    Param("iterations", int, ("learn",), 100, "PI^BB iterations per run"),
    Param("rollouts", int, ("learn",), 8, "rollouts per iteration and run"),
    Param("seed", int, KINDS, 0, "seed of the configuration's trials / runs"),
)}

FILE_FIELDS = ("kind", "trials", "fixed", "grid", "points", "layout", "weights", "task",
               "robot")


def kind_params(kind: str) -> list[Param]:
    return [p for p in PARAMS.values() if kind in p.kinds]


# ---------------------------------------------------------------------------- the spec
@dataclass(frozen=True)
class SweepSpec:
    """A sweep: ``kind`` (course, evaluate, learn), ``trials`` per configuration (course
    trials, evaluation rollouts, learning runs), ``fixed`` values, a ``grid`` (name ->
    values; every combination), ``points`` (a list of name -> value, each crossed with the
    grid), a course ``layout`` file (None: the default course), a ``weights`` file/dir
    (None: shipped; learn: the frozen base of module tasks), the ``task`` (evaluate,
    learn) and the ``robot`` (a registered name; None: the default robot)."""

    kind: str = "course"
    trials: int = 4
    fixed: Mapping[str, Any] = field(default_factory=dict)
    grid: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    points: Sequence[Mapping[str, Any]] = ()
    layout: str | None = None
    weights: str | None = None
    task: str | None = None
    robot: str | None = None

    def __post_init__(self) -> None:
        validate_spec(self.to_json(), "sweep")

    def param_names(self) -> list[str]:
        """Every parameter of this sweep's kind, in :data:`PARAMS` order."""
        return [p.name for p in kind_params(self.kind)]

    def swept(self) -> list[str]:
        """Parameters that take more than one value over the sweep, in spec order."""
        names = list(self.grid) + [k for p in self.points for k in p]
        values: dict[str, set] = {}
        for point in self.expand():
            for k in names:
                values.setdefault(k, set()).add(repr(point[k]))
        return [k for k in dict.fromkeys(names) if len(values.get(k, ())) > 1]

    def expand(self) -> list[dict[str, Any]]:
        """Every configuration's parameters (defaults, then fixed, point, grid values), in
        order: points outer, grid combinations inner (last grid name fastest). A
        parameter whose default is the robot's (``beta``: its DIL's) gets the robot's."""
        defaults = {p.name: p.default for p in kind_params(self.kind)}
        if "beta" in defaults and defaults["beta"] is None:
            defaults["beta"] = get_robot(self.robot).dil.beta
        names = list(self.grid)
        out = []
        for point in (self.points or [{}]):
            for combo in itertools.product(*(self.grid[k] for k in names)):
                out.append({**defaults, **self.fixed, **point, **dict(zip(names, combo,
                                                                         strict=True))})
        return out

    def to_json(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind, "trials": self.trials,
                             "fixed": dict(self.fixed),
                             "grid": {k: list(v) for k, v in self.grid.items()},
                             "points": [dict(p) for p in self.points]}
        for k in ("layout", "weights", "task", "robot"):
            if getattr(self, k) is not None:
                d[k] = getattr(self, k)
        return d


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, list | tuple):
        return f"a list of {len(value)}"
    if isinstance(value, Mapping):
        return "an object"
    return "null" if value is None else repr(value)


def _finite(value: int | float) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:           # an integer beyond float range
        return False


def _check_value(param: Param, value: Any, source: str, where: str) -> Any:
    """``value`` if it has ``param``'s type (ints are numbers too), else one UserError."""
    ok = False
    if param.type is bool:
        ok = isinstance(value, bool)
        what = "true or false"
    elif param.type is int:
        ok = isinstance(value, int) and not isinstance(value, bool) and _finite(value)
        what = "an integer within the range of a float"
    elif param.type is float:
        ok = (isinstance(value, int | float) and not isinstance(value, bool)
              and _finite(value))
        what = "a finite number"
        value = float(value) if ok else value
    else:
        ok = isinstance(value, str) and (not param.choices or value in param.choices)
        what = f"one of {', '.join(repr(c) for c in param.choices)}" if param.choices \
            else "a string"
    if not ok:
        raise UserError(f"{source}: field '{where}': expected {what}, got {_describe(value)}")
    return value


def validate_spec(d: Mapping[str, Any], source: str) -> SweepSpec | None:
    """Check a sweep's JSON form field by field (one UserError line naming ``source`` and
    the field); returns nothing, raises on the first problem."""
    if not isinstance(d, Mapping):
        raise UserError(f"{source}: expected an object (a table), got {_describe(d)}")
    for k in d:
        if k not in FILE_FIELDS:
            raise UserError(f"{source}: unknown field {k!r} (expected one of "
                            f"{', '.join(FILE_FIELDS)})")
    kind = d.get("kind", "course")
    if kind not in KINDS:
        raise UserError(f"{source}: field 'kind': expected one of {', '.join(KINDS)}, "
                        f"got {_describe(kind)}")
    trials = d.get("trials", 4)
    if not (isinstance(trials, int) and not isinstance(trials, bool) and trials >= 1):
        raise UserError(f"{source}: field 'trials': expected a positive integer, got "
                        f"{_describe(trials)}")
    for k in ("layout", "weights", "task", "robot"):
        if k in d and not isinstance(d[k], str):
            raise UserError(f"{source}: field '{k}': expected a string, got {_describe(d[k])}")
    if "robot" in d and d["robot"] not in robot_names():
        raise UserError(f"{source}: field 'robot': expected one of {', '.join(robot_names())}, "
                        f"got {_describe(d['robot'])}")
    if "layout" in d and kind != "course":
        raise UserError(f"{source}: field 'layout': only course sweeps have a layout")
    if "task" in d:
        if kind == "course":
            raise UserError(f"{source}: field 'task': course sweeps run the course task")
        from locoadapt.tasks import learnable_tasks

        if d["task"] not in learnable_tasks():
            raise UserError(f"{source}: field 'task': expected one of "
                            f"{', '.join(learnable_tasks())}, got {_describe(d['task'])}")
    allowed = {p.name: p for p in kind_params(kind)}

    def param(name: str, where: str) -> Param:
        if name not in allowed:
            raise UserError(f"{source}: field '{where}': unknown parameter for {kind} sweeps "
                            f"(expected one of {', '.join(allowed)})")
        return allowed[name]

    seen: dict[str, str] = {}

    def claim(name: str, section: str) -> None:
        if seen.setdefault(name, section) != section:
            raise UserError(f"{source}: field '{section}.{name}': {name} is also set in "
                            f"'{seen[name]}'")

    fixed = d.get("fixed", {})
    if not isinstance(fixed, Mapping):
        raise UserError(f"{source}: field 'fixed': expected an object, got {_describe(fixed)}")
    for name, value in fixed.items():
        _check_value(param(name, f"fixed.{name}"), value, source, f"fixed.{name}")
        claim(name, "fixed")
    grid = d.get("grid", {})
    if not isinstance(grid, Mapping):
        raise UserError(f"{source}: field 'grid': expected an object, got {_describe(grid)}")
    for name, values in grid.items():
        p = param(name, f"grid.{name}")
        if not isinstance(values, list | tuple) or not values:
            raise UserError(f"{source}: field 'grid.{name}': expected a non-empty list of "
                            f"values, got {_describe(values)}")
        checked = [_check_value(p, v, source, f"grid.{name}[{i}]") for i, v in enumerate(values)]
        if len({repr(v) for v in checked}) != len(checked):
            raise UserError(f"{source}: field 'grid.{name}': a value is listed twice")
        claim(name, "grid")
    points = d.get("points", [])
    if not isinstance(points, list | tuple):
        raise UserError(f"{source}: field 'points': expected a list of objects, got "
                        f"{_describe(points)}")
    for i, point in enumerate(points):
        if not isinstance(point, Mapping) or not point:
            raise UserError(f"{source}: field 'points[{i}]': expected a non-empty object, got "
                            f"{_describe(point)}")
        for name, value in point.items():
            _check_value(param(name, f"points[{i}].{name}"), value, source,
                         f"points[{i}].{name}")
            claim(name, "points")
    return None


def spec_from_json(d: Mapping[str, Any], source: str, base_dir: Path | None = None
                   ) -> SweepSpec:
    """A :class:`SweepSpec` from its JSON form; ``layout``/``weights`` paths are relative to
    ``base_dir`` (the sweep file's folder)."""
    validate_spec(d, source)
    kind = d.get("kind", "course")
    types = {p.name: p.type for p in kind_params(kind)}

    def typed(name: str, v: Any) -> Any:
        return float(v) if types[name] is float else v

    def path(v: str | None) -> str | None:
        if v is None or base_dir is None or Path(v).is_absolute():
            return v
        return str(base_dir / v)

    weights = d.get("weights")
    return SweepSpec(
        kind=kind, trials=d.get("trials", 4),
        fixed={k: typed(k, v) for k, v in d.get("fixed", {}).items()},
        grid={k: [typed(k, v) for v in vs] for k, vs in d.get("grid", {}).items()},
        points=tuple({k: typed(k, v) for k, v in p.items()} for p in d.get("points", [])),
        layout=path(d.get("layout")), weights=path(weights), task=d.get("task"),
        robot=d.get("robot"))


def load_sweep_file(path: Path) -> SweepSpec:
    """Read a JSON or TOML sweep file (strictly: one UserError line naming the file and
    field for anything wrong)."""
    path = Path(path)
    source = f"sweep file {path}"
    if path.suffix == ".toml":
        try:
            text = read_input(path, "sweep").decode("utf-8")
        except UnicodeDecodeError:
            raise UserError(f"{source} is not valid TOML (not UTF-8 text)") from None
        try:
            d = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise UserError(f"{source} is not valid TOML ({exc})") from None
        except RecursionError:
            raise UserError(f"{source} is not valid TOML (nested too deeply to read)"
                            ) from None
        check_json_values(d, source)
    elif path.suffix == ".json":
        d = load_json(path, "sweep")
    else:
        raise UserError(f"{source}: expected a .json or .toml file")
    return spec_from_json(d, source, path.parent)


def parse_cli_params(items: Iterable[str], kind: str) -> dict[str, list[Any]]:
    """``--param NAME=V1,V2,...`` options as grid entries (one UserError line each)."""
    allowed = {p.name: p for p in kind_params(kind)}
    grid: dict[str, list[Any]] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name or not text.strip():
            raise UserError(f"--param {item!r}: expected NAME=VALUE[,VALUE...]")
        if name not in allowed:
            raise UserError(f"--param {name}: unknown parameter for {kind} sweeps (expected "
                            f"one of {', '.join(allowed)})")
        if name in grid:
            raise UserError(f"--param {name}: given twice")
        p = allowed[name]
        values = []
        for raw in text.split(","):
            raw = raw.strip()
            try:
                if p.type is bool:
                    if raw.lower() not in ("true", "false"):
                        raise ValueError
                    v: Any = raw.lower() == "true"
                elif p.type is int:
                    v = int(raw)
                elif p.type is float:
                    v = float(raw)
                    if not math.isfinite(v):
                        raise ValueError
                else:
                    v = raw
            except ValueError:
                what = {bool: "true or false", int: "an integer", float: "a finite number"}
                raise UserError(f"--param {name}: expected {what.get(p.type, 'a string')}, "
                                f"got {raw!r}") from None
            _check_value(p, v, "--param", name)
            values.append(v)
        grid[name] = values
    return grid


def with_cli(spec: SweepSpec, grid: Mapping[str, list[Any]], trials: int | None = None,
             **base: Any) -> SweepSpec:
    """``spec`` with command-line grid entries (they replace the file's fixed or grid value
    of that name), trials and base settings (layout, weights, task, robot) that are not
    None."""
    for name in grid:
        if any(name in p for p in spec.points):
            raise UserError(f"--param {name}: already set by the sweep file's points")
    d = spec.to_json()
    d["fixed"] = {k: v for k, v in d["fixed"].items() if k not in grid}
    d["grid"] = {**d["grid"], **{k: list(v) for k, v in grid.items()}}
    if trials is not None:
        d["trials"] = trials
    d.update({k: v for k, v in base.items() if v is not None})
    return spec_from_json(d, "command line")


# ---------------------------------------------------------------------------- checks
MAX_POINTS = 100_000
"""A sweep of more configurations is refused before any is built (split it)."""
MAX_STRAIGHT_SPEED_MPS = 1.0
"""``straight_m`` is refused where walking it within the trial's time limit needs more
than this speed (MORF's fastest measured course speed is about 0.4 m/s, at 1.6 Hz)."""
MAX_STEP_HEIGHT_M = 1.0
"""As ``locoadapt course --step-height``: MORF's legs are 0.2 m long."""


def n_points(spec: SweepSpec) -> int:
    """The number of configurations, without building them."""
    return max(1, len(spec.points)) * math.prod(len(v) for v in spec.grid.values())


def check_sweep(spec: SweepSpec, workers: int = 1, threads: int = 0) -> None:
    """Refuse, before anything runs, a sweep that cannot give what it says: more than
    :data:`MAX_POINTS` configurations, parameter values the configuration cannot use (a
    step height on a layout without steps, a straight no robot walks in the time limit,
    a frequency outside the controller's range), or one whose points x trials x simulated
    time do not fit the machine's memory or :data:`locoadapt.budget.MAX_WALL_S`
    (``workers`` configurations held in memory at once). One UserError line each."""
    from locoadapt import budget
    from locoadapt.control.cpg import phi_to_hz
    from locoadapt.tasks import get_task

    n = n_points(spec)
    if n > MAX_POINTS:
        raise UserError(f"sweep: {n} configurations, more than the {MAX_POINTS} a sweep may "
                        "have; split it into several sweeps")
    points = spec.expand()
    layout = None
    if spec.kind == "course":
        from locoadapt.tasks.course import CourseLayout, default_course

        layout = CourseLayout.load(Path(spec.layout)) if spec.layout else default_course()
    robot = get_robot(spec.robot)
    rate = robot.control_rate_hz
    dil_lo = float(phi_to_hz(robot.dil.phi_min, rate))
    dil_hi = float(phi_to_hz(robot.dil.phi_max, rate))
    layout_name = f"the layout {spec.layout}" if spec.layout else "the default course"

    def refuse(name: str, value: Any, why: str) -> None:
        raise UserError(f"sweep parameter {name} = {_describe(value)}: {why}")

    total = budget.Estimate(0.0, 0.0)
    peak = 0.0
    for p in points:
        f = p.get("frequency_hz")
        if spec.kind == "course" and f is not None and not dil_lo <= f <= dil_hi:
            refuse("frequency_hz", f, f"expected {dil_lo:.4g} to {dil_hi:.4g} Hz (the course "
                   "runs the DIL, adapting or observing: its phi bounds)")
        if spec.kind != "course" and f is not None and not 0 < f < rate / 2:
            refuse("frequency_hz", f, f"expected above 0 and below {rate / 2:g} Hz (the SO(2) "
                   "CPG needs 0 < phi < pi rad/tick)")
        if spec.kind == "course":
            assert layout is not None
            if p.get("step_height_m") is not None:
                if not layout.steps:
                    refuse("step_height_m", p["step_height_m"], f"{layout_name} has no steps")
                if p["step_height_m"] > MAX_STEP_HEIGHT_M:
                    refuse("step_height_m", p["step_height_m"], f"expected at most "
                           f"{MAX_STEP_HEIGHT_M:g} m (MORF's legs are 0.2 m long)")
            if p.get("motor_performance") is not None and not layout.slow_zones:
                refuse("motor_performance", p["motor_performance"],
                       f"{layout_name} has no slow zones")
            max_time = p.get("max_time_s") or layout.max_time_s
            if p.get("straight_m") is not None:
                if spec.layout:
                    refuse("straight_m", p["straight_m"], "applies to the default course "
                           "only, not to a layout file")
                if p["straight_m"] > MAX_STRAIGHT_SPEED_MPS * max_time:
                    refuse("straight_m", p["straight_m"], f"no robot walks it within the "
                           f"{max_time:g} s time limit (that needs more than "
                           f"{MAX_STRAIGHT_SPEED_MPS:g} m/s; MORF's fastest course speed "
                           "is about 0.4 m/s)")
            est = budget.simulation(spec.trials, max(max_time, 0.0) * rate,
                                    budget.RECORD_COURSE_BYTES_PER_TICK, threads)
        elif spec.kind == "evaluate":
            task = get_task(spec.task or "walk", robot)
            duration = p.get("duration_s") or task.duration_s
            est = budget.simulation(spec.trials, max(duration, 0.0) * rate,
                                    budget.RECORD_ALL_BYTES_PER_TICK, threads)
        else:
            task = get_task(spec.task or "walk", robot)
            iterations, rollouts = max(p["iterations"], 1), max(p["rollouts"], 1)
            est = budget.simulation(spec.trials * rollouts, task.duration_s * rate,
                                    budget.RECORD_ALL_BYTES_PER_TICK, threads,
                                    batches=iterations)
            est = budget.Estimate(est.bytes + spec.trials * iterations
                                  * budget.LEARN_ROW_BYTES, est.seconds)
        total = budget.Estimate(total.bytes, total.seconds + est.seconds)
        peak = max(peak, est.bytes)
        if total.seconds > budget.MAX_WALL_S:
            break
    budget.check(f"sweep: {n} configurations x {spec.trials} trials",
                 budget.Estimate(peak * max(1, min(workers, n)), total.seconds),
                 "split the sweep, or use fewer trials or shorter runs")


# ---------------------------------------------------------------------------- the files
def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def _jsonable(row: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in row.items()}


def _from_json(row: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (float("nan") if v is None and k not in FIXED_COLUMNS and k not in PARAMS
                else v) for k, v in row.items()}


class ResultStore:
    """The files of a sweep in ``out`` (see the module docstring)."""

    CSV_EVERY_S = 2.0
    """results.csv is rewritten at most this often while the sweep runs (s)."""

    def __init__(self, out: Path, spec: SweepSpec):
        self.out, self.spec = Path(out), spec
        self.log = self.out / "results.jsonl"
        self.rows: dict[int, list[dict[str, Any]]] = {}
        self._csv_at = 0.0

    def open(self, resume: bool) -> None:
        """Start a new sweep, or (``resume``) continue the one in ``out``."""
        spec_file = self.out / "sweep.json"
        if spec_file.exists() or self.log.exists():
            if not resume:
                raise UserError(f"{self.out} already holds a sweep; pass --resume to continue "
                                f"it or choose another --out")
            saved = load_json(spec_file, "sweep")
            if saved != json.loads(json.dumps(self.spec.to_json())):
                keys = sorted(k for k in set(saved) | set(self.spec.to_json())
                              if saved.get(k) != self.spec.to_json().get(k))
                raise UserError(f"{spec_file}: the sweep there differs ({', '.join(keys)}); "
                                f"resume with the same sweep or choose another --out")
            self._read_log()
        else:
            self.out.mkdir(parents=True, exist_ok=True)
            save_json_atomic(spec_file, self.spec.to_json())

    def _read_log(self) -> None:
        if not self.log.exists():
            return
        data = self.log.read_bytes()
        good = 0
        for line in data.splitlines(keepends=True):
            try:
                if not line.endswith(b"\n"):
                    raise ValueError("torn line")
                entry = json.loads(line)
                point, rows = int(entry["point"]), entry["rows"]
            except (ValueError, KeyError, TypeError):
                if good + len(line) < len(data):
                    number = data[:good].count(b"\n") + 1
                    raise UserError(f"{self.log}: line {number} is corrupt; remove it to "
                                    f"resume") from None
                break                          # the last line, torn by a kill: run it again
            self.rows.setdefault(point, [_from_json(r) for r in rows])
            good += len(line)
        if good < len(data):
            with open(self.log, "r+b") as f:
                f.truncate(good)

    def append(self, point: int, rows: list[dict[str, Any]]) -> None:
        """Log a finished configuration (one write, fsync'ed) and refresh results.csv."""
        if point in self.rows:
            return
        line = json.dumps({"point": point, "rows": [_jsonable(r) for r in rows]},
                          allow_nan=False) + "\n"
        _append_durably(self.log, line.encode("utf-8"))
        self.rows[point] = rows
        if time.monotonic() - self._csv_at >= self.CSV_EVERY_S:
            self.write_table()

    def log_timing(self, point: int, worker: str, attempts: int, wall_s: float) -> None:
        path = self.out / "timing.csv"
        head = "" if path.exists() else "point,worker,attempts,wall_s\n"
        _append_durably(path, f"{head}{point},{worker},{attempts},{wall_s:.4f}\n".encode(),
                        sync=False)

    def table(self) -> tuple[list[str], list[dict[str, Any]]]:
        """Columns and rows of the results table, sorted by point and trial."""
        rows = [r for p in sorted(self.rows) for r in sorted(self.rows[p],
                                                             key=lambda r: r["trial"])]
        params = [p.name for p in kind_params(self.spec.kind)]
        metrics = list(dict.fromkeys(k for r in rows for k in r
                                     if k not in FIXED_COLUMNS and k not in params))
        return [*FIXED_COLUMNS, *params, *metrics], rows

    def write_table(self) -> Path:
        columns, rows = self.table()
        write_text_atomic(self.out / "results.csv", _csv_text(columns, rows))
        self._csv_at = time.monotonic()
        return self.out / "results.csv"

    def write_summary(self) -> Path:
        columns, rows = self.table()
        params = [p.name for p in kind_params(self.spec.kind)]
        metrics = [c for c in columns if c not in FIXED_COLUMNS and c not in params]
        out_rows = []
        for point in sorted(self.rows):
            trials = self.rows[point]
            ok = [r for r in trials if r["status"] == OK]
            status = OK if len(ok) == len(trials) else (FAILED if not ok else "partial")
            reason = next((r["reason"] for r in trials if r["status"] != OK), "")
            row: dict[str, Any] = {"point": point, **{k: trials[0][k] for k in params},
                                   "status": status, "trials": len(trials),
                                   "failed": len(trials) - len(ok), "reason": reason}
            for m in metrics:
                v = np.array([r.get(m, np.nan) for r in ok], dtype=float)
                v = v[np.isfinite(v)]
                row[f"{m}.mean"] = float(v.mean()) if v.size else None
                row[f"{m}.std"] = float(v.std()) if v.size else None
            out_rows.append(row)
        cols = ["point", *params, "status", "trials", "failed", "reason",
                *[f"{m}.{s}" for m in metrics for s in ("mean", "std")]]
        return write_text_atomic(self.out / "summary.csv", _csv_text(cols, out_rows))


def _append_durably(path: Path, data: bytes, sync: bool = True) -> None:
    """Append ``data`` to ``path`` in one write (fsync'ed if ``sync``); a write that fails
    (a full disk) cuts the file back to its old length, so the log never keeps a partial
    line, and raises one OutputError naming the file."""
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    size = os.fstat(fd).st_size
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        if sync:
            os.fsync(fd)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.ftruncate(fd, size)
        raise output_error(path, exc) from exc
    finally:
        os.close(fd)


def _csv_text(columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> str:
    buf = io.StringIO(newline="")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    w.writerows([_cell(r.get(c)) for c in columns] for r in rows)
    return buf.getvalue()


def read_table(path: Path) -> list[dict[str, str]]:
    """The rows of a results or summary CSV, as strings."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


# ---------------------------------------------------------------------------- running
@dataclass
class SweepRun:
    """What :func:`run_sweep` did: the output folder, the configurations run now and
    before (resumed), and how many configurations have a failed trial."""

    out: Path
    ran: int
    resumed: int
    failed: int
    wall_s: float


def make_jobs(spec: SweepSpec) -> list[SweepJob]:
    """Every configuration of ``spec`` as a job (layout and weights loaded once, here, and
    carried as data so that a remote worker needs no files)."""
    robot = get_robot(spec.robot)
    layout = None
    if spec.layout is not None:
        from locoadapt.tasks.course import CourseLayout

        layout = json.loads(json.dumps(CourseLayout.load(Path(spec.layout)).to_json()))
    base = modules = None
    if spec.weights is not None:
        from locoadapt.learn.weights import load_weights

        ws = load_weights(spec.weights, robot)       # a bad file: one line, here
        if spec.kind != "learn":
            base, modules = np.array(ws.base), {k: np.array(v) for k, v in ws.modules.items()}
    return [SweepJob(point=i, kind=spec.kind, params=p, trials=spec.trials, layout=layout,
                     weights_base=base, weights_modules=modules,
                     weights_path=spec.weights if spec.kind == "learn" else None,
                     task=spec.task or (None if spec.kind == "course" else "walk"),
                     robot=spec.robot)
            for i, p in enumerate(spec.expand())]


def run_sweep(spec: SweepSpec, out: Path, backend, *, resume: bool = False,
              plots: bool = True, progress: bool = True,
              on_point: Callable[[int, int], None] | None = None) -> SweepRun:
    """Run every configuration of ``spec`` not yet in ``out`` on ``backend``; write the
    files (see the module docstring). ``on_point(done, total)`` is called after each
    finished configuration. Ctrl-C stops after writing the table of what finished; run
    again with ``resume`` to continue."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    t0 = time.perf_counter()
    out = Path(out)
    store = ResultStore(out, spec)
    jobs_all = make_jobs(spec)
    store.open(resume)
    resumed = len(store.rows)
    jobs = [j for j in jobs_all if j.point not in store.rows]
    total = len(jobs_all)

    def finished(job: SweepJob, rows, worker: str = "", attempts: int = 1, wall: float = 0.0):
        store.append(job.point, rows)
        store.log_timing(job.point, worker, attempts, wall)
        bar.update(task, completed=len(store.rows))
        if on_point is not None:
            on_point(len(store.rows), total)

    try:
        with Progress(TextColumn(f"[bold]sweep {spec.kind} ({backend.name})"), BarColumn(),
                      TextColumn("{task.completed}/{task.total} configurations"),
                      TimeElapsedColumn(), disable=not progress) as bar:
            task = bar.add_task("sweep", total=total, completed=resumed)
            if spec.kind == "learn":
                for job in jobs:
                    t1 = time.perf_counter()
                    rows = run_learning_point(job, out / "points" / f"{job.point:04d}", backend)
                    finished(job, rows, backend.name, 1, time.perf_counter() - t1)
            else:
                for outcome in backend.map_unordered(run_job, jobs):
                    job = jobs[outcome.index]
                    rows = outcome.value if outcome.error is None else \
                        failed_rows(job, outcome.error)
                    finished(job, rows, outcome.worker, outcome.attempts, outcome.wall_s)
    except KeyboardInterrupt:
        store.write_table()
        raise Interrupted(f"{len(store.rows)} of {total} configurations are in "
                          f"{out / 'results.csv'}; continue with the same command and "
                          f"--resume") from None
    store.write_table()
    store.write_summary()
    if plots:
        from locoadapt.experiments.sweep_plots import sweep_figures

        sweep_figures(out / "plots", spec, *store.table())
    failed = sum(any(r["status"] != OK for r in rows) for rows in store.rows.values())
    return SweepRun(out, len(jobs), resumed, failed, time.perf_counter() - t0)
