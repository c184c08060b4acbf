"""``locoadapt study robots``: every registered robot walking straight with its shipped
weights, side by side (issue 19: the quadruped's table beside MORF's).

Per robot, ``trials`` seeded trials of ``seconds`` on a straight (the course task with a
straight longer than any robot walks in the time, so that the DIL, the IMU heading and the
variation are the course's), once with the DIL from 0.30 Hz and once at a fixed 0.30 Hz
(the learning frequency). Over the last ``settled_window_s`` of each trial: the walking
speed, the electrical cost of transport with and without the servos' standby current
(:func:`locoadapt.metrics.locomotion_metrics`), the raw joint tracking error, and the mean
CPG frequency (for the DIL: its settled frequency). The same seed gives every robot and
controller the same variation draws where the robots share the variation's structure.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt import metrics
from locoadapt.errors import UserError
from locoadapt.io import save_json_atomic, write_text_atomic
from locoadapt.robots import get_robot, robot_names
from locoadapt.robots.listing import shipped_tasks

FIGURES = (("speed_mps", "speed (m/s)", "{:.3f}"),
           ("cost_of_transport_electrical", "CoT electrical", "{:.2f}"),
           ("cost_of_transport_electrical_no_standby", "CoT without standby", "{:.2f}"),
           ("tracking_error", "tracking error (rad)", "{:.4f}"),
           ("frequency_hz", "frequency (Hz)", "{:.3f}"),
           ("frequency_drift_hz", "drift (Hz)", "{:+.3f}"))
"""(key, column title, format) of the table, in order. ``frequency_drift_hz``: the mean CPG
frequency of the last window minus that of the window before it (how far from settled
the DIL still is)."""


@dataclass(frozen=True)
class RobotsStudyConfig:
    """Settings of the study (saved in ``robots.json``)."""

    robots: tuple[str, ...] = ()
    """Registered robots to compare (empty: every robot that ships walk weights)."""
    trials: int = 5
    seconds: float = 300.0
    settled_window_s: float = 30.0
    seed: int = 0
    threads: int = 0

    def __post_init__(self) -> None:
        for name in self.robots:
            if name not in robot_names():
                raise UserError(f"--robots: unknown robot {name!r}; expected names among "
                                f"{', '.join(robot_names())}")
        if self.trials < 1:
            raise UserError(f"--trials: expected a positive integer, got {self.trials}")
        if not self.seconds > 2 * self.settled_window_s + 5.0:
            raise UserError(f"--seconds: expected more than two settled windows "
                            f"(2 x {self.settled_window_s:g} s) + 5 s, got {self.seconds:g}")


def compared_robots(cfg: RobotsStudyConfig) -> tuple[str, ...]:
    """The robots of ``cfg`` (all registered robots that ship walk weights if none named);
    :class:`UserError` for a named robot without shipped weights."""
    if cfg.robots:
        for name in cfg.robots:
            if "walk" not in shipped_tasks(get_robot(name)):
                raise UserError(f"--robots: {name} ships no walk weights (learn them with "
                                f"locoadapt learn walk --robot {name}, then ship them)")
        return cfg.robots
    return tuple(n for n in robot_names() if "walk" in shipped_tasks(get_robot(n)))


def straight_layout(seconds: float):
    """The course with a first straight no robot finishes in ``seconds`` (1 m/s), ending
    the trial at ``seconds``."""
    from locoadapt.tasks.course import default_course

    return default_course(straight_m=max(10.0, seconds * 1.0), settled_m=5.0,
                          max_time_s=seconds)


def settled_figures(run: Any, robot: Any, window_s: float) -> dict[str, np.ndarray]:
    """(trials,) figures of :data:`FIGURES` over the last ``window_s`` of each trial (NaN
    for an unstable trial)."""
    rec = run.result.recording
    rate = robot.control_rate_hz
    n = run.config.trials
    out = {k: np.full(n, np.nan) for k, _, _ in FIGURES}
    for i in range(n):
        end = int(run.end_tick[i])
        width = int(round(window_s * rate))
        start = end - width
        if run.result.unstable[i] or start - width < int(round(robot.metrics_start_s * rate)):
            continue
        w = rec.window(start, end, sims=i)
        before = rec.window(start - width, start, sims=i)
        m = metrics.locomotion_metrics(w, robot.mass_kg, rate)
        m["frequency_hz"] = np.array([w["frequency_hz"].mean()])
        m["frequency_drift_hz"] = m["frequency_hz"] - before["frequency_hz"].mean()
        for k, _, _ in FIGURES:
            out[k][i] = float(m[k][0])
    return out


def run(cfg: RobotsStudyConfig, progress: bool = True) -> dict[str, Any]:
    """The study: per robot, per controller (DIL, fixed 0.30 Hz), the trials' figures."""
    from locoadapt.experiments.course import DIL, ControllerSpec, CourseConfig, run_course
    from locoadapt.learn.weights import load_shipped

    controllers = (DIL, ControllerSpec(adaptive=False, frequency_hz=0.30))
    layout = straight_layout(cfg.seconds)
    result: dict[str, Any] = {"config": {**asdict(cfg), "robots": list(cfg.robots)},
                              "robots": {}}
    for name in compared_robots(cfg):
        robot = get_robot(name)
        weights = load_shipped(robot)
        rows = {}
        for spec in controllers:
            if progress:
                print(f"{name}: {spec.label}, {cfg.trials} trials of {cfg.seconds:g} s")
            course = run_course(CourseConfig(controller=spec, trials=cfg.trials, seed=cfg.seed,
                                             threads=cfg.threads), weights, layout,
                                progress=progress)
            figs = settled_figures(course, robot, cfg.settled_window_s)
            rows[spec.label] = {k: metrics.trial_stat(v) for k, v in figs.items()}
            rows[spec.label]["unstable"] = int(course.result.unstable.sum())
        result["robots"][name] = {"description": robot.description,
                                  "legs": robot.n_legs, "joints": robot.n_joints,
                                  "mass_kg": robot.mass_kg, "controllers": rows}
    return result


def table(result: dict[str, Any]) -> str:
    """The Markdown table: a row per robot and controller, mean +- std over the trials."""
    head = ["robot", "controller", *(t for _, t, _ in FIGURES), "unstable"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, r in result["robots"].items():
        for label, row in r["controllers"].items():
            cells = []
            for k, _, fmt in FIGURES:
                s = row[k]
                cells.append("-" if s["mean"] is None else
                             f"{fmt.format(s['mean'])} +- {fmt.format(s['std']).lstrip('+')}")
            lines.append(f"| {name} | {label} | " + " | ".join(cells)
                         + f" | {row['unstable']} |")
    return "\n".join(lines)


def render(result: dict[str, Any]) -> str:
    c = result["config"]
    return (f"Robots walking straight, shipped weights: {c['trials']} seeded trials of "
            f"{c['seconds']:g} s (seed {c['seed']}), figures over the last "
            f"{c['settled_window_s']:g} s (mean +- std over trials)\n\n{table(result)}\n")


def write(out: Path, result: dict[str, Any]) -> list[Path]:
    """``robots.json`` and ``robots.md`` in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [save_json_atomic(out / "robots.json", result), out / "robots.md"]
    write_text_atomic(paths[1], render(result))
    return paths
