"""The quadruped's MJCF and spec: generator in sync, the shared servo, MORF's sign
conventions, its mass and pose, and it stands and trots on flat ground."""

import mujoco
import numpy as np
import pytest

from locoadapt.experiments.delay import DelayConfig, measure
from locoadapt.experiments.robot_report import foot_positions
from locoadapt.robots.morf import MORF
from locoadapt.robots.quadruped import MJCF_PATH, QUADRUPED, QUADRUPED_DIL, generate
from locoadapt.robots.quadruped import constants as c
from locoadapt.robots.servos import XM430_W350
from locoadapt.sim.scene import build_model
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks.patterns import handmade_tripod_commands

ROBOTS = pytest.mark.parametrize("robot", [MORF, QUADRUPED], ids=lambda r: r.name)


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(MJCF_PATH))


def test_generated_file_in_sync():
    assert MJCF_PATH.read_text() == generate.quadruped_xml()


def test_spec():
    assert QUADRUPED.name == "quadruped" and QUADRUPED.mjcf_path == MJCF_PATH
    assert QUADRUPED.legs == ("lf", "lh", "rf", "rh") and QUADRUPED.n_joints == 12
    assert QUADRUPED.leg_phase.tolist() == [1, -1, -1, 1]          # trot: diagonal pairs
    assert QUADRUPED.front_legs.tolist() == [True, False, True, False]
    assert QUADRUPED.leg_side.tolist() == [1, 1, -1, -1]
    assert QUADRUPED.dil is QUADRUPED_DIL
    assert (QUADRUPED_DIL.error_reduction, QUADRUPED_DIL.error_gain) == \
        (MORF.dil.error_reduction, MORF.dil.error_gain)
    assert QUADRUPED.physics_timestep_s == pytest.approx(1 / 960)
    assert QUADRUPED.control_rate_hz == 60 and QUADRUPED.command_delay_steps == 1


def test_total_mass_matches_constant(model):
    assert model.nbody - 1 == 1 + 3 * 4                          # base + 4 x 3 segments
    assert float(np.sum(model.body_mass)) == pytest.approx(c.total_mass_kg, rel=0.01)
    assert QUADRUPED.mass_kg == c.total_mass_kg


@ROBOTS
def test_actuators_are_the_xm430(robot):
    """Both robots' joints are the one XM430-W350 of ``robots/servos.py``: kp = stall
    torque / full-PWM error, force bound 4.1 N m, damping 4.1 / 4.8 N m s / rad."""
    m = mujoco.MjModel.from_xml_path(str(robot.mjcf_path))
    assert m.nu == robot.n_joints
    assert robot.servo == XM430_W350.spec()
    assert robot.servo.stall_torque_nm == pytest.approx(4.1)
    assert robot.servo.no_load_speed_radps == pytest.approx(4.8)
    a = robot.servo.actuator()
    for name in robot.joint_names:
        act, dof = m.actuator(name), m.jnt_dofadr[m.joint(name).id]
        assert act.gainprm[0] == pytest.approx(a["kp"], rel=1e-5)
        assert act.forcerange[1] == pytest.approx(a["forcerange"], rel=1e-5)
        assert m.dof_damping[dof] == pytest.approx(a["damping"], rel=1e-5)
        assert m.dof_armature[dof] == pytest.approx(a["armature"])
        assert m.dof_frictionloss[dof] == pytest.approx(a["frictionloss"])


@ROBOTS
@pytest.mark.parametrize("joint,axis,delta", [("tc", 0, 0.2), ("cf", 2, 0.2), ("ft", 2, 0.3)])
def test_sign_conventions(robot, joint, axis, delta):
    """+TC moves every foot forward (+x); +CF and +FT lift every foot (+z); +FT also moves
    it out (the tibia rotates up from its folded standing angle)."""
    m = mujoco.MjModel.from_xml_path(str(robot.mjcf_path))
    base = foot_positions(m, robot.standing_pose_rad, robot)
    q = robot.standing_pose_rad.copy()
    q[robot.joint_types.index(joint)::robot.n_joint_types] += delta
    moved = foot_positions(m, q, robot)
    assert np.all(moved[:, axis] - base[:, axis] > 0.01)
    if joint == "ft":
        assert np.all(np.abs(moved[:, 1]) > np.abs(base[:, 1]))


