"""Evaluation of learned weights: seeded rollouts per task, with and without each module."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.control.controller import ControllerConfig
from locoadapt.learn.checkpoint import save_json_atomic
from locoadapt.learn.rollout import RolloutResult, run_rollouts
from locoadapt.learn.weights import WeightSet
from locoadapt.robots.morf import constants as morf
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks import MODULES, Task, get_task
from locoadapt.tasks.climb import on_plate

LAST_SECONDS_HEADING = 5.0
INIT_NOISE_RAD = 0.02
"""Seeded initial joint perturbation of evaluation rollouts (rad): the simulation is
deterministic, so this is what makes the 10 evaluation rollouts differ."""


def rollouts(task: Task, weights: WeightSet, n: int, seed: int, modules: tuple[str, ...],
             threads: int = 0, frequency_hz: float = 0.30) -> RolloutResult:
    """``n`` seeded rollouts of ``task`` with the given modules enabled (others zero)."""
    sim = BatchSimulation(task.build_model(), n, SimulationConfig(n_threads=threads))
    base = np.broadcast_to(weights.base, (n,) + weights.base.shape)
    mods = [np.broadcast_to(w, (n,) + w.shape) for w in weights.module_stack(modules)]
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    return run_rollouts(task, sim, base, mods, ControllerConfig(frequency_hz=frequency_hz), rng,
                        record=True, init_noise_rad=INIT_NOISE_RAD)


def summarize(task: Task, res: RolloutResult) -> dict[str, Any]:
    """Metrics of evaluation rollouts (mean, std, values), falls, and the task's success
    measure."""
    rec = res.recording
    out: dict[str, Any] = {k: _stat(v) for k, v in res.metrics.items()}
    out.update({f"term_{k}": _stat(v) for k, v in res.terms.items()})
    out["reward"] = _stat(res.rewards)
    pos = rec["body_pos"]
    fell = (pos[:, int(task.metrics_start_s * 60):, 2].min(axis=1) < 0.05) | res.unstable
    out["fell"] = int(fell.sum())
    if task.name == "steer":
        k0 = rec.n_recorded - int(LAST_SECONDS_HEADING * task.control_rate_hz)
        err = np.abs(np.angle(np.exp(1j * (rec["yaw"][:, k0:] - rec["desired_heading"][:, k0:]))))
        out["heading_error_last5s_rad"] = _stat(err.mean(axis=1))
    if task.name == "climb":
        out["on_plate"] = int(on_plate(pos[:, -1]).sum())
    out["n"] = int(len(res.rewards))
    return out


def _stat(v: np.ndarray) -> dict[str, float]:
    v = np.asarray(v, dtype=float)
    return {"mean": float(np.mean(v)), "std": float(np.std(v)), "values": v.tolist()}


def evaluate(task_name: str, weights: WeightSet, n: int = 10, seed: int = 0,
             out_dir: Path | None = None, threads: int = 0) -> dict[str, Any]:
    """Evaluate ``weights`` on ``task_name``: with all of the task's modules, and without
    each of them; writes ``evaluation.json`` and the with/without figures to ``out_dir``."""
    task = get_task(task_name)
    results = {"with": rollouts(task, weights, n, seed, task.uses_modules, threads)}
    report: dict[str, Any] = {"task": task_name, "seed": seed, "n": n,
                              "with_modules": list(task.uses_modules),
                              "with": summarize(task, results["with"])}
    for m in task.uses_modules:
        others = tuple(x for x in task.uses_modules if x != m)
        results[f"without_{m}"] = rollouts(task, weights, n, seed, others, threads)
        report[f"without_{m}"] = summarize(task, results[f"without_{m}"])
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        save_json_atomic(out_dir / "evaluation.json", report)
        _figures(task, results, out_dir)
    return report


def _figures(task: Task, results: dict[str, RolloutResult], out: Path) -> None:
    from locoadapt.experiments.plots import joint_pattern_figure, with_without_figure

    w = results["with"].recording
    t = w["time_s"][0]
    leg = 0
    for m in task.uses_modules:
        wo = results[f"without_{m}"].recording
        if m == "steer":
            err_w = np.rad2deg(np.angle(np.exp(1j * (w["yaw"] - w["desired_heading"]))))
            err_wo = np.rad2deg(np.angle(np.exp(1j * (wo["yaw"] - wo["desired_heading"]))))
            with_without_figure(out / "heading_error.png", t, np.abs(err_w), np.abs(err_wo),
                                "|heading error| (deg)", "Steering: heading error (Fig. 2F)")
        if m == "climb":
            # normalised by the flat-ground reading at the standing pose; misses and longer
            # readings (body pitched up) count as 1
            ground = morf.flat_ground_range_m
            rw, rwo = (np.clip(np.where(r < 0, ground, r) / ground, 0.0, 1.0)
                       for r in (w["range_m"], wo["range_m"]))
            with_without_figure(out / "distance_sensor.png", t, rw, rwo, "normalised distance",
                                "Climbing: optic distance sensor (Fig. 2J)")
        sl = slice(3 * leg, 3 * leg + 3)
        joint_pattern_figure(out / f"joint_patterns_{m}.png", t, w["commands"][0, :, sl],
                             wo["commands"][0, :, sl],
                             f"Left front leg commands with / without the {m} module")


__all__ = ["evaluate", "MODULES"]
