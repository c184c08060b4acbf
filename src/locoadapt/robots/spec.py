"""What a robot is, as one object: :class:`RobotSpec` (MJCF, names, pose, limits, servos).

Tasks, the batch simulation, the weights format and the controller factory all take a
:class:`RobotSpec` (the way dm_control passes a walker to a task); nothing outside
``robots/`` imports a particular robot's constants: the registry
(:func:`locoadapt.robots.get_robot`) gives a robot by name. Legs and joints are data: every per-leg
or per-joint array is derived from :attr:`RobotSpec.legs` and :attr:`RobotSpec.joint_types`,
with the joint vector leg-major (``index = leg * n_joint_types + joint``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from locoadapt.control.dil import DILConfig
from locoadapt.metrics import MotorModel
from locoadapt.robots.calibration import Calibration


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class ServoSpec:
    """One position-controlled DC servo as a DC-motor model (output side of the gear train).

    The motor: winding resistance R, torque constant Kt (output torque per ampere, gear
    losses included) and back-EMF constant Ke (volts per rad/s of the output). The built-in
    P controller sets the PWM duty u = clip((target - position) / full_pwm_error, -1, 1),
    so the winding sees u V, the current is I = (u V - Ke omega) / R and the output torque

        tau = Kt I = (Kt V / R) u - (Kt Ke / R) omega
            = stall_torque * u - (stall_torque / no_load_speed) * omega,

    the torque-speed line. In MuJoCo this is a ``<position>`` actuator with
    ``kp = stall_torque / full_pwm_error`` and ``forcerange = +-stall_torque`` (the clipped
    first term) plus passive joint damping ``Kt Ke / R`` (the back-EMF term, integrated
    implicitly): :meth:`actuator` gives these numbers, the MJCF is generated from them and
    the electrical power (:attr:`motor_model`, :func:`locoadapt.metrics.electrical_power`)
    comes from the same R, Kt, Ke. Speed saturates along the line, never at a hard cap.
    ``motor_performance`` (1.0 nominal, 0.7 = 30% slower) divides the back-EMF damping, i.e.
    scales Ke by 1 / motor_performance: the speed reached for a given torque is
    ``motor_performance`` times the nominal one, the stall torque is unchanged.

    Losses of the model, per servo: copper I^2 R, the gear train's (Ke - Kt) I omega (it
    passes Kt / Ke of the motor's torque), the gear train's Coulomb friction
    ``frictionloss_nm`` (a MuJoCo joint frictionloss, inside the output's mechanical work),
    and the electronics' standby current.
    """

    supply_voltage_v: float
    winding_resistance_ohm: float
    torque_constant_nm_per_a: float
    back_emf_constant_vs_per_rad: float
    full_pwm_error_rad: float
    armature_kgm2: float
    frictionloss_nm: float
    standby_current_a: float

    def __post_init__(self) -> None:
        for name in ("supply_voltage_v", "winding_resistance_ohm", "torque_constant_nm_per_a",
                     "back_emf_constant_vs_per_rad", "full_pwm_error_rad"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"ServoSpec.{name}: expected a finite number > 0, got {v!r}")

    @property
    def stall_torque_nm(self) -> float:
        """Torque at full PWM and zero speed, Kt V / R (N m)."""
        return self.torque_constant_nm_per_a * self.supply_voltage_v / self.winding_resistance_ohm

    @property
    def stall_current_a(self) -> float:
        """Current at stall, V / R (A)."""
        return self.supply_voltage_v / self.winding_resistance_ohm

    @property
    def no_load_speed_radps(self) -> float:
        """Speed at full PWM and zero torque, V / Ke (rad/s)."""
        return self.supply_voltage_v / self.back_emf_constant_vs_per_rad

    @property
    def damping_nms_per_rad(self) -> float:
        """Back-EMF damping, the slope of the torque-speed line, Kt Ke / R (N m s / rad)."""
        return (self.torque_constant_nm_per_a * self.back_emf_constant_vs_per_rad
                / self.winding_resistance_ohm)

    @property
    def kp_nm_per_rad(self) -> float:
        """Position gain of the MuJoCo actuator: stall torque / full-PWM error (N m / rad)."""
        return self.stall_torque_nm / self.full_pwm_error_rad

    @property
    def gear_efficiency(self) -> float:
        """Kt / Ke: the share of the motor's torque the gear train passes."""
        return self.torque_constant_nm_per_a / self.back_emf_constant_vs_per_rad

    def actuator(self) -> dict[str, float]:
        """The MuJoCo parameters of this servo: position gain ``kp`` (N m / rad), the
        ``forcerange`` bound (N m), joint ``damping`` (N m s / rad), ``armature`` (kg m^2),
        ``frictionloss`` (N m)."""
        return {"kp": self.kp_nm_per_rad, "forcerange": self.stall_torque_nm,
                "damping": self.damping_nms_per_rad, "armature": self.armature_kgm2,
                "frictionloss": self.frictionloss_nm}

    @property
    def motor_model(self) -> MotorModel:
        """The DC-motor model of the electrical power (see :mod:`locoadapt.metrics`)."""
        return MotorModel(resistance_ohm=self.winding_resistance_ohm,
                          torque_constant_nm_per_a=self.torque_constant_nm_per_a,
                          back_emf_constant_vs_per_rad=self.back_emf_constant_vs_per_rad,
                          supply_voltage_v=self.supply_voltage_v,
                          standby_current_a=self.standby_current_a)

    def damping_for(self, motor_performance: np.ndarray | float) -> np.ndarray:
        """Joint damping (N m s / rad) that gives ``motor_performance`` x the nominal speed."""
        perf = np.asarray(motor_performance, dtype=float)
        if np.any(perf <= 0) or not np.all(np.isfinite(perf)):
            raise ValueError("motor_performance must be finite and > 0")
        return self.damping_nms_per_rad / perf


@dataclass(frozen=True)
class SensorNames:
    """Names of the MJCF elements the simulation reads (per-leg names from the legs).

    ``gyro``, ``front_range`` and ``top_range`` are the sensors a robot may lack (None):
    the simulation then reports NaN angular velocity, or no range reading (-1, no
    obstacle; None for ``top_range``), and a module
    that needs the sensor (:attr:`~locoadapt.tasks.modules.SubBehaviour.sensors`) is
    refused. The foot touch and velocity sensors are required (contact, slippage)."""

    root_joint: str = "root"
    base_body: str = "base"
    gyro: str | None = "imu_gyro"
    front_range: str | None = "front_range"
    top_range: str | None = None
    """The forward-up rangefinder over the body's nose (the low module's cue), optional."""
    touch_suffix: str = "_touch"
    foot_velocity_suffix: str = "_foot_vel"

    OPTIONAL = ("gyro", "front_range", "top_range")
    """The sensors a robot may lack, by field name."""


@dataclass(frozen=True, eq=False)
class RobotSpec:
    """A legged robot for locoadapt (all angles rad, lengths m, masses kg).

    Attributes:
        name: robot name, stored in weights files.
        mjcf_path: the robot's MJCF (root body ``sensors.base_body`` with a free joint).
        legs: leg names, in the order of the joint vector.
        joint_types: joint types per leg, from the body out.
        standing_pose_rad: (L*J,) joint angles the CPG-RBF network's offsets are added to.
        joint_lower_rad, joint_upper_rad: (L*J,) servo position limits (commands are clipped).
        leg_side: (L,) +1 left, -1 right (steering signs).
        leg_phase: (L,) +1 / -1, which CPG state each leg plays (tripod gait).
        front_legs: (L,) True for the legs the step-climbing module feeds.
        mass_kg: total mass (cost of transport).
        control_rate_hz: controller rate.
        physics_timestep_s: MuJoCo timestep (divides the control period).
        command_delay_steps: ticks between computing a command and the servo receiving it.
        release_time_s: the robot is held by a weld until this time.
        metrics_start_s: time from which metrics and reward terms are computed.
        desired_body_height_m: body height the height-error term compares with.
        foot_touch_threshold_n: a foot touches the ground above this touch reading (N).
        obstacle_threshold_m: the front range sensor signals an obstacle below this (m).
        flat_ground_range_m: range reading on flat ground at the standing pose (m).
        learning_frequency_hz: CPG frequency at which motor patterns are learned.
        servo: the joint servos' figures.
        dil: the Dual Integral Learner calibrated for this robot (system delay, error unit).
        sensors: MJCF names the simulation reads.
        calibrations: the constants set to match a number from the paper
            (:mod:`locoadapt.robots.calibration`): a report lists them as "calibrated
            to ...", and the matched figures are not reproduced claims.
        link_inertia_kgm2: per joint type, the inertia (kg m^2) of the links the joint
            moves about its axis, an estimate (the servo model of
            :mod:`locoadapt.hardware` uses it); empty if not given.
        weights_dir: the folder of the robot's shipped weights (``combined.json`` and one
            file per learned task), None if it ships none.
        description: one line for ``locoadapt robots``.
    """

    name: str
    mjcf_path: Path
    legs: tuple[str, ...]
    joint_types: tuple[str, ...]
    standing_pose_rad: np.ndarray
    joint_lower_rad: np.ndarray
    joint_upper_rad: np.ndarray
    leg_side: np.ndarray
    leg_phase: np.ndarray
    front_legs: np.ndarray
    mass_kg: float
    control_rate_hz: float
    physics_timestep_s: float
    command_delay_steps: int
    release_time_s: float
    metrics_start_s: float
    desired_body_height_m: float
    foot_touch_threshold_n: float
    obstacle_threshold_m: float
    flat_ground_range_m: float
    learning_frequency_hz: float
    servo: ServoSpec
    dil: DILConfig
    sensors: SensorNames = field(default_factory=SensorNames)
    calibrations: tuple[Calibration, ...] = ()
    link_inertia_kgm2: Mapping[str, float] = field(default_factory=dict)
    weights_dir: Path | None = None
    description: str = ""

    def __post_init__(self) -> None:
        n_l, n_j = len(self.legs), len(self.joint_types)
        for name, shape in (("standing_pose_rad", (n_l * n_j,)), ("joint_lower_rad", (n_l * n_j,)),
                            ("joint_upper_rad", (n_l * n_j,)), ("leg_side", (n_l,)),
                            ("leg_phase", (n_l,))):
            a = _frozen(getattr(self, name))
            if a.shape != shape:
                raise ValueError(f"RobotSpec.{name}: expected shape {shape}, got {a.shape}")
            object.__setattr__(self, name, a)
        front = np.array(self.front_legs, dtype=bool)
        front.setflags(write=False)
        object.__setattr__(self, "front_legs", front)

    @property
    def n_legs(self) -> int:
        return len(self.legs)

    @property
    def n_joint_types(self) -> int:
        return len(self.joint_types)

    @property
    def n_joints(self) -> int:
        return self.n_legs * self.n_joint_types

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint (and actuator) names, leg-major: ``{leg}_{joint type}``."""
        return tuple(f"{leg}_{j}" for leg in self.legs for j in self.joint_types)

    @property
    def control_period_s(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def motor_model(self) -> MotorModel:
        """The servos' DC-motor model for the electrical power (see :mod:`locoadapt.metrics`)."""
        return self.servo.motor_model

    def has_sensor(self, name: str) -> bool:
        """Whether the robot carries the optional sensor ``name`` (``gyro``,
        ``front_range``: :attr:`SensorNames.OPTIONAL`)."""
        if name not in SensorNames.OPTIONAL:
            raise ValueError(f"unknown sensor {name!r}; expected one of "
                             f"{', '.join(SensorNames.OPTIONAL)}")
        return getattr(self.sensors, name) is not None

    def touch_sensor(self, leg: str) -> str:
        return f"{leg}{self.sensors.touch_suffix}"

    def foot_velocity_sensor(self, leg: str) -> str:
        return f"{leg}{self.sensors.foot_velocity_suffix}"

    def __repr__(self) -> str:
        return f"RobotSpec({self.name!r}, {self.n_legs} legs x {self.n_joint_types} joints)"
