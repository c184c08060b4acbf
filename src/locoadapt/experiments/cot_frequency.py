"""Cost of transport against CPG frequency (issue 16, item 3), with the DIL's settled
frequency marked: does adaptation land near the efficient frequency?

Straight walks of the shipped weights at fixed frequencies (0.30 to 1.6 Hz; seeded,
trial-to-trial variation, :func:`locoadapt.experiments.convergence.walk_figures`) give the
mechanical CoT (the paper's sum |tau omega|), the electrical CoT of the servos' DC-motor
model with the standby current and without it. The DIL's settled frequency comes from DIL
trials on the course's first straight (``dil_seconds`` of them, from 0.30 Hz; the mean
CPG frequency over their last ``settled_window_s``). With ``course_trials`` > 0 the
same CoTs are measured on the whole course (turns, the wall, the slow-motor zone, the
steps) at ``course_frequencies_hz`` and for the DIL itself, whose point sits at its mean
CPG frequency over the course. Writes ``cot_frequency.json``, ``cot_frequency.md`` and
``cot_frequency.png`` (a panel per setting).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.experiments.convergence import walk_figures
from locoadapt.experiments.course import DIL, ControllerSpec
from locoadapt.io import atomic_files, deferred_interrupts, save_json_atomic, write_text_atomic
from locoadapt.learn.weights import WeightSet
from locoadapt.metrics import trial_stat

COTS: tuple[tuple[str, str], ...] = (
    ("cost_of_transport", "mechanical (paper: sum |tau omega|)"),
    ("cost_of_transport_electrical", "electrical, with standby"),
    ("cost_of_transport_electrical_no_standby", "electrical, motors only"),
)


@dataclass(frozen=True)
class CotFrequencyConfig:
    frequencies_hz: tuple[float, ...] = tuple(np.round(np.arange(0.3, 1.61, 0.1), 2))
    rollouts: int = 4
    seconds: float = 10.0
    dil_trials: int = 2
    dil_seconds: float = 150.0
    settled_window_s: float = 30.0
    seed: int = 0
    threads: int = 0
    physics_timestep_s: float | None = None
    course_trials: int = 0
    course_frequencies_hz: tuple[float, ...] = (0.3, 0.6, 0.9, 1.2, 1.6)

    def __post_init__(self) -> None:
        if self.course_trials < 0:
            raise ValueError("CotFrequencyConfig.course_trials: expected >= 0")
        if self.course_trials and not self.course_frequencies_hz:
            raise ValueError("CotFrequencyConfig.course_frequencies_hz: expected at least one")
        if not self.frequencies_hz:
            raise ValueError("CotFrequencyConfig.frequencies_hz: expected at least one")
        if self.dil_trials > 0 and not self.dil_seconds > self.settled_window_s:
            raise ValueError("CotFrequencyConfig.dil_seconds: expected more than the "
                             "settled window")


def dil_settled_frequency(weights: WeightSet, cfg: CotFrequencyConfig) -> dict[str, Any]:
    """The DIL's settled frequency on the course's first straight: ``dil_trials`` trials
    of ``dil_seconds`` from 0.30 Hz, mean CPG frequency over the last
    ``settled_window_s`` (per trial)."""
    from locoadapt.experiments.course import CourseConfig, run_course
    from locoadapt.tasks.course import default_course

    layout = default_course(max_time_s=cfg.dil_seconds)
    run = run_course(CourseConfig(controller=DIL, trials=cfg.dil_trials, seed=cfg.seed,
                                  threads=cfg.threads,
                                  physics_timestep_s=cfg.physics_timestep_s),
                     weights, layout, progress=False)
    rec = run.result.recording
    t, f = rec["time_s"], rec["frequency_hz"]
    late = t >= t[:, -1:] - cfg.settled_window_s
    settled = np.array([f[i][late[i]].mean() for i in range(len(f))])
    progress = rec["progress_m"][:, -1]
    return {"settled_hz": trial_stat(settled), "seconds": float(t[0, -1]),
            "progress_m": progress.tolist()}


COURSE_KEYS = ("completed", "time_to_finish_s", "mean_frequency_hz")
"""Course figures kept beside the CoTs (per trial: finished, its time, the mean CPG
frequency over the course)."""


def course_points(weights: WeightSet, cfg: CotFrequencyConfig, layout: Any = None,
                  progress: bool = True) -> dict[str, Any]:
    """The CoTs over the whole course (``layout``, default the paper's) for each fixed
    frequency of ``cfg.course_frequencies_hz`` and for the DIL, ``cfg.course_trials``
    seeded trials each (the same variation draws for every controller)."""
    from locoadapt.experiments.course import CourseConfig, run_course
    from locoadapt.tasks.course import default_course

    layout = layout or default_course()
    t0 = time.perf_counter()
    out: dict[str, Any] = {"fixed": [], "dil": None}
    specs = [ControllerSpec(adaptive=False, frequency_hz=float(f))
             for f in cfg.course_frequencies_hz] + [DIL]
    for spec in specs:
        run = run_course(CourseConfig(controller=spec, trials=cfg.course_trials,
                                      seed=cfg.seed, threads=cfg.threads,
                                      physics_timestep_s=cfg.physics_timestep_s),
                         weights, layout, progress=False)
        m = run.trial_metrics["course"]
        point = {"frequency_hz": None if spec.adaptive else float(spec.frequency_hz),
                 **{k: trial_stat(m[k]) for k, _ in COTS},
                 **{k: trial_stat(m[k]) for k in COURSE_KEYS if k in m}}
        if spec.adaptive:
            out["dil"] = point
        else:
            out["fixed"].append(point)
        if progress:
            print(f"cot-frequency: the course, {spec.label} done "
                  f"({time.perf_counter() - t0:.0f} s)")
    return out


def run(cfg: CotFrequencyConfig, weights: WeightSet, progress: bool = True) -> dict[str, Any]:
    t0 = time.perf_counter()
    points = []
    for f in cfg.frequencies_hz:
        dt = cfg.physics_timestep_s or weights.robot.physics_timestep_s
        r = walk_figures(weights, ControllerSpec(adaptive=False, frequency_hz=float(f)), dt,
                         cfg.rollouts, cfg.seconds, cfg.seed, cfg.threads)
        points.append({"frequency_hz": float(f),
                       **{k: trial_stat(r[k]) for k, _ in COTS},
                       "speed_mps": trial_stat(r["speed_mps"]),
                       "mean_electrical_power_w": trial_stat(r["mean_electrical_power_w"]),
                       "mean_motor_power_w": trial_stat(r["mean_motor_power_w"]),
                       "mean_power_w": trial_stat(r["mean_power_w"])})
        if progress:
            print(f"cot-frequency: {f:g} Hz done ({time.perf_counter() - t0:.0f} s)")
    dil = dil_settled_frequency(weights, cfg) if cfg.dil_trials > 0 else None
    course = course_points(weights, cfg, progress=progress) if cfg.course_trials else None
    minima = {}
    for k, _ in COTS:
        means = [p[k]["mean"] for p in points]
        ok = [i for i, m in enumerate(means) if m is not None]
        minima[k] = points[min(ok, key=lambda i: means[i])]["frequency_hz"] if ok else None
    standby = weights.robot.motor_model.standby_power_w(weights.robot.n_joints)
    return {"config": {k: (list(v) if isinstance(v, tuple) else v)
                       for k, v in vars(cfg).items()},
            "points": points, "dil": dil, "minimum_hz": minima, "standby_w": standby,
            "course": course, "wall_s": time.perf_counter() - t0}


def render(result: dict[str, Any]) -> str:
    cfg = result["config"]
    lines = ["# Cost of transport against CPG frequency", "",
             f"Straight walks, {cfg['rollouts']} seeded rollouts of {cfg['seconds']:g} s per "
             f"frequency, shipped weights; standby {result['standby_w']:.2f} W. Mean (std).",
             "", "| Hz | speed (m/s) | CoT mechanical | CoT electrical | CoT electrical, no "
             "standby |", "|---|---|---|---|---|"]

    def cell(s):
        return "-" if s["mean"] is None else f"{s['mean']:.3g} ({s['std']:.2g})"

    for p in result["points"]:
        lines.append(f"| {p['frequency_hz']:g} | {cell(p['speed_mps'])} | "
                     + " | ".join(cell(p[k]) for k, _ in COTS) + " |")
    lines += ["", "Lowest mean CoT at: " + "; ".join(
        f"{label} {result['minimum_hz'][k]:g} Hz" for k, label in COTS
        if result["minimum_hz"][k] is not None) + "."]
    if result["dil"] is not None:
        d = result["dil"]["settled_hz"]
        lines.append(f"The DIL settles at {d['mean']:.3f} Hz (std {d['std']:.3f}, "
                     f"{len(d['values'])} trials, the last {cfg['settled_window_s']:g} s of "
                     f"{result['dil']['seconds']:.0f} s on the course's first straight).")
    course = result.get("course")
    if course is not None:
        lines += ["", "## The whole course", "",
                  f"{cfg['course_trials']} seeded trials per controller on the paper's course "
                  "(the same robots for every controller); CoT over the whole run. Mean (std).",
                  "", "| controller | mean Hz | completed | CoT mechanical | CoT electrical | "
                  "CoT electrical, no standby |", "|---|---|---|---|---|---|"]
        rows = [(f"{p['frequency_hz']:g} Hz", p) for p in course["fixed"]]
        rows.append(("DIL", course["dil"]))
        for name, p in rows:
            hz = p.get("mean_frequency_hz", {"mean": None, "std": None})
            done = p.get("completed", {"mean": None})["mean"]
            share = "-" if done is None else f"{done:.0%}"
            lines.append(f"| {name} | {cell(hz)} | {share} | "
                         + " | ".join(cell(p[k]) for k, _ in COTS) + " |")
    lines.append(f"Wall time {result['wall_s']:.0f} s.")
    return "\n".join(lines) + "\n"


def figure(path: Path, result: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    course = result.get("course")
    fig, axes = plt.subplots(1, 2 if course else 1, figsize=(13 if course else 7, 4.5),
                             squeeze=False)
    ax = axes[0, 0]
    _cot_lines(ax, result["points"])
    if result["dil"] is not None and result["dil"]["settled_hz"]["mean"] is not None:
        x = result["dil"]["settled_hz"]["mean"]
        ax.axvline(x, color="k", ls="--", label=f"DIL settles at {x:.2f} Hz")
    ax.set(xlabel="CPG frequency (Hz)", ylabel="cost of transport",
           title="Straight walking: CoT against frequency")
    ax.legend()
    if course:
        ax = axes[0, 1]
        colours = _cot_lines(ax, course["fixed"])
        d = course["dil"]
        x = d.get("mean_frequency_hz", {}).get("mean")
        for (k, _), c in zip(COTS, colours, strict=True):
            if x is not None and d[k]["mean"] is not None:
                ax.errorbar([x], [d[k]["mean"]], yerr=[d[k]["std"] or 0.0], marker="*",
                            ms=14, color=c, capsize=3, ls="none")
        if x is not None:
            ax.axvline(x, color="k", ls="--", label=f"DIL (stars), mean {x:.2f} Hz")
        ax.set(xlabel="CPG frequency (Hz; the DIL's: its mean over the course)",
               ylabel="cost of transport", title="The whole course: CoT against frequency")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _cot_lines(ax: Any, points: list[dict[str, Any]]) -> list[Any]:
    """One line per CoT of ``points`` (mean +- std over the trials); their colours."""
    f = [p["frequency_hz"] for p in points]
    colours = []
    for k, label in COTS:
        m = np.array([np.nan if p[k]["mean"] is None else p[k]["mean"] for p in points])
        s = np.array([np.nan if p[k]["std"] is None else p[k]["std"] for p in points])
        line = ax.errorbar(f, m, yerr=s, marker="o", capsize=3, label=label)
        colours.append(line.lines[0].get_color())
    return colours


def write(out: Path, result: dict[str, Any]) -> None:
    out = Path(out)
    with deferred_interrupts(), atomic_files(out) as tmp:
        save_json_atomic(tmp / "cot_frequency.json", result)
        write_text_atomic(tmp / "cot_frequency.md", render(result))
        figure(tmp / "cot_frequency.png", result)
