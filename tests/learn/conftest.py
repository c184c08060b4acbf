"""The learning tests' short walking task (a real MuJoCo task, shorter episodes)."""

from __future__ import annotations

import dataclasses

import pytest

from locoadapt.tasks import get_task, register_task, unregister_task

SHORT_WALK = "walk-short"
SHORT_WALK_S = 2.5
"""Episode length of :data:`SHORT_WALK` (s): the walk task's scene, rewards and robot, 2.5 s
instead of 6 s, so 1.2 s of reward window after the robot's 1.3 s metrics start. Enough
for tests of bookkeeping (resume, checkpoints, bit identity, settings), where the rewards
only need to differ between rollouts and depend on every weight, not to be the paper's."""


@pytest.fixture(scope="module")
def short_walk() -> str:
    """Registers :data:`SHORT_WALK` for the module's tests; its name."""
    register_task(SHORT_WALK, lambda robot: dataclasses.replace(
        get_task("walk", robot), name=SHORT_WALK, duration_s=SHORT_WALK_S))
    try:
        yield SHORT_WALK
    finally:
        unregister_task(SHORT_WALK)
