"""``locoadapt course`` and ``locoadapt demo``: the combined controller on the course
(paper sections 3.2-3.3, Figures 3 and 4).

Trials run batched: every trial is one simulation of one ``BatchSimulation``. Trials differ
by a seeded initial joint perturbation and seeded sensor noise (IMU heading noise and
joint encoder noise), since the simulation itself is deterministic.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt import metrics
from locoadapt.control.controller import ControllerConfig
from locoadapt.control.dil import DILConfig
from locoadapt.learn.checkpoint import save_json_atomic
from locoadapt.learn.rollout import morf_controller
from locoadapt.learn.weights import WeightSet, load_shipped, load_weights
from locoadapt.robots.morf import MJCF_PATH
from locoadapt.robots.morf import constants as morf
from locoadapt.sim.scene import build_model
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks.base import MODULES, Pathways
from locoadapt.tasks.course import CourseLayout, WaypointFollower, default_course

YAW_NOISE_RAD = 0.01
"""Std of the IMU heading noise per tick (rad)."""
INIT_NOISE_RAD = 0.02
"""Std of the seeded initial joint perturbation of each trial (rad)."""
JOINT_NOISE_RAD = 0.0015
"""Std of the joint position read-out noise (rad; about one XM430 encoder count x 1)."""


MORF_DIL = DILConfig(delay_steps=4, error_reduction="mean", error_gain=1.0)
"""The DIL on MORF: the paper's gains and beta = 0.02.

- ``delay_steps`` = 4: the system delay Delta_S of the simulated robot (1 tick of command
  latency + about 3 ticks of servo lag): the delay that minimises the forward-model error
  of the learned gait at 0.30 Hz.
- ``error_reduction`` = "mean": the error is the mean absolute error over the 18 joints
  (rad), so beta = 0.02 rad is a per-joint error. With the shipped weights the
  DIL-filtered error walking straight at fixed frequencies is 0.011 rad at 0.30 Hz,
  0.018 at 1.1 Hz, 0.023 at 1.3 Hz and 0.031 at 1.6 Hz, so the error reaches beta near
  1.2 Hz; on the course the DIL settles at 1.32 Hz after about 170 s (the paper: 1.13 Hz).
  With the sum (beta 18 x stricter) it could not rise at all. ``error_gain`` stays 1
  (FACTS.md section 3); ``python -m locoadapt.experiments.calibrate_dil`` measures the
  curve and the settled frequency for other gains.
