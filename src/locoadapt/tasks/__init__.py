"""Tasks: scene + sensory pathway + reward terms, in one registry.

:data:`TASKS` maps a task name to its factory; the CLI and the parametrised tests use it.
"""

from __future__ import annotations

from collections.abc import Callable

from locoadapt.errors import UserError
from locoadapt.tasks.base import MODULES, Task, total_reward
from locoadapt.tasks.climb import make_climb_task
from locoadapt.tasks.course import make_course_task
from locoadapt.tasks.steer import make_steer_task
from locoadapt.tasks.walk import make_walk_task

TASKS: dict[str, Callable[[], Task]] = {
    "walk": make_walk_task,
    "steer": make_steer_task,
    "climb": make_climb_task,
    "course": make_course_task,
}

LEARNED_PART = {"walk": "base", "steer": "steer", "climb": "climb"}
"""The learning tasks, and which weight set each fills: the base pattern or a module."""


def get_task(name: str) -> Task:
    """The task called ``name``; a clear error naming the known ones otherwise."""
    try:
        return TASKS[name]()
    except KeyError:
        raise UserError(f"unknown task {name!r}; expected one of {', '.join(TASKS)}") from None


__all__ = ["MODULES", "TASKS", "LEARNED_PART", "Task", "get_task", "total_reward"]
