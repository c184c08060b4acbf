"""Batched rollouts: parameter vectors in; rewards, reward terms and metrics out.

:class:`RolloutEngine` is the one interface the learner talks to. :class:`MujocoBatchEngine`
runs every rollout of a call as one episode of one lock-stepped
:class:`~locoadapt.sim.simulation.BatchSimulation` through the episode runner (all PI^BB
samples of all runs of an iteration at once). Other back ends (a cluster, a GPU simulator)
implement the same :meth:`evaluate`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from locoadapt import metrics
from locoadapt.assembly import assemble
from locoadapt.control.controller import ControllerConfig
from locoadapt.control.network import vector_to_weights
from locoadapt.episode import EpisodeResult
from locoadapt.learn.weights import WeightSet
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks import Task, registered_modules


@dataclass
class RolloutResult:
    """Outcome of ``n`` rollouts: ``rewards`` (n,), ``terms`` and ``metrics`` name -> (n,),
    ``unstable`` (n,) bool, and the episode (with its recording; None from an engine that
    runs the rollouts elsewhere and returns no time series)."""

    rewards: np.ndarray
    terms: dict[str, np.ndarray]
    metrics: dict[str, np.ndarray]
    unstable: np.ndarray
    episode: EpisodeResult | None


class RolloutEngine(Protocol):
    """Anything that turns (n, D) parameter vectors into rollout results (rewards maximised)."""
    def evaluate(self, params: np.ndarray, rng: np.random.Generator) -> RolloutResult: ...


@dataclass
class MujocoBatchEngine:
    """Evaluates parameter vectors on ``task`` with MuJoCo.

    A parameter vector fills the weights ``task.learns`` names (the base pattern when it
    is None, else that module); the other weights come from ``frozen`` (e.g. the learned
    base while learning a module), modules the task does not use are zero.

    Attributes:
        task: the task (scene, modules, rewards).
        frozen: the weights that are not learned.
        controller: controller settings (fixed 0.30 Hz while learning).
        sim: simulation options; ``n_threads`` 0 uses every core.
        common_draws: all rollouts of a call share the task's episode draw (one steering
            target per PI^BB iteration: common random numbers, so that the ranking of the
            rollouts reflects their parameters, not their targets).
    """

    task: Task
    frozen: WeightSet = field(default_factory=WeightSet.zeros)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    sim: SimulationConfig = field(default_factory=SimulationConfig)
    common_draws: bool = False

    def __post_init__(self) -> None:
        self._model = self.task.build_model()
        self._sims: dict[int, BatchSimulation] = {}

    def simulation(self, n: int) -> BatchSimulation:
        """The (cached) batch of ``n`` simulations of the task's scene."""
        if n not in self._sims:
            self._sims = {n: BatchSimulation(self._model, n, self.task.robot, self.sim)}
        return self._sims[n]

    def weights_for(self, params: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """Batched (n, H, J) base and module weights (registry order) for ``params``."""
        n = params.shape[0]
        h, j = self.frozen.n_kernels, self.task.robot.n_joint_types
        learned = np.stack([vector_to_weights(p, h, j) for p in params])
        learns = self.task.learns
        base = learned if learns is None else np.broadcast_to(self.frozen.base, (n, h, j))
        modules = []
        for m in registered_modules():
            if learns is not None and m.name == learns.name:
                modules.append(learned)
            elif m in self.task.uses_modules:
                modules.append(np.broadcast_to(self.frozen.module(m.name), (n, h, j)))
            else:
                modules.append(np.zeros((n, h, j)))
        return base, modules

    def evaluate(self, params: np.ndarray, rng: np.random.Generator) -> RolloutResult:
        params = np.asarray(params, dtype=float)
        base, modules = self.weights_for(params)
        sim = self.simulation(params.shape[0])
        experiment = assemble(self.task, sim.n_sims, (base, modules), self.controller,
                              plant=sim)
        return score(self.task, experiment.run(rng, common_draws=self.common_draws))


def score(task: Task, result: EpisodeResult) -> RolloutResult:
    """Reward terms, rewards and comparison metrics of an episode over the metrics window.
    An unstable simulation (or a non-finite term) gets the worst value of every reward term
    (so learning gives it the worst reward) and NaN metrics (they cannot be computed)."""
    w = result.recording.window(task.metrics_start_tick)
    terms = task.reward_terms(w, result.episode)
    values = metrics.locomotion_metrics(w, task.robot.mass_kg, task.control_rate_hz)
    unstable = result.unstable
    for name, value in terms.items():
        bad = unstable | ~np.isfinite(value)
        if bad.any():
            value[bad] = metrics.WORST[name]
    for value in values.values():
        value[unstable] = np.nan
    return RolloutResult(task.reward(terms), terms, values, unstable, result)
