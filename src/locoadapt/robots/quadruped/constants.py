"""Quadruped names, dimensions and servo specifications: a MORF-style four-legged robot.

There is no real robot behind these numbers: the quadruped is MORF
(:mod:`locoadapt.robots.morf.constants`) with four legs instead of six, a shorter body
and a trot instead of a tripod, built from the same parts. Every number below says whether
it is taken from MORF (its legs, servos, sensors, timing) or a design choice of this
model (the body, the leg mounts, the mass), and why.

Joint ordering and sign conventions are MORF's: the 12 joint vector is leg-major
(``index = leg * 3 + joint``) with legs in the order of :data:`LEGS` and joints in the
order of :data:`JOINTS` (TC, CF, FT); +TC swings the foot forward, +CF lifts it, +FT
rotates the tibia up (0 = stretched leg), the same on every leg.
``tests/robots/test_quadruped_model.py`` checks them on the compiled model.
"""

from __future__ import annotations

import math

import numpy as np

from locoadapt.robots.morf import constants as _morf
from locoadapt.robots.servos import XM430_W350 as _servo

# --- names -----------------------------------------------------------------------
LEGS: tuple[str, ...] = ("lf", "lh", "rf", "rh")
"""Leg names in MORF's convention (leg[0]: l/r side, leg[1]: f/h position): left front,
left hind, right front, right hind."""

JOINTS: tuple[str, ...] = _morf.JOINTS
"""Joint types per leg, from the body out (MORF's: TC, CF, FT)."""

N_LEGS = len(LEGS)
N_JOINT_TYPES = len(JOINTS)
N_JOINTS = N_LEGS * N_JOINT_TYPES

JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{j}" for leg in LEGS for j in JOINTS)
"""The 12 joint (and actuator) names, leg-major."""

LEG_SIDE = np.array([1.0 if leg[0] == "l" else -1.0 for leg in LEGS])
"""+1 for left legs, -1 for right legs, shape (4,)."""

LEG_IS_FRONT = np.array([leg[1] == "f" for leg in LEGS])
"""True for the two front legs lf, rf (the step-climbing module's legs), shape (4,)."""

TROT_PHASE = np.array([1.0, -1.0, -1.0, 1.0])
"""Trot: the diagonal pair lf, rh (+1) plays the CPG state o, the pair lh, rf (-1) plays
-o, half a period later (for the point-symmetric SO(2) cycle)."""

FOOT_SITES: tuple[str, ...] = tuple(f"{leg}_foot" for leg in LEGS)

# --- leg segments: MORF's ------------------------------------------------------------
coxa_length_m = _morf.coxa_length_m
"""MORF's coxa, 0.043 m."""
femur_length_m = _morf.femur_length_m
"""MORF's femur, 0.070 m."""
tibia_length_m = _morf.tibia_length_m
"""MORF's tibia, 0.128 m (MORF's calibrated 0.25 m leg)."""
foot_radius_m = _morf.foot_radius_m
"""MORF's foot sphere, 0.009 m."""
foot_friction = _morf.foot_friction
"""MORF's rubber-like foot tips on a hard floor."""
leg_length_m = coxa_length_m + femur_length_m + tibia_length_m + foot_radius_m
"""TC axis to foot tip, stretched: 0.25 m, MORF's leg."""

# --- body and leg mounts: design choices ---------------------------------------------
body_length_m = 0.30
"""Design choice: 0.30 m, three quarters of MORF's 0.40 m body for four legs instead of
six."""
body_width_m = 0.16
"""Design choice: 0.16 m, wider than MORF's 0.124 m so that the shorter body keeps about
MORF's footprint (0.048 against 0.050 m^2) for the same electronics and battery; with the
legs the stance is 0.42 m wide
(:data:`stance_width_m`). The width matters little for the trot's rocking: the hand-made
trot at 0.3 Hz tilts the body by max |roll| 0.113 / 0.105 / 0.097 rad with a 0.124 /
0.16 / 0.20 m wide body (measured, 10 s on flat ground)."""
body_box_half_height_m = _morf.body_box_half_height_m
"""MORF's collision box half height, 0.04 m."""
tc_mount_x_m = {"f": 0.13, "h": -0.13}
"""Design choice: TC axes 0.02 m inside the body's ends (MORF's front axis: 0.043 m
inside), symmetric so that the centre of mass lies on both support diagonals. Front to
hind axis 0.26 m (MORF's: 0.288 m). The trot pitches the body about the support diagonal
until a swing foot catches it, the more so the shorter the stance: axes at +-0.10 /
+-0.13 / +-0.16 m give max |pitch| 0.25 / 0.18 / 0.14 rad at 0.3 Hz (measured)."""
tc_mount_y_m = body_width_m / 2
"""TC axes at the body's sides (MORF: 0.063 m at a 0.062 m half width), 0.08 m."""
range_sensor_z_m = _morf.range_sensor_z_m
"""MORF's: the front distance sensor 0.02 m below the body centre."""
range_sensor_tan_down = _morf.range_sensor_tan_down
"""MORF's: the sensor's ray tilted 20 degrees down."""

