"""A hardware plant as the episode runner drives it.

:class:`HardwarePlant` wraps :class:`~locoadapt.hardware.dynamixel.DynamixelPlant` or
:class:`~locoadapt.hardware.servo_model.ServoModelPlant` (one robot; reset / step with
joint targets; joint position, velocity, torque and bus status back) in the interface of
the simulation the runner steps: ``reset``, ``step(commands) -> Observation``, ``time_s``,
``tick``, ``unstable``, ``set_variation``, ``set_motor_performance``. The combined
controller (base + modules + DIL) then runs unchanged on either.

What a servo bus does not measure is reported as "nothing": zero attitude and angular
rate (there is no IMU on the bus), no foot contact, the range sensor's miss (-1), the body
at the origin. Tasks whose modules read those (steering, climbing) need those sensors; the
base pattern and the DIL need only the joints. Pacing (a :class:`~locoadapt.hardware.
pacing.Pacer`) keeps the ticks at the control rate in wall-clock time.

Safety (:mod:`locoadapt.hardware.safety`), the same on every hardware plant:

- the first ``reset`` connects (the plant holds its present pose, torque on); later resets
  never touch the plant again, so torque is never re-enabled behind the user's back;
- the first ``step`` ramps, paced, from the present pose to that step's command (the
  gait's first command, so the CPG starts where the ramp ends) over at least ``ramp_s``;
- every command (ramp, gait, sit-down) passes the :class:`~locoadapt.hardware.safety.
  RateLimiter`: no joint target moves faster than ``max_joint_speed_radps``;
- :meth:`HardwarePlant.finish` sits down (a ramp to the rest pose, a short settle) and
  turns torque off; with ``sit=False`` (legs in the air) torque goes off where it is;
- a hardware error (a servo's alert bit) turns torque off at once and raises
  :class:`~locoadapt.hardware.safety.HardwareFault`, in the ramp as in the gait.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from locoadapt.hardware.plant import SAFE_OK, PlantObservation, PlantStatus, TickTiming
from locoadapt.hardware.safety import (
    MAX_JOINT_SPEED_RADPS,
    REST_POSE_RAD,
    SIT_S,
    SIT_SETTLE_S,
    HardwareFault,
    RateLimiter,
)
from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.sensors import Observation

PHASES = ("connect", "ramp", "walk", "sit", "off")
"""What a hardware plant is doing: connecting, the start ramp, the episode's ticks, the
sit-down, torque off."""


class HardwarePlant:
    """``plant`` (a bus or servo-model plant) driven tick by tick, paced by ``pacer``.

    Args:
        plant: a :class:`~locoadapt.hardware.dynamixel.DynamixelPlant` or
            :class:`~locoadapt.hardware.servo_model.ServoModelPlant`.
        robot: the robot (control rate, joint limits).
        pacer: wall-clock pacing of every tick (None: not paced).
        ramp_s: least duration of the start ramp (s).
        sit: sit down in :meth:`finish` (False: torque off where the legs are).
        max_joint_speed_radps: the command rate limit (rad/s of robot time).
        on_tick: called as ``on_tick(self, phase, commands, obs)`` after every tick of
            every phase (ramp, walk, sit), for a log.
    """

    n_sims = 1

    def __init__(self, plant, robot: RobotSpec, pacer=None, *, ramp_s: float = 2.0,
                 sit: bool = True, sit_s: float = SIT_S,
                 max_joint_speed_radps: float = MAX_JOINT_SPEED_RADPS,
                 on_tick: Callable | None = None):
        self.plant, self.robot, self.pacer = plant, robot, pacer
        self.ramp_s, self.sit, self.sit_s = float(ramp_s), bool(sit), float(sit_s)
        self.limiter = RateLimiter(robot.control_rate_hz, max_joint_speed_radps)
        self.on_tick = on_tick
        self.tick = 0
        self.phase = "connect"
        self.ramp_ticks = self.sit_ticks = 0
        self.sat_down = False
        self.unstable = np.zeros(1, dtype=bool)     # a real robot does not diverge
        self.unstable_reason: list[str | None] = [None]
        self.unstable_at_s = np.full(1, np.nan)
        self.motor_performance = np.ones(1)
        self.status = PlantStatus()
        self.timing = TickTiming()
        self.lateness_s = 0.0
        self.lateness_log: list[float] = []
        self._applied = robot.standing_pose_rad[None, :].copy()
        self._obs: Observation | None = None
        self._ramp_pending = False
        if hasattr(plant, "close_on_interrupt"):
            plant.close_on_interrupt = False    # Ctrl-C sits down first (finish)
            plant.log_faults = False            # the caller reports a fault, in one line

    @property
    def time_s(self) -> float:
        return self.tick / self.robot.control_rate_hz

    @property
    def safe(self) -> bool:
        """False once the plant has left normal operation (hold or torque off)."""
        return self.status.safe_state == SAFE_OK

    def set_variation(self, draw) -> None:
        if draw is not None:
            raise ValueError("a hardware plant has no simulated physical variation")

    def set_motor_performance(self, performance) -> None:
        if np.any(np.asarray(performance) != 1.0):
            raise ValueError("a hardware plant cannot change its motors' performance")

    def reset(self, rng=None, joint_noise_rad: float = 0.0, joint_pos=None,
              start_offset=None) -> Observation:
        """The first call connects (the plant holds its present pose, torque on) and arms
        the start ramp; later calls return the present observation and touch nothing."""
        if self._obs is not None:
            return self._obs
        p = self.plant.reset()
        self.limiter.reset(p.joint_pos[0])
        self._applied = np.array(p.joint_pos, dtype=float).reshape(1, -1)
        self._obs = self._observation(p)
        self._ramp_pending = True
        if self.pacer is not None:
            self.pacer.start()
        return self._obs

    def ramp_to(self, target_rad: np.ndarray, seconds: float) -> Observation:
        """Move (paced, rate-limited) from the present command to ``target_rad`` in a
        straight line over at least ``seconds``."""
        if self._obs is None:
            self.reset()
        self._ramp_pending = False
        return self._ramp(np.asarray(target_rad, dtype=float).reshape(-1), seconds, "ramp")

    def step(self, commands: np.ndarray) -> Observation:
        """One episode tick; the first one is preceded by the start ramp to ``commands``."""
        if self._obs is None:
            self.reset()
        cmd = np.asarray(commands, dtype=float).reshape(-1)
        if self._ramp_pending:
            self._ramp_pending = False
            self._ramp(cmd, self.ramp_s, "ramp")
            if not self.safe:
                return self._obs
        obs = self._tick(cmd, "walk")
        self.tick += 1
        obs = self._observation(self._last_plant_obs)
        self._obs = obs
        return obs

    def finish(self) -> None:
        """End of the run: sit down (unless ``sit`` is False, or the plant is not in
        normal operation), then torque off. Safe to call more than once."""
        try:
            moving = self.sit and self.phase in ("ramp", "walk")
            if moving and not self.safe and hasattr(self.plant, "leave_hold"):
                moving = self.plant.leave_hold()    # lost replies only: try to sit
                if moving:
                    self.status = PlantStatus()
            if moving and self.safe:
                self._ramp(REST_POSE_RAD, self.sit_s, "sit")
                n = max(1, round(SIT_SETTLE_S * self.robot.control_rate_hz))
                for _ in range(n):
                    if not self.safe:
                        break
                    self._tick(REST_POSE_RAD, "sit")
                self.sat_down = self.safe
        finally:
            self.phase = "off"
            self.close()

    # ------------------------------------------------------------------ internals
    def _ramp(self, target: np.ndarray, seconds: float, phase: str) -> Observation:
        start = self.limiter.previous if self.limiter.previous is not None else target
        start = start.copy()
        target = np.clip(target, self.robot.joint_lower_rad, self.robot.joint_upper_rad)
        n = self.limiter.ticks_to(start, target, seconds)
        for k in range(1, n + 1):
            self._tick(start + (target - start) * (k / n), phase)
            if not self.safe:
                break
        return self._obs

    def _tick(self, commands: np.ndarray, phase: str) -> Observation:
        """Pace, limit, send one tick to the plant; check for hardware errors."""
        self.phase = phase
        if self.pacer is not None:
            self.lateness_s = self.pacer.wait()
            self.lateness_log.append(self.lateness_s)
        cmd = np.clip(np.asarray(commands, dtype=float).reshape(-1),
                      self.robot.joint_lower_rad, self.robot.joint_upper_rad)
        cmd = self.limiter.limit(cmd)
        self._applied = cmd.reshape(1, -1)
        p = self.plant.step(self._applied)
        self._last_plant_obs = p
        if phase == "ramp":
            self.ramp_ticks += 1
        elif phase == "sit":
            self.sit_ticks += 1
        obs = self._observation(p)
        self._obs = obs
        if self.on_tick is not None:
            self.on_tick(self, phase, self._applied[0], obs)
        if p.status.hardware_errors:
            # a servo error: nothing recovers it but a reboot; torque off now
            self.phase = "off"
            self.close()
            port = getattr(getattr(self.plant, "config", None), "port", "PORT")
            raise HardwareFault(_hardware_error_line(p.status, port))
        return obs

    def _observation(self, p: PlantObservation) -> Observation:
        self.status, self.timing = p.status, p.timing
        n_legs = self.robot.n_legs
        zero = np.zeros(1)
        return Observation(
            time_s=np.full(1, self.time_s), joint_pos=np.array(p.joint_pos, dtype=float),
            joint_vel=np.array(p.joint_vel, dtype=float),
            joint_torque=np.array(p.joint_torque, dtype=float),
            applied_command=self._applied.copy(), roll=zero.copy(), pitch=zero.copy(),
            yaw=zero.copy(), gyro=np.zeros((1, 3)), foot_contact=np.zeros((1, n_legs), bool),
            foot_speed=np.zeros((1, n_legs)), range_m=np.full(1, -1.0),
            obstacle=np.zeros(1, bool), body_pos=np.zeros((1, 3)), body_vel=np.zeros((1, 3)))

    def close(self) -> None:
        self.plant.close()


def _hardware_error_line(status: PlantStatus, port: str) -> str:
    """The plant's own message for a hardware error ("servo 5 (lm_cf) reports hardware
    error 0x20 (overload) ..."), with the way out."""
    reason = (status.message or "a servo reports a hardware error").removeprefix(
        "locoadapt: ").split(": holding")[0]
    ids = ",".join(str(i) for i, bits in sorted(status.hardware_errors.items()) if bits)
    if not ids:     # a bus watchdog: the next run clears it
        return f"{reason}; torque turned off on every servo"
    return (f"{reason}; torque turned off on every servo (reboot the servo with "
            f"`locoadapt servo reboot --port {port} --ids {ids}` after fixing the cause)")
