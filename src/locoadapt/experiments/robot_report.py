"""Measured facts of the simulated MORF, next to the real robot's specifications.

Total mass, stretched leg length, servo no-load speed at motor performance 1.0 and 0.7, and
the joint tracking error of one hand-made tripod pattern at 0.3 Hz and 1.6 Hz (the
frequency-dependent error the DIL adapts to). The tests in ``tests/sim/test_servo.py`` and
``tests/robots/test_morf_model.py`` assert on these same functions.

Run: ``python -m locoadapt.experiments.robot_report`` (prints a table, about 5 s).
"""

from __future__ import annotations

import mujoco
import numpy as np

from locoadapt.assembly import assemble
from locoadapt.learn.weights import WeightSet
from locoadapt.robots import get_robot, resolve_robot
from locoadapt.robots.spec import RobotSpec
from locoadapt.sim.scene import build_model
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks import get_task
from locoadapt.tasks.patterns import TripodController

MORF = get_robot("morf")
"""The robot this report measures against the real robot's specifications."""
FT = MORF.joint_types.index("ft")


def foot_positions(model: mujoco.MjModel, qpos_joints: np.ndarray,
                   robot: RobotSpec | None = None) -> np.ndarray:
    """(L, 3) world positions (m) of the foot sites of ``robot`` (None: the default) with
    its joints at ``qpos_joints`` (rad) and the trunk at the model's default pose."""
    robot = resolve_robot(robot)
    d = mujoco.MjData(model)
    adr = [model.jnt_qposadr[model.joint(n).id] for n in robot.joint_names]
    d.qpos[adr] = qpos_joints
    mujoco.mj_kinematics(model, d)
    return np.array([d.site(f"{leg}_foot").xpos.copy() for leg in robot.legs])


def leg_lengths_m(model: mujoco.MjModel, robot: RobotSpec | None = None) -> np.ndarray:
    """(L,) distance (m) from each TC joint to the foot tip's surface, leg stretched (all
    joints 0): foot-site distance plus the foot sphere's radius (from the model)."""
    robot = resolve_robot(robot)
    feet = foot_positions(model, np.zeros(robot.n_joints), robot)
    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)
    tc = np.array([d.xpos[model.body(f"{leg}_coxa").id] for leg in robot.legs])
    radius = np.array([model.geom(f"{leg}_foot").size[0] for leg in robot.legs])
    return np.linalg.norm(feet - tc, axis=1) + radius


def held_simulation(n_sims: int = 2) -> BatchSimulation:
    """MORF held in the air by its weld for the whole run (it is never released)."""
    return BatchSimulation(build_model(MORF.mjcf_path), n_sims, MORF,
                           SimulationConfig(release_time_s=1e9, n_threads=1))


def peak_ft_speed(sim: BatchSimulation, performance: np.ndarray) -> np.ndarray:
    """(n_sims,) peak FT joint speed (rad/s, over the six legs) of a no-load step from
    -2.8 rad to 0.1 rad with motor performance ``performance`` (n_sims,); ``sim`` must be
    held (see :func:`held_simulation`)."""
    cmd = np.tile(MORF.standing_pose_rad, (sim.n_sims, 1))
    cmd[:, FT::3] = -2.8
    sim.reset(joint_pos=cmd)
    sim.set_motor_performance(performance)
    for _ in range(30):
        sim.step(cmd)
    cmd[:, FT::3] = 0.1
    peak = np.zeros(sim.n_sims)
    for _ in range(60):
        obs = sim.step(cmd)
        peak = np.maximum(peak, np.abs(obs.joint_vel[:, FT::3]).max(axis=1))
    return peak


def tripod_tracking_error_rad(frequency_hz: float, seconds: float = 4.0) -> float:
    """Mean over joints and ticks (after the first second) of the raw tracking error
    (:func:`locoadapt.metrics.joint_tracking_error`, rad) of the hand-made tripod pattern
    at ``frequency_hz``, walking on flat ground (released at 0.2 s)."""
    task = get_task("walk", MORF)
    experiment = assemble(task, 1, WeightSet.zeros(robot=MORF),
                          lambda robot, n, base, modules: TripodController(robot, n,
                                                                           frequency_hz),
                          sim=SimulationConfig(release_time_s=0.2, n_threads=1))
    res = experiment.run(np.random.default_rng(0),
                         n_ticks=int(seconds * MORF.control_rate_hz), channels=())
    return float(np.mean(res.recording["tracking_error"][0, 61:]))


def measure() -> dict[str, float]:
    """All the figures, keyed by name with the unit in the key."""
    model = build_model(MORF.mjcf_path)
    sim = held_simulation(2)
    nominal, slow = peak_ft_speed(sim, np.array([1.0, 0.7]))
    return {
        "total_mass_kg": float(np.sum(model.body_mass)),
        "leg_length_m": float(leg_lengths_m(model).mean()),
        "no_load_speed_radps": float(nominal),
        "no_load_speed_0.7_radps": float(slow),
        "speed_ratio_0.7": float(slow / nominal),
        "tracking_error_0.3hz_rad": tripod_tracking_error_rad(0.3),
        "tracking_error_1.6hz_rad": tripod_tracking_error_rad(1.6),
    }


def main() -> None:
    """Print the measured figures next to the real robot's."""
    m = measure()
    spec = {
        "total_mass_kg": f"{MORF.mass_kg} (real MORF)",
        "leg_length_m": "0.25 (real MORF)",
        "no_load_speed_radps": f"{MORF.servo.no_load_speed_radps:.2f} (XM430-W350 at 12 V)",
        "no_load_speed_0.7_radps": f"{0.7 * MORF.servo.no_load_speed_radps:.2f} (0.7 x "
                                   "rated)",
        "speed_ratio_0.7": "0.7",
        "tracking_error_0.3hz_rad": "-",
        "tracking_error_1.6hz_rad": "> 2 x the 0.3 Hz error (test)",
    }
    print(f"{'quantity':<28}{'simulated':>12}   specification")
    for k, v in m.items():
        print(f"{k:<28}{v:>12.4f}   {spec[k]}")


if __name__ == "__main__":
    main()
