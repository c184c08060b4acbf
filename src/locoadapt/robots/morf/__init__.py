"""The MORF hexapod (Thor et al. 2018): 0.42 m, 4.2 kg, 18 Dynamixel XM430-W350 servos.

:data:`MORF` is the robot as one :class:`~locoadapt.robots.spec.RobotSpec`; its numbers come
from :mod:`locoadapt.robots.morf.constants`, which also generates ``morf.xml``.
"""

from pathlib import Path

from locoadapt.control.dil import DILConfig
from locoadapt.robots.calibration import Calibration
from locoadapt.robots.morf import constants as _c
from locoadapt.robots.spec import RobotSpec, SensorNames, ServoSpec

MJCF_PATH = Path(__file__).with_name("morf.xml")

WEIGHTS_DIR = Path(__file__).resolve().parents[2] / "weights"
"""MORF's shipped weights (walk, steer, climb and ``combined.json``): ``locoadapt/weights``,
where they were before robots were a registry (``make weights`` writes them)."""

MORF_DIL = DILConfig(delay_steps=_c.system_delay_ticks, error_reduction="mean", error_gain=1.0)
"""The DIL on MORF: the paper's gains and beta = 0.02.

- ``delay_steps`` = 4: the system delay Delta_S of the simulated robot (1 tick of command
  latency + about 2.6 ticks of servo lag), measured from the servos' sine responses
  (:data:`constants.system_delay_ticks`, :mod:`locoadapt.experiments.delay`), not fitted
  to any controller's error.
- ``error_reduction`` = "mean": the error is the mean absolute error over the 18 joints
  (rad), so beta = 0.02 rad is a per-joint error; with the sum (beta 18 x stricter) the
  frequency could not rise at all. ``error_gain`` stays 1 (FACTS.md section 3);
  ``python -m locoadapt.experiments.calibrate_dil`` measures the error against frequency
  and the settled frequency for other gains.
"""

CALIBRATIONS: tuple[Calibration, ...] = (
    Calibration(
        name="MORF_DIL.error_reduction, MORF_DIL.error_gain", value='"mean", 1.0',
        calibrated_to="the DIL's settled frequency walking straight, 1.13 Hz (paper, "
        "section 3.3), with the paper's beta = 0.02 and gains",
        how="the unit of the tracking error against beta is not in the paper; the mean "
        "absolute error over the 18 joints settles near it, the sum (18 x stricter) never "
        "lets the frequency rise; `python -m locoadapt.experiments.calibrate_dil` measures "
        "the settled frequency for other gains",
        matched_figure="dil_settled_frequency"),
    Calibration(
        name="constants.tibia_length_m", value=f"{_c.tibia_length_m} m",
        calibrated_to="MORF's leg length, 0.25 m (paper, section 2)",
        how="the public model's 0.115 m tibia lengthened so that TC axis to foot tip, "
        "stretched, is 0.25 m"),
)
"""Every MORF constant set to match a number from the paper
(:mod:`locoadapt.robots.calibration`). Not calibrations: the system delay (measured from
the servos' response, :data:`constants.system_delay_ticks`), the servo figures (the
datasheet), the mass (the robot's)."""

def link_inertia_kgm2() -> dict[str, float]:
    """Per joint type, the inertia (kg m^2) of the links the joint moves, about its axis:
    point masses at the middle of each link of the *stretched* leg, an upper bound (in the
    standing pose the tibia hangs down). TC: the whole leg (about 0.0042 kg m^2); CF: femur
    + tibia (about 0.0024); FT: the tibia (about 0.0005)."""
    lc, lf, lt = _c.coxa_length_m, _c.femur_length_m, _c.tibia_length_m
    mc, mf, mt = _c.coxa_mass_kg, _c.femur_mass_kg, _c.tibia_mass_kg
    return {"tc": mc * (lc / 2) ** 2 + mf * (lc + lf / 2) ** 2 + mt * (lc + lf + lt / 2) ** 2,
            "cf": mf * (lf / 2) ** 2 + mt * (lf + lt / 2) ** 2,
            "ft": mt * (lt / 2) ** 2}


MORF = RobotSpec(
    name="morf",
    mjcf_path=MJCF_PATH,
    legs=_c.LEGS,
    joint_types=_c.JOINTS,
    standing_pose_rad=_c.STANDING_POSE,
    joint_lower_rad=_c.JOINT_LOWER_RAD,
    joint_upper_rad=_c.JOINT_UPPER_RAD,
    leg_side=_c.LEG_SIDE,
    leg_phase=_c.TRIPOD_PHASE,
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
    servo=ServoSpec(
        supply_voltage_v=_c.supply_voltage_v,
        winding_resistance_ohm=_c.winding_resistance_ohm,
        torque_constant_nm_per_a=_c.torque_constant_nm_per_a,
        back_emf_constant_vs_per_rad=_c.back_emf_constant_vs_per_rad,
        full_pwm_error_rad=_c.full_pwm_error_rad,
        armature_kgm2=_c.armature_kgm2,
        frictionloss_nm=_c.frictionloss_nm,
        standby_current_a=_c.standby_current_a,
    ),
    dil=MORF_DIL,
    calibrations=CALIBRATIONS,
    link_inertia_kgm2=link_inertia_kgm2(),
    weights_dir=WEIGHTS_DIR,
    sensors=SensorNames(top_range="top_range"),
    description="MORF hexapod (Thor et al. 2018): 0.42 m, 4.2 kg, 18 XM430 servos, tripod gait",
)
"""MORF as one object: pass it to tasks, the simulation and the controller factory."""

__all__ = ["CALIBRATIONS", "MJCF_PATH", "MORF", "MORF_DIL", "WEIGHTS_DIR"]
