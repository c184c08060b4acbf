"""``MorfWalkEnv``: the walk task as a Gymnasium environment (direct joint-space control).

Any registered robot walks in it (``robot=NAME``, default the registry's, MORF); the sizes
below are MORF's (J = 18 joints, L = 6 legs).

Spaces
------
- action: ``Box(-0.8, 0.8, (J,), float32)``, joint target offsets (rad) added to the
  robot's standing pose :attr:`~locoadapt.robots.spec.RobotSpec.standing_pose_rad`,
  leg-major; actions outside the box are clipped.
- observation: ``Box(low, high, (2 J + 6 + L,), float32)`` (48 on MORF): joint positions
  (J, rad, +-2 pi), joint velocities (J, rad/s, +-250), roll, pitch (+-pi) and unwrapped
  yaw (+-1000 rad), IMU gyro (3, rad/s, +-100) and foot contacts (L, 0/1), in that order
  (:func:`obs_layout`); values are clipped to the bounds.

Reward per step (60 Hz)
-----------------------
``r = v_x - w_tilt * (roll^2 + pitch^2) - w_action * mean(action^2)`` with ``v_x`` the
forward (+x) velocity of the body over the step (m/s), ``w_tilt = 0.5`` and
``w_action = 0.05``. The info dict carries each term.

Episodes
--------
``reset(seed=...)`` seeds the env's ``numpy.random.Generator``, which draws a small joint
perturbation (uniform +-``reset_noise_rad``) of the standing pose; the body is released
after ``release_time_s`` (default 0: at once). ``terminated`` when the body falls (height
below 0.05 m or |roll| or |pitch| above 1 rad) or the physics becomes unstable;
``truncated`` after ``max_steps`` = 360 steps (6 s of control at 60 Hz).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks import get_task


def obs_layout(robot: RobotSpec) -> tuple[tuple[str, int], ...]:
    """(name, size) of the observation's parts, in order, for ``robot``."""
    return (("joint_pos", robot.n_joints), ("joint_vel", robot.n_joints), ("rpy", 3),
            ("gyro", 3), ("foot_contact", robot.n_legs))


_OBS_BOUND = {"joint_pos": [2 * np.pi], "joint_vel": [250.0], "rpy": [np.pi, np.pi, 1000.0],
              "gyro": [100.0], "foot_contact": [1.0]}


