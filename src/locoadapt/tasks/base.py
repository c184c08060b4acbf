"""What every task is: a scene, the sensory pathways of the modules, and reward terms.

Rewards are named terms, returned as a dict, with weights keyed by the same names. The
paper writes R = w_d d - (w_gamma gamma + w_xi xi + w_sl sl [+ w_delta delta]) (eq. 7-9);
here penalties carry negative weights so that ``R = sum_k weights[k] * terms[k]``
(:func:`total_reward`), every term is logged, and a test checks that identity.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np

from locoadapt import metrics
from locoadapt.robots.morf import MJCF_PATH
from locoadapt.robots.morf import constants as morf
from locoadapt.sim.recording import Recorder
from locoadapt.sim.scene import Box, build_model
from locoadapt.sim.sensors import Observation
from locoadapt.tasks.pathways import ClimbingPathway, SteeringPathway

MODULES: tuple[str, ...] = ("steer", "climb")
"""The sub-behaviour modules, in the order of the network's module weights (W_b1, W_b2)."""


def total_reward(terms: Mapping[str, np.ndarray], weights: Mapping[str, float]) -> np.ndarray:
    """R = sum_k weights[k] * terms[k] over the weights' names, (n,)."""
    missing = set(weights) - set(terms)
    if missing:
        raise KeyError(f"reward terms missing: {sorted(missing)}")
    return sum(float(w) * np.asarray(terms[k], dtype=float) for k, w in weights.items())


@dataclass
class Episode:
    """Per-rollout randomisation drawn from the task's seed (e.g. the steering target)."""

    target_heading_rad: np.ndarray
    target_time_s: float = 0.0


@dataclass(frozen=True)
class Task:
    """A learning / evaluation task.

    Attributes:
        name: registry name.
        duration_s: rollout length (s).
        reward_weights: weight per reward term name (penalties negative).
        boxes: static obstacles of the scene.
        uses_modules: which modules receive sensory signals in this task.
        desired_height_m: body height the height-error term compares with.
        metrics_start_s: time from which metrics are computed (authors: 1.3 s).
    """

    name: str
    duration_s: float
    reward_weights: Mapping[str, float]
    boxes: tuple[Box, ...] = ()
    uses_modules: tuple[str, ...] = ()
    desired_height_m: float = morf.desired_body_height_m
    metrics_start_s: float = morf.metrics_start_s
    control_rate_hz: float = morf.control_rate_hz
    extra: Mapping[str, float] = field(default_factory=dict)

    @property
    def n_ticks(self) -> int:
        """Control ticks per rollout."""
        return int(round(self.duration_s * self.control_rate_hz))

    def build_model(self) -> mujoco.MjModel:
        """Compile the task's scene (robot + floor + obstacles + start-up hold)."""
        return build_model(MJCF_PATH, self.boxes)

    # --- per-episode randomisation -----------------------------------------------------
    def episode(self, n_sims: int, rng: np.random.Generator) -> Episode:
        """Draw the episode's random elements; the base task has none (heading 0)."""
        return Episode(target_heading_rad=np.zeros(n_sims))

    def desired_heading(self, episode: Episode, time_s: float, obs: Observation) -> np.ndarray:
        """(n,) heading (rad) the steering pathway steers to at ``time_s``."""
        if time_s < episode.target_time_s:
            return np.zeros_like(episode.target_heading_rad)
        return episode.target_heading_rad

    # --- sensory pathways --------------------------------------------------------------
    def make_pathways(self, n_sims: int) -> Pathways:
        """The sensory pathways of this task's modules for ``n_sims`` simulations."""
        return Pathways(n_sims, self.uses_modules)

    # --- rewards -----------------------------------------------------------------------
    def reward_terms(self, rec: Recorder, episode: Episode) -> dict[str, np.ndarray]:
        """Named reward terms (n,) from the metrics window of a recorded rollout."""
        w = rec.window(self.metrics_start_s, self.control_rate_hz)
        pos = w["body_pos"]
        heading = episode.target_heading_rad
        terms = {
            "distance": metrics.distance_along(pos[..., :2], heading_rad=heading),
            # pan: heading relative to the direction the robot should walk ("a pan of 0 deg
            # means that MORF is walking straight ahead"): the yaw itself on the walk and
            # climb tasks, yaw - target heading on the steering task
            "instability": metrics.instability(w["roll"], w["pitch"],
                                               w["yaw"] - w["desired_heading"], pos[..., 2]),
            "height_error": metrics.body_height_error(pos[..., 2], self.desired_height_m),
            "slippage": metrics.slippage(w["foot_speed"], w["foot_contact"]),
        }
        if "heading_error" in self.reward_weights:
            terms["heading_error"] = metrics.heading_error(w["yaw"], w["desired_heading"])
        return terms

    def reward(self, terms: Mapping[str, np.ndarray]) -> np.ndarray:
        """The total reward (n,) of named ``terms``: sum of weight x term."""
        return total_reward(terms, self.reward_weights)


class Pathways:
    """The sensory pathways of all modules for ``n_sims`` simulations: turns observations
    into the module signals S_n, shape (n, len(MODULES), 6); modules a task does not use
    get zeros."""

    def __init__(self, n_sims: int, active: tuple[str, ...]):
        unknown = set(active) - set(MODULES)
        if unknown:
            raise ValueError(f"unknown modules {sorted(unknown)}; known: {MODULES}")
        self.active = active
        self.steering = SteeringPathway(n_sims)
        self.climbing = ClimbingPathway(n_sims)
        self._out = np.zeros((n_sims, len(MODULES), morf.N_LEGS))

    def __call__(self, obs: Observation, desired_heading: np.ndarray) -> np.ndarray:
        out = self._out
        if "steer" in self.active:
            out[:, MODULES.index("steer")] = self.steering(obs.yaw, desired_heading)
        if "climb" in self.active:
            out[:, MODULES.index("climb")] = self.climbing(obs.obstacle)
        return out.copy()
