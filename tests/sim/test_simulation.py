"""The batched 60 Hz loop: timing, delay, determinism, instability isolation, walking."""

import numpy as np
import pytest

from locoadapt.robots.morf import MJCF_PATH, MORF
from locoadapt.robots.morf import constants as c
from locoadapt.sim.scene import build_model
from locoadapt.sim.simulation import BatchSimulation, SimulationConfig
from locoadapt.tasks.patterns import handmade_tripod_commands


@pytest.fixture(scope="module")
def model():
    return build_model(MJCF_PATH)


def test_config_validation(model):
    # the robot's timestep (1/960 s, 16 substeps a 60 Hz tick) and an override
    assert BatchSimulation(model, 1, MORF).timing.substeps == \
        round(1 / (MORF.control_rate_hz * MORF.physics_timestep_s))
    assert BatchSimulation(model, 1, MORF, SimulationConfig(physics_timestep_s=1 / 480)
                           ).timing.substeps == 8
    with pytest.raises(ValueError, match="divide"):
        BatchSimulation(model, 1, MORF, SimulationConfig(physics_timestep_s=1 / 500))
    with pytest.raises(ValueError):
        SimulationConfig(command_delay_steps=-1)


def test_command_delay(model):
    sim = BatchSimulation(model, 1, MORF, SimulationConfig(command_delay_steps=2, n_threads=1))
    cmds = [c.STANDING_POSE + 0.01 * k for k in range(1, 6)]
    applied = []
    for cmd in cmds:
        applied.append(sim.step(cmd[None]).applied_command[0])
    # the command of tick k reaches the servos at tick k + 2
    assert np.allclose(applied[2], cmds[0])
    assert np.allclose(applied[4], cmds[2])
    assert np.allclose(applied[0], c.STANDING_POSE)


def run(model, n, threads, seconds=2.0):
    sim = BatchSimulation(model, n, MORF, SimulationConfig(n_threads=threads, release_time_s=0.5))
    for k in range(int(seconds * 60)):
        obs = sim.step(handmade_tripod_commands(MORF, k / 60, 0.5, n))
    return obs


def test_deterministic_and_thread_count_independent(model):
    a, b, c2 = run(model, 3, 1), run(model, 3, 1), run(model, 3, 2)
    assert np.array_equal(a.body_pos, b.body_pos)
    assert np.array_equal(a.body_pos, c2.body_pos)
    assert np.array_equal(a.body_pos[0], a.body_pos[2])   # same scene, same commands


def test_held_until_release(model):
    sim = BatchSimulation(model, 1, MORF, SimulationConfig(release_time_s=1.0, n_threads=1))
    start = sim.observe().body_pos.copy()
    for k in range(59):
        obs = sim.step(handmade_tripod_commands(MORF, k / 60, 1.0, 1))
    assert np.allclose(obs.body_pos, start, atol=5e-3)
    assert not sim.released
    for k in range(59, 180):
        obs = sim.step(handmade_tripod_commands(MORF, k / 60, 1.0, 1))
    assert sim.released


def test_unstable_simulation_is_isolated(model):
    sim = BatchSimulation(model, 3, MORF, SimulationConfig(n_threads=1))
    cmd = np.tile(c.STANDING_POSE, (3, 1))
    sim.step(cmd)
    sim.qvel[1, :] = 1e9          # blow simulation 1 up
    for _ in range(5):
        obs = sim.step(cmd)
    assert sim.unstable.tolist() == [False, True, False]
    assert np.all(np.isfinite(obs.body_pos[[0, 2]]))
    frozen = obs.body_pos[1].copy()
    obs = sim.step(cmd)
    assert np.array_equal(obs.body_pos[1], frozen)  # no longer stepped


def test_sensors_shapes_and_flat_ground_values(model):
    sim = BatchSimulation(model, 2, MORF, SimulationConfig(n_threads=1, release_time_s=0.2))
    for _k in range(40):
        obs = sim.step(np.tile(c.STANDING_POSE, (2, 1)))
    assert obs.joint_pos.shape == (2, 18) and obs.joint_torque.shape == (2, 18)
    assert obs.foot_contact.shape == (2, 6) and obs.foot_contact.all()
    assert np.allclose(obs.roll, 0, atol=0.02) and np.allclose(obs.pitch, 0, atol=0.02)
    assert np.all(obs.range_m > c.obstacle_threshold_m) and not obs.obstacle.any()
    assert np.allclose(obs.joint_pos, c.STANDING_POSE, atol=0.05)


def test_handmade_tripod_walks_forward(model):
    """A hand-made tripod pattern at 0.3 Hz (no learning) walks MORF forward, upright."""
    sim = BatchSimulation(model, 1, MORF, SimulationConfig(n_threads=1))
    heights, rolls = [], []
    for k in range(int(7 * 60)):
        obs = sim.step(handmade_tripod_commands(MORF, k / 60, 0.3, 1))
        heights.append(obs.body_pos[0, 2])
        rolls.append(abs(obs.roll[0]))
    assert obs.body_pos[0, 0] > 0.2          # m forward in 6 s after release
    assert abs(obs.body_pos[0, 1]) < 0.1     # roughly straight
    assert min(heights) > 0.07 and max(rolls) < 0.2   # did not fall
    assert not sim.unstable.any()
