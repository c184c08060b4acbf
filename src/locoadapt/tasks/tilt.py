"""The tilt module (body levelling) and its task: rollouts over an up and a down ramp.

The authors' framework (``neutronController.cpp``, behaviour "tilt"; FACTS.md section 8)
takes the IMU angle x 5 through a low-pass filter (a = 0.96) and feeds it to one group of
legs chosen by its sign: a positive signal to one side, the magnitude of a negative one
to the other side. Here the angle is the body's pitch, the one a ramp along the path
tilts, and the two groups are the front and the hind legs: nose down (pitch > 0, walking
down a ramp) feeds the front legs, nose up (pitch < 0, walking up) the hind legs; the
middle legs get nothing. The module learns what those legs do to level the body.

Task: a 0.05 m up ramp, a plateau and a down ramp ahead (:func:`ramp_boxes`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from locoadapt import metrics
from locoadapt.control.filters import LowPassFilter
from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.scene import Box, ramp_box
from locoadapt.sim.sensors import Observation
from locoadapt.tasks.base import Episode, Task
from locoadapt.tasks.modules import FRAMEWORK, ModuleTrace, SubBehaviour

PITCH_GAIN = 5.0
"""The authors' gain on the IMU angle (per rad)."""
FILTER_A = 0.96
"""The authors' low-pass retention per tick (their LPF_6)."""


def _front(robot: RobotSpec) -> np.ndarray:
    return np.asarray(robot.front_legs, dtype=float)


def _hind(robot: RobotSpec) -> np.ndarray:
    """1 on the hind legs (leg names: side then position, ``h`` hind)."""
    return np.array([1.0 if leg[1] == "h" else 0.0 for leg in robot.legs])


class TiltPathway:
    """Per-leg S: ``y += (1 - a)(5 pitch - y)``; y > 0 (nose down) on the front legs,
    -y (nose up) on the hind legs, 0 elsewhere."""

    def __init__(self, n_sims: int, robot: RobotSpec, gain: float = PITCH_GAIN,
                 a: float = FILTER_A):
        self.filter = LowPassFilter(a, (n_sims,))
        self.gain = gain
        self.front, self.hind = _front(robot), _hind(robot)

    def __call__(self, obs: Observation, desired_heading: np.ndarray) -> np.ndarray:
        y = self.filter(self.gain * np.asarray(obs.pitch, dtype=float))
        return (np.maximum(y, 0.0)[:, None] * self.front[None, :]
                + np.maximum(-y, 0.0)[:, None] * self.hind[None, :])


def _abs_pitch_deg(w, robot: RobotSpec) -> np.ndarray:
    return np.rad2deg(np.abs(w["pitch"]))


TILT = SubBehaviour(
    name="tilt", pathway=TiltPathway, robot_pathway=True,
    legs=lambda robot: np.ones(robot.n_legs),
    description="body levelling from pitch: front legs nose down, hind legs nose up",
    trace=ModuleTrace(_abs_pitch_deg, "|pitch| (deg)", "Tilt: body pitch", "pitch.png"),
    suite=FRAMEWORK)
"""The tilt module (the authors' framework); registered after obstacle."""

TILT_WEIGHTS = {"distance": 0.5, "instability": -1.0, "height_error": 0.0, "slippage": -0.5,
                "tilt": -5.0}
"""The climbing task's weights (eq. 9, walking on) plus the mean |pitch| (rad) at 5: the
levelling the module is for (the authors' tilt reward is not in their framework's files)."""

RAMP_RISE_M = 0.05
RAMP_LENGTH_M = 0.30
"""Each ramp rises (falls) 0.05 m over 0.30 m: 9.5 degrees."""
RAMP_START_X_M = 0.30
"""The up ramp's foot, 0.1 m ahead of the standing front feet (m)."""
PLATEAU_M = 0.45
"""The top between the ramps (m), about the body's length."""
RAMP_WIDTH_M = 1.5


def ramp_boxes(start_x_m: float = RAMP_START_X_M, rise_m: float = RAMP_RISE_M,
               prefix: str = "ramp") -> tuple[Box, ...]:
    """The tilt task's scene: an up ramp, a plateau, a down ramp along +x."""
    up_end = start_x_m + RAMP_LENGTH_M
    down = up_end + PLATEAU_M
    return (ramp_box(f"{prefix}_up", start_x_m, RAMP_LENGTH_M, rise_m, RAMP_WIDTH_M),
            Box(f"{prefix}_top", ((up_end + down) / 2, 0.0, rise_m / 2),
                (PLATEAU_M / 2 + 0.01, RAMP_WIDTH_M / 2, rise_m / 2),
                rgba=(0.5, 0.55, 0.5, 1.0)),
            ramp_box(f"{prefix}_down", down, RAMP_LENGTH_M, -rise_m, RAMP_WIDTH_M))


@dataclass(frozen=True)
class TiltTask(Task):
    """The tilt task; success: the mean |pitch| (rad) while the body centre is over a
    ramp's slope (NaN for a rollout that never reaches one), and the distance walked."""

    def reward_terms(self, w, episode: Episode) -> dict[str, np.ndarray]:
        terms = super().reward_terms(w, episode)
        terms["tilt"] = metrics.mean_abs(w["pitch"])
        return terms

    def on_slope(self, body_pos: np.ndarray) -> np.ndarray:
        """(...) True where the body centre is over a ramp's slope."""
        x = body_pos[..., 0]
        s, up_end = RAMP_START_X_M, RAMP_START_X_M + RAMP_LENGTH_M
        down = up_end + PLATEAU_M
        return ((x >= s) & (x <= up_end)) | ((x >= down) & (x <= down + RAMP_LENGTH_M))

    def success(self, w, episode: Episode) -> dict[str, np.ndarray]:
        mask = self.on_slope(w["body_pos"])
        pitch = np.abs(w["pitch"])
        count = mask.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            ramp = np.where(count > 0, (pitch * mask).sum(axis=1) / np.maximum(count, 1),
                            np.nan)
        return {"ramp_abs_pitch_rad": ramp,
                "distance_m": w["body_pos"][:, -1, 0] - w["body_pos"][:, 0, 0]}


def make_tilt_task(robot: RobotSpec) -> Task:
    """The tilt task (ramps ahead, tilt module on and learned)."""
    return TiltTask(name="tilt", robot=robot, duration_s=26.0, reward_weights=TILT_WEIGHTS,
                    boxes=ramp_boxes(), uses_modules=(TILT,), learns=TILT)
