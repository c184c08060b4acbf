"""The combined controller on the course (paper sections 3.2-3.3, Figures 3 and 4).

Trials run batched: every trial is one simulation of one ``BatchSimulation``, driven by the
episode runner on the course task (:class:`~locoadapt.tasks.course.CourseTask`: slow zones,
waypoints, sensor noise on what the controller sees, finish line). Trials differ by a seeded
initial joint perturbation and seeded sensor noise, since the simulation itself is
deterministic. Metrics are computed per trial, on the trial's own samples up to its finish,
with the :mod:`locoadapt.metrics` functions.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt import metrics
from locoadapt.assembly import assemble
from locoadapt.control.afo import AFOConfig, AFOController
from locoadapt.control.controller import ControllerConfig
from locoadapt.episode import EpisodeResult, make_controller
from locoadapt.io import atomic_path, atomic_writer, deferred_interrupts, save_json_atomic
from locoadapt.learn.weights import WeightSet
from locoadapt.replay.recording import MODULE_OUTPUT_CHANNEL, PoseRecorder
from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.randomize import DEFAULT_VARIATION, Variation
from locoadapt.sim.sensors import SensorNoise
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks.course import (
    SETTLED_STRAIGHT,
    STEPS,
    CourseLayout,
    CourseTask,
    default_course,
    make_course_task,
)


@dataclass(frozen=True)
class ControllerSpec:
    """Which frequency the combined controller walks at: adapted online by the DIL from
    ``frequency_hz`` (``adaptive``), or fixed at ``frequency_hz``; or, with
    ``trial_frequencies_hz`` (one per trial, see :func:`matched_to`), fixed per trial at
    its own frequency for the whole course (the frequency-matched controller, label
    "matched")."""

    adaptive: bool
    frequency_hz: float = 0.30
    trial_frequencies_hz: tuple[float, ...] = ()
    beta_rule: str = "fixed"
    """The DIL's beta rule (:data:`locoadapt.control.dil.BETA_RULES`)."""
    beta_rule_gain: float | None = None
    """The rule's gain k (None: the robot's DIL calibration's, 10)."""

    def __post_init__(self) -> None:
        if self.trial_frequencies_hz and self.adaptive:
            raise ValueError("ControllerSpec: per-trial frequencies need a fixed frequency "
                             "(adaptive=False)")
        if not all(np.isfinite(f) and f > 0 for f in self.trial_frequencies_hz):
            raise ValueError("ControllerSpec.trial_frequencies_hz: expected positive "
                             "frequencies")

    @property
    def label(self) -> str:
        """Name in tables, figures and file names: "DIL" (with a beta rule: "DIL boost"),
        "matched" or e.g. "0.30 Hz"."""
        if self.trial_frequencies_hz:
            return MATCHED_LABEL
        if not self.adaptive:
            return f"{self.frequency_hz:.2f} Hz"
        if self.beta_rule == "fixed":
            return "DIL"
        gain = "" if self.beta_rule_gain is None else f" k{self.beta_rule_gain:g}"
        return f"DIL {self.beta_rule}{gain}"

    @property
    def slug(self) -> str:
        """``label`` for file names: "dil", "0p30hz"."""
        return self.label.replace(" ", "").replace(".", "p").lower()

    def config(self, robot: RobotSpec) -> ControllerConfig:
        """The controller settings, with the robot's DIL calibration; a fixed-frequency
        controller runs the DIL as an observer, so its filtered error is recorded too."""
        dil = robot.dil if self.beta_rule == "fixed" else replace(robot.dil,
                                                                   beta_rule=self.beta_rule)
        if self.beta_rule_gain is not None:
            dil = replace(dil, beta_rule_gain=self.beta_rule_gain)
        return ControllerConfig(frequency_hz=self.frequency_hz, adapt_frequency=self.adaptive,
                                observe_error=True, dil=dil,
                                control_rate_hz=robot.control_rate_hz)

    def make(self, robot: RobotSpec, n: int, base: np.ndarray, modules) -> Any:
        """The batched controller of ``n`` trials with these weights."""
        return make_controller(robot, n, base, modules, self.config(robot))


