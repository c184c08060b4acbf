"""Energy balance of the one DC-motor model (issue 16, item 3): the electrical energy the
servos draw equals the mechanical work they do plus copper, gear and friction losses,
the regeneration no supply takes back, and standby, within 1%. On one servo the
mechanical work is measured by the physics (MuJoCo's energy change plus the friction's
dissipation), the electrical side from the motor's own equations (PWM from the P law,
I = (u V - Ke omega) / R); on a walking robot the recorded electrical power is checked
against the servo spec, the trial's variation draw and the motor performance."""

from dataclasses import fields, replace

import mujoco
import numpy as np
import pytest

from locoadapt import metrics
from locoadapt.experiments.evaluate import rollouts
from locoadapt.learn.weights import load_shipped
from locoadapt.robots.morf import MORF
from locoadapt.sim.randomize import DEFAULT_VARIATION
from locoadapt.sim.scene import servo_bench_model
from locoadapt.tasks import get_task
from locoadapt.tasks.base import Task


class _SlowedFrom2s(Task):
    """The walk task, the second simulation's motors at 0.7 from 2 s on."""

    def before_tick(self, episode, sim, obs) -> None:
        if sim.time_s >= 2.0:
            sim.set_motor_performance(np.array([1.0, 0.7]))


def _bench_energies(model: mujoco.MjModel, seconds: float = 3.0) -> dict[str, float]:
    """Drive the bench servo (lift the arm, a 1 Hz swing, lower it) step by step and
    integrate every energy (J). Powers use the step's mean speed, which is what MuJoCo's
    semi-implicit step moves the joint with."""
    s = MORF.servo
    v_s, r, kt, ke = (s.supply_voltage_v, s.winding_resistance_ohm, s.torque_constant_nm_per_a,
                      s.back_emf_constant_vs_per_rad)
    d = mujoco.MjData(model)
    h = model.opt.timestep
    mujoco.mj_forward(model, d)
    e0 = float(d.energy.sum())
    acc = dict.fromkeys(("electrical", "mechanical", "copper", "gear", "unrecovered",
                         "friction", "torque_gap"), 0.0)
    for k in range(round(seconds / h)):
        t = k * h
        d.ctrl[0] = 1.2 if t < 1.0 else (0.6 + 0.8 * np.sin(2 * np.pi * t) if t < 2.0 else -0.3)
        u = np.clip((d.ctrl[0] - d.qpos[0]) / s.full_pwm_error_rad, -1.0, 1.0)   # P law
        v0 = float(d.qvel[0])
        mujoco.mj_step(model, d)
        force = float(d.actuator_force[0])
        omega = 0.5 * (v0 + float(d.qvel[0]))
        current = (u * v_s - ke * omega) / r                   # the motor's electrics
        tau = force - float(model.dof_damping[0]) * omega      # what MuJoCo applied
        supply = u * v_s * current
        acc["electrical"] += max(supply, 0.0) * h
        acc["unrecovered"] += max(-supply, 0.0) * h
        acc["copper"] += current**2 * r * h
        acc["gear"] += (ke - kt) * current * omega * h
        acc["mechanical"] += tau * omega * h
        acc["friction"] += -float(d.qfrc_constraint[0]) * omega * h
        acc["torque_gap"] = max(acc["torque_gap"], abs(tau - kt * current))
    acc["energy_change"] = float(d.energy.sum()) - e0
    return acc


def _bench(damping_factor: float = 1.0) -> mujoco.MjModel:
    model = servo_bench_model(MORF.servo, timestep_s=1e-4)
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    model.dof_damping[0] *= damping_factor
    return model