"""


@dataclass(frozen=True)
class CourseConfig:
    """Settings of a course run: controller ('dil' or 'fixed'), its (start) frequency (Hz),
    number of batched trials, seed, slow-zone motor performance override, threads."""
    controller: str = "dil"            # "dil" or "fixed"
    frequency_hz: float = 0.30         # fixed mode frequency, DIL start frequency
    trials: int = 10
    seed: int = 0
    motor_performance: float | None = None   # overrides the layout's slow-zone factor
    threads: int = 0

    @property
    def label(self) -> str:
        """Controller label used in tables and file names ('DIL', '0.30 Hz', ...)."""
        return "DIL" if self.controller == "dil" else f"{self.frequency_hz:.2f} Hz"


def run_course(cfg: CourseConfig, weights: WeightSet, layout: CourseLayout | None = None,
               progress: bool = True, video: Path | None = None) -> dict[str, Any]:
    """Run ``cfg.trials`` batched trials; returns the recorded arrays and per-trial metrics."""
    layout = layout or default_course()
    n = cfg.trials
    model = build_model(MJCF_PATH, layout.boxes())
    sim = BatchSimulation(model, n, SimulationConfig(n_threads=cfg.threads))
    base = weights.base
    ctrl = morf_controller(
        n, base, weights.module_stack(MODULES),
        ControllerConfig(frequency_hz=cfg.frequency_hz, adapt_frequency=cfg.controller == "dil",
                         dil=MORF_DIL),
    )
    pathways = Pathways(n, MODULES)
    follower = WaypointFollower(layout, n)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 11]))
    n_ticks = int(layout.max_time_s * morf.control_rate_hz)
    keys = ("time_s", "frequency_hz", "filtered_error", "tracking_error", "section", "x", "y",
            "motor_performance", "progress_m", "yaw", "desired_heading", "roll", "pitch",
            "z", "power_w", "slipping", "contact")
    rec = {k: [] for k in keys}
    finished_at = np.full(n, np.nan)
    writer = None
    if video is not None:
        from locoadapt.sim.render import VideoWriter

        # time-lapse: 4 frames per simulated second, played at 30 fps (7.5x)
        writer = VideoWriter(sim, video, every=15, fps=30, progress=False)
        writer.__enter__()
    obs = sim.reset(rng, INIT_NOISE_RAD)
    prev_cmd = sim.ctrl[:, sim._act].copy()
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    done = np.zeros(n, dtype=bool)
    with Progress(TextColumn(f"[bold]course {cfg.label}"), BarColumn(),
                  TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                  disable=not progress) as bar:
        job = bar.add_task("course", total=n_ticks, info="")
        for k in range(n_ticks):
            xy = obs.body_pos[:, :2]
            s = layout.progress(xy)
            sim.set_motor_performance(layout.motor_performance(s, cfg.motor_performance))
            desired = follower(xy)
            obs.yaw = obs.yaw + rng.normal(0, YAW_NOISE_RAD, n)
            signals = pathways(obs, desired)
            measured = obs.joint_pos + rng.normal(0, JOINT_NOISE_RAD, obs.joint_pos.shape)
            cmd = ctrl.step(signals, measured)
            rec["time_s"].append(np.full(n, sim.time_s))
            rec["frequency_hz"].append(ctrl.frequency_hz.copy())
            rec["filtered_error"].append(ctrl.filtered_error)
            rec["tracking_error"].append(np.abs(prev_cmd - obs.joint_pos).mean(axis=1))
            rec["section"].append(layout.section_index(s))
            rec["x"].append(xy[:, 0].copy())
            rec["y"].append(xy[:, 1].copy())
            rec["motor_performance"].append(sim.motor_performance.copy())
            rec["progress_m"].append(s)
            rec["yaw"].append(obs.yaw.copy())
            rec["desired_heading"].append(desired.copy())
            rec["roll"].append(obs.roll.copy())
            rec["pitch"].append(obs.pitch.copy())
            rec["z"].append(obs.body_pos[:, 2].copy())
            rec["power_w"].append(np.abs(obs.joint_torque * obs.joint_vel).sum(axis=1))
            rec["slipping"].append(obs.foot_speed > 0.025)
            rec["contact"].append(obs.foot_contact.copy())
            prev_cmd = sim.ctrl[:, sim._act].copy()
            obs = sim.step(cmd)
            if writer is not None:
                writer.capture()
            newly = ~done & (s >= layout.length_m - 0.3)
            finished_at[newly] = sim.time_s
            done |= newly
            if k % 60 == 0:
                bar.update(job, completed=k, info=(
                    f"t={sim.time_s:5.0f}s f={np.mean(ctrl.frequency_hz):.2f}Hz "
                    f"done {int(done.sum())}/{n}"))
            if done.all() or (sim.unstable | done).all():
                break
        bar.update(job, completed=n_ticks)
    if writer is not None:
        writer.__exit__(None, None, None)
    data = {k: np.stack(v, axis=1) for k, v in rec.items()}
    data["finished_at_s"] = finished_at
    data["unstable"] = sim.unstable.copy()
    data["trial_metrics"] = trial_metrics(data, layout)
    data["config"] = cfg
    return data


def finish_tick(d: dict[str, np.ndarray], i: int) -> int:
    """Number of recorded ticks of trial ``i`` up to its finish (all of them if unfinished):
    the batch runs on for the other trials, and what a finished robot does then is not part
    of its trial."""
    t_len = d["x"].shape[1]
    fin = d["finished_at_s"][i]
    return t_len if np.isnan(fin) else min(t_len, int(fin * morf.control_rate_hz))


def trial_metrics(d: dict[str, np.ndarray], layout: CourseLayout) -> dict[str, np.ndarray]:
    """Per-trial metrics over [1.3 s, finish] (or the whole trial if unfinished)."""
    n, t_len = d["x"].shape
    dt = 1.0 / morf.control_rate_hz
    k0 = int(morf.metrics_start_s * morf.control_rate_hz)
    out = {k: np.zeros(n) for k in ("cot", "tracking_error", "heading_error", "roll", "tilt",
                                    "slippage", "stuck_rate", "completed", "time_to_finish_s",
                                    "frequency_straight_hz", "mean_speed_mps",
                                    "mean_power_w")}
    for i in range(n):
        end = finish_tick(d, i)
        sl = slice(k0, max(end, k0 + 2))
        s = d["progress_m"][i, sl]
        duration = (sl.stop - sl.start) * dt
        v = max((s[-1] - s[0]) / duration, 1e-6)
        out["mean_speed_mps"][i] = v
        out["mean_power_w"][i] = d["power_w"][i, sl].mean()
        out["cot"][i] = out["mean_power_w"][i] / (morf.total_mass_kg * morf.gravity_mps2 * v)
        out["tracking_error"][i] = d["tracking_error"][i, sl].mean()
        err = np.angle(np.exp(1j * (d["yaw"][i, sl] - d["desired_heading"][i, sl])))
        out["heading_error"][i] = np.abs(err).mean()
        out["roll"][i] = np.abs(d["roll"][i, sl]).mean()
        out["tilt"][i] = np.abs(d["pitch"][i, sl]).mean()
        contact = d["contact"][i, sl]
        slip = d["slipping"][i, sl] & contact
        per_leg = slip.sum(axis=0) / np.maximum(contact.sum(axis=0), 1)
        out["slippage"][i] = per_leg.max()
        stuck = 0
        for riser in layout.step_positions_m:
            mask = (d["progress_m"][i] > riser - 0.45) & (d["progress_m"][i] < riser + 0.35)
            eps = metrics.stuck_episodes(d["progress_m"][i][None], dt, mask=mask[None])
            stuck += int(eps[0] > 0)
        out["stuck_rate"][i] = stuck / max(len(layout.step_positions_m), 1)
        out["completed"][i] = float(not np.isnan(d["finished_at_s"][i]))
        out["time_to_finish_s"][i] = d["finished_at_s"][i]
        straight = (d["section"][i] == 0) & (np.arange(t_len) * dt > 5.0) & (np.arange(t_len) < end)
        out["frequency_straight_hz"][i] = (d["frequency_hz"][i, straight][-120:].mean()
                                           if straight.any() else np.nan)
    return out


SUMMARY_KEYS = ("cot", "tracking_error", "heading_error", "roll", "tilt", "slippage",
                "stuck_rate", "completed", "time_to_finish_s", "frequency_straight_hz",
                "mean_speed_mps", "mean_power_w")
"""Per-trial metrics over [1.3 s, finish]: CoT = P / (m g v) (P the mean of sum |torque x
joint speed|, W; v the mean speed along the path, m/s); raw tracking error (rad, mean over
joints of |applied command - joint position|); heading error (rad, mean |yaw - heading to
the current waypoint|); mean |roll|, |tilt| (rad); slippage (worst leg's fraction of
contact time with the foot faster than 0.025 m/s); stuck_rate (fraction of the three step
risers at which the robot made < 0.02 m progress in some 3 s window); completed (0/1);
time_to_finish_s; frequency_straight_hz (mean CPG frequency over the last 2 s on the
straight); mean_speed_mps; mean_power_w."""


def summarize(data: dict[str, Any]) -> dict[str, dict[str, float]]:
    """Mean, std and per-trial values of every summary metric of one controller's trials."""
    tm = data["trial_metrics"]
    out = {}
    for k in SUMMARY_KEYS:
        v = np.asarray(tm[k], dtype=float)
        out[k] = {"mean": _nan(np.nanmean(v)) if np.isfinite(v).any() else None,
                  "std": _nan(np.nanstd(v)) if np.isfinite(v).any() else None,
                  "values": [None if not np.isfinite(x) else float(x) for x in v]}
    return out