@dataclass(frozen=True)
class AFOSpec(ControllerSpec):
    """The adaptive-frequency-oscillator baseline (:mod:`locoadapt.control.afo`), starting
    from ``frequency_hz``; the DIL runs as an observer (its filtered error is recorded)."""

    adaptive: bool = True
    afo: AFOConfig = field(default_factory=AFOConfig)

    @property
    def label(self) -> str:
        return "AFO"

    def config(self, robot: RobotSpec) -> ControllerConfig:
        return replace(super().config(robot), adapt_frequency=False)

    def make(self, robot: RobotSpec, n: int, base: np.ndarray, modules) -> Any:
        return AFOController(n, base, modules, robot.standing_pose_rad, robot.leg_phase,
                             self.config(robot), (robot.joint_lower_rad, robot.joint_upper_rad),
                             afo=replace(self.afo, control_rate_hz=robot.control_rate_hz))


FIXED_LOW = ControllerSpec(adaptive=False, frequency_hz=0.30)
"""Fixed 0.30 Hz, the learning frequency (the paper's low-frequency baseline)."""
DIL = ControllerSpec(adaptive=True, frequency_hz=0.30)
"""The DIL, starting from 0.30 Hz."""
FIXED_HIGH = ControllerSpec(adaptive=False, frequency_hz=1.6)
"""Fixed 1.6 Hz (the paper's high-frequency baseline)."""
MATCHED_LABEL = "matched"
"""Label of the frequency-matched fixed controller (:func:`matched_to`)."""


def matched_to(dil_run: CourseRun) -> ControllerSpec:
    """The frequency-matched fixed controller of a DIL run: trial i holds, for the whole
    course, the frequency the DIL's trial i settled at on the straight
    (``frequency_straight_hz``); run it with the DIL run's seed, trials and variation, so
    trial i is the same robot. A DIL trial without a settled frequency (unstable) gets the
    median of the others (its metrics are null, so the pair drops out anyway)."""
    if not dil_run.config.controller.adaptive:
        raise ValueError("matched_to: expected a DIL (adaptive) run")
    f = np.asarray(dil_run.trial_metrics[COURSE]["frequency_straight_hz"], dtype=float)
    ok = np.isfinite(f) & (f > 0)
    if not ok.any():
        raise ValueError("matched_to: no DIL trial has a settled straight frequency")
    f = np.where(ok, f, np.median(f[ok]))
    return ControllerSpec(adaptive=False, frequency_hz=float(np.mean(f)),
                          trial_frequencies_hz=tuple(float(x) for x in f))

COURSE_CONTROLLERS: Mapping[str, Callable[[float], ControllerSpec]] = {
    "dil": lambda f: ControllerSpec(adaptive=True, frequency_hz=f),
    "fixed": lambda f: ControllerSpec(adaptive=False, frequency_hz=f),
    "afo": lambda f: AFOSpec(frequency_hz=f),
}
"""``course --controller NAME``: the controller spec for a (start) frequency in Hz."""


@dataclass(frozen=True)
class CourseConfig:
    """Settings of a course run: the controller, the number of batched trials, the seed,
    the slow zones' motor performance (None: the layout's), the sensor noise on what the
    controller sees (None: the course task's), the trial-to-trial variation of the physical
    setup and the threads (0 = all)."""

    controller: ControllerSpec = DIL
    trials: int = 10
    seed: int = 0
    motor_performance: float | None = None
    noise: SensorNoise | None = None
    variation: Variation = DEFAULT_VARIATION
    threads: int = 0
    physics_timestep_s: float | None = None
    """MuJoCo timestep (None: the robot's)."""


COURSE_CHANNELS: Mapping[str, Callable | None] = {
    "time_s": None, "frequency_hz": None, "filtered_error": None, "section": None,
    "progress_m": None, "motor_performance": None, "body_pos": None, "yaw": None,
    "desired_heading": None, "roll": None, "pitch": None, "foot_speed": None,
    "foot_contact": None, "foot_speed_horizontal": None, **MODULE_OUTPUT_CHANNEL,
}
"""What a course trial records per tick besides the runner's per-tick channels (power,
electrical power, tracking errors): scalars and per-leg arrays only (a 1000 s trial of 18
joints would otherwise take hundreds of MB); ``module_output`` is one value per module (for
the replay). The replay's 30 Hz poses come from a :class:`PoseRecorder` callback."""


