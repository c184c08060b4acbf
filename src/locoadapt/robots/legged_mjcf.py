"""The MJCF of a MORF-style legged robot, generated from data (shared by every robot here).

A robot is a box body with legs mounted on its sides; every leg is the same chain of a
TC (vertical axis), a CF and an FT hinge (coxa, femur, tibia, a spherical foot), driven by
position servos. The legs are data (:class:`LegMount`: name, mount position, side, TC
range) and every dimension, mass and servo figure comes from the robot's constants through
one :class:`LeggedDesign`; ``robots/<robot>/generate.py`` builds the design and writes the
file. The sign conventions (the same on every leg, the MJCF axes mirrored on the right):

- TC: positive swings the foot forward (+x);
- CF: positive lifts the foot;
- FT: positive rotates the tibia upward relative to the femur, 0 = stretched leg.

The MJCF names the simulation reads (:class:`~locoadapt.robots.spec.SensorNames`) are fixed
here: root body ``base`` with free joint ``root``, site ``imu`` with ``imu_gyro`` and
``imu_acc``, ``{leg}_touch`` and ``{leg}_foot_vel`` on the foot sites ``{leg}_foot``, the
rangefinder ``front_range`` at the body's front.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from locoadapt.robots.spec import ServoSpec


@dataclass(frozen=True)
class LegMount:
    """One leg on the body.

    Attributes:
        name: leg name (``{l|r}{position}``, e.g. ``lf``).
        mount_x_m, mount_y_m: position of the TC axis in the body frame (m, y signed).
        side: +1 left (the leg extends to +y), -1 right.
        tc_range_rad: (lower, upper) TC range of this leg (rad).
    """

    name: str
    mount_x_m: float
    mount_y_m: float
    side: float
    tc_range_rad: tuple[float, float]


@dataclass(frozen=True)
class LeggedDesign:
    """Everything the MJCF of one robot is generated from (lengths m, masses kg, angles rad).

    Attributes:
        model_name: the MJCF's model name.
        header: the MJCF's leading comment (its text, without ``<!--`` / ``-->``).
        legs: the legs, in the robot's leg order (sensors follow it).
        physics_timestep_s: MuJoCo timestep.
        servo: the joints' servo (position gain, force bound, back-EMF damping, armature,
            gear friction: :meth:`ServoSpec.actuator`).
        joint_range_rad: per joint type (``tc``, ``cf``, ``ft``) the default range.
        body_length_m, body_width_m, body_box_half_height_m: the body's collision box.
        body_mass_kg: mass of the body box (frame, electronics, battery).
        tc_servo_mass_kg: mass of one TC servo, carried by the body (a visual-less box).
        standing_height_m: initial height of the body centre.
        range_sensor_z_m: height of the front range sensor relative to the body centre.
        range_sensor_tan_down: tan of the range sensor ray's downward tilt.
        coxa_length_m, femur_length_m, tibia_length_m: the leg segments.
        coxa_mass_kg, femur_mass_kg, tibia_mass_kg: the segments' masses.
        foot_radius_m: radius of the foot sphere.
        foot_friction: sliding friction of the foot.
        front_range: whether the robot carries the front range sensor (rangefinder
            ``front_range``); without it the simulation reports no obstacle, and a module
            that needs it (climbing) is refused.
        top_range_tan_up: None, or the rangefinder ``top_range`` on the top of the body's
            nose, its ray tilted up by this tan (the low module's sensor).
    """

    model_name: str
    header: str
    legs: tuple[LegMount, ...]
    physics_timestep_s: float
    servo: ServoSpec
    joint_range_rad: dict[str, tuple[float, float]]
    body_length_m: float
    body_width_m: float
    body_box_half_height_m: float
    body_mass_kg: float
    tc_servo_mass_kg: float
    standing_height_m: float
    range_sensor_z_m: float
    range_sensor_tan_down: float
    coxa_length_m: float
    femur_length_m: float
    tibia_length_m: float
    coxa_mass_kg: float
    femur_mass_kg: float
    tibia_mass_kg: float
    foot_radius_m: float
    foot_friction: float
    front_range: bool = True
    top_range_tan_up: float | None = None


def _f(*values: float) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def leg_xml(d: LeggedDesign, leg: LegMount) -> str:
    """MJCF of one leg: TC, CF, FT hinge joints with this project's sign conventions."""
    name, side = leg.name, leg.side
    cls = "left" if side > 0 else "right"
    tip = d.tibia_length_m
    return f"""
    <body name="{name}_coxa" pos="{_f(leg.mount_x_m, leg.mount_y_m, 0.0)}" childclass="{cls}">
      <joint name="{name}_tc" class="{cls}_tc" range="{_f(*leg.tc_range_rad)}"/>
      <geom name="{name}_coxa" class="link" fromto="0 0 0 {_f(0, side * d.coxa_length_m, 0)}"
            mass="{d.coxa_mass_kg}"/>
      <body name="{name}_femur" pos="{_f(0, side * d.coxa_length_m, 0)}">
        <joint name="{name}_cf" class="{cls}_cf"/>
        <geom name="{name}_femur" class="link" fromto="0 0 0 {_f(0, side * d.femur_length_m, 0)}"
              mass="{d.femur_mass_kg}"/>
        <body name="{name}_tibia" pos="{_f(0, side * d.femur_length_m, 0)}">
          <joint name="{name}_ft" class="{cls}_ft"/>
          <geom name="{name}_tibia" class="tibia" fromto="0 0 0 {_f(0, side * tip, 0)}"
                mass="{d.tibia_mass_kg}"/>
          <geom name="{name}_foot" class="foot" pos="{_f(0, side * tip, 0)}"/>
          <site name="{name}_foot" class="foot_site" pos="{_f(0, side * tip, 0)}"/>
        </body>
      </body>
    </body>"""


def actuator_xml(name: str) -> str:
    return f'    <position name="{name}" joint="{name}" class="servo"/>'


def sensor_xml(legs: tuple[str, ...], front_range: bool = True, top_range: bool = False) -> str:
    lines = ['    <gyro name="imu_gyro" site="imu"/>',
             '    <accelerometer name="imu_acc" site="imu"/>']
    lines += [f'    <touch name="{leg}_touch" site="{leg}_foot"/>' for leg in legs]
    lines += [f'    <framelinvel name="{leg}_foot_vel" objtype="site" objname="{leg}_foot"/>'
              for leg in legs]
    if front_range:
        lines += ['    <rangefinder name="front_range" site="front_range"/>']
    if top_range:
        lines += ['    <rangefinder name="top_range" site="top_range"/>']
    return "\n".join(lines)


JOINT_TYPES: tuple[str, ...] = ("tc", "cf", "ft")
"""The joint types of every leg, from the body out (the actuators' order within a leg)."""


_DESIGN_CONSTANTS = ("body_length_m", "body_width_m", "body_box_half_height_m",
                     "body_mass_kg", "tc_servo_mass_kg", "standing_height_m",
                     "range_sensor_z_m", "range_sensor_tan_down", "coxa_length_m",
                     "femur_length_m", "tibia_length_m", "coxa_mass_kg", "femur_mass_kg",
                     "tibia_mass_kg", "foot_radius_m", "foot_friction")
"""The :class:`LeggedDesign` fields a robot's constants module holds under the same name."""


def design_from_constants(c: Any, model_name: str, header: str, servo: ServoSpec
                          ) -> LeggedDesign:
    """A robot's design from its constants module ``c`` (``LEGS``, ``LEG_SIDE``,
    ``tc_mount_x_m`` by leg position, ``tc_mount_y_m``, ``joint_range_rad(leg, joint)``,
    ``JOINT_RANGE_RAD``, ``physics_timestep_s`` and every name of
    :data:`_DESIGN_CONSTANTS`): one leg mount per leg, mirrored by side."""
    legs = tuple(
        LegMount(name=leg, mount_x_m=c.tc_mount_x_m[leg[1]],
                 mount_y_m=side * c.tc_mount_y_m, side=side,
                 tc_range_rad=c.joint_range_rad(leg, "tc"))
        for leg, side in zip(c.LEGS, c.LEG_SIDE.tolist(), strict=True))
    return LeggedDesign(model_name=model_name, header=header, legs=legs,
                        physics_timestep_s=c.physics_timestep_s, servo=servo,
                        joint_range_rad=c.JOINT_RANGE_RAD,
                        top_range_tan_up=getattr(c, "top_range_tan_up", None),
                        **{k: getattr(c, k) for k in _DESIGN_CONSTANTS})


def legged_xml(d: LeggedDesign) -> str:
    """The whole MJCF of the robot ``d`` as a string."""
    r = d.joint_range_rad
    a = d.servo.actuator()
    hb = (d.body_length_m / 2, d.body_width_m / 2, d.body_box_half_height_m)
    servo_mass_total = len(d.legs) * d.tc_servo_mass_kg
    legs = "".join(leg_xml(d, leg) for leg in d.legs)
    actuators = "\n".join(actuator_xml(f"{leg.name}_{j}") for leg in d.legs for j in JOINT_TYPES)
    front = d.body_length_m / 2
    top = ("" if d.top_range_tan_up is None else
           f'\n      <site name="top_range" pos="{_f(front, 0, hb[2])}"\n'
           f'            zaxis="{_f(1.0, 0.0, d.top_range_tan_up)}" size="0.006" rgba="0 0 1 1"/>')
    return f"""<!-- {d.header} -->
<mujoco model="{d.model_name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{d.physics_timestep_s:.8g}" integrator="implicitfast" cone="elliptic"
          impratio="10"/>
  <default>
    <joint type="hinge" damping="{a['damping']:.6g}"
           armature="{a['armature']}" frictionloss="{a['frictionloss']}" limited="true"/>
    <geom contype="1" conaffinity="2" condim="3" friction="0.8 0.02 0.001"
          solref="0.004 1" rgba="0.25 0.35 0.8 1"/>
    <position kp="{a['kp']:.6g}"
              forcerange="{_f(-a['forcerange'], a['forcerange'])}"
              ctrlrange="-3.1 3.1"/>
    <default class="servo"/>
    <default class="link">
      <geom type="capsule" size="0.012"/>
    </default>
    <default class="tibia">
      <geom type="capsule" size="0.008" rgba="0.2 0.2 0.25 1"/>
    </default>
    <default class="foot">
      <geom type="sphere" size="{d.foot_radius_m}" mass="0.001" condim="3"
            friction="{d.foot_friction} 0.01 0.0005" rgba="0.1 0.1 0.1 1"/>
    </default>
    <default class="foot_site">
      <site type="sphere" size="{d.foot_radius_m + 0.002:.6g}" group="4"/>
    </default>
    <default class="left">
      <default class="left_tc"><joint axis="0 0 -1" range="{_f(*r['tc'])}"/></default>
      <default class="left_cf"><joint axis="1 0 0" range="{_f(*r['cf'])}"/></default>
      <default class="left_ft"><joint axis="1 0 0" range="{_f(*r['ft'])}"/></default>
    </default>
    <default class="right">
      <default class="right_tc"><joint axis="0 0 1" range="{_f(*r['tc'])}"/></default>
      <default class="right_cf"><joint axis="-1 0 0" range="{_f(*r['cf'])}"/></default>
      <default class="right_ft"><joint axis="-1 0 0" range="{_f(*r['ft'])}"/></default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 {d.standing_height_m:.6g}">
      <freejoint name="root"/>
      <geom name="base" type="box" size="{_f(*hb)}" mass="{d.body_mass_kg:.6g}"
            rgba="0.8 0.45 0.1 1"/>
      <geom name="tc_servos" type="box" size="{_f(hb[0] * 0.8, hb[1] * 0.9, 0.01)}"
            pos="0 0 {-hb[2] + 0.01:.6g}" mass="{servo_mass_total:.6g}" contype="0"
            conaffinity="0" group="3"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <site name="front_range" pos="{_f(front, 0, d.range_sensor_z_m)}"
            zaxis="{_f(1.0, 0.0, -d.range_sensor_tan_down)}" size="0.006" rgba="1 0 0 1"/>{top}
{legs}
    </body>
  </worldbody>

  <actuator>
{actuators}
  </actuator>

  <sensor>
{sensor_xml(tuple(leg.name for leg in d.legs), d.front_range, d.top_range_tan_up is not None)}
  </sensor>
</mujoco>
"""
