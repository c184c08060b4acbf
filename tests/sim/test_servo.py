"""The XM430-W350 servo model: speed saturation along the torque-speed line, stall torque,
motor_performance, and the frequency-dependent tracking error the DIL exploits."""

import numpy as np
import pytest

from locoadapt.robots.morf import MJCF_PATH
from locoadapt.robots.morf import constants as c
from locoadapt.sim.scene import build_model
from locoadapt.sim.servo import ServoSpec
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks.patterns import handmade_tripod_commands

FT = c.JOINTS.index("ft")


@pytest.fixture(scope="module")
def held_sim():
    """Two simulations held in place for the whole test (release never happens)."""
    model = build_model(MJCF_PATH)
    return BatchSimulation(model, 2, SimulationConfig(release_time_s=1e9, n_threads=1))


def peak_ft_speed(sim, performance):
    """Step every FT joint from -2.8 rad to 0.1 rad and return the peak speed (rad/s)."""
    sim.reset()
    sim.qpos[:, sim._qadr[FT::3]] = -2.8
    sim.set_motor_performance(performance)
    cmd = np.tile(c.STANDING_POSE, (sim.n_sims, 1))
    cmd[:, FT::3] = -2.8
    for _ in range(30):
        sim.step(cmd)
    cmd[:, FT::3] = 0.1
    peak = np.zeros(sim.n_sims)
    for _ in range(60):
        obs = sim.step(cmd)
        peak = np.maximum(peak, np.abs(obs.joint_vel[:, FT::3]).max(axis=1))
    return peak


def test_no_load_speed_saturates_at_rated_speed(held_sim):
    peak = peak_ft_speed(held_sim, np.ones(2))
    assert np.all(peak == pytest.approx(c.no_load_speed_radps, rel=0.10))
    assert np.all(peak <= c.no_load_speed_radps * 1.0001)


def test_motor_performance_scales_peak_speed(held_sim):
    nominal = peak_ft_speed(held_sim, np.ones(2))
    slow = peak_ft_speed(held_sim, np.array([0.7, 1.0]))
    assert slow[0] / nominal[0] == pytest.approx(0.7, rel=0.10)
    assert slow[1] == pytest.approx(nominal[1], rel=1e-9)  # per simulation


def test_motor_performance_changes_mid_rollout(held_sim):
    """Setting the factor between ticks takes effect without rebuilding the model."""
    sim = held_sim
    sim.reset()
    sim.set_motor_performance(0.5)
    assert np.allclose(sim.batch.expanded("dof_damping")[:, sim._vadr],
                       ServoSpec().damping_for(0.5))


def test_standing_torques_below_stall():
    model = build_model(MJCF_PATH)
    sim = BatchSimulation(model, 1, SimulationConfig(release_time_s=0.5, n_threads=1))
    cmd = np.tile(c.STANDING_POSE, (1, 1))
    worst = 0.0
    for k in range(180):
        obs = sim.step(cmd)
        if k > 60:
            worst = max(worst, float(np.abs(obs.joint_torque).max()))
    assert 0.05 < worst < c.stall_torque_nm
    assert obs.body_pos[0, 2] > 0.08  # still standing


def tracking_error(frequency_hz, seconds=4.0):
    model = build_model(MJCF_PATH)
    sim = BatchSimulation(model, 1, SimulationConfig(release_time_s=0.2, n_threads=1))
    errs = []
    for k in range(int(seconds * 60)):
        cmd = handmade_tripod_commands(k / 60, frequency_hz, 1)
        obs = sim.step(cmd)
        if k > 60:
            errs.append(np.abs(sim.ctrl[0, sim._act] - obs.joint_pos[0]).mean())
    return float(np.mean(errs))


def test_fast_pattern_tracked_worse():
    """The same pattern at 1.6 Hz is tracked visibly worse than at 0.3 Hz."""
    slow, fast = tracking_error(0.3), tracking_error(1.6)
    assert fast > 2.0 * slow
    assert fast > 0.03   # rad, mean over joints
