"""MORF names, dimensions and servo specifications (FACTS.md sections 1-2).

Legs and joints are data: every per-leg or per-joint quantity in locoadapt is derived
from :data:`LEGS` and :data:`JOINTS`, never written out 18 times.

Joint ordering
--------------
The 18 joint vector is leg-major: ``index = leg * 3 + joint`` with legs in the order of
:data:`LEGS` (the authors' numbering: 0/1/2 = left front/middle/hind, 3/4/5 = right
front/middle/hind) and joints in the order of :data:`JOINTS` (TC, CF, FT).

Sign conventions (the same on every leg; the MJCF axes are mirrored so that no
left/right mirroring is needed in the controller)
------------------------------------------------------------------------------------
- TC (thoraco-coxal, vertical axis): **positive swings the foot forward** (+x).
- CF (coxa-femur): **positive lifts the foot** (the femur rotates upward).
- FT (femur-tibia): **positive rotates the tibia upward relative to the femur**;
  0 is the stretched leg (tibia in line with the femur), negative folds the tibia down.
  The standing pose therefore has a positive CF and a strongly negative FT.

``tests/robots/test_morf_model.py`` checks these conventions on the compiled model.
"""

from __future__ import annotations

import math

import numpy as np

from locoadapt.robots.servos import XM430_W350 as _servo

# --- names -----------------------------------------------------------------------
LEGS: tuple[str, ...] = ("lf", "lm", "lh", "rf", "rm", "rh")
"""Leg names: left/right x front/middle/hind, in the authors' order 0..5."""

JOINTS: tuple[str, ...] = ("tc", "cf", "ft")
"""Joint types per leg, from the body out."""

N_LEGS = len(LEGS)
N_JOINT_TYPES = len(JOINTS)
N_JOINTS = N_LEGS * N_JOINT_TYPES

JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{j}" for leg in LEGS for j in JOINTS)
"""The 18 joint (and actuator) names, leg-major."""

LEG_SIDE = np.array([1.0 if leg[0] == "l" else -1.0 for leg in LEGS])
"""+1 for left legs, -1 for right legs, shape (6,)."""

LEG_IS_FRONT = np.array([leg[1] == "f" for leg in LEGS])
"""True for the two front legs (the step-climbing module's legs), shape (6,)."""

TRIPOD_PHASE = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
"""Tripod gait: +1 legs (lf, lh, rm) play the CPG state o, -1 legs (lm, rf, rh) play -o,
which for the point-symmetric SO(2) cycle is the same pattern half a period later."""

FOOT_SITES: tuple[str, ...] = tuple(f"{leg}_foot" for leg in LEGS)

# --- dimensions (FACTS.md section 1) ------------------------------------------------
body_length_m = 0.40
body_width_m = 0.124
body_box_half_height_m = 0.04
"""Half height of the collision box of the body (the 0.13 m includes parts above it)."""
standing_height_m = 0.112
"""Initial height of the body centre (feet just touching at the standing pose)."""
range_sensor_z_m = -0.02
"""Height of the front optic distance sensor relative to the body centre."""
range_sensor_tan_down = 0.364
"""tan of the downward tilt of the distance sensor ray (20 degrees)."""
top_range_tan_up = 0.577
"""tan of the upward tilt of the optional ``top_range`` rangefinder on the top of the nose
(30 degrees): it sees a bar overhead ahead of the body (the low module's cue; the authors'
framework used a cue from the scene script instead, FACTS.md section 8)."""
foot_friction = 1.0
"""Rubber-like foot tips on a hard floor."""
tc_mount_x_m = {"f": 0.157, "m": 0.013, "h": -0.131}
tc_mount_y_m = 0.063
coxa_length_m = 0.043
femur_length_m = 0.070
tibia_length_m = 0.128
foot_radius_m = 0.009
leg_length_m = coxa_length_m + femur_length_m + tibia_length_m + foot_radius_m
"""TC axis to foot tip, stretched: 0.25 m as in the paper (tibia 0.128 m, the public
model's 0.115 m lengthened to match)."""

# --- masses (kg) -------------------------------------------------------------------
total_mass_kg = 4.2
tc_servo_mass_kg = 0.082
coxa_mass_kg = 0.09
femur_mass_kg = 0.02
tibia_mass_kg = 0.13
leg_mass_kg = tc_servo_mass_kg + coxa_mass_kg + femur_mass_kg + tibia_mass_kg
body_mass_kg = total_mass_kg - N_LEGS * leg_mass_kg

# --- joint limits (rad), per joint type, in this project's sign conventions ----------
_deg = math.pi / 180.0
JOINT_RANGE_RAD: dict[str, tuple[float, float]] = {
    "tc": (-60 * _deg, 60 * _deg),
    "cf": (-60 * _deg, 110 * _deg),
    "ft": (-170 * _deg, 10 * _deg),
}
"""Per joint type; TC is narrowed per leg position by :data:`TC_RANGE_RAD`."""

TC_RANGE_RAD: dict[str, tuple[float, float]] = {
    "f": (-25 * _deg, 60 * _deg),
    "m": (-25 * _deg, 25 * _deg),
    "h": (-60 * _deg, 25 * _deg),
}
"""TC range by leg position (front / middle / hind), after the authors' simulation: front
legs reach far forward, hind legs far back, middle legs +-22..25 degrees."""


def joint_range_rad(leg: str, joint: str) -> tuple[float, float]:
    """(lower, upper) range (rad) of ``joint`` on ``leg``."""
    return TC_RANGE_RAD[leg[1]] if joint == "tc" else JOINT_RANGE_RAD[joint]


