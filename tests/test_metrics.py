"""Tests for locoadapt.metrics on synthetic trajectories with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from locoadapt import metrics as M
from locoadapt.errors import UserError

DT = 1.0 / 60.0


def _line(speed: float, heading: float, seconds: float) -> np.ndarray:
    t = np.arange(round(seconds / DT) + 1) * DT
    return np.stack([speed * t * np.cos(heading), speed * t * np.sin(heading)], axis=-1)


def test_distance_along_straight_line():
    # 0.07 m/s for 6 s along 30 deg; second sim walks the other way.
    h = math.radians(30)
    pos = np.stack([_line(0.07, h, 6.0), _line(0.07, h + math.pi, 6.0)])
    pos_copy = pos.copy()
    u = np.array([math.cos(h), math.sin(h)])
    np.testing.assert_allclose(M.distance_along(pos, u), [0.42, -0.42], atol=1e-12)
    np.testing.assert_allclose(M.distance_along(pos, 2 * u), [0.42, -0.42], atol=1e-12)
    np.testing.assert_allclose(M.distance_along(pos, h), [0.42, -0.42], atol=1e-12)
    np.testing.assert_allclose(
        M.distance_along(pos, heading_rad=[h, h + math.pi]), [0.42, 0.42], atol=1e-12
    )
    np.testing.assert_allclose(M.distance_along(pos, np.stack([u, -u])), [0.42, 0.42], atol=1e-12)
    # perpendicular direction: zero
    np.testing.assert_allclose(M.distance_along(pos, h + math.pi / 2), [0, 0], atol=1e-12)
    np.testing.assert_array_equal(pos, pos_copy)


def test_distance_along_errors():
    pos = np.zeros((2, 5, 2))
    with pytest.raises(UserError, match="exactly one"):
        M.distance_along(pos)
    with pytest.raises(UserError, match="non-zero"):
        M.distance_along(pos, np.zeros(2))
    with pytest.raises(UserError, match="direction"):
        M.distance_along(pos, np.ones(3))
    with pytest.raises(UserError, match="position_xy"):
        M.distance_along(np.zeros((2, 5, 3)), 0.0)


def test_instability_known_variance_and_cap():
    t = np.arange(600) * DT  # 10 s, whole periods of 1 Hz
    roll = 0.1 * np.sin(2 * np.pi * t)  # var = 0.1^2 / 2
    pitch = 0.2 * np.sin(2 * np.pi * t)  # var = 0.02
    yaw = np.zeros_like(t)
    height = 0.1 + 0.01 * np.sin(2 * np.pi * t)  # var = 5e-5
    g = M.instability(roll[None], pitch[None], yaw[None], height[None], angle_scale=1.0)
    np.testing.assert_allclose(g, [0.005 + 0.02 + 5e-5], rtol=1e-9)
    deg = M.instability(roll[None] / 10, pitch[None] / 10, yaw[None], height[None])
    k2 = (180 / np.pi) ** 2   # default: angle variances in deg^2, height in m^2
    np.testing.assert_allclose(deg, [k2 * (0.005 + 0.02) / 100 + 5e-5], rtol=1e-9)
    big = 10 * np.sin(2 * np.pi * t)[None]
    assert M.instability(big, big, yaw[None], height[None])[0] == 8.0
    assert M.instability(big, big, yaw[None], height[None], cap=3.0)[0] == 3.0


def test_instability_unwraps_yaw():
    yaw = M.wrap_angle(np.pi - 0.01 + 0.02 * np.linspace(0, 1, 100))[None]
    assert np.ptp(yaw) > 6  # crosses +-pi
    z = np.zeros_like(yaw)
    g = M.instability(z, z, yaw, z, angle_scale=1.0)
    np.testing.assert_allclose(g, [np.var(0.02 * np.linspace(0, 1, 100))], rtol=1e-9)


def test_body_height_error():
    h = np.array([[0.10, 0.12, 0.14], [0.2, 0.2, 0.2]])
    np.testing.assert_allclose(M.body_height_error(h, 0.15), [0.03, 0.05], atol=1e-12)
    np.testing.assert_allclose(M.body_height_error(h, [0.12, 0.2]), [0.0, 0.0], atol=1e-12)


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
    with pytest.raises(UserError, match="bool"):
        M.slippage(speed, contact.astype(float))


def test_heading_error_wraps_across_pi():
    yaw = np.array([[np.pi - 0.1, -np.pi + 0.1], [0.2, 0.2]])
    # target +pi: errors 0.1 and 0.1 (not 2 pi - 0.1)
    np.testing.assert_allclose(M.heading_error(yaw, np.pi), [0.1, abs(M.wrap_angle(0.2 - np.pi))])
    np.testing.assert_allclose(M.heading_error(yaw, [np.pi, 0.0]), [0.1, 0.2])
    np.testing.assert_allclose(M.heading_error(yaw, np.full((2, 2), 0.2))[1], 0.0)
    # facing away: pi
    np.testing.assert_allclose(M.heading_error(np.zeros((1, 3)), np.pi), [np.pi])
    assert M.wrap_angle(np.pi) == np.pi and M.wrap_angle(-np.pi) == np.pi
    with pytest.raises(UserError, match="target_yaw"):
        M.heading_error(yaw, np.zeros((2, 3)))


def test_unwrap_yaw():
    true = np.linspace(0, 4 * np.pi, 200)[None]
    wrapped = M.wrap_angle(true)
    np.testing.assert_allclose(M.unwrap_yaw(wrapped), true, atol=1e-12)
    assert np.max(np.abs(np.diff(M.unwrap_yaw(wrapped), axis=1))) < 0.1


def test_cost_of_transport_known_value():
    n, T, J = 3, 100, 18
    tau = np.full((n, T, J), 0.5)
    omega = np.full((n, T, J), -2.0)
    omega[:, ::2] = 2.0  # sign flips: |tau * omega| is still 1 W per joint
    # P = 18 W; v = 0.1 m/s: CoT = 18 / (4.2 * 9.82 * 0.1)
    cot = M.cost_of_transport(tau, omega, np.array([0.1, 0.0, -0.1]))
    assert cot[0] == pytest.approx(18 / (4.2 * 9.82 * 0.1), rel=1e-12)
    assert cot[1] == math.inf and cot[2] == math.inf
    assert M.cost_of_transport(tau, omega, 0.2, mass_kg=1.0, gravity_mps2=10.0)[0] == (
        pytest.approx(9.0)
    )
    with pytest.raises(UserError, match="mass_kg"):
        M.cost_of_transport(tau, omega, 0.1, mass_kg=0.0)


def test_tracking_error_and_mean_abs():
    c = np.zeros((2, 4, 3))
    m = np.zeros((2, 4, 3))
    m[0] = 0.1
    m[1, :, 0] = -0.3  # one joint of three off by 0.3
    np.testing.assert_allclose(M.tracking_error(c, m), [0.1, 0.1])
    x = np.array([[-0.2, 0.2, -0.2, 0.2], [0.0, 0.0, 0.0, 0.4]])
    np.testing.assert_allclose(M.mean_abs(x), [0.2, 0.1])
    with pytest.raises(UserError, match="measured"):
        M.tracking_error(c, m[:, :3])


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
    frac = M.stuck_fraction(p, DT, mask=zone[None])[0]
    assert frac == pytest.approx(1.8 / 10.0, abs=0.01)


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
    assert M.stuck_fraction(never, DT).tolist() == [0.0]
    # standing still all the time without a mask: one episode, stuck all eligible time
    still = np.zeros((1, 600))
    assert M.stuck_episodes(still, DT).tolist() == [1]
    assert M.stuck_fraction(still, DT).tolist() == [1.0]
    with pytest.raises(UserError, match="mask"):
        M.stuck_episodes(still, DT, mask=np.ones((1, 600)))
    with pytest.raises(UserError, match="dt_s"):
        M.stuck_episodes(still, 0.0)


def test_worst_values_and_with_worst():
    assert M.WORST["distance"] == 0.0
    assert M.WORST["instability"] == 8.0
    assert M.WORST["slippage"] == 1.0
    assert M.WORST["heading_error"] == math.pi
    assert M.WORST["cost_of_transport"] == math.inf
    with pytest.raises(TypeError):
        M.WORST["distance"] = 1.0  # type: ignore[index]
    v = np.array([0.3, np.nan, np.inf])
    out = M.with_worst("slippage", v)
    np.testing.assert_array_equal(out, [0.3, 1.0, 1.0])
    assert np.isnan(v[1])  # input untouched
    with pytest.raises(UserError, match="unknown metric"):
        M.with_worst("speed", v)


def test_shape_errors_name_the_field():
    with pytest.raises(UserError, match="pitch"):
        M.instability(np.zeros((2, 5)), np.zeros((2, 4)), np.zeros((2, 5)), np.zeros((2, 5)))
    with pytest.raises(UserError, match="height"):
        M.body_height_error(np.zeros(5), 0.1)
    with pytest.raises(UserError, match="desired_height_m"):
        M.body_height_error(np.zeros((2, 5)), [0.1, 0.2, 0.3])
