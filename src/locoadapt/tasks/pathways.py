"""Sensory pathways of the closed-loop modules (FACTS.md section 3; paper section 3.1).

Both are vectorised over simulations and return per-leg signals S_n, shape (n, 6), that
the CPG-RBF network multiplies into its module weights (shunting, eq. 6).
"""

from __future__ import annotations

import numpy as np

from locoadapt.control.filters import FilterChain, LowPassFilter
from locoadapt.robots.morf import constants as morf
from locoadapt.sim.sensors import wrap_angle


class SteeringPathway:
    """S_1 from the IMU heading error delta = yaw - desired heading (rad):
    ``y += (1 - a)(gain * delta - y)`` with a = 0.375 and gain 1.2, clipped to +-0.5, then
    given to the left legs with + sign and to the right legs with - sign."""

    def __init__(self, n_sims: int, a: float = 0.375, gain: float = 1.2, clip: float = 0.5,
                 leg_side: np.ndarray = morf.LEG_SIDE):
        self.filter = LowPassFilter(a, (n_sims,))
        self.gain, self.clip = gain, clip
        self.leg_side = np.asarray(leg_side, dtype=float)

    def __call__(self, yaw: np.ndarray, desired_heading: np.ndarray) -> np.ndarray:
        delta = wrap_angle(np.asarray(yaw) - desired_heading)
        y = np.clip(self.filter(self.gain * delta), -self.clip, self.clip)
        return y[:, None] * self.leg_side[None, :]


class ClimbingPathway:
    """S_2 from the front distance sensor's binary obstacle signal, on the two front legs
    only, through three single-pole low-pass filters in series (a = 0.5, 0.5, 0.95): the
    series keeps the signal alive for a while after the sensor stops seeing the step.

    The authors feed 10 when the sensor sees something; here the input is 1 (so the module
    weights have the magnitude of the base weights), which only rescales W_b2.
    """

    def __init__(self, n_sims: int, a_values=(0.5, 0.5, 0.95),
                 legs: np.ndarray = morf.LEG_IS_FRONT):
        self.chain = FilterChain(a_values, (n_sims,))
        self.legs = np.asarray(legs, dtype=float)

    def __call__(self, obstacle: np.ndarray) -> np.ndarray:
        y = self.chain(np.asarray(obstacle, dtype=float))
        return y[:, None] * self.legs[None, :]