JOINT_LOWER_RAD = np.array([joint_range_rad(leg, j)[0] for leg in LEGS for j in JOINTS])
JOINT_UPPER_RAD = np.array([joint_range_rad(leg, j)[1] for leg in LEGS for j in JOINTS])
"""(18,) joint limits, leg-major. The servos' position limits: commands are clipped to
them (as the Dynamixel firmware does with its min/max position limits)."""

# --- standing pose (rad): the zero of the CPG-RBF pattern ------------------------------
STANDING_POSE_RAD: dict[str, float] = {"tc": 0.0, "cf": 0.35, "ft": -1.75}
"""Neutral joint angles; the CPG-RBF network's output is added to these."""

STANDING_POSE = np.tile([STANDING_POSE_RAD[j] for j in JOINTS], N_LEGS)
"""(18,) standing joint targets, leg-major."""

# --- Dynamixel XM430-W350 at 12 V (FACTS.md section 2): the datasheet figures ---------
# written once in locoadapt.robots.servos (the quadruped uses the same servo)
supply_voltage_v = _servo.supply_voltage_v
stall_torque_nm = _servo.stall_torque_nm
"""Datasheet stall torque at 12 V (output shaft), 4.1 N m."""
no_load_speed_radps = _servo.no_load_speed_radps
"""Datasheet no-load speed at 12 V (46 rpm), 4.8 rad/s."""
stall_current_a = _servo.stall_current_a
"""Datasheet stall current at 12 V, 2.3 A."""
standby_current_a = _servo.standby_current_a
"""Current of an idle servo (its electronics), drawn whatever the motor does, 0.04 A."""
full_pwm_error_rad = _servo.full_pwm_error_rad
"""Position error at which the built-in P controller saturates the PWM (estimate), 0.22 rad."""
armature_kgm2 = _servo.armature_kgm2
"""Rotor inertia reflected to the output (MuJoCo joint armature), 0.045 kg m^2."""
frictionloss_nm = _servo.frictionloss_nm
"""Coulomb friction of the gear train at the output (MuJoCo joint frictionloss), 0.03 N m."""

# --- the servo's DC-motor model (output side of the gear train) ------------------------
# The ONE model of the servo: the MuJoCo actuator (robots/legged_mjcf.py) and the
# electrical power (locoadapt.metrics.electrical_power) are both derived from these three
# constants and the supply voltage, through robots.spec.ServoSpec.
winding_resistance_ohm = supply_voltage_v / stall_current_a
"""R = V / I_stall = 5.22 ohm: at stall the winding alone limits the current."""
torque_constant_nm_per_a = stall_torque_nm / stall_current_a
"""Kt = tau_stall / I_stall = 1.783 N m / A: output torque per ampere, gear losses included."""
back_emf_constant_vs_per_rad = supply_voltage_v / no_load_speed_radps
"""Ke = V / omega_no_load = 2.50 V s / rad (output speed): at no load the back-EMF meets
the supply. Ke > Kt: the gear train passes Kt / Ke = 71% of the motor's torque (its
efficiency, the gear loss (Ke - Kt) I omega)."""
servo_kp_nm_per_rad = (torque_constant_nm_per_a * supply_voltage_v / winding_resistance_ohm
                       / full_pwm_error_rad)
"""Position gain of the MuJoCo actuator: stall torque (Kt V / R) over the full-PWM error."""
back_emf_damping_nms_per_rad = (torque_constant_nm_per_a * back_emf_constant_vs_per_rad
                                / winding_resistance_ohm)
"""Slope of the torque-speed line, Kt Ke / R = stall torque / no-load speed = 0.854 N m s/rad."""

# --- control -----------------------------------------------------------------------
control_rate_hz = 60.0
physics_timestep_s = 1.0 / 960.0
"""16 substeps a 60 Hz tick: the cheapest timestep whose figures stay within 5% (or their
noise floor) of the converged 1/1920 s reference (``locoadapt convergence-study``, issue
16; 1/480 s moved the slip distance at 0.30 Hz by 8.4% and the tilt at 1.1 Hz by 14%)."""
learning_frequency_hz = 0.30
command_delay_steps = 1
"""One control tick between computing a command and the servo receiving it (ROS latency)."""
system_delay_ticks = 4
"""The system delay Delta_S of the DIL's forward model and of the delayed tracking error,
measured (``locoadapt servo-delay``, :mod:`locoadapt.experiments.delay`): MORF hanging in
the air, every joint following a 0.15 rad sine command through the 60 Hz loop, the phase
lag of the response is 3.66 / 3.51 / 3.49 / 3.54 / 3.63 / 3.93 ticks at 0.3 / 0.5 / 0.75 /
1.0 / 1.25 / 1.6 Hz at 1/960 s, mean 3.63 (3.60 at 1/480 s), rounded to 4 (1 tick of
command latency, the rest the servo's lag). ``tests/sim/test_delay.py`` re-measures it."""
release_time_s = 1.0
metrics_start_s = 1.3
obstacle_threshold_m = 0.20
"""The front distance sensor reports an obstacle below this range. On flat ground at the
standing height the tilted ray meets the floor at about 0.27 m."""
foot_touch_threshold_n = 0.05
"""A foot is in ground contact when its touch sensor reads more than this (N)."""
desired_body_height_m = 0.11
"""Body height the height-error reward term compares with (the standing height, m)."""
flat_ground_range_m = (standing_height_m + range_sensor_z_m) * math.hypot(
    1.0, 1.0 / range_sensor_tan_down)
"""Front distance sensor reading on flat ground at the standing pose (m), about 0.27 m."""
