"""The step-climbing module and its task (paper section 3.1.3, eq. 9): 14 s rollouts.

Module: the front distance sensor's binary obstacle signal through
:class:`~locoadapt.tasks.pathways.ClimbingPathway`, on the two front legs only.

Task: walk onto a 0.04 m plate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.scene import Box
from locoadapt.tasks.base import Episode, Task
from locoadapt.tasks.modules import ModuleTrace, SubBehaviour
from locoadapt.tasks.pathways import ClimbingPathway


def _normalised_range(w, robot: RobotSpec) -> np.ndarray:
    """The distance sensor normalised by its flat-ground reading at the standing pose;
    misses and longer readings (body pitched up) count as 1."""
    ground = robot.flat_ground_range_m
    r = w["range_m"]
    return np.clip(np.where(r < 0, ground, r) / ground, 0.0, 1.0)


CLIMB = SubBehaviour(
    name="climb", pathway=ClimbingPathway,
    legs=lambda robot: np.asarray(robot.front_legs, dtype=float),
    description="step climbing from the front distance sensor, on the front legs",
    sensors=("front_range",),
    trace=ModuleTrace(_normalised_range, "normalised distance",
                      "Climbing: optic distance sensor (Fig. 2J)", "distance_sensor.png"))
"""The step-climbing module (W_b2); registered second by :mod:`locoadapt.tasks`."""

CLIMB_WEIGHTS = {"distance": 0.5, "instability": -1.0, "height_error": 0.0, "slippage": -0.5}
"""Eq. 9: w_d = 0.5, w_gamma = 1, w_xi = 0 (no height term), w_sl = 0.5."""

PLATE_HEIGHT_M = 0.04
PLATE_EDGE_X_M = 0.30
"""The plate's front edge, 0.30 m ahead of the body centre (0.10 m ahead of the nose):
at the learned 0.06 m/s the 14 s rollout leaves about 0.7 m of walking to get on it."""
PLATE_LENGTH_M = 2.0


def plate_box(edge_x_m: float = PLATE_EDGE_X_M, height_m: float = PLATE_HEIGHT_M) -> Box:
    """The 0.04 m plate of the climbing task as a box whose front edge is at ``edge_x_m``."""
    return Box("plate", (edge_x_m + PLATE_LENGTH_M / 2, 0.0, height_m / 2),
               (PLATE_LENGTH_M / 2, 1.5, height_m / 2), rgba=(0.55, 0.5, 0.45, 1.0))


def on_plate(body_pos: np.ndarray, edge_x_m: float = PLATE_EDGE_X_M,
             height_m: float = PLATE_HEIGHT_M) -> np.ndarray:
    """(n,) True when the whole body is over the plate (its rear, 0.2 m behind the centre,
    past the edge) and carried above the plate (centre higher than plate + 0.06 m).
    ``body_pos`` (n, 3) final base positions."""
    return (body_pos[:, 0] - 0.2 > edge_x_m) & (body_pos[:, 2] > height_m + 0.06)


@dataclass(frozen=True)
class ClimbTask(Task):
    """The climbing task; success: the fraction of rollouts that end on the plate."""

    def success(self, w, episode: Episode) -> dict[str, np.ndarray]:
        return {"on_plate": on_plate(w["body_pos"][:, -1]).astype(float)}


def make_climb_task(robot: RobotSpec) -> Task:
    """The climbing task (eq. 9, 14 s, plate ahead, climbing module on and learned)."""
    return ClimbTask(name="climb", robot=robot, duration_s=14.0, reward_weights=CLIMB_WEIGHTS,
                boxes=(plate_box(),), uses_modules=(CLIMB,), learns=CLIMB)
