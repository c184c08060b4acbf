"""What one configuration of a sweep runs, on whichever worker gets it: course trials,
evaluation rollouts or learning runs, and their per-trial metrics as table rows.

:func:`run_job` runs a :class:`SweepJob` (a configuration: its parameters, its number of
trials, the layout and weights as plain data) and returns one row per trial. Every trial
of a configuration runs in one batch simulation; the seeds come from the configuration
(``seed``) exactly as ``locoadapt course`` / ``evaluate`` / ``learn`` derive them, so a
configuration gives the same numbers on any worker, with any number of threads, and the
same as the command it mirrors. A configuration that cannot be built (a value out of
range) or that raises comes back as failed rows with the reason; a trial whose simulation
went unstable is a failed row ("diverged").
"""

from __future__ import annotations

import re
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from locoadapt.errors import UserError
from locoadapt.learn.weights import WeightSet, load_shipped
from locoadapt.robots import get_robot
from locoadapt.robots.spec import RobotSpec

OK, FAILED = "ok", "failed"
DIVERGED = "diverged: the simulation went unstable"
FIXED_COLUMNS = ("point", "trial", "status", "reason")
_COMPILE_LOCK = threading.Lock()
"""MuJoCo's XML loader keeps global state (the "last XML" it loaded): jobs that run side by
side in threads (a Ray actor's slots) compile their scenes one at a time."""


@dataclass(frozen=True)
class SweepJob:
    """One configuration of a sweep: ``params`` (every parameter of the kind, resolved),
    ``trials`` (course trials, evaluation rollouts or learning runs), the course layout as
    its JSON (None: the default course), the weights' arrays (None: shipped) or, for
    learning, the frozen base's path, the task (evaluate, learn) and the robot (a
    registered name; None: the default robot)."""

    point: int
    kind: str
    params: Mapping[str, Any]
    trials: int
    layout: Mapping[str, Any] | None = None
    weights_base: np.ndarray | None = None
    weights_modules: Mapping[str, np.ndarray] | None = None
    weights_path: str | None = None
    task: str | None = None
    robot: str | None = None


def failed_rows(job: SweepJob, reason: str) -> list[dict[str, Any]]:
    """One failed row per trial of ``job`` (no metrics)."""
    reason = " ".join(str(reason).split())[:500]
    return [{"point": job.point, "trial": t, "status": FAILED, "reason": reason,
             **job.params} for t in range(job.trials)]


def run_job(job: SweepJob, threads: int) -> list[dict[str, Any]]:
    """The rows of ``job`` (one per trial) on a batch simulation of ``threads`` threads
    (its kind's runner in :data:`JOB_RUNNERS`)."""
    try:
        if job.kind not in JOB_RUNNERS:
            raise ValueError(f"sweep kind {job.kind!r} does not run as a job")
        return JOB_RUNNERS[job.kind](job, threads)
    except (UserError, ValueError) as err:
        return failed_rows(job, f"bad value: {err}")
    except Exception as err:  # noqa: BLE001 - a failing configuration must not stop a sweep
        return failed_rows(job, f"error: {type(err).__name__}: {err}")


def slug(text: str) -> str:
    """A phase name as a column prefix: ``"settled straight"`` -> ``settled_straight``."""
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")


def _robot(job: SweepJob) -> RobotSpec:
    """The job's robot, with the configuration's DIL beta."""
    robot = get_robot(job.robot)
    beta = job.params.get("beta")
    if beta is None or beta == robot.dil.beta:
        return robot
    return replace(robot, dil=replace(robot.dil, beta=float(beta)))


def _weights(job: SweepJob, robot: RobotSpec) -> WeightSet:
    if job.weights_base is None:
        ws = load_shipped(robot.name)
        return WeightSet(ws.base, dict(ws.modules), dict(ws.meta), robot=robot)
    return WeightSet(np.asarray(job.weights_base), dict(job.weights_modules or {}), robot=robot)


