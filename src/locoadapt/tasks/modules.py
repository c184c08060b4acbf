"""Sub-behaviour modules (paper eq. 6) as registry entries, and their sensory pathways.

A module is a :class:`SubBehaviour`: a name, a sensory pathway that turns the observation
into one scalar signal per simulation, or one per leg (the obstacle reflex's TC torques),
and which legs that signal feeds (a per-leg gain from the robot: +-1 by side for steering,
1 on the front legs for climbing). The
controller holds one weight set W_bn per registered module, in registration order; a task
says which modules receive signals (the others get zeros).

Adding a module is one new file: define its pathway and its :class:`SubBehaviour`, call
:func:`register_module`, and register the task that learns it
(:func:`locoadapt.tasks.register_task`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from locoadapt.errors import UserError
from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.sensors import Observation


class Pathway(Protocol):
    """A module's sensory pathway for ``n_sims`` simulations: one scalar signal each, or
    one per leg."""

    def __call__(self, obs: Observation, desired_heading: np.ndarray) -> np.ndarray:
        """(n_sims,) or (n_sims, L) signal from the controller's (noisy) observation and the
        heading the robot should walk in (rad)."""
        ...


PAPER = "paper"
"""The paper's module suite (steer, climb): learned by ``make weights``, shipped in
``combined.json``, run on the paper's course. A module that names no suite joins it."""
FRAMEWORK = "framework"
"""The authors' framework's further modules (obstacle, tilt, low; FACTS.md section 8):
learned by ``make modules`` on the shipped base, shipped in ``modules.json``, run on the
advanced course (:func:`locoadapt.tasks.course.advanced_course`)."""


@dataclass(frozen=True)
class ModuleTrace:
    """What shows a module at work in a recorded episode (the evaluation plots it with and
    without the module, as the paper's Fig. 2F/J).

    Attributes:
        compute: ``compute(recording, robot) -> (n, T)`` from the recorded channels.
        ylabel, title: the figure's labels.
        filename: the figure's file name in the evaluation folder.
    """

    compute: Callable[[Mapping[str, np.ndarray], RobotSpec], np.ndarray]
    ylabel: str
    title: str
    filename: str


@dataclass(frozen=True)
class SubBehaviour:
    """A closed-loop sub-behaviour module (paper section 2.2, eq. 6).

    Attributes:
        name: registry name; also the key of its weights in weights files.
        pathway: ``pathway(n_sims) -> Pathway`` (``pathway(n_sims, robot)`` where
            ``robot_pathway``), a fresh (stateful) pathway per episode.
        legs: ``legs(robot) -> (L,)`` gain of the signal on each leg.
        description: one line for docs and ``--help``.
        trace: what the evaluation plots with and without the module (None: nothing).
        sensors: the robot's optional sensors its pathway reads
            (:attr:`~locoadapt.robots.spec.SensorNames.OPTIONAL`); a robot without one
            cannot run the module.
        suite: :data:`PAPER` or :data:`FRAMEWORK`: which learning sequence learns it,
            which shipped weights file holds it and which course runs it.
        robot_pathway: the pathway factory takes the robot too (its legs, its joints).
    """

    name: str
    pathway: Callable[[int], Pathway]
    legs: Callable[[RobotSpec], np.ndarray]
    description: str = ""
    trace: ModuleTrace | None = None
    sensors: tuple[str, ...] = ()
    suite: str = PAPER
    robot_pathway: bool = False

    def make_pathway(self, n_sims: int, robot: RobotSpec) -> Pathway:
        """A fresh pathway for ``n_sims`` simulations of ``robot``."""
        return self.pathway(n_sims, robot) if self.robot_pathway else self.pathway(n_sims)

    def __post_init__(self) -> None:
        if self.suite not in (PAPER, FRAMEWORK):
            raise ValueError(f"SubBehaviour.suite: expected {PAPER!r} or {FRAMEWORK!r}, "
                             f"got {self.suite!r}")


_REGISTRY: dict[str, SubBehaviour] = {}


def register_module(module: SubBehaviour) -> SubBehaviour:
    """Add ``module`` to the registry (after the ones already there); returns it."""
    if module.name in _REGISTRY:
        raise ValueError(f"a module called {module.name!r} is already registered")
    _REGISTRY[module.name] = module
    return module


def unregister_module(name: str) -> None:
    """Remove the module ``name`` (tests that register a temporary module)."""
    _REGISTRY.pop(name)


