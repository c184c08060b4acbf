"""Tasks: a robot in a scene, the modules it feeds, reward terms; in one registry.

:data:`TASKS` maps a task name to its factory ``factory(robot) -> Task``; the CLI and the
parametrised tests use it. :func:`register_task` adds one (e.g. the task that learns a new
module); the modules themselves live in :mod:`locoadapt.tasks.modules`.
"""

from __future__ import annotations

from collections.abc import Callable

from locoadapt.errors import UserError
from locoadapt.robots import resolve_robot
from locoadapt.robots.spec import RobotSpec
from locoadapt.tasks.base import Episode, Task, total_reward
from locoadapt.tasks.climb import CLIMB, make_climb_task
from locoadapt.tasks.course import CourseTask, make_course_task
from locoadapt.tasks.low import LOW, make_low_task
from locoadapt.tasks.modules import (
    FRAMEWORK,
    PAPER,
    ModuleTrace,
    PathwaySet,
    SubBehaviour,
    get_module,
    module_names,
    register_module,
    registered,
    registered_modules,
    suite_modules,
)
from locoadapt.tasks.obstacle import OBSTACLE, make_obstacle_task
from locoadapt.tasks.steer import STEER, make_steer_task
from locoadapt.tasks.tilt import TILT, make_tilt_task
from locoadapt.tasks.walk import make_walk_task

# the built-in modules, in the order of the network's module weights (W_b1, W_b2: the
# paper's; then the authors' framework's); modules defined elsewhere register themselves
# after these. A module adds zero terms to eq. 6 where its signal or weights are zero, and
# the network sums in a fixed order, so the paper's numbers do not change with the others.
for _module in (STEER, CLIMB, OBSTACLE, TILT, LOW):
    register_module(_module)

TaskFactory = Callable[[RobotSpec], Task]

TASKS: dict[str, TaskFactory] = {
    "walk": make_walk_task,
    "steer": make_steer_task,
    "climb": make_climb_task,
    "course": make_course_task,
    "obstacle": make_obstacle_task,
    "tilt": make_tilt_task,
    "low": make_low_task,
}


def register_task(name: str, factory: TaskFactory) -> None:
    """Add a task factory under ``name`` (e.g. the learning task of a new module)."""
    if name in TASKS:
        raise ValueError(f"a task called {name!r} is already registered")
    TASKS[name] = factory


def unregister_task(name: str) -> None:
    TASKS.pop(name)


def get_task(name: str, robot: RobotSpec | str | None = None) -> Task:
    """The task called ``name`` for ``robot`` (a spec, a registered robot's name, or None:
    the registry's default robot); a clear error naming the known ones otherwise."""
    try:
        factory = TASKS[name]
    except KeyError:
        raise UserError(f"unknown task {name!r}; expected one of {', '.join(TASKS)}") from None
    return factory(resolve_robot(robot))


def learnable_tasks() -> tuple[str, ...]:
    """Names of the tasks ``locoadapt learn`` offers."""
    return tuple(name for name in TASKS if get_task(name).learnable)


def learning_order(robot: RobotSpec | str | None = None,
                   suite: str = PAPER) -> tuple[Task, ...]:
    """A learning sequence: for the paper's suite (``make weights``), the task that learns
    the base pattern, then the task that learns each of the suite's modules (in the
    modules' order) on that frozen base; for :data:`FRAMEWORK` (``make modules``), the
    tasks of the framework's modules alone (they learn on the shipped base).

    Raises ValueError unless exactly one task learns the base and one each module.
    """
    tasks = [get_task(name, robot) for name in learnable_tasks()]
    base = [t for t in tasks if t.learns is None]
    if len(base) != 1:
        raise ValueError(f"expected one task learning the base, got {[t.name for t in base]}")
    order = [base[0]] if suite == PAPER else []
    for module in suite_modules(suite):
        learners = [t for t in tasks if t.learns is module]
        if len(learners) != 1:
            raise ValueError(f"expected one task learning the module {module.name!r}, got "
                             f"{[t.name for t in learners]}")
        order.append(learners[0])
    return tuple(order)


__all__ = ["CLIMB", "FRAMEWORK", "LOW", "OBSTACLE", "PAPER", "STEER", "TASKS", "TILT",
           "CourseTask", "Episode", "ModuleTrace", "PathwaySet", "SubBehaviour", "Task",
           "get_module", "get_task", "learnable_tasks", "learning_order", "module_names",
           "register_module", "register_task", "registered", "registered_modules",
           "suite_modules", "total_reward", "unregister_task"]
