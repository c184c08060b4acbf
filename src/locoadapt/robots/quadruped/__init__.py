"""A MORF-style quadruped: 0.30 m, 2.8 kg, 12 Dynamixel XM430-W350 servos, a trot.

:data:`QUADRUPED` is the robot as one :class:`~locoadapt.robots.spec.RobotSpec`; its numbers
come from :mod:`locoadapt.robots.quadruped.constants` (MORF's legs, servos, sensors and
timing; its own body, leg mounts and mass), which also generate ``quadruped.xml``.

Measured (10 s on flat ground after the release, 1/960 s): the hand-made pattern
(:mod:`locoadapt.tasks.patterns`) with the trot's leg phases walks it at 5.3 / 10.9 /
17.3 cm/s at 0.3 / 0.6 / 1.0 Hz (MORF's tripod: 5.7 / 11.5 / 20.4 cm/s). With two feet on
the ground the body rocks about the support diagonal until a swing foot catches it:
max |roll| 0.11 / 0.12 / 0.13 rad and max |pitch| 0.18 / 0.20 / 0.21 rad, mostly nose up
(MORF: below 0.02 rad). The stance feet slide about 1 mm per stance (MORF's too), the body
never touches the ground.
"""

from pathlib import Path

from locoadapt.control.dil import DILConfig
from locoadapt.robots.calibration import Calibration
from locoadapt.robots.quadruped import constants as _c
from locoadapt.robots.spec import RobotSpec

MJCF_PATH = Path(__file__).with_name("quadruped.xml")

QUADRUPED_DIL = DILConfig(delay_steps=_c.system_delay_ticks, error_reduction="mean",
                          error_gain=1.0)
"""The DIL on the quadruped: MORF's (:data:`locoadapt.robots.morf.MORF_DIL`), with the
quadruped's own system delay.

- ``delay_steps``: the system delay Delta_S of the simulated quadruped, measured from the
  servos' sine responses (:data:`constants.system_delay_ticks`,
  :mod:`locoadapt.experiments.delay`), not fitted to any controller's error.
- ``error_reduction`` = "mean", ``error_gain`` = 1.0: MORF's, taken over, not calibrated
  on the quadruped (the mean absolute error over the 12 joints against beta).
"""

CALIBRATIONS: tuple[Calibration, ...] = ()
"""No quadruped constant was set to match a paper figure: there is no paper robot. Its
leg length and the DIL's error normalisation are MORF's (calibrated there, see
:data:`locoadapt.robots.morf.CALIBRATIONS`), taken over unchanged."""

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
"""The quadruped's shipped weights (``combined.json`` and one file per learned task)."""

QUADRUPED = RobotSpec(
    name="quadruped",
    mjcf_path=MJCF_PATH,
    legs=_c.LEGS,
    joint_types=_c.JOINTS,
    standing_pose_rad=_c.STANDING_POSE,
    joint_lower_rad=_c.JOINT_LOWER_RAD,
    joint_upper_rad=_c.JOINT_UPPER_RAD,
    leg_side=_c.LEG_SIDE,
    leg_phase=_c.TROT_PHASE,
    front_legs=_c.LEG_IS_FRONT,
    mass_kg=_c.total_mass_kg,
    control_rate_hz=_c.control_rate_hz,
    physics_timestep_s=_c.physics_timestep_s,
    command_delay_steps=_c.command_delay_steps,
    release_time_s=_c.release_time_s,
    metrics_start_s=_c.metrics_start_s,
    desired_body_height_m=_c.desired_body_height_m,
    foot_touch_threshold_n=_c.foot_touch_threshold_n,
    obstacle_threshold_m=_c.obstacle_threshold_m,
    flat_ground_range_m=_c.flat_ground_range_m,
    learning_frequency_hz=_c.learning_frequency_hz,
    servo=_c.SERVO.spec(),
    dil=QUADRUPED_DIL,
    calibrations=CALIBRATIONS,
    description="MORF-style quadruped: 0.30 m, 2.8 kg, 12 XM430 servos, trot gait",
    weights_dir=WEIGHTS_DIR,
)
"""The quadruped as one object: pass it to tasks, the simulation and the controller
factory."""

__all__ = ["CALIBRATIONS", "MJCF_PATH", "QUADRUPED", "QUADRUPED_DIL"]
