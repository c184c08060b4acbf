"""The MORF MJCF: mass, leg length, sign conventions, generator in sync."""

import mujoco
import numpy as np
import pytest

from locoadapt.experiments.robot_report import foot_positions, leg_lengths_m
from locoadapt.robots.morf import MJCF_PATH, MORF, generate
from locoadapt.robots.morf import constants as c


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(MJCF_PATH))


def test_generated_file_in_sync():
    assert MJCF_PATH.read_text() == generate.morf_xml()


def test_total_mass_matches_real_robot(model):
    total = float(np.sum(model.body_mass))
    assert total == pytest.approx(c.total_mass_kg, rel=0.02)


def test_leg_length_stretched(model):
    """TC axis to foot tip with every joint at 0 (stretched leg): 0.25 m +- 5%."""
    lengths = leg_lengths_m(model)
    assert lengths.shape == (len(c.LEGS),)
    assert np.all(lengths == pytest.approx(0.25, rel=0.05))


def test_body_dimensions(model):
    half = model.geom("base").size
    assert 2 * half[0] == pytest.approx(0.40, abs=0.01)
    feet = foot_positions(model, c.STANDING_POSE)
    assert feet[:, 0].max() - feet[:, 0].min() > 0.25   # front to hind foot


@pytest.mark.parametrize("joint,axis,sign", [("tc", 0, 1.0), ("cf", 2, 1.0)])
def test_sign_conventions(model, joint, axis, sign):
    """+TC moves every foot forward (+x); +CF lifts every foot (+z)."""
    base = foot_positions(model, c.STANDING_POSE)
    q = c.STANDING_POSE.copy()
    q[c.JOINTS.index(joint)::c.N_JOINT_TYPES] += 0.2
    moved = foot_positions(model, q)
    assert np.all(sign * (moved[:, axis] - base[:, axis]) > 0.01)


def test_ft_positive_raises_tibia(model):
    """+FT rotates the tibia up: from the standing pose every foot rises and moves out."""
    base = foot_positions(model, c.STANDING_POSE)
    q = c.STANDING_POSE.copy()
    q[2::3] += 0.3
    moved = foot_positions(model, q)
    assert np.all(moved[:, 2] > base[:, 2] + 0.01)
    assert np.all(np.abs(moved[:, 1]) > np.abs(base[:, 1]))


def test_standing_pose_feet_on_ground(model):
    """At the standing pose and the initial height the foot spheres just touch z=0."""
    feet = foot_positions(model, c.STANDING_POSE)
    assert np.allclose(feet[:, 2] - c.foot_radius_m, 0.0, atol=0.004)


def test_actuators_are_the_servo_specs_dc_motor(model):
    """Every joint's MuJoCo servo comes from the one DC-motor model: kp = (Kt V / R) / the
    full-PWM error, force bound Kt V / R (4.1 N m), damping Kt Ke / R (the torque-speed
    line's slope, 4.1 / 4.8 N m s / rad), to the MJCF's 6 significant digits."""
    s = MORF.servo
    assert s.stall_torque_nm == pytest.approx(4.1) and s.no_load_speed_radps == pytest.approx(4.8)
    assert s.gear_efficiency == pytest.approx(1.783 / 2.5, rel=1e-3)
    a = s.actuator()
    for name in MORF.joint_names:
        act, dof = model.actuator(name), model.jnt_dofadr[model.joint(name).id]
        assert act.gainprm[0] == pytest.approx(a["kp"], rel=1e-5)
        assert act.forcerange[1] == pytest.approx(a["forcerange"], rel=1e-5)
        assert model.dof_damping[dof] == pytest.approx(a["damping"], rel=1e-5)
        assert model.dof_frictionloss[dof] == pytest.approx(a["frictionloss"])
