"""Steering toward a target heading (paper section 3.1.2, eq. 8): 10 s rollouts.

The target appears 2 s into the rollout at a heading drawn from the episode's seed:
uniform in magnitude between 30 and 90 degrees, to the left or right with equal
probability. Before it appears the desired heading is the start heading (0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from locoadapt.tasks.base import Episode, Task

STEER_WEIGHTS = {
    "distance": 0.1, "instability": -1.0, "height_error": -3.0, "slippage": -1.0,
    "heading_error": -6.0,
}
"""Eq. 8: w_d = 0.1, w_gamma = 1, w_xi = 3, w_sl = 1, w_delta = 6."""

TARGET_MIN_DEG = 30.0
TARGET_MAX_DEG = 90.0
TARGET_TIME_S = 2.0


@dataclass(frozen=True)
class SteerTask(Task):
    """The steering task: draws a target heading per rollout from the episode RNG."""
    def episode(self, n_sims: int, rng: np.random.Generator) -> Episode:
        mag = np.deg2rad(rng.uniform(TARGET_MIN_DEG, TARGET_MAX_DEG, n_sims))
        sign = rng.choice([-1.0, 1.0], n_sims)
        return Episode(target_heading_rad=mag * sign, target_time_s=TARGET_TIME_S)


def make_steer_task() -> Task:
    """The steering task (eq. 8, 10 s, steering module on)."""
    return SteerTask(name="steer", duration_s=10.0, reward_weights=STEER_WEIGHTS,
                     uses_modules=("steer",))