def test_one_servo_energy_balance():
    """electrical = (energy change + friction) + copper + gear + unrecovered, to 1%, with
    the mechanical work taken from the physics, not from the motor model."""
    e = _bench_energies(_bench())
    physics_work = e["energy_change"] + e["friction"]
    assert e["mechanical"] == pytest.approx(physics_work, rel=0.01, abs=1e-4)
    losses = e["copper"] + e["gear"] + e["unrecovered"]
    assert e["electrical"] == pytest.approx(physics_work + losses, rel=0.01)
    # every term does work in this drive: a balance of zeros would prove nothing
    for name in ("mechanical", "copper", "gear", "unrecovered", "friction"):
        assert e[name] > 0.005 * e["electrical"], name
    assert e["torque_gap"] < 1e-9          # MuJoCo's torque is Kt I: the same motor


def test_energy_balance_fails_for_an_actuator_off_the_motor_model():
    """With the joint damping 10% off Kt Ke / R the physics' work no longer matches
    the motor's electrics: the balance above is a real check."""
    e = _bench_energies(_bench(damping_factor=1.1))
    physics_work = e["energy_change"] + e["friction"]
    losses = e["copper"] + e["gear"] + e["unrecovered"]
    assert abs(e["electrical"] / (physics_work + losses) - 1) > 0.01


def test_walking_robot_energy_balance_and_cot_with_and_without_standby():
    """Two varied MORFs walk 3 s (one with its motors slowed to 0.7 from 2 s): the
    recorded electrical energy equals mechanical work + copper + gear + unrecovered +
    standby within 1%, with current and back-EMF predicted from the servo spec, the
    trial's strength / speed draw and the motor performance (the simulation's own readouts
    must agree with them); CoT without standby is below CoT with it by standby / (m g v)."""
    walk = replace(get_task("walk", MORF), duration_s=3.0, variation=DEFAULT_VARIATION)
    task = _SlowedFrom2s(**{f.name: getattr(walk, f.name) for f in fields(walk)})
    res = rollouts(task, load_shipped(), 2, seed=5, enabled=(), threads=1, frequency_hz=1.0)
    rec = res.episode.recording
    draw = res.episode.variation
    s = MORF.servo
    tau, omega = rec["joint_torque"], rec["joint_vel"]
    kt = s.torque_constant_nm_per_a * draw.servo_strength[:, None, :]
    perf = np.where(rec["time_s"] > 2.0 + 1e-9, np.array([1.0, 0.7])[:, None], 1.0)
    ke = s.back_emf_constant_vs_per_rad / draw.servo_speed[:, None, :] / perf[..., None]
    current = tau / kt
    # the MJCF writes the actuator with 6 significant digits: agreement to 1e-5
    np.testing.assert_allclose(rec["motor_current_a"], current, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(rec["motor_back_emf_v"], ke * omega, rtol=1e-5, atol=1e-9)
    dt = MORF.control_period_s
    terms = metrics.power_terms(tau, omega, s.motor_model, current, ke * omega)
    e = {k: v.sum(axis=1) * dt for k, v in terms.items()}
    gear_w = np.sum((ke - kt) * current * omega, axis=-1)
    gear = gear_w.sum(axis=1) * dt
    balance = e["mechanical_w"] + e["copper_w"] + gear + e["unrecovered_w"] + e["standby_w"]
    electrical = rec["electrical_power_w"].sum(axis=1) * dt
    np.testing.assert_allclose(electrical, balance, rtol=0.01)
    # every term does work: a balance of zeros would prove nothing (the gear term is signed:
    # a back-driven joint returns (Ke - Kt) I omega < 0, so its size is what counts)
    assert np.all(e["copper_w"] > 0.05 * electrical)
    assert np.all(np.abs(gear_w).sum(axis=1) * dt > 0.01 * electrical)
    m = res.metrics
    standby = s.motor_model.standby_power_w(MORF.n_joints)
    np.testing.assert_allclose(m["mean_electrical_power_w"] - m["mean_motor_power_w"], standby)
    v = m["speed_mps"]
    np.testing.assert_allclose(
        m["cost_of_transport_electrical"] - m["cost_of_transport_electrical_no_standby"],
        standby / (MORF.mass_kg * metrics.GRAVITY_MPS2 * v))
