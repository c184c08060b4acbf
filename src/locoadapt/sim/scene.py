"""Scene assembly: the robot's MJCF plus floor, obstacles and the start-up hold.

Scenes are built from data (:class:`Box` tuples) with ``mujoco.MjSpec``, so that tasks and
course variants need no MJCF editing. World geoms use contype 2 / conaffinity 1 and robot
geoms contype 1 / conaffinity 2: the robot touches the world, never itself.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

HOLD_EQUALITY = "hold"
"""Name of the weld that holds the robot still until it is released."""


@dataclass(frozen=True)
class Box:
    """A static box in the world. ``pos`` is the centre (m), ``half_size`` the half extents
    (m), ``yaw_rad`` a rotation about the vertical axis, ``pitch_rad`` then a rotation about
    the box's own y axis (> 0 tips its +x end down: a ramp, :func:`ramp_box`)."""

    name: str
    pos: tuple[float, float, float]
    half_size: tuple[float, float, float]
    yaw_rad: float = 0.0
    rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.6, 1.0)
    pitch_rad: float = 0.0

    def quat(self) -> list[float]:
        """MuJoCo quaternion (w, x, y, z): the yaw, then the pitch about the box's y axis."""
        cy, sy = math.cos(self.yaw_rad / 2), math.sin(self.yaw_rad / 2)
        if self.pitch_rad == 0:
            return [cy, 0, 0, sy]
        cp, sp = math.cos(self.pitch_rad / 2), math.sin(self.pitch_rad / 2)
        return [cy * cp, -sy * sp, cy * sp, sy * cp]


RAMP_THICKNESS_M = 0.05
"""Thickness of a :func:`ramp_box` (m): its lower edge sinks into the floor."""


def ramp_box(name: str, start_x_m: float, length_m: float, rise_m: float, width_m: float,
             rgba: tuple[float, float, float, float] = (0.5, 0.55, 0.5, 1.0)) -> Box:
    """A ramp along +x as a pitched box: its top surface runs from height
    0 at ``start_x_m`` to ``rise_m`` at ``start_x_m + length_m`` (``rise_m`` < 0: a
    ramp down from ``-rise_m`` to the floor), ``width_m`` wide, centred on y = 0."""
    slope = math.atan2(rise_m, length_m)
    pitch = -slope                                      # +x end up: a negative pitch
    half = RAMP_THICKNESS_M / 2
    top_mid = (start_x_m + length_m / 2, abs(rise_m) / 2)
    # the box's centre lies half a thickness below the middle of its top face
    normal = (math.sin(pitch), math.cos(pitch))
    centre = (top_mid[0] - half * normal[0], top_mid[1] - half * normal[1])
    return Box(name, (centre[0], 0.0, centre[1]),
               (math.hypot(length_m, rise_m) / 2, width_m / 2, half), rgba=rgba,
               pitch_rad=pitch)


def ground_height(boxes: Sequence[Box], xy: np.ndarray) -> np.ndarray:
    """Height (m) of the ground under points ``xy`` (..., 2): the top of the highest box
    whose footprint contains the point (a pitched box's sloping top face), else the floor
    (0)."""
    xy = np.asarray(xy, dtype=float)
    out = np.zeros(xy.shape[:-1])
    for box in boxes:
        c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
        d = xy - np.asarray(box.pos[:2])
        u, v = c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]
        if box.pitch_rad == 0:
            inside = (np.abs(u) <= box.half_size[0]) & (np.abs(v) <= box.half_size[1])
            out = np.where(inside, np.maximum(out, box.pos[2] + box.half_size[2]), out)
            continue
        cp, sp = math.cos(box.pitch_rad), math.sin(box.pitch_rad)
        hz = box.half_size[2]
        a = (u - hz * sp) / cp                      # along the top face from its middle
        top = box.pos[2] - a * sp + hz * cp
        inside = (np.abs(a) <= box.half_size[0]) & (np.abs(v) <= box.half_size[1])
        out = np.where(inside, np.maximum(out, top), out)
    return out