@dataclass
class CourseRun:
    """The trials of one controller on one layout: the episode (recording, finish times),
    and the per-trial metrics (name -> (n_trials,)); ``poses``: the 30 Hz poses for the
    replay."""

    config: CourseConfig
    layout: CourseLayout
    result: EpisodeResult
    trial_metrics: dict[str, np.ndarray] = field(default_factory=dict)
    poses: PoseRecorder | None = None

    @property
    def label(self) -> str:
        return self.config.controller.label

    def __getitem__(self, name: str) -> np.ndarray:
        return self.result.recording[name]

    @property
    def end_tick(self) -> np.ndarray:
        return self.result.end_tick


def course_task(layout: CourseLayout, robot: RobotSpec, cfg: CourseConfig) -> CourseTask:
    """The course task of ``layout`` with the overrides of ``cfg`` (slow zones' motor
    performance, sensor noise)."""
    if cfg.motor_performance is not None:
        layout = layout.with_slow_performance(cfg.motor_performance)
    task = replace(make_course_task(robot, layout), variation=cfg.variation)
    return task if cfg.noise is None else replace(task, noise=cfg.noise)


def run_course(cfg: CourseConfig, weights: WeightSet, layout: CourseLayout | None = None,
               progress: bool = True, callbacks=(),
               build_model: Callable[[Any], Any] | None = None) -> CourseRun:
    """Run ``cfg.trials`` batched trials of the combined controller (every registered
    module on) and compute their metrics. ``callbacks`` go to the episode runner (e.g. a
    video writer); ``build_model`` compiles the task's scene (default
    ``task.build_model()``; a sweep scales its friction)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    layout = layout or default_course()
    robot = weights.robot
    task = course_task(layout, robot, cfg)
    n = cfg.trials
    model = task.build_model() if build_model is None else build_model(task)
    experiment = assemble(                      # the matched controller: a phi per trial
        task, n, weights, cfg.controller.make, model=model,
        sim=SimulationConfig(n_threads=cfg.threads, physics_timestep_s=cfg.physics_timestep_s),
        frequencies_hz=cfg.controller.trial_frequencies_hz or None)
    ctrl = experiment.controller
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 11]))
    label = cfg.controller.label
    with Progress(TextColumn(f"[bold]course {label}"), BarColumn(),
                  TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                  disable=not progress) as bar:
        job = bar.add_task("course", total=task.n_ticks, info="")

        def show(sim: BatchSimulation, obs) -> None:
            if sim.tick % 60 == 0:
                bar.update(job, completed=sim.tick, info=(
                    f"t={sim.time_s:5.0f}s f={np.mean(ctrl.frequency_hz):.2f}Hz"))

        poses = PoseRecorder()
        result = experiment.run(rng, channels=COURSE_CHANNELS,
                                callbacks=(show, poses, *callbacks))
        bar.update(job, completed=task.n_ticks)
    run = CourseRun(cfg, layout, result, poses=poses)
    run.trial_metrics = trial_metrics(run, robot)
    return run


STUCK_WINDOW_BEFORE_RISER_M = 0.45
STUCK_WINDOW_AFTER_RISER_M = 0.35
"""A robot is stuck at a riser when, between 0.45 m before and 0.35 m after it, it makes
less than 0.02 m of progress in some 3 s window (:func:`locoadapt.metrics.stuck_episodes`)."""
FREQUENCY_STRAIGHT_LAST_S = 2.0
"""``frequency_straight_hz`` is the mean CPG frequency over the last 2 s on the straight."""


COURSE = "course"
"""The whole course (from the metrics start to the finish), next to the layout's phases."""
RISE_FRACTION = 0.9
"""The DIL's rise time: until the frequency first covers 90% of its rise from the start
frequency to the settled one (``frequency_straight_hz``)."""