@dataclass(frozen=True)
class ModuleSwitch:
    """At ``time_s`` (simulated), switch the module ``module`` on (``on``) or off."""

    time_s: float
    module: str
    on: bool


@contextmanager
def registered(module: SubBehaviour) -> Iterator[SubBehaviour]:
    """Register ``module`` for the duration of a ``with`` block."""
    register_module(module)
    try:
        yield module
    finally:
        unregister_module(module.name)


def registered_modules() -> tuple[SubBehaviour, ...]:
    """Every registered module, in registration order (the order of the network's W_bn;
    the built-in ones are registered by :mod:`locoadapt.tasks`, which Python imports before
    this module, its submodule)."""
    return tuple(_REGISTRY.values())


def suite_modules(suite: str = PAPER) -> tuple[SubBehaviour, ...]:
    """The registered modules of ``suite`` (:data:`PAPER` or :data:`FRAMEWORK`), in
    registration order."""
    return tuple(m for m in registered_modules() if m.suite == suite)


def module_names() -> tuple[str, ...]:
    return tuple(m.name for m in registered_modules())


def get_module(name: str) -> SubBehaviour:
    """The registered module ``name``; ValueError naming the known ones otherwise."""
    registered_modules()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown module {name!r}; registered: {', '.join(_REGISTRY)}") from None


def check_sensors(module: SubBehaviour, robot: RobotSpec) -> None:
    """:class:`~locoadapt.errors.UserError` if ``robot`` lacks a sensor ``module`` reads."""
    missing = [s for s in module.sensors if not robot.has_sensor(s)]
    if missing:
        raise UserError(f"module {module.name!r} reads the {' and '.join(missing)} sensor, "
                        f"which robot {robot.name!r} does not have")


class PathwaySet:
    """The sensory pathways of every module of a controller, for ``n_sims`` simulations.

    ``modules`` are the controller's modules in weight order; only those in ``active``
    compute signals, the others stay zero. Calling it returns S, ``(n, len(modules), L)``:
    a pathway's ``(n,)`` signal times its module's per-leg gain, or its ``(n, L)`` per-leg
    signal times the gain leg by leg.
    :meth:`switch` adds or removes a module while the robot runs (the authors' claim that
    modules can be switched on and off at run time): its signal starts from a fresh
    pathway, or drops to zero; the other modules' pathways keep their state.
    """

    def __init__(self, n_sims: int, robot: RobotSpec, modules: Sequence[SubBehaviour],
                 active: Sequence[SubBehaviour]):
        names = [m.name for m in modules]
        missing = [m.name for m in active if m.name not in names]
        if missing:
            raise ValueError(f"active modules {missing} are not among the controller's {names}")
        self.modules = tuple(modules)
        self._n_sims, self._robot = n_sims, robot
        for m in active:
            check_sensors(m, robot)
        self._active = [(names.index(m.name), m.make_pathway(n_sims, robot),
                         np.asarray(m.legs(robot), dtype=float)) for m in active]
        self._out = np.zeros((n_sims, len(modules), robot.n_legs))

    @property
    def active(self) -> tuple[str, ...]:
        """Names of the modules that compute signals now, in weight order."""
        return tuple(self.modules[i].name for i, _, _ in sorted(self._active,
                                                               key=lambda a: a[0]))

    def switch(self, name: str, on: bool) -> None:
        """Switch the module ``name`` (one of the controller's) on (a fresh pathway) or off
        (its signal zero from now on); a no-op if it already is."""
        names = [m.name for m in self.modules]
        if name not in names:
            raise ValueError(f"module {name!r} is not among the controller's {names}")
        index = names.index(name)
        if (name in self.active) == on:
            return
        if on:
            module = self.modules[index]
            check_sensors(module, self._robot)
            self._active.append((index, module.make_pathway(self._n_sims, self._robot),
                                 np.asarray(module.legs(self._robot), dtype=float)))
        else:
            self._active = [a for a in self._active if a[0] != index]
            self._out[:, index] = 0.0

    def __call__(self, obs: Observation, desired_heading: np.ndarray) -> np.ndarray:
        out = self._out
        for index, pathway, gain in self._active:
            signal = pathway(obs, desired_heading)
            if signal.ndim == 1:
                out[:, index] = signal[:, None] * gain[None, :]
            else:                                   # one signal per leg
                out[:, index] = signal * gain[None, :]
        return out.copy()