def _nan(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


def write_outputs(out: Path, results: dict[str, dict[str, Any]], layout: CourseLayout) -> None:
    """timeseries.csv, summary.json and the Fig. 3C/D plot for one or more controllers."""
    out.mkdir(parents=True, exist_ok=True)
    summary = {label: summarize(d) for label, d in results.items()}
    save_json_atomic(out / "summary.json", summary)
    with (out / "timeseries.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["controller", "trial", "time_s", "frequency_hz", "tracking_error",
                    "filtered_error", "section", "x", "y", "motor_performance"])
        names = np.array([z.name for z in layout.sections])
        for label, d in results.items():
            n = d["x"].shape[0]
            for i in range(n):
                stop = finish_tick(d, i)
                cols = zip(*(d[k][i, :stop] for k in ("time_s", "frequency_hz",
                                                     "tracking_error", "filtered_error")),
                           names[d["section"][i, :stop]], d["x"][i, :stop], d["y"][i, :stop],
                           d["motor_performance"][i, :stop], strict=True)
                w.writerows([label, i, f"{ts:.4f}", f"{f:.4f}", f"{te:.5f}", f"{fe:.5f}", sec,
                             f"{x:.3f}", f"{y:.3f}", f"{mp:.2f}"]
                            for ts, f, te, fe, sec, x, y, mp in cols)
    (out / "layout.json").write_text(json.dumps(layout.to_json(), indent=2))
    from locoadapt.experiments.plots_course import (
        frequency_by_progress_figure,
        frequency_error_figure,
    )

    for label, d in results.items():
        frequency_error_figure(out / f"fig3_{_slug(label)}.png", d, layout, label)
        frequency_by_progress_figure(out / f"fig3_{_slug(label)}_by_position.png", d, layout,
                                     label)