# --- masses (kg) -------------------------------------------------------------------
tc_servo_mass_kg = _morf.tc_servo_mass_kg
"""MORF's TC servo, 0.082 kg (an XM430-W350), carried by the body."""
coxa_mass_kg = _morf.coxa_mass_kg
"""MORF's coxa, 0.09 kg."""
femur_mass_kg = _morf.femur_mass_kg
"""MORF's femur, 0.02 kg."""
tibia_mass_kg = _morf.tibia_mass_kg
"""MORF's tibia, 0.13 kg."""
leg_mass_kg = tc_servo_mass_kg + coxa_mass_kg + femur_mass_kg + tibia_mass_kg
"""One leg with its three servos, 0.322 kg (MORF's leg)."""
total_mass_kg = _morf.total_mass_kg * 2 / 3
"""Design choice: 2.8 kg, so that the load per stance leg of the trot (two legs on the
ground) is that of MORF's tripod (4.2 kg on three legs): 1.4 kg a leg, what MORF's legs
and servos carry when MORF walks."""
body_mass_kg = total_mass_kg - N_LEGS * leg_mass_kg
"""Frame, electronics and battery, what the total leaves: 1.512 kg (MORF's body: 2.268 kg)."""

# --- joint limits (rad): MORF's ------------------------------------------------------
JOINT_RANGE_RAD: dict[str, tuple[float, float]] = dict(_morf.JOINT_RANGE_RAD)
"""MORF's per joint type; TC is narrowed per leg position by :data:`TC_RANGE_RAD`."""
TC_RANGE_RAD: dict[str, tuple[float, float]] = {p: _morf.TC_RANGE_RAD[p] for p in "fh"}
"""MORF's front and hind TC ranges: front legs reach far forward, hind legs far back."""


def joint_range_rad(leg: str, joint: str) -> tuple[float, float]:
    """(lower, upper) range (rad) of ``joint`` on ``leg``."""
    return TC_RANGE_RAD[leg[1]] if joint == "tc" else JOINT_RANGE_RAD[joint]


JOINT_LOWER_RAD = np.array([joint_range_rad(leg, j)[0] for leg in LEGS for j in JOINTS])
JOINT_UPPER_RAD = np.array([joint_range_rad(leg, j)[1] for leg in LEGS for j in JOINTS])
"""(12,) joint limits, leg-major (commands are clipped to them)."""

# --- standing pose (rad): the zero of the CPG-RBF pattern ------------------------------
STANDING_POSE_RAD: dict[str, float] = dict(_morf.STANDING_POSE_RAD)
"""MORF's neutral joint angles (TC 0, CF 0.35, FT -1.75)."""

STANDING_POSE = np.tile([STANDING_POSE_RAD[j] for j in JOINTS], N_LEGS)
"""(12,) standing joint targets, leg-major."""


def _foot_offset_m(pose: dict[str, float]) -> tuple[float, float]:
    """(outward, up) position (m) of the foot sphere's centre relative to the TC axis at
    ``pose`` (TC 0): the coxa horizontal, the femur at +CF, the tibia at CF + FT."""
    cf, ft = pose["cf"], pose["ft"]
    out = coxa_length_m + femur_length_m * math.cos(cf) + tibia_length_m * math.cos(cf + ft)
    up = femur_length_m * math.sin(cf) + tibia_length_m * math.sin(cf + ft)
    return out, up


standing_height_m = math.ceil(1000 * (foot_radius_m - _foot_offset_m(STANDING_POSE_RAD)[1])) / 1000
"""Initial height of the body centre at the standing pose: the feet just touch the ground
at 0.1111 m, rounded up to the millimetre, 0.112 m (MORF's legs at MORF's pose give MORF's
0.112 m)."""
stance_width_m = 2 * (tc_mount_y_m + _foot_offset_m(STANDING_POSE_RAD)[0])
"""Left to right foot distance at the standing pose, 0.42 m."""

# --- the servo: the Dynamixel XM430-W350 at 12 V, MORF's (robots/servos.py) -----------
SERVO = _servo
"""The 12 joints' servo, :data:`locoadapt.robots.servos.XM430_W350` (MORF's)."""

# --- control: MORF's ---------------------------------------------------------------
control_rate_hz = _morf.control_rate_hz
"""60 Hz, MORF's."""
physics_timestep_s = 1.0 / 960.0
"""MORF's 1/960 s (16 substeps a tick), from MORF's convergence study (not re-run for the
quadruped)."""
learning_frequency_hz = 0.30
"""MORF's learning frequency, 0.30 Hz (not re-chosen for the trot)."""
command_delay_steps = 1
"""MORF's one tick of command latency."""
system_delay_ticks = 4
"""The system delay Delta_S of the DIL's forward model and of the delayed tracking error,
measured as MORF's (:func:`locoadapt.experiments.delay.measure` with the default
``DelayConfig()``): the quadruped hanging in the air, every joint following a 0.15 rad sine
command through the 60 Hz loop, the phase lag of the response is 3.66 / 3.51 / 3.49 /
3.54 / 3.63 / 3.93 ticks at 0.3 / 0.5 / 0.75 / 1.0 / 1.25 / 1.6 Hz at 1/960 s, mean 3.63
(3.60 at 1/480 s), rounded to 4. MORF's to two decimals: hanging, each joint moves the same
leg with the same servo (the body, the only difference, is held)."""
release_time_s = 1.0
"""MORF's: held by the weld for the first second."""
metrics_start_s = 1.3
"""MORF's: metrics from 0.3 s after the release."""
obstacle_threshold_m = _morf.obstacle_threshold_m
"""MORF's: the front distance sensor reports an obstacle below 0.20 m."""
foot_touch_threshold_n = _morf.foot_touch_threshold_n
"""MORF's: a foot touches the ground above 0.05 N."""
desired_body_height_m = round(standing_height_m, 2)
"""Body height the height-error reward term compares with: the standing height rounded to
centimetres as MORF's (0.112 m -> 0.11 m)."""
flat_ground_range_m = (standing_height_m + range_sensor_z_m) * math.hypot(
    1.0, 1.0 / range_sensor_tan_down)
"""Front distance sensor reading on flat ground at the standing pose (m), as MORF's."""