def trial_metrics(run: CourseRun, robot: RobotSpec) -> dict[str, dict[str, np.ndarray]]:
    """Per-trial metrics, by phase: ``"course"`` (from the metrics start to the finish, the
    whole trial if unfinished) and each phase of the layout (its samples in that window).

    Every phase gets the comparison measures of :func:`locoadapt.metrics.locomotion_metrics`
    (speed along the path, mechanical and electrical power and cost of transport, the
    delayed and raw tracking error, heading error toward the path, mean |roll| and |tilt|,
    slippage) and the mean CPG frequency. The course adds ``stuck_rate`` (fraction of the
    risers at which the robot got stuck), ``stuck_risers`` (their number) and ``risers``,
    ``completed`` (0/1), ``time_to_finish_s``, ``frequency_straight_hz`` (mean over the
    last 2 s before the straight ends) and ``rise_time_s``. NaN where a trial went
    unstable or never reached a phase.
    """
    rec, layout = run.result.recording, run.layout
    n = run.config.trials
    rate = robot.control_rate_hz
    k0 = int(round(robot.metrics_start_s * rate))
    rows: list[dict[str, dict[str, float]] | None] = []
    for i in range(n):
        end = int(run.end_tick[i])
        if run.result.unstable[i] or min(end, rec.n_recorded) < k0 + 2:
            rows.append(None)       # unstable, or ended before the metrics window: null
            continue
        w = rec.window(k0, max(end, k0 + 2), sims=i)
        row = {COURSE: _phase_metrics(w, robot)}
        # a phase's samples are those inside its sections (behind the start line counts as
        # the start): a section the robot never reached, or a gap between sections, gets
        # no samples, so its metrics are null (with the reason), not another section's
        prog = np.maximum(w["progress_m"][0], 0.0)
        for name in layout.phases:
            mask = np.zeros(prog.shape, dtype=bool)
            for z in layout.sections:
                if z.phase == name:
                    mask |= (prog >= z.start_m) & (prog < z.end_m)
            row[name] = (_phase_metrics({k: v[:, mask] for k, v in w.items()}, robot)
                         if mask.sum() >= 2 else {})
        whole = rec.window(0, end, sims=i)
        row[COURSE].update(_course_only(run, i, whole, robot))
        if row.get(STEPS):        # getting stuck is the steps' measure
            row[STEPS].update({k: row[COURSE][k] for k in ("stuck_rate", "stuck_risers",
                                                            "risers")})
        rows.append(row)
    out: dict[str, dict[str, np.ndarray]] = {}
    # a phase no trial has samples of (every trial shorter than the metrics window, or
    # none reached it) still lists every metric, null with its reason, never an empty {}
    phase_keys = next((list(r[p]) for r in rows if r is not None for p in layout.phases
                       if r[p]), None)
    if phase_keys is None and rec.n_recorded >= 2:
        phase_keys = list(_phase_metrics(rec.window(0, 2, sims=0), robot))
    for p in (COURSE, *layout.phases):
        keys = next((list(r[p]) for r in rows if r is not None and r[p]), None)
        if keys is None:
            keys = list(phase_keys or [])
            if p == COURSE and keys:
                keys += list(_COURSE_ONLY_KEYS)
        out[p] = {k: np.array([np.nan if r is None else r[p].get(k, np.nan) for r in rows])
                  for k in keys}
    return out


_COURSE_ONLY_KEYS = ("stuck_rate", "stuck_risers", "risers", "completed", "time_to_finish_s",
                    "frequency_straight_hz", "rise_time_s")
"""The trial-level metrics :func:`_course_only` adds to the whole course's."""


def trial_status(run: CourseRun, i: int) -> dict[str, Any]:
    """``{"trial", "status", "reason"}`` of trial ``i``: "completed", "unfinished" (the
    time limit came first) or "unstable" (the reason says why and when)."""
    res = run.result
    if res.unstable[i]:
        return {"trial": i, "status": "unstable", "reason": res.instability(i)}
    if np.isfinite(res.finished_at_s[i]):
        return {"trial": i, "status": "completed", "reason": None}
    return {"trial": i, "status": "unfinished",
            "reason": f"not at the finish after {run.layout.max_time_s:g} s (max_time_s)"}


def unstable_trials(run: CourseRun) -> list[int]:
    """Indices of the trials that went numerically unstable."""
    return [int(i) for i in np.flatnonzero(run.result.unstable)]