def _variation(params: Mapping[str, Any]):
    from locoadapt.sim.randomize import VARIATIONS

    variation = VARIATIONS[params["variation"]]
    if params.get("friction_variation") is not None:
        variation = replace(variation, friction=float(params["friction_variation"]))
    return variation


def _scaled_model(task, friction_scale: float):
    """The task's compiled scene with every geom's sliding friction x ``friction_scale``
    (MuJoCo uses the larger of two geoms' coefficients, so all are scaled)."""
    if not (np.isfinite(friction_scale) and friction_scale > 0):
        raise ValueError(f"friction_scale: expected a positive factor, got {friction_scale}")
    with _COMPILE_LOCK:
        model = task.build_model()
    if friction_scale != 1.0:
        model.geom_friction[:, 0] *= friction_scale
    return model


def course_layout(job: SweepJob):
    """The layout of a course configuration: the given one or the default course, with the
    configuration's straight length, step height and time limit."""
    from locoadapt.tasks.course import CourseLayout, default_course

    p = job.params
    if job.layout is not None:
        if p.get("straight_m") is not None:
            raise ValueError("straight_m: applies to the default course only, not to a layout "
                             "file")
        layout = CourseLayout.from_json(dict(job.layout), "sweep layout")
    elif p.get("straight_m") is not None:
        straight = float(p["straight_m"])
        if not straight > 0:
            raise ValueError(f"straight_m: expected a positive length, got {straight}")
        layout = default_course(straight_m=straight, settled_m=min(15.0, straight / 3))
    else:
        layout = default_course()
    if p.get("step_height_m") is not None:
        if not float(p["step_height_m"]) > 0:
            raise ValueError(f"step_height_m: expected a positive height, got "
                             f"{p['step_height_m']}")
        layout = layout.with_step_height(float(p["step_height_m"]))
    if p.get("max_time_s") is not None:
        if not float(p["max_time_s"]) > 0:
            raise ValueError(f"max_time_s: expected a positive time, got {p['max_time_s']}")
        layout = replace(layout, max_time_s=float(p["max_time_s"]))
    return layout


def _course_rows(job: SweepJob, threads: int) -> list[dict[str, Any]]:
    """Course trials, as :func:`locoadapt.experiments.course.run_course` runs them (same
    seeds, same recorded channels, same metrics), on a scene with scaled friction."""
    from locoadapt.experiments.course import ControllerSpec, CourseConfig, run_course

    p = job.params
    robot = _robot(job)
    weights = _weights(job, robot)
    layout = course_layout(job)
    freq = float(p["frequency_hz"])
    if not (np.isfinite(freq) and freq > 0):
        raise ValueError(f"frequency_hz: expected a positive frequency, got {freq}")
    cfg = CourseConfig(controller=ControllerSpec(adaptive=bool(p["adaptive"]), frequency_hz=freq),
                       trials=job.trials, seed=int(p["seed"]),
                       motor_performance=p.get("motor_performance"),
                       variation=_variation(p), threads=threads)
    friction = float(p["friction_scale"])
    run = run_course(cfg, weights, layout, progress=False,
                     build_model=lambda task: _scaled_model(task, friction))
    result, n = run.result, cfg.trials
    rows = []
    for t in range(n):
        row = _base_row(job, t, bool(result.unstable[t]), result)
        for phase, values in run.trial_metrics.items():
            row.update({f"{slug(phase)}.{k}": float(v[t]) for k, v in values.items()})
        rows.append(row)
    return rows


def _base_row(job: SweepJob, trial: int, unstable: bool, result=None) -> dict[str, Any]:
    reason = ""
    if unstable:
        why = getattr(result, "instability", None)
        reason = f"{DIVERGED} ({why(trial)})" if why is not None else DIVERGED
    return {"point": job.point, "trial": trial, "status": FAILED if unstable else OK,
            "reason": reason, **job.params}