def test_leg_length_and_standing_pose(model):
    """MORF's 0.25 m legs; at the standing pose and the initial height the feet just touch
    z = 0, 0.42 m apart across and 0.26 m front to hind."""
    feet0 = foot_positions(model, np.zeros(12), QUADRUPED)
    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)
    tc = np.array([d.xpos[model.body(f"{leg}_coxa").id] for leg in QUADRUPED.legs])
    assert np.linalg.norm(feet0 - tc, axis=1) + c.foot_radius_m == pytest.approx(0.25, rel=0.01)
    feet = foot_positions(model, QUADRUPED.standing_pose_rad, QUADRUPED)
    assert np.allclose(feet[:, 2] - c.foot_radius_m, 0.0, atol=0.002)
    assert np.ptp(feet[:, 1]) == pytest.approx(c.stance_width_m, abs=1e-6)
    assert np.ptp(feet[:, 0]) == pytest.approx(0.26, abs=1e-6)


def test_dils_delay_is_the_measured_delay():
    r = measure(QUADRUPED, DelayConfig(frequencies_hz=(0.3, 1.0, 1.6), periods=2))
    assert r["system_delay_ticks"] == c.system_delay_ticks == QUADRUPED_DIL.delay_steps


@pytest.fixture(scope="module")
def scene():
    return build_model(MJCF_PATH)


def test_stands_after_release(scene):
    """Released at 1 s, at the standing pose: on its four feet, level, at about the standing
    height (0.110 m measured) 1.5 s later."""
    sim = BatchSimulation(scene, 1, QUADRUPED, SimulationConfig(n_threads=1))
    for _ in range(int(2.5 * 60)):
        obs = sim.step(QUADRUPED.standing_pose_rad[None])
    assert sim.released and not sim.unstable.any()
    assert obs.foot_contact.all()
    assert abs(obs.roll[0]) < 0.01 and abs(obs.pitch[0]) < 0.01
    assert obs.body_pos[0, 2] == pytest.approx(c.standing_height_m, abs=0.005)
    assert np.allclose(obs.joint_pos, QUADRUPED.standing_pose_rad, atol=0.05)
    assert obs.range_m[0] == pytest.approx(QUADRUPED.flat_ground_range_m, abs=0.01)
    assert not obs.obstacle.any()


def test_handmade_trot_walks_forward(scene):
    """The hand-made pattern with the trot's leg phases at 0.5 Hz walks the quadruped
    forward without tipping over: 0.55 m in the 6 s after the release, max |roll| 0.11
    and max |pitch| 0.19 rad, the body never below 0.103 m (measured)."""
    sim = BatchSimulation(scene, 1, QUADRUPED, SimulationConfig(n_threads=1))
    base = scene.geom("base").id
    start, heights, tilt, base_contacts = None, [], [], 0
    for k in range(int((QUADRUPED.release_time_s + 6.0) * 60)):
        obs = sim.step(handmade_tripod_commands(QUADRUPED, k / 60, 0.5, 1))
        if not sim.released:
            continue
        start = obs.body_pos[0].copy() if start is None else start
        heights.append(obs.body_pos[0, 2])
        tilt.append((abs(obs.roll[0]), abs(obs.pitch[0])))
        d = sim.get_data(0)
        base_contacts += int(np.any(np.isin(base, [d.contact.geom1[:d.ncon],
                                                   d.contact.geom2[:d.ncon]])))
    moved = obs.body_pos[0] - start
    roll, pitch = np.max(tilt, axis=0)
    assert moved[0] > 0.35                      # m forward (0.55 m measured)
    assert abs(moved[1]) < 0.1                  # roughly straight
    assert roll < 0.2 and pitch < 0.3           # rocks about the diagonal, does not tip
    assert min(heights) > 0.08 and base_contacts == 0   # the body never drags
    assert not sim.unstable.any()