def _null_reason(run: CourseRun, i: int, phase: str, metric: str) -> str:
    """Why metric ``metric`` of ``phase`` is null for trial ``i``."""
    res = run.result
    if res.unstable[i]:
        return f"the trial went unstable ({res.instability(i)})"
    course = run.trial_metrics.get(COURSE, {})
    if not course or not np.isfinite(course.get("speed_mps", np.array([np.nan]))[i]):
        return "the trial ended before the metrics window began"
    if metric.startswith("cost_of_transport"):
        return "no forward motion in this phase (CoT = P / (m g v) needs v > 0)"
    if metric == "time_to_finish_s":
        return "the trial did not finish"
    if metric == "rise_time_s":
        return ("a fixed-frequency controller has no rise" if not run.config.controller.adaptive
                else "the frequency did not rise to 90% of its settled value")
    if metric == "stuck_rate":
        return "the layout has no step risers"
    if metric == "frequency_straight_hz":
        return "no samples on the straight"
    if phase != COURSE and not np.isfinite(run.trial_metrics[phase].get(
            "speed_mps", np.full(i + 1, np.nan))[i]):
        return "the trial did not reach this phase (or spent under 2 samples in it)"
    return "not computable from the trial's samples"


def _phase_metrics(w: Mapping[str, np.ndarray], robot: RobotSpec) -> dict[str, float]:
    m = metrics.locomotion_metrics(w, robot.mass_kg, robot.control_rate_hz)
    out = {k: float(v[0]) for k, v in m.items()}
    out["mean_frequency_hz"] = float(w["frequency_hz"].mean())
    out["mean_filtered_error"] = float(w["filtered_error"].mean())
    return out


def _course_only(run: CourseRun, i: int, whole: Mapping[str, np.ndarray], robot: RobotSpec
                 ) -> dict[str, float]:
    """The trial-level metrics of trial ``i`` (``whole``: its samples up to its finish)."""
    layout, rate = run.layout, robot.control_rate_hz
    prog = whole["progress_m"]
    stuck = [metrics.stuck_episodes(
        prog, 1.0 / rate,
        mask=(prog > r - STUCK_WINDOW_BEFORE_RISER_M) & (prog < r + STUCK_WINDOW_AFTER_RISER_M)
    )[0] > 0 for r in layout.step_positions_m]
    fin = run.result.finished_at_s[i]
    t, freq = whole["time_s"][0], whole["frequency_hz"][0]
    straight_sections = [k for k, z in enumerate(layout.sections)
                         if z.phase in (layout.sections[0].phase, SETTLED_STRAIGHT)]
    straight = np.isin(whole["section"][0], straight_sections) & (t > 5.0)
    last = int(FREQUENCY_STRAIGHT_LAST_S * rate)
    settled = float(freq[straight][-last:].mean()) if straight.any() else float("nan")
    rise = float("nan")
    if run.config.controller.adaptive and np.isfinite(settled):
        f0 = run.config.controller.frequency_hz
        reached = np.flatnonzero(freq >= f0 + RISE_FRACTION * (settled - f0))
        rise = float(t[reached[0]]) if reached.size else float("nan")
    return {"stuck_rate": float(np.mean(stuck)) if stuck else float("nan"),
            "stuck_risers": float(np.sum(stuck)),
            "risers": float(len(stuck)),
            "completed": float(np.isfinite(fin)),
            "time_to_finish_s": float(fin),
            "frequency_straight_hz": settled,
            "rise_time_s": rise}


def summarize(run: CourseRun) -> dict[str, Any]:
    """Mean, std (over trials) and per-trial values of every metric, by phase ("course"
    first; a null value has its reason under ``"null"``, by trial), plus the variation
    drawn for the trials (None: no variation)."""
    out: dict[str, Any] = {}
    for p, m in run.trial_metrics.items():
        out[p] = {}
        for k, v in m.items():
            stat = metrics.trial_stat(v)
            nulls = {str(i): _null_reason(run, i, p, k)
                     for i, x in enumerate(stat["values"]) if x is None}
            if nulls:
                stat["null"] = nulls      # trial -> why its value is null
            out[p][k] = stat
    draw = run.result.variation
    out["variation"] = None if draw is None else draw.summary()
    return out


TIMESERIES_COLUMNS = ("time_s", "frequency_hz", "tracking_error", "filtered_error")


def write_outputs(out: Path, runs: Mapping[str, CourseRun], layout: CourseLayout) -> None:
    """summary.json, timeseries.csv, layout.json, the Fig. 3C/D plots, recording.npz and
    replay.html (:func:`locoadapt.replay.write_course_replay`) for one or more controllers
    (each file written atomically; Ctrl-C waits until all are written)."""
    with deferred_interrupts():
        _write_outputs(out, runs, layout)


