"""The steering module and its task (paper section 3.1.2, eq. 8): 10 s rollouts.

Module: the IMU heading error through :class:`~locoadapt.tasks.pathways.SteeringPathway`,
on every leg with the sign of its side (left +, right -).

Task: the target appears 2 s into the rollout at a heading drawn from the episode's seed,
uniform in magnitude between 30 and 90 degrees, to the left or right with equal
probability. Before it appears the desired heading is the start heading (0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from locoadapt import metrics
from locoadapt.angles import wrap_angle
from locoadapt.robots.spec import RobotSpec
from locoadapt.tasks.base import Episode, Task
from locoadapt.tasks.modules import ModuleTrace, SubBehaviour
from locoadapt.tasks.pathways import SteeringPathway


def _heading_error_deg(w, robot: RobotSpec) -> np.ndarray:
    return np.rad2deg(np.abs(wrap_angle(w["yaw"] - w["desired_heading"])))


STEER = SubBehaviour(
    name="steer", pathway=SteeringPathway, legs=lambda robot: robot.leg_side,
    description="steering from the IMU heading error, opposite signs on the two sides",
    trace=ModuleTrace(_heading_error_deg, "|heading error| (deg)",
                      "Steering: heading error (Fig. 2F)", "heading_error.png"))
"""The steering module (W_b1); registered first by :mod:`locoadapt.tasks`."""

STEER_WEIGHTS = {
    "distance": 0.1, "instability": -1.0, "height_error": -3.0, "slippage": -1.0,
    "heading_error": -6.0,
}
"""Eq. 8: w_d = 0.1, w_gamma = 1, w_xi = 3, w_sl = 1, w_delta = 6."""

TARGET_MIN_DEG = 30.0
TARGET_MAX_DEG = 90.0
TARGET_TIME_S = 2.0
LAST_SECONDS_HEADING = 5.0
"""The evaluation's success measure: the heading error over the last 5 s (rad)."""


@dataclass(frozen=True)
class SteerTask(Task):
    """The steering task: draws a target heading per rollout from the episode RNG."""

    def start(self, n_sims: int, rng: np.random.Generator, common: bool = False) -> Episode:
        """A target 30-90 deg to the left or right per simulation, or (``common``, as in
        learning) one target for all of them."""
        size = None if common else n_sims
        mag = np.deg2rad(rng.uniform(TARGET_MIN_DEG, TARGET_MAX_DEG, size))
        sign = rng.choice([-1.0, 1.0], size)
        target = np.broadcast_to(mag * sign, (n_sims,)).astype(float)
        return Episode(target_heading_rad=target, target_time_s=TARGET_TIME_S)

    def success(self, w, episode: Episode) -> dict[str, np.ndarray]:
        n_last = int(LAST_SECONDS_HEADING * self.control_rate_hz)
        if w["yaw"].shape[1] < n_last:          # shorter than the window: not measurable
            return {"heading_error_last5s_rad": np.full(w["yaw"].shape[0], np.nan)}
        k0 = w["yaw"].shape[1] - n_last
        return {"heading_error_last5s_rad": metrics.heading_error(
            w["yaw"][:, k0:], w["desired_heading"][:, k0:])}

    def success_windows_s(self) -> dict[str, float]:
        return {"heading_error_last5s_rad": LAST_SECONDS_HEADING}


def make_steer_task(robot: RobotSpec) -> Task:
    """The steering task (eq. 8, 10 s, steering module on and learned)."""
    return SteerTask(name="steer", robot=robot, duration_s=10.0, reward_weights=STEER_WEIGHTS,
                     uses_modules=(STEER,), learns=STEER, instability_pan=False)
