"""The one place where :mod:`locoadapt.hardware` touches the rest of locoadapt.

Everything the hardware package needs from the robot description (joint names, limits,
standing pose, servo figures) and from the MuJoCo simulation goes through this module, so
that a refactoring of ``locoadapt.robots`` or ``locoadapt.sim`` only has to change the
imports here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from locoadapt.robots import get_robot

MORF = ROBOT = get_robot("morf")
"""The robot the hardware package drives (its RobotSpec, from the registry): the real
MORF's Dynamixel bus, its servo IDs and calibration are this robot's, so hardware names it
rather than taking ``--robot``."""
JOINT_NAMES: tuple[str, ...] = MORF.joint_names
"""The 18 joint names, leg-major (``lf_tc``, ``lf_cf``, ``lf_ft``, ..., ``rh_ft``)."""
N_JOINTS = MORF.n_joints
JOINT_LOWER_RAD: np.ndarray = np.array(MORF.joint_lower_rad, dtype=float)
JOINT_UPPER_RAD: np.ndarray = np.array(MORF.joint_upper_rad, dtype=float)
STANDING_POSE_RAD: np.ndarray = np.array(MORF.standing_pose_rad, dtype=float)
CONTROL_RATE_HZ: float = float(MORF.control_rate_hz)
JOINT_TYPES: tuple[str, ...] = tuple(j for _ in MORF.legs for j in MORF.joint_types)


@dataclass(frozen=True)
class ServoFigures:
    """The project's XM430-W350 model figures (FACTS.md section 2, robots.morf.constants).

    Attributes:
        stall_torque_nm: stall torque at 12 V (N m).
        no_load_speed_radps: no-load speed at 12 V (rad/s).
        full_pwm_error_rad: position error at which the P controller saturates the PWM (rad).
        armature_kgm2: reflected rotor inertia at the output (kg m^2).
        frictionloss_nm: Coulomb friction of the gear train (N m).
    """

    stall_torque_nm: float = MORF.servo.stall_torque_nm
    no_load_speed_radps: float = MORF.servo.no_load_speed_radps
    full_pwm_error_rad: float = MORF.servo.full_pwm_error_rad
    armature_kgm2: float = MORF.servo.armature_kgm2
    frictionloss_nm: float = MORF.servo.frictionloss_nm

    @property
    def damping_nms_per_rad(self) -> float:
        """Back-EMF damping, the slope of the torque-speed line (N m s / rad)."""
        return self.stall_torque_nm / self.no_load_speed_radps


def link_inertia_kgm2() -> np.ndarray:
    """(18,) inertia (kg m^2) of the links each joint moves, about its axis (estimate).

    Point masses at the middle of each link of the *stretched* leg (the robot's
    :attr:`~locoadapt.robots.spec.RobotSpec.link_inertia_kgm2`): an upper bound, since in
    the standing pose the tibia hangs down. TC: the whole leg (about 0.0042 kg m^2); CF:
    femur + tibia (about 0.0024); FT: the tibia (about 0.0005). All are small next to the
    0.045 kg m^2 armature, so the estimate hardly matters for the servo model.
    """
    return np.array([ROBOT.link_inertia_kgm2[t] for t in JOINT_TYPES])


@dataclass
class RobotState:
    """One reading of the simulated robot (single robot, SI units)."""

    time_s: float
    joint_pos: np.ndarray
    """(18,) rad."""
    joint_vel: np.ndarray
    """(18,) rad/s."""
    joint_torque: np.ndarray
    """(18,) net servo output torque (N m)."""
    body_pos: np.ndarray
    """(3,) base position in the world (m)."""
    body_rpy: np.ndarray
    """(3,) base roll, pitch, yaw (rad, ZYX Tait-Bryan)."""


class MujocoRobot:
    """One MORF in the project's MuJoCo scene, stepped ``1 / control_rate_hz`` at a time.

    A thin wrapper of the project's batch simulation with one simulation, no command delay
    (the bus adds its own) and one thread. Starts held by the scene's hold weld, which the
    simulation releases after its release time (1 s), as in the project's rollouts.
    """

    def __init__(self, control_rate_hz: float = 240.0) -> None:
        self._sim, self.control_period_s = _make_simulation(control_rate_hz)
        self._state = self._convert(self._sim.reset())

    @staticmethod
    def _convert(obs) -> RobotState:
        return RobotState(
            time_s=float(obs.time_s[0]),
            joint_pos=np.array(obs.joint_pos[0], dtype=float),
            joint_vel=np.array(obs.joint_vel[0], dtype=float),
            joint_torque=np.array(obs.joint_torque[0], dtype=float),
            body_pos=np.array(obs.body_pos[0], dtype=float),
            body_rpy=np.array([obs.roll[0], obs.pitch[0], obs.yaw[0]], dtype=float),
        )

    @property
    def state(self) -> RobotState:
        return self._state

    @property
    def unstable(self) -> bool:
        return bool(self._sim.unstable[0])

    def reset(self) -> RobotState:
        self._state = self._convert(self._sim.reset())
        return self._state

    def step(self, joint_targets_rad: np.ndarray) -> RobotState:
        """Send (18,) joint targets and advance one period."""
        cmd = np.asarray(joint_targets_rad, dtype=float).reshape(1, N_JOINTS)
        self._state = self._convert(self._sim.step(cmd))
        return self._state


def _make_simulation(control_rate_hz: float):
    """(BatchSimulation of one MORF, control period) at ``control_rate_hz``, no command
    delay (the bus adds its own), one thread."""
    import dataclasses

    from locoadapt.sim.scene import build_model
    from locoadapt.sim.simulation import BatchSimulation, SimulationConfig

    robot = dataclasses.replace(MORF, control_rate_hz=control_rate_hz, command_delay_steps=0)
    sim = BatchSimulation(build_model(robot.mjcf_path), 1, robot,
                          SimulationConfig(n_threads=1))
    return sim, 1.0 / control_rate_hz