def _write_outputs(out: Path, runs: Mapping[str, CourseRun], layout: CourseLayout) -> None:
    from locoadapt.experiments.plots_course import (
        frequency_by_progress_figure,
        frequency_error_figure,
    )

    # summary.json: summarize() of each controller and each trial's status ("trials":
    # completed, unfinished or unstable, with the reason)
    summary = {label: {**summarize(run),
                       "trials": [trial_status(run, i) for i in range(run.config.trials)]}
               for label, run in runs.items()}
    save_json_atomic(out / "summary.json", summary)
    names = np.array([z.name for z in layout.sections])
    with atomic_writer(out / "timeseries.csv", newline="") as f:
        w = csv.writer(f)
        w.writerow(["controller", "trial", *TIMESERIES_COLUMNS, "section", "x", "y",
                    "motor_performance"])
        for label, run in runs.items():
            for i in range(run.config.trials):
                stop = int(run.end_tick[i])
                cols = zip(*(run[k][i, :stop] for k in TIMESERIES_COLUMNS),
                           names[run["section"][i, :stop]], run["body_pos"][i, :stop, 0],
                           run["body_pos"][i, :stop, 1], run["motor_performance"][i, :stop],
                           strict=True)
                w.writerows([label, i, f"{ts:.4f}", f"{fr:.4f}", f"{te:.5f}", f"{fe:.5f}", sec,
                             f"{x:.3f}", f"{y:.3f}", f"{mp:.2f}"]
                            for ts, fr, te, fe, sec, x, y, mp in cols)
    save_json_atomic(out / "layout.json", layout.to_json())
    figures = set()
    for label, run in runs.items():
        slug = run.config.controller.slug
        with atomic_path(out / f"fig3_{slug}.png") as tmp:
            frequency_error_figure(tmp, run, layout, label)
        with atomic_path(out / f"fig3_{slug}_by_position.png") as tmp:
            frequency_by_progress_figure(tmp, run, layout, label)
        figures |= {f"fig3_{slug}.png", f"fig3_{slug}_by_position.png"}
    for old in out.glob("fig3_*.png"):     # an earlier run's controller, into this folder:
        if old.name not in figures:         # its figures would mix with this run's
            old.unlink(missing_ok=True)
    from locoadapt.replay import write_course_replay

    write_course_replay(out, runs, layout)


def print_summary(summary: Mapping[str, Mapping[str, Any]], phase: str = COURSE) -> None:
    """A table of every metric of ``phase``: mean +- std over trials per controller."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"course summary, {phase} (mean +- std over trials)")
    table.add_column("metric")
    for label in summary:
        table.add_column(label)
    first = next(iter(summary.values()))[phase]
    for k in first:
        cells = []
        for label in summary:
            v = summary[label][phase].get(k, {"mean": None})
            cells.append("-" if v["mean"] is None else f"{v['mean']:.4g} +- {v['std']:.2g}")
        table.add_row(k, *cells)
    Console().print(table)


def print_demo(run: CourseRun) -> None:
    """The demo's table: settled frequency, frequency per section, CoT, tracking, finish."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"demo: one {run.label} trial on the course")
    table.add_column("quantity")
    table.add_column("value")
    tm = run.trial_metrics[COURSE]
    table.add_row("frequency settled on the straight (Hz)",
                  f"{tm['frequency_straight_hz'][0]:.2f}")
    table.add_row("DIL rise time (s)", f"{tm['rise_time_s'][0]:.0f}")
    end = int(run.end_tick[0])
    section, freq = run["section"][0, :end], run["frequency_hz"][0, :end]
    for i, z in enumerate(run.layout.sections):
        f = freq[section == i]
        if f.size:
            table.add_row(f"  frequency in '{z.name}' (Hz, mean; min-max)",
                          f"{f.mean():.2f}; {f.min():.2f}-{f.max():.2f}")
    table.add_row("cost of transport (mechanical; electrical)",
                  f"{tm['cost_of_transport'][0]:.2f}; {tm['cost_of_transport_electrical'][0]:.2f}")
    table.add_row("tracking error (rad; delayed forward model, raw)",
                  f"{tm['tracking_error_delayed'][0]:.4f}, {tm['tracking_error'][0]:.4f}")
    fin = tm["time_to_finish_s"][0]
    table.add_row("finished", "no" if np.isnan(fin) else f"yes, at {fin:.0f} s")
    Console().print(table)
