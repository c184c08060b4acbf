"""The replay's 3D scene from the compiled MJCF: the static geoms (floor, walls, steps) at
their world poses, the robot's kinematic tree (each body's pose in its parent, its joints)
and its geoms in their bodies' frames. The page poses the robot with MuJoCo's forward
kinematics (``mj_kinematics``) of that tree: :func:`body_poses` is the same computation in
Python, which the tests compare the page with.

Only primitives are exported (plane, sphere, capsule, ellipsoid, cylinder, box: MORF and the
course use nothing else); geoms in groups 3 and above (collision-only, hidden in MuJoCo's
viewer too) are left out.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from locoadapt.replay.recording import Recording, rpy_to_quat

GEOM_TYPES = {int(mujoco.mjtGeom.mjGEOM_PLANE): "plane",
              int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
              int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
              int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
              int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
              int(mujoco.mjtGeom.mjGEOM_BOX): "box"}
VISIBLE_GROUPS = (0, 1, 2)
"""The geom groups MuJoCo's viewer shows by default."""


def _r(v: Any, nd: int = 6) -> list[float]:
    return [round(float(x), nd) for x in np.ravel(v)]


def scene_model(recording: Recording, robot: Any) -> mujoco.MjModel:
    """The compiled scene a recording was made in (the course of its layout, or a task's)."""
    from locoadapt.tasks import get_task
    from locoadapt.tasks.course import CourseLayout, make_course_task

    scene = recording.scene
    if scene.get("kind") == "course":
        layout = CourseLayout.from_json(scene["layout"], "recording's course layout")
        return make_course_task(robot, layout).build_model()
    return get_task(str(scene.get("task", "walk")), robot).build_model()


def root_qpos0(model: mujoco.MjModel, robot: Any) -> np.ndarray:
    """The root free joint's initial position (m): a log without a body pose shows the
    robot there."""
    adr = int(model.jnt_qposadr[model.joint(robot.sensors.root_joint).id])
    return np.array(model.qpos0[adr:adr + 3])


def export_scene(model: mujoco.MjModel, robot: Any) -> dict[str, Any]:
    """JSON-able scene: ``static`` geoms (world poses), ``bodies`` (the robot's tree in
    MuJoCo's body order: parent index into ``bodies`` or -1 for a static parent, pose in the
    parent, joints with type, axis, anchor, qpos0 and the ``joint_pos`` column, or "free"),
    and each geom (type, size, pos, quat (w, x, y, z), rgba)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    columns = {model.joint(n).id: i for i, n in enumerate(robot.joint_names)}
    moving = [b for b in range(1, model.nbody) if model.body_weldid[b] != 0]
    index = {b: k for k, b in enumerate(moving)}
    bodies = []
    for b in moving:
        joints = []
        for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
            jt = int(model.jnt_type[j])
            if jt == int(mujoco.mjtJoint.mjJNT_FREE):
                joints.append({"type": "free"})
            elif jt == int(mujoco.mjtJoint.mjJNT_HINGE):
                joints.append({"type": "hinge", "axis": _r(model.jnt_axis[j]),
                               "pos": _r(model.jnt_pos[j]),
                               "qpos0": float(model.qpos0[model.jnt_qposadr[j]]),
                               "column": columns.get(j, -1)})
            else:
                raise ValueError(f"replay: joint {model.joint(j).name!r} of type {jt}: only "
                                 "free and hinge joints are replayed")
        parent = int(model.body_parentid[b])
        bodies.append({"name": model.body(b).name, "parent": index.get(parent, -1),
                       "parent_pos": _r(data.xpos[parent]) if parent not in index else None,
                       "parent_quat": _r(data.xquat[parent]) if parent not in index else None,
                       "pos": _r(model.body_pos[b]), "quat": _r(model.body_quat[b]),
                       "joints": joints, "geoms": []})
    static = []
    for g in range(model.ngeom):
        kind = GEOM_TYPES.get(int(model.geom_type[g]))
        if kind is None or int(model.geom_group[g]) not in VISIBLE_GROUPS:
            continue
        mat = int(model.geom_matid[g])
        rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
        if rgba[3] <= 0:
            continue
        b = int(model.geom_bodyid[g])
        geom = {"name": model.geom(g).name, "type": kind, "size": _r(model.geom_size[g]),
                "rgba": _r(rgba, 3)}
        if b in index:
            geom.update(pos=_r(model.geom_pos[g]), quat=_r(model.geom_quat[g]))
            bodies[index[b]]["geoms"].append(geom)
        else:
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, data.geom_xmat[g])
            geom.update(pos=_r(data.geom_xpos[g]), quat=_r(quat))
            static.append(geom)
    return {"static": static, "bodies": bodies}


def body_poses(model: mujoco.MjModel, robot: Any, body_pos: np.ndarray, rpy: np.ndarray,
               joint_pos: np.ndarray) -> dict[str, np.ndarray]:
    """World positions (m) of the robot's moving bodies for one pose, by MuJoCo
    (``mj_kinematics``): what the page must show."""
    data = mujoco.MjData(model)
    root = model.joint(robot.sensors.root_joint)
    adr = int(model.jnt_qposadr[root.id])
    data.qpos[adr:adr + 3] = body_pos
    data.qpos[adr + 3:adr + 7] = rpy_to_quat(np.asarray(rpy, float))
    for name, q in zip(robot.joint_names, joint_pos, strict=True):
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = q
    mujoco.mj_kinematics(model, data)
    return {model.body(b).name: data.xpos[b].copy() for b in range(1, model.nbody)
            if model.body_weldid[b] != 0}
