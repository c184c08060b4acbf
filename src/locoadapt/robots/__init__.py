"""Robots, in one registry: a name maps to the robot's :class:`~locoadapt.robots.spec.RobotSpec`.

Each robot is one folder (``robots/morf``, ``robots/quadruped``): its constants, its MJCF
generator and the generated MJCF, its servo figures, its DIL calibration and its shipped
weights. Nothing outside the robot folders imports a robot's constants: commands take a
robot name (``--robot NAME``, ``locoadapt robots`` lists them) and ask :func:`get_robot`.
The one default robot is :data:`DEFAULT_ROBOT`, here.

A robot defined elsewhere (a test, a user's package) joins with :func:`register_robot`::

    register_robot("mybot", lambda: MYBOT)
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import TYPE_CHECKING

from locoadapt.errors import UserError

if TYPE_CHECKING:
    from locoadapt.robots.spec import RobotSpec


def _from_module(path: str) -> Callable[[], RobotSpec]:
    """A loader of ``"package.module:ATTRIBUTE"``, imported when first called."""
    module, attr = path.split(":")
    return lambda: getattr(importlib.import_module(module), attr)


ROBOTS: dict[str, Callable[[], RobotSpec]] = {
    "morf": _from_module("locoadapt.robots.morf:MORF"),
    "quadruped": _from_module("locoadapt.robots.quadruped:QUADRUPED"),
}
"""Robot name -> loader of its spec (imported on first use); the CLI's ``--robot`` choices
and the parametrised tests use it."""

DEFAULT_ROBOT = "morf"
"""The robot a command uses without ``--robot``: the paper's."""


def register_robot(name: str, load: Callable[[], RobotSpec]) -> None:
    """Add a robot under ``name``; ``load()`` returns its spec."""
    if name in ROBOTS:
        raise ValueError(f"a robot called {name!r} is already registered")
    ROBOTS[name] = load


def unregister_robot(name: str) -> None:
    """Remove a robot added with :func:`register_robot` (tests)."""
    if name == DEFAULT_ROBOT:
        raise ValueError(f"{name!r} is the default robot")
    ROBOTS.pop(name)


def robot_names() -> tuple[str, ...]:
    """Names of the registered robots, in registration order."""
    return tuple(ROBOTS)


def get_robot(name: str | None = None) -> RobotSpec:
    """The robot called ``name`` (:data:`DEFAULT_ROBOT` if None); a :class:`UserError`
    naming the known robots otherwise."""
    name = DEFAULT_ROBOT if name is None else name
    try:
        load = ROBOTS[name]
    except KeyError:
        raise UserError(f"unknown robot {name!r}; expected one of {', '.join(ROBOTS)} "
                        "(locoadapt robots lists them)") from None
    spec = load()
    if spec.name != name:
        raise ValueError(f"robot {name!r} is registered with a spec named {spec.name!r}")
    return spec


def resolve_robot(robot: RobotSpec | str | None) -> RobotSpec:
    """A spec for a spec, a registered name, or None (the default robot)."""
    if robot is None or isinstance(robot, str):
        return get_robot(robot)
    return robot


__all__ = ["DEFAULT_ROBOT", "ROBOTS", "get_robot", "register_robot",
           "resolve_robot", "robot_names", "unregister_robot"]