def obs_bounds(robot: RobotSpec) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) float32 bounds of the observation of ``robot`` (contacts 0 to 1)."""
    layout = obs_layout(robot)
    high = np.concatenate([np.broadcast_to(_OBS_BOUND[k], (n,)) for k, n in layout]
                          ).astype(np.float32)
    low = np.where(np.arange(high.size) >= high.size - robot.n_legs, 0.0, -high
                   ).astype(np.float32)
    return low, high


ACTION_LIMIT_RAD = 0.8
FALL_HEIGHT_M = 0.05
FALL_TILT_RAD = 1.0
TILT_PENALTY = 0.5
ACTION_PENALTY = 0.05


_METADATA = {"render_modes": ["rgb_array"], "render_fps": 60}


class _Metadata:
    """``MorfWalkEnv.metadata``: on the class, every render mode; on an environment made
    with ``render_mode=None``, only the modes this process can render (none without an
    OpenGL context), so that Gymnasium's ``check_env``, which makes and renders an
    environment of each declared mode, passes without one. Assigning ``env.metadata``
    still works (it shadows this)."""

    def __get__(self, env, owner=None) -> dict[str, Any]:
        if env is None or env.render_mode is not None:
            return _METADATA
        from locoadapt.sim.render import rendering_available

        return _METADATA if rendering_available() else {**_METADATA, "render_modes": []}


class MorfWalkEnv(gymnasium.Env):
    """A robot (MORF unless ``robot`` names another) on flat ground, one simulation, 60 Hz
    actions (module docstring for details).

    Args:
        render_mode: ``None`` or ``"rgb_array"``.
        max_steps: steps until ``truncated`` (360 = 6 s).
        release_time_s: the start-up hold of the body (s).
        reset_noise_rad: half width of the uniform joint perturbation at reset.
        width, height: size of rendered frames.
        robot: a registered robot's name or a spec (None: the registry's default).
    """

    metadata = _Metadata()

    def __init__(
        self,
        render_mode: str | None = None,
        max_steps: int = 360,
        release_time_s: float = 0.0,
        reset_noise_rad: float = 0.02,
        width: int = 640,
        height: int = 480,
        robot: str | RobotSpec | None = None,
    ):
        if render_mode is not None and render_mode not in _METADATA["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {_METADATA['render_modes']}")
        self.render_mode = render_mode
        self.max_steps = int(max_steps)
        self.reset_noise_rad = float(reset_noise_rad)
        self.width, self.height = int(width), int(height)
        self.task = get_task("walk", robot)
        self.robot = self.task.robot
        self._obs_low, self._obs_high = obs_bounds(self.robot)
        self.sim = BatchSimulation(
            self.task.build_model(), 1, self.robot,
            SimulationConfig(release_time_s=release_time_s, n_threads=1))
        self.dt = self.sim.timing.control_period_s
        self.action_space = spaces.Box(-ACTION_LIMIT_RAD, ACTION_LIMIT_RAD,
                                       (self.robot.n_joints,), dtype=np.float32)
        self.observation_space = spaces.Box(self._obs_low, self._obs_high, dtype=np.float32)
        self._renderer = None
        self._camera = None
        self._steps = 0
        self._obs = None

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        noise = self.np_random.uniform(-self.reset_noise_rad, self.reset_noise_rad,
                                       self.robot.n_joints)
        self._obs = self.sim.reset(joint_pos=self.robot.standing_pose_rad + noise)
        self._steps = 0
        return self._vector(self._obs), self._info(self._obs, {})

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        a = np.clip(np.asarray(action, dtype=float).reshape(self.robot.n_joints),
                    -ACTION_LIMIT_RAD, ACTION_LIMIT_RAD)
        x0 = float(self._obs.body_pos[0, 0])
        obs = self.sim.step((self.robot.standing_pose_rad + a)[None, :])
        self._obs = obs
        self._steps += 1
        unstable = bool(self.sim.unstable[0])
        roll, pitch = float(obs.roll[0]), float(obs.pitch[0])
        terms = {
            "forward_velocity": (float(obs.body_pos[0, 0]) - x0) / self.dt,
            "tilt": -TILT_PENALTY * (roll**2 + pitch**2),
            "action": -ACTION_PENALTY * float(np.mean(a**2)),
        }
        reward = 0.0 if unstable else float(sum(terms.values()))
        fallen = (float(obs.body_pos[0, 2]) < FALL_HEIGHT_M or abs(roll) > FALL_TILT_RAD
                  or abs(pitch) > FALL_TILT_RAD)
        terminated = bool(unstable or fallen)
        truncated = bool(self._steps >= self.max_steps and not terminated)
        return self._vector(obs), reward, terminated, truncated, self._info(obs, terms)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from locoadapt.sim.render import make_renderer, render_frame, tracking_camera

        if self._renderer is None:
            self._renderer = make_renderer(self.sim.model, self.width, self.height)
            self._camera = tracking_camera(self.sim.model, self.robot.sensors.base_body)
        return render_frame(self._renderer, self.sim.get_data(0), self._camera)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ helpers
    def _vector(self, obs) -> np.ndarray:
        vec = np.concatenate([
            obs.joint_pos[0], obs.joint_vel[0],
            [obs.roll[0], obs.pitch[0], obs.yaw[0]], obs.gyro[0],
            obs.foot_contact[0].astype(float),
        ])
        vec = np.nan_to_num(vec, nan=0.0, posinf=0.0, neginf=0.0)
        return np.clip(vec, self._obs_low, self._obs_high).astype(np.float32)

    def _info(self, obs, terms: dict[str, float]) -> dict[str, Any]:
        return {
            "time_s": float(obs.time_s[0]),
            "body_pos": obs.body_pos[0].copy(),
            "reward_terms": dict(terms),
        }
