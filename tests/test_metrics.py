"""Tests for locoadapt.metrics on synthetic trajectories with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from locoadapt import metrics as M
from locoadapt.angles import wrap_angle

DT = 1.0 / 60.0


def _line(speed: float, heading: float, seconds: float) -> np.ndarray:
    t = np.arange(round(seconds / DT) + 1) * DT
    return np.stack([speed * t * np.cos(heading), speed * t * np.sin(heading)], axis=-1)


def test_distance_straight_line():
    # 0.07 m/s for 6 s along 30 deg; second sim walks the other way.
    h = math.radians(30)
    pos = np.stack([_line(0.07, h, 6.0), _line(0.07, h + math.pi, 6.0)])
    pos_copy = pos.copy()
    u = np.array([math.cos(h), math.sin(h)])
    np.testing.assert_allclose(M.distance(pos, u), [0.42, -0.42], atol=1e-12)
    np.testing.assert_allclose(M.distance(pos, 2 * u), [0.42, -0.42], atol=1e-12)
    np.testing.assert_allclose(M.distance(pos, h), [0.42, -0.42], atol=1e-12)
    np.testing.assert_allclose(
        M.distance(pos, heading_rad=[h, h + math.pi]), [0.42, 0.42], atol=1e-12
    )
    np.testing.assert_allclose(M.distance(pos, np.stack([u, -u])), [0.42, 0.42], atol=1e-12)
    # perpendicular direction: zero
    np.testing.assert_allclose(M.distance(pos, h + math.pi / 2), [0, 0], atol=1e-12)
    np.testing.assert_array_equal(pos, pos_copy)


def test_distance_errors():
    pos = np.zeros((2, 5, 2))
    with pytest.raises(ValueError, match="exactly one"):
        M.distance(pos)
    with pytest.raises(ValueError, match="non-zero"):
        M.distance(pos, np.zeros(2))
    with pytest.raises(ValueError, match="direction"):
        M.distance(pos, np.ones(3))
    with pytest.raises(ValueError, match="position_xy"):
        M.distance(np.zeros((2, 5, 3)), 0.0)


def test_instability_counts_fluctuations_not_trends():
    """gamma sums the variances (deg^2, cm^2) of the fluctuations faster than half the gait
    frequency: a 1 deg sine wobble at twice the 0.3 Hz stride frequency counts 0.5 deg^2,
    a slow turn or a step up counts (almost) nothing, and a violent wobble hits the cap."""
    t = np.arange(600) * DT  # 10 s
    wobble = np.deg2rad(1.0) * np.sin(2 * np.pi * 0.6 * t)[None]
    zero = np.zeros_like(wobble)
    height = np.full_like(wobble, 0.1)
    g = M.instability(wobble, zero, zero, height, 60.0, 0.3)
    assert g[0] == pytest.approx(0.5, rel=0.1)
    assert M.instability(zero, wobble, zero, height, 60.0, 0.3)[0] == pytest.approx(g[0])
    turn = (np.deg2rad(60.0) * t / t[-1])[None]                  # a 60 deg turn over 10 s
    step = 0.1 + 0.04 / (1 + np.exp(-(t - 5.0) / 1.0))[None]    # up 4 cm over about 4 s
    assert M.instability(zero, zero, turn, step, 60.0, 0.3)[0] < 0.05
    bob = 0.1 + 0.01 * np.sin(2 * np.pi * 0.6 * t)[None]          # 1 cm bobbing: 0.5 cm^2
    assert M.instability(zero, zero, zero, bob, 60.0, 0.3)[0] == pytest.approx(0.5, rel=0.1)
    assert M.instability(10 * wobble, zero, zero, height, 60.0, 0.3)[0] == 8.0   # the cap
    assert M.instability(10 * wobble, zero, zero, height, 60.0, 0.3, cap=3.0)[0] == 3.0
    # pan: a yaw wobble counts like the others, and not at all with pan=False
    assert M.instability(zero, zero, wobble, height, 60.0, 0.3)[0] == pytest.approx(g[0])
    assert M.instability(zero, zero, wobble, height, 60.0, 0.3, pan=False)[0] < 1e-12
    assert M.instability(wobble, zero, wobble, height, 60.0, 0.3, pan=False)[0] == \
        pytest.approx(g[0])


def test_ground_height_under_boxes():
    from locoadapt.sim.scene import Box, ground_height

    plate = Box("p", (1.0, 0.0, 0.02), (0.5, 0.5, 0.02))
    rotated = Box("r", (3.0, 0.0, 0.05), (1.0, 0.1, 0.05), yaw_rad=np.pi / 2)
    xy = np.array([[0.0, 0.0], [1.2, 0.3], [3.0, 0.9], [3.0 + 0.5, 0.0]])
    np.testing.assert_allclose(ground_height((plate, rotated), xy), [0.0, 0.04, 0.1, 0.0])


def test_height_error():
    h = np.array([[0.10, 0.12, 0.14], [0.2, 0.2, 0.2]])
    np.testing.assert_allclose(M.height_error(h, 0.15), [0.03, 0.05], atol=1e-12)
    np.testing.assert_allclose(M.height_error(h, [0.12, 0.2]), [0.0, 0.0], atol=1e-12)


def test_slippage_quarter_of_contact_time():
    T, L = 400, 6
    contact = np.zeros((1, T, L), dtype=bool)
    speed = np.zeros((1, T, L))
    contact[0, :200, 0] = True  # leg 0 in contact half the time
    speed[0, :50, 0] = 0.1  # and slips in 50 of its 200 contact samples
    speed[0, 200:, 0] = 1.0  # fast in the air: not slippage
    contact[0, :, 1] = True
    speed[0, :40, 1] = 0.1  # leg 1: 10%
    speed[0, 40:80, 1] = 0.025  # at the threshold: not slipping (strictly greater)
    speed[0, :, 2] = 5.0  # leg 2 never in contact: 0
    np.testing.assert_allclose(M.slippage(speed, contact), [0.25])
    np.testing.assert_allclose(M.slippage(speed, contact, threshold_mps=0.5), [0.0])
    full = np.ones((2, 10, 6), dtype=bool)
    assert np.all(M.slippage(np.ones((2, 10, 6)), full) == 1.0)
    assert np.all(M.slippage(np.ones((2, 10, 6)), ~full) == 0.0)
    with pytest.raises(ValueError, match="bool"):
        M.slippage(speed, contact.astype(float))


def test_heading_error_wraps_across_pi():
    yaw = np.array([[np.pi - 0.1, -np.pi + 0.1], [0.2, 0.2]])
    # target +pi: errors 0.1 and 0.1 (not 2 pi - 0.1)
    np.testing.assert_allclose(M.heading_error(yaw, np.pi), [0.1, abs(wrap_angle(0.2 - np.pi))])
    np.testing.assert_allclose(M.heading_error(yaw, [np.pi, 0.0]), [0.1, 0.2])
    np.testing.assert_allclose(M.heading_error(yaw, np.full((2, 2), 0.2))[1], 0.0)
    # facing away: pi
    np.testing.assert_allclose(M.heading_error(np.zeros((1, 3)), np.pi), [np.pi])
    assert wrap_angle(np.pi) == np.pi and wrap_angle(-np.pi) == np.pi
    with pytest.raises(ValueError, match="target_yaw"):
        M.heading_error(yaw, np.zeros((2, 3)))


def test_cost_of_transport_known_value():
    n, T, J = 3, 100, 18
    tau = np.full((n, T, J), 0.5)
    omega = np.full((n, T, J), -2.0)
    omega[:, ::2] = 2.0  # sign flips: |tau * omega| is still 1 W per joint
    power = M.mechanical_power(tau, omega)
    np.testing.assert_allclose(power, 18.0)
    # P = 18 W; v = 0.1 m/s: CoT = 18 / (4.2 * 9.82 * 0.1)
    cot = M.cost_of_transport(power, np.array([0.1, 0.0, -0.1]), mass_kg=4.2)
    assert cot[0] == pytest.approx(18 / (4.2 * 9.82 * 0.1), rel=1e-12)
    assert np.isnan(cot[1]) and np.isnan(cot[2])      # no forward motion: no CoT
    assert M.cost_of_transport(power, 0.2, mass_kg=1.0, gravity_mps2=10.0)[0] == (
        pytest.approx(9.0)
    )
    with pytest.raises(ValueError, match="mass_kg"):
        M.cost_of_transport(power, 0.1, mass_kg=0.0)


def test_tracking_error_and_mean_abs():
    c = np.zeros((2, 4, 3))
    m = np.zeros((2, 4, 3))
    m[0] = 0.1
    m[1, :, 0] = -0.3  # one joint of three off by 0.3
    per_tick = M.joint_tracking_error(c, m)
    assert per_tick.shape == (2, 4)
    np.testing.assert_allclose(per_tick, 0.1)
    x = np.array([[-0.2, 0.2, -0.2, 0.2], [0.0, 0.0, 0.0, 0.4]])
    np.testing.assert_allclose(M.mean_abs(x), [0.2, 0.1])
    with pytest.raises(ValueError, match="measured"):
        M.joint_tracking_error(c, m[:, :3])


MOTOR = M.MotorModel(resistance_ohm=5.2, torque_constant_nm_per_a=1.8,
                     back_emf_constant_vs_per_rad=2.5, supply_voltage_v=12.0,
                     standby_current_a=0.04)


def test_electrical_power_counts_holding_torque():
    """Holding 1 N m still costs I^2 R (the paper's |tau omega| says 0); moving adds
    (Ke / Kt) tau omega, the mechanical power plus the gear loss; a driven joint
    regenerates nothing; every servo draws its standby current."""
    tau = np.array([[1.0, 0.0], [1.0, 0.0], [-1.0, 0.0]])
    omega = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 0.0]])
    standby = 2 * 12.0 * 0.04
    p = M.electrical_power(tau, omega, MOTOR)
    hold = (1 / 1.8) ** 2 * 5.2
    np.testing.assert_allclose(p, [hold + standby, hold + 2.0 * 2.5 / 1.8 + standby, standby])
    np.testing.assert_allclose(M.electrical_power(tau, omega, MOTOR, standby=False),
                               p - standby)
    np.testing.assert_allclose(M.mechanical_power(tau, omega), [0.0, 2.0, 2.0])


def test_power_terms_add_up_to_the_electrical_power():
    """electrical = mechanical + copper + gear + unrecovered + standby, sample by sample;
    the gear loss is (Ke - Kt) I omega; the simulated motor's own current and back-EMF,
    when given, replace the nominal motor's."""
    rng = np.random.default_rng(3)
    tau, omega = rng.normal(size=(4, 50, 18)), rng.normal(size=(4, 50, 18))
    t = M.power_terms(tau, omega, MOTOR)
    total = t["mechanical_w"] + t["copper_w"] + t["gear_w"] + t["unrecovered_w"] + t["standby_w"]
    np.testing.assert_allclose(t["electrical_w"], total, rtol=1e-12)
    np.testing.assert_allclose(t["electrical_w"], M.electrical_power(tau, omega, MOTOR))
    np.testing.assert_allclose(t["gear_w"], np.sum((2.5 - 1.8) * tau / 1.8 * omega, axis=-1))
    assert np.all(t["unrecovered_w"] > 0)              # some joints are driven
    # a servo slowed to 0.5 (Ke doubled) and 10% stronger (Kt x 1.1)
    kt, ke = 1.8 * 1.1, 2.5 / 0.5
    slow = M.power_terms(tau, omega, MOTOR, current_a=tau / kt, back_emf_v=ke * omega)
    np.testing.assert_allclose(slow["gear_w"], np.sum((ke - kt) * tau / kt * omega, axis=-1))
    np.testing.assert_allclose(slow["copper_w"], np.sum((tau / kt) ** 2 * 5.2, axis=-1))
    with pytest.raises(ValueError, match="both"):
        M.power_terms(tau, omega, MOTOR, current_a=tau)


def test_slip_distance_leaves_out_touchdown_and_lift_off():
    """A foot that moves only at the first and last sample of each contact slides 0 m by
    the stance figure, and slips in 2 of 5 samples by the paper's literal one; sliding in
    mid-stance counts, per contact."""
    contact = np.array([[0, 1, 1, 1, 1, 1, 0, 0, 1, 1, 1, 0]], bool)[..., None]
    speed = np.array([[0.3, 0.2, 0.0, 0.0, 0.0, 0.1, 0.3, 0.3, 0.2, 0.0, 0.2, 0.3]])[..., None]
    assert M.slippage(speed[:, :8], contact[:, :8])[0] == pytest.approx(2 / 5)
    assert M.slip_distance(speed, contact, 10.0)[0] == 0.0
    speed[0, 3, 0] = 0.05                      # slides 0.05 m/s for 0.1 s in mid-stance
    speed[0, 9, 0] = 0.03
    assert M.slip_distance(speed, contact, 10.0)[0] == pytest.approx((0.005 + 0.003) / 2)
    np.testing.assert_array_equal(M.settled_contact(contact)[0, :8, 0],
                                  [0, 0, 1, 1, 1, 0, 0, 0])


def test_delayed_tracking_error_compares_the_command_of_delay_ticks_ago():
    ch = M.DelayedTrackingError(3)
    first = {"applied_command": np.zeros((1, 2)), "commands": np.full((1, 2), 1.0),
             "joint_pos": np.zeros((1, 2))}
    out = [ch(first)[0]]                      # before 3 commands: the first applied one
    for k in range(2, 8):
        out.append(ch({"applied_command": np.zeros((1, 2)), "commands": np.full((1, 2), k),
                       "joint_pos": np.full((1, 2), k - 3.0)})[0])
    np.testing.assert_allclose(out[3:], 0.0)   # the command of 3 ticks ago = the position
    assert out[0] == 0.0 and out[1] == 1.0     # |0 - (2-3)|


def test_locomotion_metrics_of_a_window():
    """Known channels give the known comparison measures."""
    n, T = 2, 61
    rng = np.random.default_rng(0)
    tau, omega = rng.normal(size=(n, T, 18)), rng.normal(size=(n, T, 18))
    w = {"progress_m": np.stack([np.linspace(0, 1.0, T), np.zeros(T)]),   # 1 m in 1 s
         "roll": np.full((n, T), 0.1), "pitch": np.full((n, T), -0.2),
         "yaw": np.zeros((n, T)), "desired_heading": np.full((n, T), 0.3),
         "foot_speed": np.zeros((n, T, 6)), "foot_contact": np.ones((n, T, 6), dtype=bool),
         "power_w": M.mechanical_power(tau, omega),
         "electrical_power_w": M.electrical_power(tau, omega, MOTOR),
         "motor_power_w": M.electrical_power(tau, omega, MOTOR, standby=False),
         "foot_speed_horizontal": np.zeros((n, T, 6)),
         "tracking_error": np.full((n, T), 0.01), "tracking_error_delayed": np.full((n, T), 0.005)}
    m = M.locomotion_metrics(w, mass_kg=4.2, control_rate_hz=60.0)
    np.testing.assert_allclose(m["speed_mps"], [1.0, 0.0])
    np.testing.assert_allclose(m["roll"], 0.1)
    np.testing.assert_allclose(m["tilt"], 0.2)
    np.testing.assert_allclose(m["heading_error"], 0.3)
    np.testing.assert_allclose(m["tracking_error"], 0.01)
    np.testing.assert_allclose(m["tracking_error_delayed"], 0.005)
    assert m["cost_of_transport"][0] == pytest.approx(w["power_w"][0].mean() / (4.2 * 9.82))
    assert m["cost_of_transport_electrical"][0] > m["cost_of_transport"][0]
    assert m["cost_of_transport_electrical_no_standby"][0] == pytest.approx(
        (w["electrical_power_w"][0].mean() - 18 * 12.0 * 0.04) / (4.2 * 9.82))
    assert m["slip_distance_m"][0] == 0.0
    assert np.isnan(m["cost_of_transport"][1])


def _walk_with_stops(stops: list[tuple[float, float]], seconds: float = 20.0, v: float = 0.05):
    """Progress (T,) of a robot walking at v m/s that stands still during each (start, end)."""
    t = np.arange(round(seconds / DT) + 1) * DT
    speed = np.full_like(t, v)
    for a, b in stops:
        speed[(t >= a) & (t < b)] = 0.0
    return np.concatenate([[0.0], np.cumsum(speed[:-1] * DT)]), t


def test_stuck_one_episode_for_a_4s_stop_in_mask():
    prog, t = _walk_with_stops([(8.0, 12.0)])
    zone = (t > 6.0) & (t < 16.0)
    p = prog[None]
    assert M.stuck_episodes(p, DT, mask=zone[None]).tolist() == [1]
    # window covers the stop fully from 11 s, plus up to 0.4 s walking (0.05 m/s * 0.4 s
    # = 0.02 m) at either end: stuck from about 10.6 s to 12.4 s
    s = M.stuck_mask(p, DT, mask=zone[None])[0]
    assert t[s].min() == pytest.approx(10.6, abs=2 * DT)
    assert t[s].max() == pytest.approx(12.4, abs=2 * DT)


def test_stuck_outside_mask_short_stop_and_two_stops():
    prog, t = _walk_with_stops([(8.0, 12.0)])
    far_zone = (t > 14.0)[None]
    assert M.stuck_episodes(prog[None], DT, mask=far_zone).tolist() == [0]
    short, _ = _walk_with_stops([(8.0, 10.0)])  # 2 s < the 3 s window
    two, _ = _walk_with_stops([(3.0, 7.5), (11.0, 16.0)])
    batch = np.stack([prog, short, two])
    assert M.stuck_episodes(batch, DT).tolist() == [1, 0, 2]
    assert M.stuck_episodes(batch, DT).dtype == np.int64
    never = np.zeros((1, 10))  # shorter than one window: never stuck
    assert M.stuck_episodes(never, DT).tolist() == [0]
    # standing still all the time without a mask: one episode, stuck all eligible time
    still = np.zeros((1, 600))
    assert M.stuck_episodes(still, DT).tolist() == [1]
    with pytest.raises(ValueError, match="mask"):
        M.stuck_episodes(still, DT, mask=np.ones((1, 600)))
    with pytest.raises(ValueError, match="dt_s"):
        M.stuck_episodes(still, 0.0)


def test_worst_values_are_keyed_by_the_reward_term_names():
    assert M.WORST["distance"] == 0.0
    assert M.WORST["instability"] == 8.0
    assert M.WORST["slippage"] == 1.0
    assert M.WORST["heading_error"] == math.pi
    assert set(M.WORST) == {"distance", "instability", "height_error", "slippage",
                            "heading_error", "tilt", "height_excess"}  # the framework's
    from locoadapt.tasks import TASKS, get_task

    for name in TASKS:      # every task's terms have a worst value (a diverged rollout's)
        assert set(get_task(name).reward_weights) <= set(M.WORST), name
    with pytest.raises(TypeError):
        M.WORST["distance"] = 1.0  # type: ignore[index]


def test_height_excess_is_one_sided():
    h = np.array([[0.08, 0.10, 0.12, 0.09], [0.05, 0.06, 0.07, 0.08]])
    np.testing.assert_allclose(M.height_excess(h, 0.09), [(0.01 + 0.03) / 4, 0.0])
    np.testing.assert_allclose(M.height_excess(h, np.array([0.0, 0.05])),
                               [h[0].mean(), (0.01 + 0.02 + 0.03) / 4])
    with pytest.raises(ValueError, match="max_height_m"):
        M.height_excess(h, np.zeros(3))


def test_shape_errors_name_the_field():
    with pytest.raises(ValueError, match="pitch"):
        M.instability(np.zeros((2, 5)), np.zeros((2, 4)), np.zeros((2, 5)), np.zeros((2, 5)),
                      60.0, 0.3)
    with pytest.raises(ValueError, match="height"):
        M.height_error(np.zeros(5), 0.1)
    with pytest.raises(ValueError, match="desired_height_m"):
        M.height_error(np.zeros((2, 5)), [0.1, 0.2, 0.3])


def test_per_tick_figures_of_a_row_do_not_depend_on_the_batch_or_its_layout():
    """A rollout's power differed in its last digit between a batch of 3 and a batch of 1
    (found at 1/960 s by ``tests/test_batch_independence.py``): MuJoCo's batch arrays,
    sliced by joint, come out in Fortran order, and numpy sums a strided axis in another
    order than a contiguous one. Every per-tick reduction over joints must give each row
    the bits it gets alone."""
    from locoadapt.robots.morf import MORF

    rng = np.random.default_rng(11)
    motor = MORF.servo.motor_model
    n, j = 5, 18
    figures = {
        "mechanical": lambda t, w: M.mechanical_power(t, w),
        "electrical": lambda t, w: M.electrical_power(t, w, motor),
        "tracking": lambda t, w: M.joint_tracking_error(t, w),
        **{k: (lambda t, w, k=k: M.power_terms(t, w, motor)[k])
           for k in ("mechanical_w", "copper_w", "gear_w", "unrecovered_w", "electrical_w")},
    }
    differ = {k: 0 for k in figures}
    for _ in range(200):
        tau = np.asfortranarray(rng.normal(0, 0.5, (n, j)))
        omega = np.asfortranarray(rng.normal(0, 3.0, (n, j)))
        assert not tau.flags.c_contiguous
        for k, f in figures.items():
            whole = f(tau, omega)
            alone = np.array([f(tau[i:i + 1].copy(), omega[i:i + 1].copy())[0]
                              for i in range(n)])
            differ[k] += int(not np.array_equal(whole, alone))
    assert differ == {k: 0 for k in figures}
