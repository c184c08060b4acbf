"""The obstacle module (a leg-lift reflex) and its task: 14 s rollouts over low bars.

The authors' framework (``neutronController.cpp``, behaviour "obstacle"; FACTS.md
section 8) feeds each leg its own |TC joint torque| when it exceeds 5 N m (0 below),
through three single-pole low-pass stages a = 0.5, 0.5, 0.95 (the chain of the climbing
pathway), so that a leg that bumps into something gets a lift that outlasts the bump.

Here the threshold is scaled to our servo (the XM430, 4.1 N m stall; the authors' 5 N m was
set for their simulated servo): :data:`TORQUE_THRESHOLD_NM`, measured in our simulation
with the shipped walking weights (``docs/modules.md``): on flat ground the TC torque of
every leg stays below 0.85 N m (14 s, 4 rollouts); a leg whose swing hits a 0.015-0.025 m
bar sees 1.5-5.0 N m. The input above the threshold is |tau| / threshold (>= 1: the
authors' proportional input, normalised as the climbing pathway's binary 1).

Task: walk over two bars of :data:`BAR_HEIGHT_M` across the path, which the base gait's
foot clearance does not clear.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from locoadapt.control.filters import FilterChain
from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.scene import Box
from locoadapt.sim.sensors import Observation
from locoadapt.tasks.base import Episode, Task
from locoadapt.tasks.modules import FRAMEWORK, ModuleTrace, SubBehaviour

TORQUE_THRESHOLD_NM = 1.2
"""|TC torque| (N m) above which a leg's reflex fires: 1.4 x the flat-ground maximum
(0.85 N m), below the 1.5 N m the weakest measured bar contact gave, 29% of the XM430's
stall torque (the authors: 5 N m)."""
FILTER_A = (0.5, 0.5, 0.95)
"""The authors' three low-pass stages (retention per tick)."""


class ObstaclePathway:
    """Per-leg S from the TC joints' torques: |tau_TC| / threshold where it exceeds
    :data:`TORQUE_THRESHOLD_NM`, else 0, through the low-pass chain :data:`FILTER_A`.
    The TC joint is each leg's first (the joint vector is leg-major, joints from the body
    out)."""

    def __init__(self, n_sims: int, robot: RobotSpec,
                 torque_threshold_nm: float = TORQUE_THRESHOLD_NM, a_values=FILTER_A):
        self.n_legs, self.n_joint_types = robot.n_legs, robot.n_joint_types
        self.torque_threshold_nm = torque_threshold_nm
        self.chain = FilterChain(tuple(a_values), (n_sims, robot.n_legs))

    def __call__(self, obs: Observation, desired_heading: np.ndarray) -> np.ndarray:
        tq = np.asarray(obs.joint_torque, dtype=float)
        tc = np.abs(tq.reshape(tq.shape[0], self.n_legs, self.n_joint_types)[:, :, 0])
        x = np.where(tc > self.torque_threshold_nm, tc / self.torque_threshold_nm, 0.0)
        return self.chain(x)


def _tc_torque(w, robot: RobotSpec) -> np.ndarray:
    """(n, T): the largest |TC torque| over the legs (N m)."""
    tq = np.abs(w["joint_torque"])
    return tq.reshape(*tq.shape[:2], robot.n_legs, robot.n_joint_types)[..., 0].max(axis=-1)


OBSTACLE = SubBehaviour(
    name="obstacle", pathway=ObstaclePathway, robot_pathway=True,
    legs=lambda robot: np.ones(robot.n_legs),
    description="leg-lift reflex from each leg's TC joint torque, per leg",
    trace=ModuleTrace(_tc_torque, "max |TC torque| (N m)", "Obstacle: TC joint torque",
                      "tc_torque.png"),
    suite=FRAMEWORK)
"""The obstacle module (the authors' framework); registered after climb."""

OBSTACLE_WEIGHTS = {"distance": 0.5, "instability": -1.0, "height_error": 0.0,
                    "slippage": -0.5}
"""The climbing task's weights (eq. 9): getting over the bars is distance, as getting onto
the plate is (the authors' obstacle reward is not in their framework's files)."""

BAR_HEIGHT_M = 0.02
"""Height of the bars (m): the base gait is stopped by bars of 0.015 m and more."""
BAR_DEPTH_M = 0.02
"""Extent of a bar along the path (m)."""
BAR_X_M = (0.40, 0.70)
"""The bars' centres ahead of the start (m): the front feet stand about 0.15 m before the
first; the base gait walks about 0.8 m in 14 s on flat ground."""
BAR_HALF_WIDTH_M = 1.0
REAR_OFFSET_M = 0.2
"""The body's rear is this far behind its centre (m): a bar is crossed once it is behind."""


def bar_boxes(xs_m=BAR_X_M, height_m: float = BAR_HEIGHT_M, prefix: str = "bar") -> tuple[Box, ...]:
    """Low bars across the path (the obstacle task's scene)."""
    return tuple(Box(f"{prefix}{i}", (x, 0.0, height_m / 2),
                     (BAR_DEPTH_M / 2, BAR_HALF_WIDTH_M, height_m / 2),
                     rgba=(0.7, 0.45, 0.3, 1.0)) for i, x in enumerate(xs_m))


@dataclass(frozen=True)
class ObstacleTask(Task):
    """The obstacle task; success: the distance walked (m, final body x) and the number of
    bars the whole body has passed."""

    def success(self, w, episode: Episode) -> dict[str, np.ndarray]:
        x = w["body_pos"][:, -1, 0]
        crossed = sum(((x - REAR_OFFSET_M) > bx + BAR_DEPTH_M / 2).astype(float)
                      for bx in BAR_X_M)
        return {"distance_m": x - w["body_pos"][:, 0, 0], "bars_crossed": crossed}


def make_obstacle_task(robot: RobotSpec) -> Task:
    """The obstacle task (14 s as the authors', two low bars ahead, obstacle module on and
    learned)."""
    return ObstacleTask(name="obstacle", robot=robot, duration_s=14.0,
                        reward_weights=OBSTACLE_WEIGHTS, boxes=bar_boxes(),
                        uses_modules=(OBSTACLE,), learns=OBSTACLE)
