"""The low module (crouching under a bar) and its task: bars overhead at decreasing heights.

The authors' framework (behaviour "low"; FACTS.md section 8) feeds a binary cue that its
scene script raises between waypoints, and its reward penalises a body higher than
0.16 m. Here the cue comes from one of the robot's own sensors instead (issue 19: a
scripted cue is used only where no sensor can serve): the optional ``top_range``
rangefinder on the top of MORF's nose, tilted 30 degrees up
(:data:`locoadapt.robots.spec.SensorNames.top_range`), sees a bar overhead ahead of the
body. Its reading below :data:`CUE_RANGE_M` is the cue; a bar that close stops the base
gait (measured: bars with their lower edge at 0.15 m and below stop it, 0.17 m does not;
the body's top is at about 0.147 m walking). The ray stops seeing the bar once the nose is
under it, while the body still has its length to go, so the cue is held for
:data:`HOLD_S` after the sensor last saw something, then goes through the climbing
pathway's low-pass chain (0.5, 0.5, 0.95) for a smooth onset. One signal for all legs.

Task: three bars across the path, lower edges 0.16, 0.15, 0.14 m (:func:`low_bars`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from locoadapt import metrics
from locoadapt.control.filters import FilterChain
from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.scene import Box
from locoadapt.sim.sensors import Observation
from locoadapt.tasks.base import Episode, Task
from locoadapt.tasks.modules import FRAMEWORK, ModuleTrace, SubBehaviour

CUE_RANGE_M = 0.30
"""The cue: the forward-up ray meets something nearer than this (m), i.e. at most 0.15 m
above the nose's top (the 30 degree ray rises half its length)."""
HOLD_S = 8.0
"""The cue is held this long after the sensor last saw something (s): the body's 0.4 m
plus a bar's depth at the base gait's 0.057 m/s."""
FILTER_A = (0.5, 0.5, 0.95)


class LowPathway:
    """S from the ``top_range`` reading: 1 while something is within :data:`CUE_RANGE_M`
    and for :data:`HOLD_S` after, through the low-pass chain :data:`FILTER_A`."""

    def __init__(self, n_sims: int, robot: RobotSpec, cue_range_m: float = CUE_RANGE_M,
                 hold_s: float = HOLD_S, a_values=FILTER_A):
        self.cue_range_m = cue_range_m
        self.hold_ticks = int(round(hold_s * robot.control_rate_hz))
        self.left = np.zeros(n_sims, dtype=int)
        self.chain = FilterChain(a_values, (n_sims,))

    def __call__(self, obs: Observation, desired_heading: np.ndarray) -> np.ndarray:
        r = obs.top_range_m
        seen = (r >= 0) & (r < self.cue_range_m)
        self.left = np.where(seen, self.hold_ticks, np.maximum(self.left - 1, 0))
        return self.chain((self.left > 0).astype(float))


def _top_range(w, robot: RobotSpec) -> np.ndarray:
    r = w["top_range_m"]
    return np.where(r < 0, np.nan, r)


LOW = SubBehaviour(
    name="low", pathway=LowPathway, robot_pathway=True,
    legs=lambda robot: np.ones(robot.n_legs),
    description="crouching under a bar seen by the forward-up rangefinder, all legs",
    trace=ModuleTrace(_top_range, "top range (m)", "Low: forward-up rangefinder",
                      "top_range.png"),
    sensors=("top_range",), suite=FRAMEWORK)
"""The low module (the authors' framework); registered after tilt."""

LOW_WEIGHTS = {"distance": 0.5, "instability": -1.0, "height_error": 0.0, "slippage": -0.5,
               "height_excess": -20.0}
"""The climbing task's weights (eq. 9) plus the authors' one-sided height penalty
(their "low" reward penalises a body higher than 0.16 m, about 1 cm under their walking
height): here the mean clearance above :data:`CROUCH_HEIGHT_M` (m) at 20 per m, so 1 cm
too high costs as much as 0.4 m less distance. A first version without it (the
climbing weights alone) learned to stop in front of the first bar: pushing into a bar
costs instability (capped at 8), far more than the 0.5 x distance passing it earns
(docs/modules.md)."""

BAR_BOTTOMS_M = (0.16, 0.15, 0.14)
"""Lower edges of the bars (m), decreasing."""
BAR_X_M = (0.45, 0.75, 1.05)
"""Centres of the bars ahead of the start (m); the nose starts at 0.2 m."""
CROUCH_HEIGHT_M = min(BAR_BOTTOMS_M) - 0.04 - 0.01
"""The highest body-centre clearance without penalty (m): the lowest bar's lower edge less
MORF's body half height (0.04 m, its ``body_box_half_height_m``) and 1 cm of margin; the
shipped base walks at about 0.107 m."""
BAR_DEPTH_M = 0.05
BAR_TALL_M = 0.2
"""Each bar is a beam this tall (m), as wide as the scene."""
BAR_HALF_WIDTH_M = 1.0
REAR_OFFSET_M = 0.2


def low_bars(xs_m=BAR_X_M, bottoms_m=BAR_BOTTOMS_M, prefix: str = "beam") -> tuple[Box, ...]:
    """Beams overhead across the path (the low task's scene)."""
    return tuple(Box(f"{prefix}{i}", (x, 0.0, b + BAR_TALL_M / 2),
                     (BAR_DEPTH_M / 2, BAR_HALF_WIDTH_M, BAR_TALL_M / 2),
                     rgba=(0.35, 0.4, 0.7, 1.0))
                 for i, (x, b) in enumerate(zip(xs_m, bottoms_m, strict=True)))


@dataclass(frozen=True)
class LowTask(Task):
    """The low task; success: the number of bars the whole body passed under, and the
    distance walked (m)."""

    def reward_terms(self, w, episode: Episode) -> dict[str, np.ndarray]:
        terms = super().reward_terms(w, episode)
        terms["height_excess"] = metrics.height_excess(self.clearance(w["body_pos"]),
                                                       CROUCH_HEIGHT_M)
        return terms

    def success(self, w, episode: Episode) -> dict[str, np.ndarray]:
        x = w["body_pos"][:, -1, 0]
        passed = sum(((x - REAR_OFFSET_M) > bx + BAR_DEPTH_M / 2).astype(float)
                     for bx in BAR_X_M)
        return {"bars_passed": passed, "distance_m": x - w["body_pos"][:, 0, 0]}


def make_low_task(robot: RobotSpec) -> Task:
    """The low task (24 s, three bars overhead, low module on and learned). The whole
    body is past the first bar 0.675 m from the start (12 s at the base gait's 0.057 m/s
    on flat ground), past the third at 1.275 m (22 s). Tried once: 40 s rollouts (same
    protocol) learned to stop at the first bar (0.512 m walked against 0.526 m without
    the module), where pushing against a bar for longer costs more instability."""
    return LowTask(name="low", robot=robot, duration_s=24.0, reward_weights=LOW_WEIGHTS,
                   boxes=low_bars(), uses_modules=(LOW,), learns=LOW)
