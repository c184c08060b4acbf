"""``locoadapt robots``: the registered robots, one row each."""

from __future__ import annotations

from locoadapt.robots import get_robot, robot_names
from locoadapt.robots.spec import RobotSpec


def shipped_tasks(robot: RobotSpec) -> tuple[str, ...]:
    """Names of the tasks whose learned weights the robot ships (``TASK.json`` beside
    ``combined.json`` in its weights folder)."""
    folder = robot.weights_dir
    if folder is None or not (folder / "combined.json").is_file():
        return ()
    return tuple(sorted(p.stem for p in folder.glob("*.json")
                        if p.stem != "combined" and not p.stem.endswith("_config")))


def robot_row(robot: RobotSpec) -> dict[str, str]:
    """One robot's row: legs and joints, servos, mass, gait, physics, shipped weights."""
    groups = {+1.0: [], -1.0: []}
    for leg, phase in zip(robot.legs, robot.leg_phase, strict=True):
        groups[float(phase)].append(leg)
    return {
        "robot": robot.name,
        "legs x joints": f"{robot.n_legs} x {robot.n_joint_types} "
                         f"({', '.join(robot.joint_types)})",
        "servos": f"{robot.n_joints} (stall {robot.servo.stall_torque_nm:.3g} N m, no-load "
                  f"{robot.servo.no_load_speed_radps:.3g} rad/s)",
        "mass_kg": f"{robot.mass_kg:g}",
        "gait": f"{'+'.join(groups[1.0])} / {'+'.join(groups[-1.0])}",
        "physics": f"1/{1.0 / robot.physics_timestep_s:.0f} s, {robot.control_rate_hz:g} Hz "
                   "control",
        "shipped weights": ", ".join(shipped_tasks(robot)) or "none",
        "description": robot.description,
    }


def robots_table() -> str:
    """The registered robots as a Markdown table."""
    rows = [robot_row(get_robot(n)) for n in robot_names()]
    keys = list(rows[0])
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(r[k] for k in keys) + " |" for r in rows]
    return "\n".join(lines)
