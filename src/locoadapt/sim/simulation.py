"""The 60 Hz control loop over a batch of MuJoCo simulations.

:class:`BatchSimulation` runs ``n_sims`` copies of one scene in lock-step on a thread pool
(``mujoco.batch.Batch``, which releases the GIL and is bit-identical to a plain loop at any
thread count). Each control tick the caller hands in one ``(n_sims, J)`` array of joint
targets; the loop delays it by the robot's command latency, writes it to the servos and
runs the physics substeps. Everything robot-specific (names, pose, timing) comes from the
:class:`~locoadapt.robots.spec.RobotSpec` it is given.

A simulation that raises a MuJoCo error, that MuJoCo warns about (bad qpos, qvel, qacc or
ctrl), whose state becomes non-finite or too fast, or that is sent a non-finite command is
flagged in :attr:`BatchSimulation.unstable` (why and when: :attr:`unstable_reason`,
:attr:`unstable_at_s`), stops being stepped and keeps its last state; the others continue.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import mujoco.batch
import numpy as np

from locoadapt import signals
from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.scene import HOLD_EQUALITY
from locoadapt.sim.sensors import Observation, YawUnwrapper, obstacle_signal, quat_to_rpy


@dataclass(frozen=True)
class SimulationConfig:
    """Options of a batch simulation; timing defaults to the robot's.

    Attributes:
        n_threads: worker threads for the batch (0 = all cores).
        max_joint_speed_radps: a joint faster than this marks the simulation unstable.
        physics_timestep_s: MuJoCo timestep (None: the robot's); must divide the control
            period evenly.
        release_time_s: the robot is held still by a weld until this time (None: the
            robot's).
        command_delay_steps: command latency in ticks (None: the robot's).
    """

    n_threads: int = 0
    max_joint_speed_radps: float = 200.0
    physics_timestep_s: float | None = None
    release_time_s: float | None = None
    command_delay_steps: int | None = None

    def __post_init__(self) -> None:
        if self.n_threads < 0:
            raise ValueError("n_threads must be >= 0 (0 = all cores)")
        if self.command_delay_steps is not None and self.command_delay_steps < 0:
            raise ValueError("command_delay_steps must be >= 0")
        if self.physics_timestep_s is not None and not self.physics_timestep_s > 0:
            raise ValueError("physics_timestep_s must be > 0")


@dataclass(frozen=True)
class LoopTiming:
    """The resolved timing of a batch simulation."""

    control_rate_hz: float
    physics_timestep_s: float
    command_delay_steps: int
    release_time_s: float

    def __post_init__(self) -> None:
        ratio = 1.0 / (self.control_rate_hz * self.physics_timestep_s)
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(
                f"physics_timestep_s={self.physics_timestep_s} must divide the control period "
                f"1/{self.control_rate_hz} s evenly"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return round(1.0 / (self.control_rate_hz * self.physics_timestep_s))

    @property
    def control_period_s(self) -> float:
        return 1.0 / self.control_rate_hz


def resolve_timing(robot: RobotSpec, config: SimulationConfig) -> LoopTiming:
    """The loop timing of ``robot`` with the overrides of ``config``."""
    def pick(value, default):
        return default if value is None else value

    return LoopTiming(
        control_rate_hz=robot.control_rate_hz,
        physics_timestep_s=pick(config.physics_timestep_s, robot.physics_timestep_s),
        command_delay_steps=pick(config.command_delay_steps, robot.command_delay_steps),
        release_time_s=pick(config.release_time_s, robot.release_time_s),
    )


class BatchSimulation:
    """``n_sims`` lock-stepped simulations of one compiled scene.

    Args:
        model: the compiled scene (robot + world), e.g. from
            :func:`locoadapt.sim.scene.build_model`.
        n_sims: number of simulations.
        robot: the robot in the scene (names, standing pose, timing, servo figures).
        config: options (threads, timing overrides).
    """

    def __init__(self, model: mujoco.MjModel, n_sims: int, robot: RobotSpec,
                 config: SimulationConfig | None = None):
        if n_sims < 1:
            raise ValueError("n_sims must be >= 1")
        self.config = config or SimulationConfig()
        self.robot = robot
        self.timing = resolve_timing(robot, self.config)
        model = _with_timestep(model, self.timing.physics_timestep_s)
        self.model = model
        self.n_sims = n_sims
        self.batch = mujoco.batch.Batch(model, n_sims, self.config.n_threads, persistent=True)
        # --- index arrays, all from the robot's name tables ---------------------------
        names = robot.sensors
        jids = [model.joint(n).id for n in robot.joint_names]
        self._qadr = np.array([model.jnt_qposadr[j] for j in jids])
        self._vadr = np.array([model.jnt_dofadr[j] for j in jids])
        self._act = np.array([model.actuator(n).id for n in robot.joint_names])
        root = model.joint(names.root_joint)
        self._root_q = int(model.jnt_qposadr[root.id])
        self._root_v = int(model.jnt_dofadr[root.id])

        def sens(name: str) -> slice:
            s = model.sensor(name)
            return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

        self._s_gyro = None if names.gyro is None else sens(names.gyro)
        self._s_touch = np.array([sens(robot.touch_sensor(leg)).start for leg in robot.legs])
        self._s_footvel = np.array(
            [np.arange(sens(robot.foot_velocity_sensor(leg)).start,
                       sens(robot.foot_velocity_sensor(leg)).stop) for leg in robot.legs]
        )
        self._s_range = None if names.front_range is None else sens(names.front_range).start
        self._s_top = None if names.top_range is None else sens(names.top_range).start
        self._hold = model.equality(HOLD_EQUALITY).id if _has_equality(model) else None
        # --- live arrays -------------------------------------------------------------
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.sensordata = self.batch.bind("sensordata")
        self.actuator_force = self.batch.bind("actuator_force")
        self.eq_active = self.batch.bind("eq_active") if self._hold is not None else None
        self._damping = self.batch.expand("dof_damping")
        self._nominal_damping = np.tile(model.dof_damping[self._vadr], (n_sims, 1))
        self._yaw = YawUnwrapper(n_sims)
        self.motor_performance = np.ones(n_sims)
        self._varied: dict[str, tuple[np.ndarray, np.ndarray]] | None = None
        self.reset()

    # ------------------------------------------------------------------ state control
    def reset(
        self, rng: np.random.Generator | None = None, joint_noise_rad: float = 0.0,
        joint_pos: np.ndarray | None = None, start_offset: np.ndarray | None = None,
    ) -> Observation:
        """Reset all simulations to the standing pose (or ``joint_pos``, (n, J) or (J,)),
        held, at time 0.

        With ``rng``, each simulation's initial joint angles get N(0, joint_noise_rad)
        offsets (the servos pull them back to the pose during the hold): a seeded
        perturbation that makes otherwise identical rollouts differ. ``start_offset``
        (n, 3): x, y (m) and heading (rad) of each simulation's start pose (the hold
        keeps the robot there until it is released).
        """
        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        if start_offset is not None:
            self._offset_start(np.asarray(start_offset, dtype=float))
        standing = self.robot.standing_pose_rad
        pose = np.tile(standing, (self.n_sims, 1)) if joint_pos is None else \
            np.broadcast_to(np.asarray(joint_pos, dtype=float), (self.n_sims, len(standing))).copy()
        if rng is not None and joint_noise_rad > 0:
            pose += rng.normal(0.0, joint_noise_rad, pose.shape)
        self.qpos[:, self._qadr] = pose
        self.ctrl[:, self._act] = standing
        if self.eq_active is not None:
            self.eq_active[:, self._hold] = 1.0
        self.batch.forward()
        self.tick = 0
        self.released = self.eq_active is None
        self.unstable = np.zeros(self.n_sims, dtype=bool)
        self.unstable_reason: list[str | None] = [None] * self.n_sims
        """Why each unstable simulation was flagged (None while stable)."""
        self.unstable_at_s = np.full(self.n_sims, np.nan)
        """Simulated time (s) at which each simulation was flagged (NaN while stable)."""
        self._warnings = self.batch.warning[:, _BAD_STATE_WARNINGS, 1].copy()
        self.set_motor_performance(np.ones(self.n_sims))
        d = self.timing.command_delay_steps
        self._delay = np.tile(standing, (d + 1, self.n_sims, 1))
        self._yaw.reset(quat_to_rpy(self.qpos[:, self._root_q + 3 : self._root_q + 7])[2])
        return self.observe()

    def _offset_start(self, offset: np.ndarray) -> None:
        """Move each simulation's root pose (and the hold that keeps it there) by
        ``offset`` (n, 3): x, y, heading."""
        q0 = self.model.qpos0[self._root_q : self._root_q + 3]
        half = offset[:, 2] / 2
        quat = np.column_stack([np.cos(half), np.zeros_like(half), np.zeros_like(half),
                                np.sin(half)])
        self.qpos[:, self._root_q : self._root_q + 2] = q0[:2] + offset[:, :2]
        self.qpos[:, self._root_q + 2] = q0[2]
        self.qpos[:, self._root_q + 3 : self._root_q + 7] = quat
        if self._hold is not None:
            # the weld with its anchor at the base origin: data = [world position (3),
            # world origin in the base frame (3), inverse rotation (4), torque scale, ...]
            data = self._expanded("eq_data")[:, self._hold]
            data[:, 0:2] = offset[:, :2]
            data[:, 2] = 0.0
            data[:, 3:6] = (0.0, 0.0, -q0[2])
            data[:, 6:10] = quat * np.array([1.0, -1.0, -1.0, -1.0])

    def _expanded(self, name: str) -> np.ndarray:
        """The per-simulation array of model field ``name`` (its nominal values kept)."""
        if self._varied is None:
            self._varied = {}
        if name not in self._varied:
            live = self.batch.expand(name)
            self._varied[name] = (live, np.array(live))
        return self._varied[name][0]

    def _nominal(self, name: str) -> np.ndarray:
        self._expanded(name)
        return self._varied[name][1]

    def set_variation(self, draw) -> None:
        """Apply a :class:`~locoadapt.sim.randomize.VariationDraw` (per-simulation friction,
        servo strength and speed, body mass) to the model fields, or restore the nominal
        values (``None``; a no-op if nothing was ever varied). The start offset of the
        draw is applied by :meth:`reset`."""
        if draw is None and self._varied is None:
            return
        ones = np.ones(self.n_sims)
        friction = ones if draw is None else draw.friction
        strength = np.ones((self.n_sims, len(self._act))) if draw is None else draw.servo_strength
        speed = np.ones_like(strength) if draw is None else draw.servo_speed
        mass = ones if draw is None else draw.body_mass
        f = self._expanded("geom_friction")
        f[:, :, 0] = self._nominal("geom_friction")[:, :, 0] * friction[:, None]
        for name, cols in (("actuator_gainprm", [0]), ("actuator_biasprm", [1, 2]),
                           ("actuator_forcerange", [0, 1])):
            arr, nominal = self._expanded(name), self._nominal(name)
            for c in cols:
                arr[:, self._act, c] = nominal[:, self._act, c] * strength
        base_damping = self.model.dof_damping[self._vadr]
        self._nominal_damping = base_damping[None, :] * strength / speed
        self._damping[:, self._vadr] = self._nominal_damping / self.motor_performance[:, None]
        base = self.model.body(self.robot.sensors.base_body).id
        bm, bi = self._expanded("body_mass"), self._expanded("body_inertia")
        bm[:, base] = self._nominal("body_mass")[:, base] * mass
        bi[:, base] = self._nominal("body_inertia")[:, base] * mass[:, None]
        self.batch.set_const()

    def set_motor_performance(self, performance: np.ndarray | float) -> None:
        """Per-simulation motor performance (1.0 nominal, 0.7 = 30% slower); takes effect
        from the next physics step without recompiling the model."""
        perf = np.broadcast_to(np.asarray(performance, dtype=float), (self.n_sims,)).copy()
        if np.array_equal(perf, self.motor_performance):
            return
        with np.errstate(over="ignore", divide="ignore"):   # a tiny one: infinite damping,
            damping = self._nominal_damping / perf[:, None]  # flagged unstable at the step
        self._damping[:, self._vadr] = damping
        self.motor_performance = perf

    @property
    def time_s(self) -> float:
        """Simulated time of the loop (s)."""
        return self.tick * self.timing.control_period_s

    # ------------------------------------------------------------------ stepping
    def step(self, commands: np.ndarray) -> Observation:
        """Send ``commands`` (n_sims, J) joint targets (rad) and advance one control tick."""
        signals.raise_if_lost()     # Ctrl-C that a __del__ swallowed stops the run here
        commands = np.asarray(commands, dtype=float)
        if commands.shape != (self.n_sims, len(self._act)):
            raise ValueError(f"commands must have shape {(self.n_sims, len(self._act))}")
        self._flag(~np.isfinite(commands).all(axis=1), "non-finite joint command")
        d = self.timing.command_delay_steps
        self._delay[self.tick % (d + 1)] = commands
        self.ctrl[:, self._act] = self._delay[(self.tick + 1) % (d + 1)] if d else commands
        active = None if not self.unstable.any() else np.flatnonzero(~self.unstable)
        if active is None or len(active):
            try:
                self.batch.step(ids=active, nstep=self.timing.substeps)
            except mujoco.batch.SimulationError as err:
                mask = np.zeros(self.n_sims, dtype=bool)
                mask[np.asarray(err.ids, dtype=int)] = True
                self._flag(mask, f"MuJoCo error: {_one_line(err)}")
        self.tick += 1
        # MuJoCo resets a simulation whose qpos / qvel / qacc goes bad (and zeroes a bad
        # ctrl) and counts a warning
        warnings = self.batch.warning[:, _BAD_STATE_WARNINGS, 1].copy()
        raised = warnings > self._warnings
        for k, name in enumerate(_BAD_STATE_NAMES):
            self._flag(raised[:, k], f"MuJoCo warning: {name}")
        self._flag(~np.isfinite(self.qpos).all(axis=1) | ~np.isfinite(self.qvel).all(axis=1),
                   "non-finite state")
        with np.errstate(invalid="ignore"):
            fast = np.abs(self.qvel[:, self._vadr]).max(axis=1) > \
                self.config.max_joint_speed_radps
        self._flag(fast, f"a joint faster than {self.config.max_joint_speed_radps:g} rad/s")
        self._warnings = warnings
        if not self.released and self.time_s >= self.timing.release_time_s - 1e-9:
            self.eq_active[:, self._hold] = 0.0
            self.released = True
        return self.observe()

    def _flag(self, mask: np.ndarray, reason: str) -> None:
        """Flag the simulations of ``mask`` that are still stable as unstable, for
        ``reason``, at the current time."""
        new = np.asarray(mask, dtype=bool) & ~self.unstable
        if not new.any():
            return
        for i in np.flatnonzero(new):
            self.unstable_reason[i] = reason
        self.unstable_at_s[new] = self.time_s
        self.unstable |= new

    def observe(self) -> Observation:
        """Current sensor readings (copies; safe to keep)."""
        q = self.qpos
        quat = q[:, self._root_q + 3 : self._root_q + 7]
        roll, pitch, yaw = quat_to_rpy(quat)
        sd = self.sensordata
        jvel = self.qvel[:, self._vadr]
        damping = self._damping[:, self._vadr]
        torque = self.actuator_force[:, self._act] - damping * jvel
        current, back_emf = self._motor_readouts(torque, jvel, damping)
        foot_vel = sd[:, self._s_footvel]
        rng = (np.full(self.n_sims, -1.0) if self._s_range is None    # no sensor: no reading
               else sd[:, self._s_range].copy())
        return Observation(
            time_s=np.full(self.n_sims, self.time_s),
            joint_pos=q[:, self._qadr].copy(),
            joint_vel=jvel,
            joint_torque=torque,
            applied_command=self.ctrl[:, self._act],
            roll=roll,
            pitch=pitch,
            yaw=self._yaw(yaw),
            gyro=(np.full((self.n_sims, 3), np.nan) if self._s_gyro is None
                  else sd[:, self._s_gyro].copy()),
            foot_contact=sd[:, self._s_touch] > self.robot.foot_touch_threshold_n,
            foot_speed=np.linalg.norm(foot_vel, axis=2),
            range_m=rng,
            obstacle=obstacle_signal(rng, self.robot.obstacle_threshold_m),
            body_pos=q[:, self._root_q : self._root_q + 3].copy(),
            body_vel=self.qvel[:, self._root_v : self._root_v + 3].copy(),
            foot_speed_horizontal=np.linalg.norm(foot_vel[..., :2], axis=2),
            motor_current_a=current,
            motor_back_emf_v=back_emf,
            top_range_m=None if self._s_top is None else sd[:, self._s_top].copy(),
        )

    def _motor_readouts(self, torque: np.ndarray, jvel: np.ndarray, damping: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
        """The servo motors' current I and back-EMF e (n, J), from the actuator each
        simulation runs with (its strength, speed and motor performance included) and the
        robot's DC-motor model (:class:`~locoadapt.robots.spec.ServoSpec`): the actuator's
        force bound is the stall torque Kt V / R, so Kt = bound R / V; its damping is
        Kt Ke / R, so Ke = damping R / Kt; then I = tau / Kt and e = Ke omega."""
        servo = self.robot.servo
        if self._varied is not None and "actuator_forcerange" in self._varied:
            bound = self._varied["actuator_forcerange"][0][:, self._act, 1]
        else:
            bound = self.model.actuator_forcerange[self._act, 1][None, :]
        r_over_v = servo.winding_resistance_ohm / servo.supply_voltage_v
        kt = bound * r_over_v
        ke = damping * servo.winding_resistance_ohm / kt
        return torque / kt, ke * jvel

    def foot_touch_n(self) -> np.ndarray:
        """(n, L) the feet's touch sensor readings now (N, the normal force), of which
        :attr:`Observation.foot_contact` is the thresholded copy."""
        return self.sensordata[:, self._s_touch].copy()

    def get_data(self, sim: int = 0) -> mujoco.MjData:
        """A full MjData of simulation ``sim`` (for rendering)."""
        return self.batch.get_data(sim)


_BAD_STATE_WARNINGS = [
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADQACC),
    int(mujoco.mjtWarning.mjWARN_BADCTRL),
]
_BAD_STATE_NAMES = ("bad qpos", "bad qvel", "bad qacc (the state diverged)", "bad ctrl")


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return text if len(text) <= 200 else text[:197] + "..."


def _has_equality(model: mujoco.MjModel) -> bool:
    try:
        model.equality(HOLD_EQUALITY)
    except KeyError:
        return False
    return True


def _with_timestep(model: mujoco.MjModel, timestep_s: float) -> mujoco.MjModel:
    if abs(model.opt.timestep - timestep_s) > 1e-12:
        model = copy.copy(model)
        model.opt.timestep = timestep_s
    return model
