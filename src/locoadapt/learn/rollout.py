"""Batched rollouts: parameter vectors in; rewards, reward terms and metrics out.

:class:`RolloutEngine` is the one interface the learner talks to. :class:`MujocoBatchEngine`
runs every rollout of a call in one lock-stepped :class:`~locoadapt.sim.simulation.BatchSimulation`
(all PI^BB samples of all runs of an iteration at once). Other back ends (a cluster, a GPU
simulator) implement the same :meth:`evaluate`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from locoadapt import metrics
from locoadapt.control.controller import ControllerConfig, LocomotionController
from locoadapt.control.network import vector_to_weights
from locoadapt.learn.weights import WeightSet
from locoadapt.robots.morf import constants as morf
from locoadapt.sim.recording import Recorder
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks.base import MODULES, Task

TERM_TO_METRIC = {
    "distance": "distance", "instability": "instability", "height_error": "body_height_error",
    "slippage": "slippage", "heading_error": "heading_error",
}


@dataclass
class RolloutResult:
    """Outcome of ``n`` rollouts: ``rewards`` (n,), ``terms`` and ``metrics`` name -> (n,),
    ``unstable`` (n,) bool, and the recording when asked for."""

    rewards: np.ndarray
    terms: dict[str, np.ndarray]
    metrics: dict[str, np.ndarray]
    unstable: np.ndarray
    recording: Recorder | None = None
    episode: object | None = None


class RolloutEngine(Protocol):
    """Anything that turns (n, D) parameter vectors into rollout results (rewards maximised)."""
    def evaluate(self, params: np.ndarray, rng: np.random.Generator) -> RolloutResult: ...


@dataclass
class MujocoBatchEngine:
    """Evaluates parameter vectors on ``task`` with MuJoCo.

    Attributes:
        task: the task (scene, pathways, rewards).
        learned: which weight set a parameter vector fills: "base" or a module name.
        frozen: the other weights (e.g. the learned base while learning a module).
        controller: controller settings (fixed 0.30 Hz while learning).
        sim: loop timing; ``n_threads`` 0 uses every core.
    """

    task: Task
    learned: str = "base"
    frozen: WeightSet = field(default_factory=WeightSet.zeros)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    sim: SimulationConfig = field(default_factory=SimulationConfig)

    def __post_init__(self) -> None:
        if self.learned != "base" and self.learned not in MODULES:
            raise ValueError(f"learned must be 'base' or one of {MODULES}")
        self._model = self.task.build_model()
        self._sims: dict[int, BatchSimulation] = {}

    def simulation(self, n: int) -> BatchSimulation:
        """The (cached) batch of ``n`` simulations of the task's scene."""
        if n not in self._sims:
            self._sims = {n: BatchSimulation(self._model, n, self.sim)}
        return self._sims[n]

    def weights_for(self, params: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """Batched (n, H, J) base and module weights for ``params`` (n, D)."""
        n = params.shape[0]
        h = self.frozen.n_kernels
        learned = np.stack([vector_to_weights(p, h, morf.N_JOINT_TYPES) for p in params])
        base = learned if self.learned == "base" else np.broadcast_to(self.frozen.base, (n, h, 3))
        modules = []
        for m in MODULES:
            if m == self.learned:
                modules.append(learned)
            elif m in self.task.uses_modules:
                modules.append(np.broadcast_to(self.frozen.module(m), (n, h, 3)))
            else:
                modules.append(np.zeros((n, h, 3)))
        return base, modules

    def evaluate(self, params: np.ndarray, rng: np.random.Generator, *,
                 record: bool = False) -> RolloutResult:
        params = np.asarray(params, dtype=float)
        base, modules = self.weights_for(params)
        return run_rollouts(self.task, self.simulation(params.shape[0]), base, modules,
                            self.controller, rng, record=record)


def morf_controller(n: int, base: np.ndarray, modules: list[np.ndarray],
                    config: ControllerConfig) -> LocomotionController:
    """The locomotion controller wired to MORF: standing pose and servo position limits."""
    return LocomotionController(n, base, modules, morf.STANDING_POSE, config,
                                joint_limits=(morf.JOINT_LOWER_RAD, morf.JOINT_UPPER_RAD))


def run_rollouts(
    task: Task,
    sim: BatchSimulation,
    base: np.ndarray,
    modules: list[np.ndarray],
    controller_config: ControllerConfig,
    rng: np.random.Generator,
    *,
    record: bool = False,
    episode=None,
    init_noise_rad: float = 0.0,
) -> RolloutResult:
    """Run one rollout of ``task`` per simulation of ``sim`` and score it.

    ``init_noise_rad``: std of seeded initial joint offsets (see
    :meth:`BatchSimulation.reset`); 0 during learning, as in the paper's protocol.
    """
    n = sim.n_sims
    episode = episode or task.episode(n, rng)
    ctrl = morf_controller(n, base, modules, controller_config)
    pathways = task.make_pathways(n)
    rec = Recorder(task.n_ticks)
    obs = sim.reset(rng, init_noise_rad)
    for _ in range(task.n_ticks):
        desired = task.desired_heading(episode, sim.time_s, obs)
        signals = pathways(obs, desired)
        commands = ctrl.step(signals, obs.joint_pos)
        extras = {"desired_heading": desired, "commands": commands,
                  "frequency_hz": ctrl.frequency_hz, "signals": signals}
        obs = sim.step(commands)
        rec.record(obs, **extras)
    terms = task.reward_terms(rec, episode)
    unstable = sim.unstable.copy()
    for name, value in terms.items():
        bad = unstable | ~np.isfinite(value)
        if bad.any():
            value[bad] = metrics.WORST[TERM_TO_METRIC[name]]
    rewards = task.reward(terms)
    return RolloutResult(rewards, terms, evaluation_metrics(task, rec, unstable), unstable,
                         rec if record else None, episode)


def evaluation_metrics(task: Task, rec: Recorder, unstable: np.ndarray) -> dict[str, np.ndarray]:
    """Metrics reported for a rollout (beyond the reward terms), worst values if unstable."""
    w = rec.window(task.metrics_start_s, task.control_rate_hz)
    pos = w["body_pos"]
    duration = max(pos.shape[1] - 1, 1) / task.control_rate_hz
    speed = metrics.distance_along(pos[..., :2], heading_rad=np.zeros(pos.shape[0])) / duration
    out = {
        "speed_mps": speed,
        "tracking_error": metrics.tracking_error(w["commands"][:, :-1], w["joint_pos"][:, 1:]),
        "roll": metrics.mean_abs(w["roll"]),
        "tilt": metrics.mean_abs(w["pitch"]),
        "cost_of_transport": metrics.cost_of_transport(
            w["joint_torque"], w["joint_vel"],
            np.linalg.norm(pos[:, -1, :2] - pos[:, 0, :2], axis=1) / duration),
        "min_height_m": pos[..., 2].min(axis=1),
        "final_x_m": pos[:, -1, 0],
        "final_y_m": pos[:, -1, 1],
        "final_z_m": pos[:, -1, 2],
    }
    for k, v in out.items():
        v = np.asarray(v, dtype=float)
        if k in ("tracking_error", "cost_of_transport"):
            v = np.where(unstable, metrics.WORST[k], v)
        out[k] = v
    return out


def with_threads(engine: MujocoBatchEngine, n_threads: int) -> MujocoBatchEngine:
    """A copy of ``engine`` that steps on ``n_threads`` threads."""
    return replace(engine, sim=replace(engine.sim, n_threads=n_threads))
