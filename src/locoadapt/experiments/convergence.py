"""Convergence of the reported figures in the physics timestep (issue 16, item 1).

Straight walks of the shipped weights at fixed CPG frequencies, each at every timestep of
``timesteps_s`` with the same seeds (the same trial-to-trial variation draws and initial
perturbations: common random numbers), give every walking figure per rollout: distance
and speed, both tracking errors, roll, tilt, both slippage figures (the paper's literal
one and the slip distance per stance, :func:`locoadapt.metrics.slip_distance`), the
mechanical and electrical CoT (with and without standby). The reference is the finest
timestep. For each figure, frequency and timestep the study reports the mean, the
discretisation error (mean of the paired differences to the reference), the figure's
noise floor (twice the standard error of its mean over the rollouts, about a 95% band:
how well the rollouts know the figure) and the paired floor (twice the standard error of
the paired differences: whether the error itself is resolved). A figure is **converged**
at a frequency when its two finest values agree within its noise floor.

With ``dil_trials`` > 0 the DIL's figures join them: ``dil_trials`` DIL trials of
``dil_seconds`` from 0.30 Hz on the course's 45 m first straight at every timestep (same
seeds), their settled frequency (mean CPG frequency over the last 30 s) and rise time
(first time the frequency has risen by 90% of the way to the settled one), judged the same
way (row "DIL").

With ``variants`` (:class:`PhysicsVariant`: a timestep plus solver options, the friction
cone, impratio, the solver's iterations and tolerance), each variant runs the same walks
and DIL trials and is judged against the same reference, the finest timestep with the
robot's own options, like a timestep (:func:`adoption`).

Not covered here: heading error (straight walks have no target to steer to) and getting
stuck (no steps). Run ``locoadapt course --physics-timestep DT`` for those.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.assembly import assemble
from locoadapt.experiments.course import ControllerSpec
from locoadapt.io import atomic_files, deferred_interrupts, save_json_atomic, write_text_atomic
from locoadapt.learn.rollout import score
from locoadapt.learn.weights import WeightSet
from locoadapt.sim.randomize import DEFAULT_VARIATION, Variation
from locoadapt.sim.simulation import SimulationConfig
from locoadapt.sim.solver import CONES as _SOLVER_CONES
from locoadapt.sim.solver import SOLVERS as _SOLVER_NAMES
from locoadapt.sim.solver import with_solver_options
from locoadapt.tasks import get_task

FIGURES: tuple[str, ...] = (
    "distance", "speed_mps", "tracking_error_delayed", "tracking_error", "roll", "tilt",
    "slippage", "slip_distance_m", "cost_of_transport", "cost_of_transport_electrical",
    "cost_of_transport_electrical_no_standby",
)
"""The figures the study judges (metric names of :func:`locoadapt.metrics.locomotion_metrics`
plus the reward term ``distance``)."""

DEFAULT_TIMESTEPS_S: tuple[float, ...] = (1 / 240, 1 / 480, 1 / 960, 1 / 1920)

CONES = tuple(_SOLVER_CONES)
SOLVERS = tuple(_SOLVER_NAMES)


@dataclass(frozen=True)
class PhysicsVariant:
    """A physics setting other than a plain timestep: ``timestep_s`` plus MuJoCo solver
    options (``mjOption``; None keeps the robot's MJCF value): the friction ``cone``
    (:data:`CONES`), ``impratio``, the ``solver`` (:data:`SOLVERS`), its ``iterations``,
    ``ls_iterations`` and ``tolerance``."""

    timestep_s: float
    cone: str | None = None
    impratio: float | None = None
    solver: str | None = None
    iterations: int | None = None
    ls_iterations: int | None = None
    tolerance: float | None = None

    def __post_init__(self) -> None:
        if not self.timestep_s > 0:
            raise ValueError("PhysicsVariant.timestep_s: expected > 0")
        if self.cone is not None and self.cone not in CONES:
            raise ValueError(f"PhysicsVariant.cone: expected one of {', '.join(CONES)}, "
                             f"got {self.cone!r}")
        if self.solver is not None and self.solver not in SOLVERS:
            raise ValueError(f"PhysicsVariant.solver: expected one of {', '.join(SOLVERS)}, "
                             f"got {self.solver!r}")
        for name in ("impratio", "tolerance"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise ValueError(f"PhysicsVariant.{name}: expected > 0, got {v!r}")
        for name in ("iterations", "ls_iterations"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, int) and v >= 1):
                raise ValueError(f"PhysicsVariant.{name}: expected an integer >= 1, "
                                 f"got {v!r}")
        if not self.options:
            raise ValueError("PhysicsVariant: expected at least one solver option (a plain "
                             "timestep goes in the study's timesteps)")

    @property
    def options(self) -> dict[str, Any]:
        """The solver options set (name -> value)."""
        return {k: getattr(self, k) for k in ("cone", "impratio", "solver", "iterations",
                                               "ls_iterations", "tolerance")
                if getattr(self, k) is not None}

    @property
    def name(self) -> str:
        """``1/480 s, cone=pyramidal, impratio=1``."""
        return ", ".join([f"1/{round(1 / self.timestep_s)} s"]
                         + [f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                            for k, v in self.options.items()])

    def apply(self, model: Any) -> Any:
        """A copy of the compiled ``model`` with these solver options (the timestep is the
        simulation's, :class:`~locoadapt.sim.simulation.SimulationConfig`)."""
        return with_solver_options(model, **self.options)


def parse_variant(text: str) -> PhysicsVariant:
    """``"1/480,cone=pyramidal,impratio=1"`` -> a :class:`PhysicsVariant` (the command
    line's ``--variant``); raises ValueError naming what was expected."""
    head, *rest = [p.strip() for p in text.split(",")]
    (timestep,) = parse_list(head, f"--variant {text!r}: the timestep")
    kw: dict[str, Any] = {}
    types = {"cone": str, "solver": str, "impratio": float, "tolerance": float,
             "iterations": int, "ls_iterations": int}
    for part in rest:
        key, eq, value = part.partition("=")
        if not eq or key not in types:
            raise ValueError(f"--variant {text!r}: expected TIMESTEP followed by NAME=VALUE "
                             f"with NAME one of {', '.join(types)}, got {part!r}")
        try:
            kw[key] = types[key](value)
        except ValueError:
            raise ValueError(f"--variant {text!r}: {key} expects "
                             f"{types[key].__name__}, got {value!r}") from None
    try:
        return PhysicsVariant(timestep, **kw)
    except ValueError as err:
        raise ValueError(f"--variant {text!r}: "
                         f"{str(err).removeprefix('PhysicsVariant').lstrip('.: ')}") from None
DEFAULT_FREQUENCIES_HZ: tuple[float, ...] = (0.30, 1.10, 1.60)


@dataclass(frozen=True)
class ConvergenceConfig:
    """The study's size: ``rollouts`` seeded walks of ``seconds`` per (timestep,
    frequency), with trial-to-trial ``variation``, on ``threads`` threads (0 = all).
    With ``cycles``, each frequency's walks last long enough for that many gait cycles in
    the metrics window (``seconds`` is then the least duration): a figure per stance is
    otherwise known from 2.6 cycles at 0.30 Hz in 10 s against 16 at 1.6 Hz. Measured:
    at 8 walks of 10 s the slip distance per stance at 0.30 Hz moved by +13% from 1/960
    to 1/1920 s (beyond its noise floor: "not converged"); at 16 walks of 40 s (11.6
    cycles) it moved by -1.4% between them and +1.6% from 1/1920 to 1/3840 s."""

    timesteps_s: tuple[float, ...] = DEFAULT_TIMESTEPS_S
    frequencies_hz: tuple[float, ...] = DEFAULT_FREQUENCIES_HZ
    rollouts: int = 8
    seconds: float = 10.0
    seed: int = 0
    threads: int = 0
    variation: Variation = DEFAULT_VARIATION
    dil_trials: int = 0
    dil_seconds: float = 130.0
    cycles: float | None = None
    variants: tuple[PhysicsVariant, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if len(self.timesteps_s) < 2:
            raise ValueError("ConvergenceConfig.timesteps_s: expected at least two timesteps")
        if self.rollouts < 2:
            raise ValueError("ConvergenceConfig.rollouts: expected at least 2 (a noise floor "
                             "needs a spread)")
        if not self.seconds > 1.5:
            raise ValueError("ConvergenceConfig.seconds: expected more than 1.5 s (the robot "
                             "is released at 1 s, metrics start at 1.3 s)")
        if self.cycles is not None and not self.cycles > 0:
            raise ValueError("ConvergenceConfig.cycles: expected a positive number of gait "
                             "cycles")

    def walk_seconds(self, frequency_hz: float, metrics_start_s: float) -> float:
        """The walks' duration at ``frequency_hz`` (s): ``seconds``, or long enough for
        ``cycles`` gait cycles after ``metrics_start_s`` where that is longer."""
        if self.cycles is None:
            return float(self.seconds)
        return max(float(self.seconds), metrics_start_s + self.cycles / frequency_hz)


def walk_figures(weights: WeightSet, controller: ControllerSpec, timestep_s: float, n: int,
                 seconds: float, seed: int, threads: int = 0,
                 variation: Variation = DEFAULT_VARIATION,
                 options: Callable[[Any], Any] | None = None) -> dict[str, np.ndarray]:
    """Every walking figure of ``n`` seeded straight walks of ``seconds`` (n,) each, at
    ``timestep_s`` (``options``: applied to the compiled model, e.g.
    :meth:`PhysicsVariant.apply`); the seeds do not depend on the timestep (common random
    numbers). Also ``mean_frequency_hz`` (the CPG's, over the metrics window)."""
    robot = weights.robot
    task = replace(get_task("walk", robot), duration_s=float(seconds), variation=variation)
    model = task.build_model()
    experiment = assemble(task, n, weights, controller.config(robot), enabled=(),
                          model=model if options is None else options(model),
                          sim=SimulationConfig(n_threads=threads, physics_timestep_s=timestep_s))
    rng = np.random.default_rng(np.random.SeedSequence([seed, 16]))
    res = score(task, experiment.run(rng, init_noise_rad=0.02))
    out = {k: np.asarray(v, float) for k, v in res.metrics.items()}
    out["distance"] = np.where(res.unstable, np.nan, np.asarray(res.terms["distance"], float))
    w = res.episode.recording.window(task.metrics_start_tick)
    out["mean_frequency_hz"] = np.mean(w["frequency_hz"], axis=1)
    return out


DIL_FIGURES: tuple[str, ...] = ("dil_settled_frequency_hz", "dil_rise_time_s")
DIL_SETTLED_WINDOW_S = 30.0


def dil_figures(weights: WeightSet, timestep_s: float | None, trials: int, seconds: float,
                seed: int, threads: int = 0, options: Callable[[Any], Any] | None = None
                ) -> dict[str, np.ndarray]:
    """The DIL's settled frequency (Hz; mean over the last 30 s) and rise time (s; first
    time it rose 90% of the way from its start to the settled frequency, from the release),
    (trials,) each, from DIL trials of ``seconds`` on the course's first straight."""
    from locoadapt.experiments.course import DIL, CourseConfig, run_course
    from locoadapt.tasks.course import default_course

    run = run_course(CourseConfig(controller=DIL, trials=trials, seed=seed, threads=threads,
                                  physics_timestep_s=timestep_s),
                     weights, default_course(max_time_s=seconds), progress=False,
                     build_model=None if options is None else
                     (lambda task: options(task.build_model())))
    rec = run.result.recording
    t, f = rec["time_s"], rec["frequency_hz"]
    settled = np.array([f[i][t[i] >= t[i, -1] - DIL_SETTLED_WINDOW_S].mean()
                        for i in range(len(f))])
    start = f[:, 0]
    rise = np.full(len(f), np.nan)
    for i in range(len(f)):
        hit = np.flatnonzero(f[i] >= start[i] + 0.9 * (settled[i] - start[i]))
        if hit.size:
            rise[i] = t[i, hit[0]] - weights.robot.release_time_s
    unstable = run.result.unstable
    settled[unstable], rise[unstable] = np.nan, np.nan
    return {"dil_settled_frequency_hz": settled, "dil_rise_time_s": rise}


def _two_se(x: np.ndarray) -> float | None:
    """Twice the standard error of the mean of ``x`` (None below 2 values)."""
    return float(2 * np.std(x, ddof=1) / math.sqrt(x.size)) if x.size >= 2 else None


def compare(values: np.ndarray, ref: np.ndarray) -> dict[str, Any]:
    """One setting's per-rollout ``values`` against the reference's (same seeds): the mean,
    the error (mean paired difference), the noise floor (2 x the standard error of the
    reference's mean), the paired floor (2 x that of the differences), n and the relative
    error."""
    v = np.asarray(values, float)
    ref = np.asarray(ref, float)
    ok = np.isfinite(v) & np.isfinite(ref)
    diff = v[ok] - ref[ok]
    mean = float(np.mean(v[np.isfinite(v)])) if np.isfinite(v).any() else None
    err = float(np.mean(diff)) if diff.size else None
    ref_mean = float(np.mean(ref[ok])) if ok.any() else None
    return {"substeps_per_tick": None, "mean": mean, "error": err,
            "noise_floor": _two_se(ref[ok]), "paired_floor": _two_se(diff),
            "n": int(ok.sum()),
            "relative_error": None if err is None or not ref_mean else err / ref_mean}


def judge(values: dict[float, np.ndarray]) -> dict[str, Any]:
    """Discretisation errors of one figure at one frequency: ``values`` maps timestep ->
    per-rollout values (same seeds). The reference is the finest timestep. Per timestep:
    the mean, the error (mean paired difference to the reference), the figure's noise
    floor (2 x the standard error of the reference's mean over the rollouts: how well the
    rollouts know the figure) and ``paired_floor`` (2 x the standard error of the paired
    differences: whether the error itself is resolved). ``converged``: the two finest
    agree within the noise floor (None when a value is missing)."""
    steps = sorted(values, reverse=True)          # coarse -> fine
    ref = np.asarray(values[steps[-1]], float)
    rows = [{"timestep_s": dt, **compare(values[dt], ref)} for dt in steps]
    second = rows[-2]
    converged = (None if second["error"] is None or second["noise_floor"] is None else
                 bool(abs(second["error"]) <= second["noise_floor"]))
    return {"rows": rows, "converged": converged}


def run_study(cfg: ConvergenceConfig, weights: WeightSet, progress: bool = True
              ) -> dict[str, Any]:
    """The whole study: figures x timesteps x frequencies (see the module docstring)."""
    t0 = time.perf_counter()
    raw: dict[float, dict[float, dict[str, np.ndarray]]] = {}
    walls: dict[str, float] = {}
    seconds = {f: cfg.walk_seconds(f, weights.robot.metrics_start_s)
               for f in cfg.frequencies_hz}
    for f in cfg.frequencies_hz:
        raw[f] = {}
        for dt in cfg.timesteps_s:
            t1 = time.perf_counter()
            raw[f][dt] = walk_figures(weights, ControllerSpec(adaptive=False, frequency_hz=f),
                                      dt, cfg.rollouts, seconds[f], cfg.seed, cfg.threads,
                                      cfg.variation)
            walls[f"{f:g} Hz, 1/{round(1 / dt)} s"] = time.perf_counter() - t1
            if progress:
                print(f"convergence: {f:g} Hz at 1/{round(1 / dt)} s: "
                      f"{walls[f'{f:g} Hz, 1/{round(1 / dt)} s']:.1f} s")
    dil: dict[float, dict[str, np.ndarray]] = {}
    if cfg.dil_trials > 0:
        for dt in cfg.timesteps_s:
            t1 = time.perf_counter()
            dil[dt] = dil_figures(weights, dt, cfg.dil_trials, cfg.dil_seconds, cfg.seed,
                                  cfg.threads)
            walls[f"DIL, 1/{round(1 / dt)} s"] = time.perf_counter() - t1
            if progress:
                print(f"convergence: DIL at 1/{round(1 / dt)} s: "
                      f"{walls[f'DIL, 1/{round(1 / dt)} s']:.1f} s")
    var_raw: dict[str, dict[float, dict[str, np.ndarray]]] = {}
    var_dil: dict[str, dict[str, np.ndarray]] = {}
    for var in cfg.variants:
        var_raw[var.name] = {}
        for f in cfg.frequencies_hz:
            t1 = time.perf_counter()
            var_raw[var.name][f] = walk_figures(
                weights, ControllerSpec(adaptive=False, frequency_hz=f), var.timestep_s,
                cfg.rollouts, seconds[f], cfg.seed, cfg.threads, cfg.variation,
                options=var.apply)
            walls[f"{f:g} Hz, {var.name}"] = time.perf_counter() - t1
            if progress:
                print(f"convergence: {f:g} Hz at {var.name}: "
                      f"{walls[f'{f:g} Hz, {var.name}']:.1f} s")
        if cfg.dil_trials > 0:
            t1 = time.perf_counter()
            var_dil[var.name] = dil_figures(weights, var.timestep_s, cfg.dil_trials,
                                            cfg.dil_seconds, cfg.seed, cfg.threads,
                                            options=var.apply)
            walls[f"DIL, {var.name}"] = time.perf_counter() - t1
            if progress:
                print(f"convergence: DIL at {var.name}: {walls[f'DIL, {var.name}']:.1f} s")
    control_rate = weights.robot.control_rate_hz
    figures: dict[str, dict[str, Any]] = {}
    for name in FIGURES:
        figures[name] = {}
        for f in cfg.frequencies_hz:
            j = judge({dt: raw[f][dt][name] for dt in cfg.timesteps_s})
            for row in j["rows"]:
                row["substeps_per_tick"] = round(1 / (control_rate * row["timestep_s"]))
            figures[name][f"{f:g}"] = j
    for name in DIL_FIGURES if dil else ():
        j = judge({dt: dil[dt][name] for dt in cfg.timesteps_s})
        for row in j["rows"]:
            row["substeps_per_tick"] = round(1 / (control_rate * row["timestep_s"]))
        figures[name] = {"DIL": j}
    result = {"config": {"timesteps_s": list(cfg.timesteps_s),
                       "frequencies_hz": list(cfg.frequencies_hz), "rollouts": cfg.rollouts,
                       "seconds": cfg.seconds, "cycles": cfg.cycles,
                       "seconds_by_frequency": {f"{f:g}": s for f, s in seconds.items()},
                       "seed": cfg.seed,
                       "dil_trials": cfg.dil_trials, "dil_seconds": cfg.dil_seconds,
                       "variation": vars(cfg.variation)},
            "figures": figures,
            "values": {f"{f:g}": {f"{dt:.10g}": {k: [None if not np.isfinite(x) else float(x)
                                                     for x in v]
                                                 for k, v in raw[f][dt].items()}
                                  for dt in cfg.timesteps_s} for f in cfg.frequencies_hz}
            | ({"DIL": {f"{dt:.10g}": {k: [None if not np.isfinite(x) else float(x)
                                              for x in v] for k, v in dil[dt].items()}
                        for dt in cfg.timesteps_s}} if dil else {}),
            "wall_s": time.perf_counter() - t0, "wall_by_run_s": walls}
    ref_dt = min(cfg.timesteps_s)
    if cfg.variants:
        result["config"]["variants"] = [{"name": v.name, "timestep_s": v.timestep_s,
                                         **v.options} for v in cfg.variants]
        result["variants"] = {}
        for var in cfg.variants:
            figs: dict[str, dict[str, Any]] = {}
            for name in FIGURES:
                figs[name] = {f"{f:g}": compare(var_raw[var.name][f][name], raw[f][ref_dt][name])
                              for f in cfg.frequencies_hz}
            for name in DIL_FIGURES if var.name in var_dil else ():
                figs[name] = {"DIL": compare(var_dil[var.name][name], dil[ref_dt][name])}
            for by_f in figs.values():
                for row in by_f.values():
                    row["substeps_per_tick"] = round(1 / (control_rate * var.timestep_s))
            result["variants"][var.name] = {"timestep_s": var.timestep_s,
                                            "options": var.options, "figures": figs}
        result["values"]["variants"] = {
            name: {f"{f:g}": {k: [None if not np.isfinite(x) else float(x) for x in v]
                              for k, v in by_f.items()} for f, by_f in runs.items()}
            | ({"DIL": {k: [None if not np.isfinite(x) else float(x) for x in v]
                        for k, v in var_dil[name].items()}} if name in var_dil else {})
            for name, runs in var_raw.items()}
    if any(abs(dt - weights.robot.physics_timestep_s) < 1e-12 for dt in cfg.timesteps_s):
        result["adoption"] = adoption(result, weights.robot.physics_timestep_s)
    return result


def converged(result: dict[str, Any], figure: str, frequency_hz: float) -> bool | None:
    """Whether ``figure`` converged at ``frequency_hz`` in a :func:`run_study` result."""
    return result["figures"][figure][f"{frequency_hz:g}"]["converged"]


ADOPTION_TOLERANCE = 0.05
"""A cheaper timestep is adopted when every figure stays within this fraction of the
reference's value, or within the figure's noise floor where that is larger (issue 16)."""


def adoption(result: dict[str, Any], current_timestep_s: float,
             tolerance: float = ADOPTION_TOLERANCE) -> dict[str, Any]:
    """Which timestep to simulate with, judged against the converged reference (the finest
    timestep of the study): per timestep, the figures (at every frequency, and the DIL's)
    whose discretisation error exceeds ``max(tolerance * |reference|, noise floor)``, and
    the speed-up (the study's wall time at ``current_timestep_s`` over its wall time at
    that timestep, walks and DIL trials together, in this one run). ``adopted``: the
    passing timestep with the largest speed-up (None if none passes, the reference
    excluded); ``current`` says whether today's passes."""
    steps = sorted(result["config"]["timesteps_s"], reverse=True)
    ref_dt = steps[-1]
    walls = result["wall_by_run_s"]
    wall = {dt: sum(v for k, v in walls.items() if k.endswith(f", 1/{round(1 / dt)} s"))
            for dt in steps}
    def ref_row(name: str, f: str) -> dict[str, Any]:
        return next(r for r in result["figures"][name][f]["rows"]
                    if r["timestep_s"] == ref_dt)

    def failures(row_of) -> list[str]:
        failed = []
        for name, by_f in result["figures"].items():
            for f in by_f:
                ref, row = ref_row(name, f), row_of(name, f)
                if row is None or row["error"] is None or ref["mean"] is None:
                    failed.append(f"{name} @ {f}: no value")
                    continue
                bound = max(tolerance * abs(ref["mean"]), row["noise_floor"] or 0.0)
                if abs(row["error"]) > bound:
                    failed.append(f"{name} @ {f}: {row['error']:+.3g} beyond +-{bound:.3g}")
        return failed

    def speedup(w: float) -> float | None:
        return wall[current_timestep_s] / w if current_timestep_s in wall and w > 0 else None

    rows = []
    for dt in steps[:-1]:
        failed = failures(lambda name, f, dt=dt: next(
            r for r in result["figures"][name][f]["rows"] if r["timestep_s"] == dt))
        rows.append({"setting": f"1/{round(1 / dt)} s", "timestep_s": dt,
                     "passes": not failed, "failed": failed, "wall_s": wall[dt],
                     "speedup_vs_current": speedup(wall[dt])})
    for vname, var in result.get("variants", {}).items():
        w = sum(v for k, v in walls.items() if k.endswith(f", {vname}"))
        failed = failures(lambda name, f, var=var: var["figures"].get(name, {}).get(f))
        rows.append({"setting": vname, "timestep_s": var["timestep_s"],
                     "options": var["options"], "passes": not failed, "failed": failed,
                     "wall_s": w, "speedup_vs_current": speedup(w)})
    passing = [r for r in rows if r["passes"]]
    best = max(passing, key=lambda r: r["speedup_vs_current"] or 0.0) if passing else None
    current = next((r for r in rows if "options" not in r
                    and abs(r["timestep_s"] - current_timestep_s) < 1e-12), None)
    return {"reference_timestep_s": ref_dt, "current_timestep_s": current_timestep_s,
            "tolerance": tolerance, "rows": rows,
            "adopted_timestep_s": None if best is None else best["timestep_s"],
            "adopted_setting": None if best is None else best["setting"],
            "current_passes": None if current is None else current["passes"]}


def render_adoption(adopt: dict[str, Any]) -> str:
    """The adoption table (markdown)."""
    lines = ["", "## Which timestep to simulate with", "",
             f"Reference 1/{round(1 / adopt['reference_timestep_s'])} s (the finest). A "
             f"timestep passes when every figure above, at every frequency, is within "
             f"{adopt['tolerance']:.0%} of the reference or within its noise floor where "
             f"that is larger. Speed-up: this run's wall time at today's "
             f"1/{round(1 / adopt['current_timestep_s'])} s over that at the timestep.", "",
             "| timestep | passes | speed-up | figures beyond the bound |", "|---|---|---|---|"]
    for r in adopt["rows"]:
        sp = "-" if r["speedup_vs_current"] is None else f"{r['speedup_vs_current']:.2f}x"
        setting = r.get("setting") or f"1/{round(1 / r['timestep_s'])} s"
        lines.append(f"| {setting} | {'yes' if r['passes'] else 'no'}"
                     f" | {sp} | {'; '.join(r['failed']) or '-'} |")
    a = adopt.get("adopted_setting") or (None if adopt["adopted_timestep_s"] is None else
                                         f"1/{round(1 / adopt['adopted_timestep_s'])} s")
    lines += ["", "Adopted: " + ("none of the settings passes" if a is None else a)]
    return "\n".join(lines) + "\n"


def _fmt(x: float | None, digits: int = 4) -> str:
    return "-" if x is None else f"{x:.{digits}g}"


def render_table(result: dict[str, Any]) -> str:
    """The convergence table (markdown): figure x frequency x timestep."""
    cfg = result["config"]
    steps = sorted(cfg["timesteps_s"], reverse=True)
    head = " | ".join(f"1/{round(1 / dt)} s" for dt in steps)
    by_f = cfg.get("seconds_by_frequency")
    length = (f"{cfg['seconds']:g} s" if not cfg.get("cycles") or not by_f else
              f"{cfg['cycles']:g} gait cycles after the metrics start ("
              + ", ".join(f"{s:.3g} s at {f} Hz" for f, s in by_f.items()) + ")")
    lines = [
        "# Convergence of the walking figures in the physics timestep", "",
        f"{cfg['rollouts']} seeded straight walks of {length} per timestep and "
        f"frequency (the same seeds at every timestep), shipped weights, fixed frequency; "
        f"reference: the finest timestep. Each cell: mean, then the discretisation error "
        f"(paired, against the reference) +- the figure's noise floor (2 standard errors "
        f"of its mean over the rollouts). "
        f"Converged: the two finest agree within the noise floor. DIL rows: "
        f"{cfg['dil_trials']} DIL trials of {cfg['dil_seconds']:g} s on the course's "
        f"straight per timestep (settled: mean frequency over the last 30 s). Wall time "
        f"{result['wall_s']:.0f} s.", "",
        f"| figure | Hz | {head} | converged |",
        "|---|---|" + "---|" * len(steps) + "---|",
    ]
    for name, by_f in result["figures"].items():
        for f, j in by_f.items():
            cells = []
            for row in j["rows"]:
                if row["timestep_s"] == steps[-1]:
                    cells.append(f"{_fmt(row['mean'])} (ref)")
                else:
                    cells.append(f"{_fmt(row['mean'])}, {_fmt(row['error'], 2)} +- "
                                 f"{_fmt(row['noise_floor'], 2)}")
            verdict = {True: "yes", False: "no", None: "-"}[j["converged"]]
            lines.append(f"| {name} | {f} | " + " | ".join(cells) + f" | {verdict} |")
    variants = result.get("variants", {})
    if variants:
        lines += ["", "## Solver variants against the same reference", "",
                  f"Each cell: mean, then the error against 1/{round(1 / steps[-1])} s with "
                  f"the robot's options (paired) +- the reference's noise floor.", "",
                  "| figure | Hz | " + " | ".join(variants) + " |",
                  "|---|---|" + "---|" * len(variants)]
        for name, by_f in result["figures"].items():
            for f in by_f:
                cells = []
                for var in variants.values():
                    row = var["figures"].get(name, {}).get(f)
                    cells.append("-" if row is None else
                                 f"{_fmt(row['mean'])}, {_fmt(row['error'], 2)} +- "
                                 f"{_fmt(row['noise_floor'], 2)}")
                lines.append(f"| {name} | {f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_study(out: Path, result: dict[str, Any]) -> None:
    """``results.json`` and ``results.md`` into ``out``, all or none."""
    out = Path(out)
    table = render_table(result)
    if "adoption" in result:
        table += render_adoption(result["adoption"])
    with deferred_interrupts(), atomic_files(out) as tmp:
        save_json_atomic(tmp / "results.json", result)
        write_text_atomic(tmp / "results.md", table)


def parse_list(text: str, what: str) -> Sequence[float]:
    """``"1/240,1/480"`` or ``"0.3,1.1"`` -> floats (for the command line)."""
    out = []
    for part in text.split(","):
        num, _, den = part.strip().partition("/")
        try:
            out.append(float(num) / float(den) if den else float(num))
        except (ValueError, ZeroDivisionError):
            raise ValueError(f"{what}: expected numbers or 1/N separated by commas, "
                             f"got {part!r}") from None
    return out