def _slug(label: str) -> str:
    return label.replace(" ", "").replace(".", "p").lower()


def _weights(spec: str | None) -> WeightSet:
    return load_shipped() if spec is None else load_weights(spec)


def course_command(args) -> int:
    """``locoadapt course``: run the trials, write timeseries.csv, summary.json and Fig. 3."""
    if args.write_layout is not None:
        layout = default_course(step_height_m=args.step_height or 0.04,
                                slow_performance=args.motor_performance or 0.7)
        args.write_layout.write_text(json.dumps(layout.to_json(), indent=2))
        print(f"course layout written to {args.write_layout}")
        return 0
    layout = CourseLayout.load(args.layout) if args.layout else default_course()
    cfg = CourseConfig(controller=args.controller, frequency_hz=args.frequency,
                       trials=args.trials, seed=args.seed,
                       motor_performance=args.motor_performance, threads=args.threads)
    if args.controller == "dil" and args.frequency != 0.30:
        print("note: --frequency sets the DIL's start frequency")
    data = run_course(cfg, _weights(args.weights), layout, video=args.video)
    write_outputs(args.out, {cfg.label: data}, layout)
    _print_summary({cfg.label: summarize(data)})
    print(f"outputs in {args.out}")
    return 0


def demo_command(args) -> int:
    """``locoadapt demo``: one DIL trial on the course with the shipped weights, a summary
    table and the Fig. 3 plot."""
    layout = default_course()
    cfg = CourseConfig(controller="dil", trials=1, seed=args.seed)
    from locoadapt.learn.weights import shipped_weights_dir

    print(f"demo: DIL controller on the course, shipped weights from {shipped_weights_dir()}")
    data = run_course(cfg, load_shipped(), layout, video=args.video)
    write_outputs(args.out, {cfg.label: data}, layout)
    from rich.console import Console
    from rich.table import Table

    table = Table(title="demo: one DIL trial on the course")
    table.add_column("quantity")
    table.add_column("value")
    tm = data["trial_metrics"]
    table.add_row("frequency settled on the straight (Hz)", f"{tm['frequency_straight_hz'][0]:.2f}")
    for i, z in enumerate(layout.sections):
        m = data["section"][0] == i
        if m.any():
            f = data["frequency_hz"][0, m]
            table.add_row(f"  frequency in '{z.name}' (Hz, mean; min-max)",
                          f"{f.mean():.2f}; {f.min():.2f}-{f.max():.2f}")
    table.add_row("cost of transport", f"{tm['cot'][0]:.2f}")
    table.add_row("tracking error (rad, raw mean)", f"{tm['tracking_error'][0]:.4f}")
    fin = tm["time_to_finish_s"][0]
    table.add_row("finished", "no" if np.isnan(fin) else f"yes, at {fin:.0f} s")
    Console().print(table)
    print(f"figure: {args.out / 'fig3_dil.png'}")
    return 0


def _print_summary(summary: dict[str, dict[str, dict[str, float]]]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title="course summary (mean +- std over trials)")
    table.add_column("metric")
    for label in summary:
        table.add_column(label)
    for k in SUMMARY_KEYS:
        cells = []
        for label in summary:
            v = summary[label][k]
            cells.append("-" if v["mean"] is None else f"{v['mean']:.3f} +- {v['std']:.3f}")
        table.add_row(k, *cells)
    Console().print(table)
