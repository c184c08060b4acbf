"""The one place where an experiment is put together (issue 19): robot and task, weights,
controller, plant (a batch simulation or another back end), and the modules.

:func:`assemble` builds an :class:`Experiment` from (task, number of simulations, weights,
controller settings or factory, plant or simulation options); :meth:`Experiment.run` runs
one seeded episode of it with :func:`~locoadapt.episode.run_episode`. Learning, evaluation,
the course, ``view``, ``run``, the DIL calibration and the physics study all assemble their
experiments here, so that a new back end (another simulator, another robot's hardware)
plugs in as a ``plant`` in one place.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from locoadapt.control.controller import ControllerConfig
from locoadapt.episode import Controller, EpisodeResult, Plant, make_controller, run_episode
from locoadapt.learn.weights import WeightSet
from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks import Task, registered_modules
from locoadapt.tasks.modules import SubBehaviour

ControllerFactory = Callable[[RobotSpec, int, np.ndarray, list[np.ndarray]], Controller]
"""``factory(robot, n_sims, base, module_weights) -> controller`` (e.g.
:meth:`locoadapt.experiments.course.ControllerSpec.make`)."""


@dataclass
class Experiment:
    """An assembled experiment: ``task`` on ``plant`` driven by ``controller``, whose
    module weights are those of ``modules`` (registry order)."""

    task: Task
    plant: Plant
    controller: Controller
    modules: tuple[SubBehaviour, ...]

    def run(self, rng: np.random.Generator, **options: Any) -> EpisodeResult:
        """One episode in every simulation (``options``: those of
        :func:`~locoadapt.episode.run_episode`: channels, callbacks, n_ticks, ...)."""
        return run_episode(self.task, self.plant, self.controller, rng, modules=self.modules,
                           **options)


def module_weights(weights: WeightSet, modules: Sequence[SubBehaviour],
                   enabled: Sequence[SubBehaviour] | None = None
                   ) -> tuple[np.ndarray, list[np.ndarray]]:
    """(base, module weights in the order of ``modules``) of ``weights``: the modules of
    ``enabled`` (None: all of ``modules``) with their weights, the others zero."""
    return weights.base, weights.module_stack(modules, modules if enabled is None else enabled)


def assemble(task: Task, n_sims: int,
             weights: WeightSet | tuple[np.ndarray, Sequence[np.ndarray]],
             controller: ControllerConfig | ControllerFactory, *,
             enabled: Sequence[SubBehaviour] | None = None,
             modules: Sequence[SubBehaviour] | None = None,
             plant: Plant | None = None,
             sim: SimulationConfig | None = None,
             model: Any = None,
             frequencies_hz: np.ndarray | Sequence[float] | None = None,
             reset_dil: bool = False) -> Experiment:
    """Build one experiment.

    Args:
        task: the task, built for its robot (:func:`locoadapt.tasks.get_task`).
        n_sims: simulations (trials, rollouts) driven at once.
        weights: a :class:`WeightSet` (its modules of ``enabled`` weighted, the others zero)
            or ``(base, module weights in registry order)`` arrays, (H, J) or (n, H, J).
        controller: :class:`ControllerConfig` (the locomotion controller on the task's
            robot, :func:`~locoadapt.episode.make_controller`) or a
            :data:`ControllerFactory`.
        enabled: the modules whose weights a :class:`WeightSet` contributes (None: all).
        modules: the controller's modules, in weight order (None: every registered one;
            ``()``: the base pattern alone).
        plant: what to step (None: a :class:`BatchSimulation` of ``n_sims`` copies of
            ``model``, default the task's compiled scene, with ``sim``'s options).
        frequencies_hz: (n_sims,) CPG frequency per simulation (None: the controller's).
        reset_dil: with ``frequencies_hz``, the DIL also restarts from them.
    """
    robot = task.robot
    mods = registered_modules() if modules is None else tuple(modules)
    if isinstance(weights, WeightSet):
        base, stack = module_weights(weights, mods, enabled)
    else:
        base, stack = weights[0], list(weights[1])
        if len(stack) != len(mods):
            raise ValueError(f"{len(stack)} module weights for {len(mods)} modules")
    if plant is None:
        plant = BatchSimulation(task.build_model() if model is None else model, n_sims, robot,
                                sim or SimulationConfig())
    if isinstance(controller, ControllerConfig):
        ctrl = make_controller(robot, n_sims, base, stack, controller)
    else:
        ctrl = controller(robot, n_sims, base, stack)
    if frequencies_hz is not None:
        if len(frequencies_hz) != n_sims:
            raise ValueError(f"{len(frequencies_hz)} per-simulation frequencies for {n_sims} "
                             "simulations")
        ctrl.set_frequency_hz(np.asarray(frequencies_hz, dtype=float), reset_dil=reset_dil)
    return Experiment(task, plant, ctrl, mods)