def build_model(
    robot_mjcf: Path,
    boxes: Sequence[Box] = (),
    *,
    floor_half_size_m: float = 20.0,
    hold: bool = True,
    markers: Sequence[tuple[str, tuple[float, float, float]]] = (),
) -> mujoco.MjModel:
    """Compile robot + flat floor + ``boxes`` (+ a weld holding the base while active).

    Args:
        robot_mjcf: path of the robot's MJCF (its root body must be named ``base``).
        boxes: static obstacles (steps, walls, plates).
        floor_half_size_m: half size of the floor plane.
        hold: add the ``hold`` weld of the base to the world (active at reset).
        markers: (name, position) of small visual-only spheres (e.g. waypoints, targets).
    """
    spec = mujoco.MjSpec.from_file(str(robot_mjcf))
    world = spec.worldbody
    tex = spec.add_texture(
        name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.32, 0.34, 0.36], rgb2=[0.42, 0.44, 0.46], width=256, height=256,
    )
    mat = spec.add_material(name="grid", texrepeat=[8, 8])
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    world.add_light(pos=[0, 0, 4], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                    castshadow=False)
    world.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[floor_half_size_m, floor_half_size_m, 0.1], contype=2, conaffinity=1,
        material="grid", friction=[1.0, 0.02, 0.001],
    )
    for box in boxes:
        world.add_geom(
            name=box.name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(box.pos),
            size=list(box.half_size), quat=box.quat(),
            contype=2, conaffinity=1, rgba=list(box.rgba), friction=[1.0, 0.02, 0.001],
        )
    for name, pos in markers:
        world.add_geom(
            name=name, type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=list(pos), size=[0.03, 0, 0],
            contype=0, conaffinity=0, rgba=[0.9, 0.1, 0.1, 0.8],
        )
    if hold:
        spec.add_equality(
            name=HOLD_EQUALITY, type=mujoco.mjtEq.mjEQ_WELD, name1="base",
            objtype=mujoco.mjtObj.mjOBJ_BODY, solref=[0.005, 1.0],
        )
    return spec.compile()


SERVO_BENCH_JOINT = "servo"
"""Name of the one joint (and actuator) of :func:`servo_bench_model`."""


def servo_bench_model(servo, *, arm_mass_kg: float = 0.2, arm_length_m: float = 0.1,
                      timestep_s: float = 1e-4, gravity: bool = True) -> mujoco.MjModel:
    """One servo on a test bench: a horizontal hinge driving a point-mass arm
    (``arm_mass_kg`` at ``arm_length_m``, hanging down at 0 rad), with the MuJoCo actuator
    derived from ``servo`` (a :class:`~locoadapt.robots.spec.ServoSpec`: position gain,
    force bound, back-EMF damping, armature, gear friction; :meth:`ServoSpec.actuator`)
    exactly as the robot's joints are. For the energy balance and the measured response of
    the servo."""
    a = servo.actuator()
    g = "0 0 -9.81" if gravity else "0 0 0"
    xml = f"""<mujoco model="servo_bench">
  <option timestep="{timestep_s:.10g}" integrator="implicitfast" gravity="{g}"/>
  <worldbody>
    <body name="arm">
      <joint name="{SERVO_BENCH_JOINT}" type="hinge" axis="1 0 0" damping="{a['damping']:.17g}"
             armature="{a['armature']:.17g}" frictionloss="{a['frictionloss']:.17g}"/>
      <geom type="sphere" size="0.01" pos="0 0 {-arm_length_m:.17g}" mass="{arm_mass_kg:.17g}"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <position name="{SERVO_BENCH_JOINT}" joint="{SERVO_BENCH_JOINT}" kp="{a['kp']:.17g}"
              forcerange="{-a['forcerange']:.17g} {a['forcerange']:.17g}" ctrlrange="-3.1 3.1"/>
  </actuator>
</mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)
