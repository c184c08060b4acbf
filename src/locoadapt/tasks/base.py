"""What every task is: a robot in a scene, the modules it feeds, per-tick hooks and reward
terms.

A task is built around a :class:`~locoadapt.robots.spec.RobotSpec` passed in (as dm_control
passes a walker). The episode runner (:func:`locoadapt.episode.run_episode`) calls, each
control tick: :meth:`Task.before_tick` (e.g. the course sets the motor performance by
progress), :meth:`Task.desired_heading`, and after the physics step
:meth:`Task.record_extras` and :meth:`Task.finished`. What the controller sees is the
observation corrupted by :attr:`Task.noise`; what is recorded is the true state.

Rewards are named terms, returned as a dict, with weights keyed by the same names (the
names of the :mod:`locoadapt.metrics` functions). The paper writes
R = w_d d - (w_gamma gamma + w_xi xi + w_sl sl [+ w_delta delta]) (eq. 7-9); here penalties
carry negative weights so that ``R = sum_k weights[k] * terms[k]`` (:func:`total_reward`),
every term is logged, and a test checks that identity.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from locoadapt import metrics
from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.randomize import NO_VARIATION, Variation
from locoadapt.sim.scene import Box, build_model, ground_height
from locoadapt.sim.sensors import Observation, SensorNoise
from locoadapt.tasks.modules import SubBehaviour


def total_reward(terms: Mapping[str, np.ndarray], weights: Mapping[str, float]) -> np.ndarray:
    """R = sum_k weights[k] * terms[k] over the weights' names, (n,)."""
    missing = set(weights) - set(terms)
    if missing:
        raise KeyError(f"reward terms missing: {sorted(missing)}")
    return sum(float(w) * np.asarray(terms[k], dtype=float) for k, w in weights.items())


@dataclass
class Episode:
    """Per-episode state drawn from the task's seed (e.g. the steering target)."""

    target_heading_rad: np.ndarray
    target_time_s: float = 0.0


@dataclass(frozen=True)
class Task:
    """A learning / evaluation task.

    Attributes:
        name: registry name.
        robot: the robot.
        duration_s: episode length (s).
        reward_weights: weight per reward term name (penalties negative).
        boxes: static obstacles of the scene.
        uses_modules: the modules that receive sensory signals in this task.
        learns: what PI^BB learns on this task: None for the base pattern W_b0, or a
            module (its W_bn, with the base frozen).
        learnable: whether ``locoadapt learn`` offers this task.
        noise: sensor noise on what the controller sees (the recorded state stays true).
        init_noise_rad: std of the seeded initial joint perturbation (rad).
        variation: trial-to-trial variation of the physical setup, drawn per episode
            (friction, servo strength and speed, body mass, start pose).
        instability_pan: whether the instability term counts pan (yaw) fluctuations
            (not on the steering task, as in the authors' framework).

    """

    name: str
    robot: RobotSpec
    duration_s: float
    reward_weights: Mapping[str, float]
    boxes: tuple[Box, ...] = ()
    uses_modules: tuple[SubBehaviour, ...] = ()
    learns: SubBehaviour | None = None
    learnable: bool = True
    noise: SensorNoise = field(default_factory=SensorNoise)
    init_noise_rad: float = 0.0
    variation: Variation = NO_VARIATION
    instability_pan: bool = True

    @property
    def control_rate_hz(self) -> float:
        return self.robot.control_rate_hz

    @property
    def n_ticks(self) -> int:
        """Control ticks per episode."""
        return int(round(self.duration_s * self.control_rate_hz))

    @property
    def metrics_start_tick(self) -> int:
        """First recorded sample of the metrics window (the robot's metrics_start_s)."""
        return int(round(self.robot.metrics_start_s * self.control_rate_hz))

    def build_model(self) -> mujoco.MjModel:
        """Compile the task's scene (robot + floor + obstacles + start-up hold)."""
        return build_model(self.robot.mjcf_path, self.boxes)

    # --- per-episode state and per-tick hooks ------------------------------------------
    def start(self, n_sims: int, rng: np.random.Generator, common: bool = False) -> Episode:
        """Draw the episode's random elements; the base task has none (heading 0).

        ``common``: one draw shared by all ``n_sims`` simulations (common random numbers:
        learning compares the rollouts of an iteration on the same episode, so PI^BB ranks
        parameters, not the luck of the draw)."""
        return Episode(target_heading_rad=np.zeros(n_sims))

    def before_tick(self, episode: Episode, sim: Any, obs: Observation) -> None:
        """Called before each control tick with the true observation (no-op here)."""

    def desired_heading(self, episode: Episode, time_s: float, obs: Observation) -> np.ndarray:
        """(n,) heading (rad) the robot should walk in at ``time_s``."""
        if time_s < episode.target_time_s:
            return np.zeros_like(episode.target_heading_rad)
        return episode.target_heading_rad

    def progress(self, episode: Episode, obs: Observation) -> np.ndarray:
        """(n,) progress (m) along the task's direction: here along the start heading (+x)."""
        return obs.body_pos[:, 0].copy()

    def record_extras(self, episode: Episode, sim: Any, obs: Observation) -> dict[str, np.ndarray]:
        """Task quantities recorded with every tick (after the step)."""
        return {"progress_m": self.progress(episode, obs)}

    def finished(self, episode: Episode, obs: Observation) -> np.ndarray | None:
        """(n,) True where the episode is over early (None: episodes run their length)."""
        return None

    def clearance(self, body_pos: np.ndarray) -> np.ndarray:
        """Body height above the ground under it (m), ``(..., 3) -> (...)``."""
        return body_pos[..., 2] - ground_height(self.boxes, body_pos[..., :2])

    # --- rewards -----------------------------------------------------------------------
    def reward_terms(self, w: Mapping[str, np.ndarray], episode: Episode) -> dict[str, np.ndarray]:
        """Named reward terms (n,) of a recorded window ``w`` (name -> (n, T, ...))."""
        pos = w["body_pos"]
        clearance = self.clearance(pos)
        terms = {
            "distance": metrics.distance(pos[..., :2], heading_rad=episode.target_heading_rad),
            "instability": metrics.instability(
                w["roll"], w["pitch"], w["yaw"], pos[..., 2], self.control_rate_hz,
                self.robot.learning_frequency_hz, pan=self.instability_pan),
            "height_error": metrics.height_error(clearance, self.robot.desired_body_height_m),
            "slippage": metrics.slippage(w["foot_speed"], w["foot_contact"]),
        }
        if "heading_error" in self.reward_weights:
            terms["heading_error"] = metrics.heading_error(w["yaw"], w["desired_heading"])
        return terms

    def reward(self, terms: Mapping[str, np.ndarray]) -> np.ndarray:
        """The total reward (n,) of named ``terms``: sum of weight x term."""
        return total_reward(terms, self.reward_weights)

    def success(self, w: Mapping[str, np.ndarray], episode: Episode) -> dict[str, np.ndarray]:
        """The task's own success measures of a recorded episode (name -> (n,)); the
        evaluation reports them next to the metrics. Empty for the base task. A measure
        over a final window (see :meth:`success_windows_s`) is NaN where the recording is
        shorter than that window."""
        return {}

    def success_windows_s(self) -> dict[str, float]:
        """The success measures taken over the last seconds of an episode: name -> window
        (s). An evaluation shorter than a window reports that measure as null with this
        reason, never a value from fewer samples. Empty for the base task."""
        return {}
