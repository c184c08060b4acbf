"""Evaluation of learned weights: seeded rollouts of a task, with and without each module.

An evaluation written to a folder also records every rollout's pose at 30 Hz
(``recording.npz``, :mod:`locoadapt.replay.recording`) and writes ``replay.html`` (the first
rollout with and without each module), which ``locoadapt replay DIR`` rewrites."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt import metrics
from locoadapt.assembly import assemble
from locoadapt.control.controller import ControllerConfig
from locoadapt.io import atomic_files, deferred_interrupts, save_json_atomic
from locoadapt.learn.rollout import RolloutResult, score
from locoadapt.learn.weights import WeightSet
from locoadapt.replay.recording import PoseRecorder
from locoadapt.sim.randomize import DEFAULT_VARIATION, Variation
from locoadapt.sim.simulation import SimulationConfig
from locoadapt.tasks import SubBehaviour, Task, get_task

INIT_NOISE_RAD = 0.02
"""Seeded initial joint perturbation of evaluation rollouts (rad): the simulation is
deterministic, so this is what makes the evaluation rollouts differ."""
FALL_HEIGHT_M = 0.05
"""A rollout whose body centre gets lower than this has fallen (m)."""


@dataclass(frozen=True)
class EvaluateConfig:
    """An evaluation: ``rollouts`` seeded rollouts of ``task`` (with all of the task's
    modules, and without each of them) with trial-to-trial ``variation`` of the physical
    setup, on ``threads`` threads (0 = all cores)."""

    task: str
    rollouts: int = 10
    seed: int = 0
    threads: int = 0
    frequency_hz: float = 0.30
    variation: Variation = DEFAULT_VARIATION
    physics_timestep_s: float | None = None
    """MuJoCo timestep (None: the robot's)."""


def rollouts(task: Task, weights: WeightSet, n: int, seed: int,
             enabled: Sequence[SubBehaviour], threads: int = 0,
             frequency_hz: float = 0.30, model: Any = None,
             physics_timestep_s: float | None = None,
             poses: PoseRecorder | None = None) -> RolloutResult:
    """``n`` seeded rollouts of ``task`` with the ``enabled`` modules (the others zero), in
    ``model`` (default the task's compiled scene), at ``physics_timestep_s`` (None: the
    robot's); ``poses`` records their 30 Hz poses for the replay (None: not recorded)."""
    experiment = assemble(task, n, weights, ControllerConfig(frequency_hz=frequency_hz),
                          enabled=enabled, model=model, sim=SimulationConfig(
                              n_threads=threads, physics_timestep_s=physics_timestep_s))
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    result = experiment.run(rng, init_noise_rad=INIT_NOISE_RAD,
                            callbacks=() if poses is None else (poses,))
    return score(task, result)


def summarize(task: Task, res: RolloutResult) -> dict[str, Any]:
    """Metrics, reward terms and reward of evaluation rollouts (mean, std, values; a null
    value has its reason under ``"null"``, by rollout), the task's success measures (their
    names under ``"success_measures"``), how many fell, and the rollouts that went unstable
    (``"unstable"``: rollout and reason)."""
    rec = res.episode.recording
    w = rec.window(task.metrics_start_tick)
    episode = res.episode
    out: dict[str, Any] = {}
    for k, v in res.metrics.items():
        stat = metrics.trial_stat(v)
        nulls = {str(i): (f"the rollout went unstable ({episode.instability(i)})"
                          if res.unstable[i] else
                          "no forward motion (CoT = P / (m g v) needs v > 0)"
                          if k.startswith("cost_of_transport") else
                          "not computable from the rollout's samples")
                 for i, x in enumerate(stat["values"]) if x is None}
        if nulls:
            stat["null"] = nulls
        out[k] = stat
    out.update({k: metrics.trial_stat(v) for k, v in res.terms.items()})
    windows = task.success_windows_s()
    recorded_s = w["yaw"].shape[1] / task.control_rate_hz
    success = task.success(w, res.episode.episode)
    out["success_measures"] = list(success)
    for k, v in success.items():
        stat = metrics.trial_stat(v)
        nulls = {str(i): (f"the rollout went unstable ({episode.instability(i)})"
                          if res.unstable[i] else
                          f"the rollout's metrics window ({recorded_s:.2f} s) is shorter than "
                          f"this measure's last {windows[k]:g} s"
                          if k in windows and recorded_s < windows[k] else
                          "not computable from the rollout's samples")
                 for i, x in enumerate(stat["values"]) if x is None}
        if nulls:
            stat["null"] = nulls
        out[k] = stat
    out["reward"] = metrics.trial_stat(res.rewards)
    out["fell"] = int(((w["body_pos"][..., 2].min(axis=1) < FALL_HEIGHT_M) | res.unstable).sum())
    out["n"] = int(len(res.rewards))
    out["unstable"] = [{"rollout": int(i), "reason": episode.instability(int(i))}
                       for i in np.flatnonzero(res.unstable)]
    return out


def evaluate(cfg: EvaluateConfig, weights: WeightSet, out_dir: Path | None = None
             ) -> dict[str, Any]:
    """Evaluate ``weights``: with all of the task's modules, and without each of them;
    writes ``evaluation.json``, the with/without figures and the replay (``recording.npz``,
    ``replay.html``) to ``out_dir``."""
    task = replace(get_task(cfg.task, weights.robot), variation=cfg.variation)
    poses: dict[str, tuple[PoseRecorder, tuple[str, ...]]] = {}

    def run(enabled, key):
        if out_dir is not None:
            poses[key] = (PoseRecorder(), tuple(m.name for m in enabled))
        return rollouts(task, weights, cfg.rollouts, cfg.seed, enabled, cfg.threads,
                        cfg.frequency_hz, physics_timestep_s=cfg.physics_timestep_s,
                        poses=poses[key][0] if key in poses else None)

    results = {"with": run(task.uses_modules, "with")}
    report: dict[str, Any] = {"task": cfg.task, "seed": cfg.seed, "n": cfg.rollouts,
                              "physics_timestep_s": cfg.physics_timestep_s
                              or weights.robot.physics_timestep_s,
                              "variation": vars(cfg.variation),
                              "with_modules": [m.name for m in task.uses_modules],
                              "with": summarize(task, results["with"])}
    for m in task.uses_modules:
        key = f"without_{m.name}"
        results[key] = run(tuple(x for x in task.uses_modules if x != m), key)
        report[key] = summarize(task, results[key])
    if out_dir is not None:
        out_dir = Path(out_dir)
        with deferred_interrupts():      # evaluation.json and its figures, all or none
            save_json_atomic(out_dir / "evaluation.json", report)
            with atomic_files(out_dir) as tmp:
                _figures(task, results, tmp)
                _replay(tmp, out_dir.name, cfg.task, task.robot, results, poses)
    return report


def _replay(tmp: Path, name: str, task_name: str, robot: Any,
            results: dict[str, RolloutResult],
            poses: dict[str, tuple[PoseRecorder, tuple[str, ...]]]) -> None:
    """The evaluation's recording.npz and replay.html (see the module docstring)."""
    from locoadapt.replay import write_episode_replay

    runs = {k: (poses[k][0], results[k].episode, poses[k][1]) for k in results}
    write_episode_replay(tmp, task_name, runs, robot,
                         f"locoadapt replay: {name} (evaluate {task_name})")


def _figures(task: Task, results: dict[str, RolloutResult], out: Path) -> None:
    """Fig. 2F/J-like plots (module on vs off) and the joint patterns of one leg."""
    from locoadapt.experiments.plots import joint_pattern_figure, with_without_figure

    w = results["with"].episode.recording
    t = w["time_s"][0]
    leg = 0
    j = task.robot.n_joint_types
    for m in task.uses_modules:
        wo = results[f"without_{m.name}"].episode.recording
        if m.trace is not None:
            tw, two = (m.trace.compute(r, task.robot) for r in (w, wo))
            with_without_figure(out / m.trace.filename, t, tw, two, m.trace.ylabel,
                                m.trace.title)
        sl = slice(j * leg, j * leg + j)
        joint_pattern_figure(out / f"joint_patterns_{m.name}.png", t, w["commands"][0, :, sl],
                             wo["commands"][0, :, sl],
                             f"Leg {task.robot.legs[leg]} commands with / without the {m.name} "
                             "module", task.robot.joint_types)