def _evaluate_rows(job: SweepJob, threads: int) -> list[dict[str, Any]]:
    """Evaluation rollouts (all of the task's modules on), as
    :func:`locoadapt.experiments.evaluate.rollouts` runs them, on a scene with scaled
    friction: reward, reward terms, metrics, the task's success measures, fell."""
    from locoadapt.experiments.evaluate import FALL_HEIGHT_M, rollouts
    from locoadapt.tasks import get_task

    p = job.params
    robot = _robot(job)
    task = replace(get_task(job.task or "walk", robot), variation=_variation(p))
    if p.get("duration_s") is not None:
        if not float(p["duration_s"]) > robot.metrics_start_s:
            raise ValueError(f"duration_s: expected more than the metrics start "
                             f"{robot.metrics_start_s} s, got {p['duration_s']}")
        task = replace(task, duration_s=float(p["duration_s"]))
    freq = float(p["frequency_hz"])
    if not (np.isfinite(freq) and freq > 0):
        raise ValueError(f"frequency_hz: expected a positive frequency, got {freq}")
    weights = _weights(job, robot)
    n = job.trials
    res = rollouts(task, weights, n, int(p["seed"]), task.uses_modules, threads, freq,
                   model=_scaled_model(task, float(p["friction_scale"])))
    result = res.episode
    w = result.recording.window(task.metrics_start_tick)
    success = task.success(w, result.episode)
    fell = (w["body_pos"][..., 2].min(axis=1) < FALL_HEIGHT_M) | res.unstable
    rows = []
    for t in range(n):
        row = _base_row(job, t, bool(res.unstable[t]), result)
        row["reward"] = float(res.rewards[t])
        row.update({k: float(v[t]) for k, v in res.metrics.items()})
        row.update({f"term_{k}": float(v[t]) for k, v in res.terms.items()})
        row.update({k: float(np.asarray(v)[t]) for k, v in success.items()})
        row["fell"] = float(fell[t])
        rows.append(row)
    return rows


JOB_RUNNERS: dict[str, Callable[[SweepJob, int], list[dict[str, Any]]]] = {
    "course": _course_rows,
    "evaluate": _evaluate_rows,
}
"""Sweep kind -> the function that runs one configuration of it as a job on a worker
(``learn`` points run in the sweep's own process: :func:`run_learning_point`)."""


def run_learning_point(job: SweepJob, out_dir: Path, backend, threads: int = 0
                       ) -> list[dict[str, Any]]:
    """A learning configuration (``trials`` PI^BB runs in lock-step, their rollouts on
    ``backend``), checkpointed in ``out_dir`` (a killed sweep continues it); one row per
    run: its final reward (its final mean, on the learner's seeded episodes) and the
    reward statistics and terms of its last iteration."""
    from locoadapt.experiments.learn import LearnConfig, Learner

    p = job.params
    try:
        cfg = LearnConfig(task=job.task or "walk", iterations=int(p["iterations"]),
                          rollouts=int(p["rollouts"]), runs=job.trials, seed=int(p["seed"]),
                          frequency_hz=float(p["frequency_hz"]), base=job.weights_path,
                          **({} if job.robot is None else {"robot": job.robot}))
        if not (np.isfinite(cfg.frequency_hz) and cfg.frequency_hz > 0):
            raise ValueError(f"frequency_hz: expected a positive frequency, got "
                             f"{cfg.frequency_hz}")
        from locoadapt.learn.checkpoint import has_checkpoint

        learner = Learner(cfg, out_dir, threads=threads, resume=has_checkpoint(out_dir),
                          engine=backend.rollout_engine)
        while learner.iteration < cfg.iterations:
            learner.step()
        ws = learner.finish()
    except (UserError, ValueError) as err:
        return failed_rows(job, f"bad value: {err}")
    final = ws.meta["final_reward_per_run"]
    last = {r["run"]: r for r in learner.rows if r["iteration"] == cfg.iterations - 1}
    rows = []
    for run in range(cfg.runs):
        row = _base_row(job, run, False)
        row["final_reward"] = float(final[run])
        row["best_run"] = float(ws.meta["best_run"] == run)
        row.update({k: float(v) for k, v in last[run].items() if k not in ("run", "iteration")})
        rows.append(row)
    return rows
