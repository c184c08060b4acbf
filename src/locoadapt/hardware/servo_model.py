"""The project's XM430-W350 servo model, integrated at a fixed rate, without a bus.

Each joint is a DC servo in position mode whose output torque follows the torque-speed line

    tau = stall_torque * u - (stall_torque / no_load_speed) * omega,
    u   = clip((goal - position) / full_pwm_error, -1, 1),

driving a joint inertia ``J = armature + link inertia`` (no gravity, no contact), integrated
with semi-implicit Euler at ``internal_rate_hz`` (default 1200 Hz, 20 steps per 60 Hz tick):

    omega += tau / J * dt,    position += omega * dt.

With torque off the motor gives no torque and the gear train's Coulomb friction
(``frictionloss_nm``) brakes the joint. The figures (4.1 N m, 4.8 rad/s, 0.22 rad,
0.045 kg m^2) come from the robot description through :mod:`locoadapt.hardware._robot`;
the link inertias are the estimate of :func:`locoadapt.hardware._robot.link_inertia_kgm2`.

:class:`ServoModel` is the integrator (used by the bus emulator in its ``servo`` mode, on
servo angles); :class:`ServoModelPlant` drives it directly with the 60 Hz loop's commands,
with the same tick semantics as the bus back end, so that the two can be compared.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from locoadapt.hardware import _robot
from locoadapt.hardware.calibration import CommandLimiter, JointLimits
from locoadapt.hardware.plant import PlantObservation, PlantStatus, TickTiming, as_command_row


@dataclass(frozen=True)
class ServoModelConfig:
    """Servo model options.

    Attributes:
        figures: stall torque, no-load speed, full-PWM error, armature, friction.
        internal_rate_hz: integration rate (Hz); a multiple of the control rate keeps the
            ticks of :class:`ServoModelPlant` on the integration grid.
        control_rate_hz: the loop's rate (Hz), for :class:`ServoModelPlant`.
    """

    figures: _robot.ServoFigures = field(default_factory=_robot.ServoFigures)
    internal_rate_hz: float = 1200.0
    control_rate_hz: float = _robot.CONTROL_RATE_HZ

    def __post_init__(self) -> None:
        if not self.internal_rate_hz > 0 or not self.control_rate_hz > 0:
            raise ValueError("internal_rate_hz and control_rate_hz must be > 0")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.internal_rate_hz

    @property
    def steps_per_tick(self) -> int:
        return max(1, round(self.internal_rate_hz / self.control_rate_hz))


def default_inertia_kgm2(figures: _robot.ServoFigures | None = None) -> np.ndarray:
    """(18,) joint inertia: armature + link inertia estimate (kg m^2)."""
    figures = figures or _robot.ServoFigures()
    return figures.armature_kgm2 + _robot.link_inertia_kgm2()


class ServoModel:
    """``n`` independent servo joints (arrays of shape (n,), rad, rad/s, N m).

    Attributes:
        position, velocity: state.
        goal: position targets.
        torque_on: bool, servos with torque enabled.
        torque: net output torque of the last integration step.
        time_s: integrated time.
    """

    def __init__(self, inertia_kgm2: np.ndarray, config: ServoModelConfig | None = None,
                 position: np.ndarray | None = None) -> None:
        self.config = config or ServoModelConfig()
        self.inertia = np.asarray(inertia_kgm2, dtype=float).copy()
        if self.inertia.ndim != 1 or not np.all(self.inertia > 0):
            raise ValueError("inertia_kgm2 must be a 1-D array of positive values")
        n = len(self.inertia)
        f = self.config.figures
        self._stall = f.stall_torque_nm
        self._damp = f.damping_nms_per_rad
        self._inv_err = 1.0 / f.full_pwm_error_rad
        self._friction_dv = f.frictionloss_nm / self.inertia * self.config.dt_s
        self._dt_over_j = self.config.dt_s / self.inertia
        self.position = np.zeros(n) if position is None else np.array(position, float)
        self.velocity = np.zeros(n)
        self.goal = self.position.copy()
        self.torque_on = np.zeros(n, dtype=bool)
        self.torque = np.zeros(n)
        self.time_s = 0.0
        self._u = np.empty(n)

    @property
    def n(self) -> int:
        return len(self.inertia)

    def step(self, n_steps: int = 1) -> None:
        """Advance ``n_steps`` integration steps."""
        dt = self.config.dt_s
        pos, vel, tau, u = self.position, self.velocity, self.torque, self._u
        all_on = bool(self.torque_on.all())
        off = None if all_on else ~self.torque_on
        for _ in range(int(n_steps)):
            np.subtract(self.goal, pos, out=u)
            u *= self._inv_err
            np.clip(u, -1.0, 1.0, out=u)
            np.multiply(u, self._stall, out=tau)
            tau -= self._damp * vel
            if off is not None:
                tau[off] = 0.0
            vel += tau * self._dt_over_j
            if off is not None:  # Coulomb friction brakes an unpowered joint
                v = vel[off]
                vel[off] = np.sign(v) * np.maximum(np.abs(v) - self._friction_dv[off], 0.0)
            pos += vel * dt
        self.time_s += n_steps * dt

    def advance_to(self, time_s: float) -> int:
        """Step until ``time_s`` (whole steps only); returns the steps taken."""
        n = int((time_s - self.time_s) * self.config.internal_rate_hz + 1e-9)
        if n > 0:
            self.step(n)
        return max(n, 0)


class ServoModelPlant:
    """The 60 Hz loop's plant made of :class:`ServoModel` joints, without a bus.

    Tick semantics (the same as :class:`~locoadapt.hardware.dynamixel.DynamixelPlant`,
    where a tick writes the goals and reads the servos right away): ``step(commands)``
    first integrates one control period under the targets of the *previous* tick, then
    latches ``commands`` (clipped to the joint limits) as the new targets, and returns the
    state at the end of the period. Torque is on from :meth:`reset`, which holds the
    initial pose.

    Args:
        config: servo model options.
        initial_joint_pos: (18,) initial joint angles (rad); default the standing pose.
        limits: joint limits (default the robot's).
    """

    def __init__(self, config: ServoModelConfig | None = None,
                 initial_joint_pos: np.ndarray | None = None,
                 limits: JointLimits | None = None) -> None:
        self.config = config or ServoModelConfig()
        self.n_joints = _robot.N_JOINTS
        init = _robot.STANDING_POSE_RAD if initial_joint_pos is None else initial_joint_pos
        self._initial = np.asarray(init, dtype=float).reshape(self.n_joints).copy()
        self.limiter = CommandLimiter(limits)
        self.model = ServoModel(default_inertia_kgm2(self.config.figures), self.config)
        self.tick = 0
        self.messages: list[str] = []
        """One-line messages of the run, as the bus plant's (the model has none)."""
        self._t0 = time.perf_counter()

    @property
    def control_period_s(self) -> float:
        return 1.0 / self.config.control_rate_hz

    def reset(self) -> PlantObservation:
        """Back to the initial pose at rest, torque on, holding it; tick 0."""
        m = self.model
        m.position[:] = self._initial
        m.velocity[:] = 0.0
        m.goal[:] = self._initial
        m.torque[:] = 0.0
        m.torque_on[:] = True
        m.time_s = 0.0
        self.tick = 0
        self.limiter.reset_counts()
        self._t0 = time.perf_counter()
        return self._observe(np.zeros(self.n_joints, dtype=bool), 0.0)

    def step(self, commands: np.ndarray) -> PlantObservation:
        """Integrate one period under the last targets, then latch ``commands`` (1, 18)."""
        t_start = time.perf_counter()
        cmd = as_command_row(commands, self.n_joints)
        self.model.step(self.config.steps_per_tick)
        clipped, mask = self.limiter.clip(cmd)
        self.model.goal[:] = clipped
        self.tick += 1
        return self._observe(mask, time.perf_counter() - t_start, t_start)

    def move_to(self, target_rad: np.ndarray, duration_s: float) -> PlantObservation:
        """Ramp the targets linearly from the present position to ``target_rad``."""
        start = self.model.position.copy()
        target = as_command_row(target_rad, self.n_joints)
        n = max(1, round(duration_s * self.config.control_rate_hz))
        obs = None
        for k in range(1, n + 1):
            obs = self.step(start + (target - start) * (k / n))
        return obs

    def close(self) -> None:
        """Torque off (for symmetry with the bus plant)."""
        self.model.torque_on[:] = False

    def __enter__(self) -> ServoModelPlant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _observe(self, clipped: np.ndarray, cycle_s: float,
                 t_start: float | None = None) -> PlantObservation:
        m = self.model
        status = PlantStatus(clipped=clipped, total_clipped=self.limiter.total_clipped)
        wall = (t_start if t_start is not None else time.perf_counter()) - self._t0
        return PlantObservation(
            time_s=np.array([self.tick * self.control_period_s]),
            joint_pos=m.position.copy()[None],
            joint_vel=m.velocity.copy()[None],
            joint_torque=m.torque.copy()[None],
            status=status,
            timing=TickTiming(cycle_s=cycle_s, wall_time_s=wall),
        )
