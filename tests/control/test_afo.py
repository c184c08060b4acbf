"""Hopf adaptive frequency oscillator (Righetti, Buchli & Ijspeert 2006) and the AFO
controller (locoadapt.control.afo).

Entrainment (analytic check): with ``F = sin(omega_F t)`` the averaged AFO dynamics have
their only stable fixed point at ``omega = omega_F``; from 0.6 and from 1.5 times the
target, with epsilon = 2, the learned frequency is within 0.5 % of it after 60 s and the
oscillator stays phase-locked (its frequency then holds when the input stops). Measured
here: the final frequency error is below 0.1 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from locoadapt.control.afo import AFOConfig, AFOController, HopfAFO
from locoadapt.control.controller import ControllerConfig
from locoadapt.control.network import fit_pattern_weights
from locoadapt.control.plant import SyntheticServoPlant
from locoadapt.control.rbf import RBFLayer

RATE_HZ = 60.0


def _drive(afo: HopfAFO, target_hz: np.ndarray, seconds: float, t0_s: float = 0.0
           ) -> np.ndarray:
    """Step ``afo`` with F = sin(2 pi f t) for ``seconds``; returns the frequency (n, T)."""
    n_ticks = int(round(seconds * RATE_HZ))
    out = np.empty((afo.n_sims, n_ticks))
    for k in range(n_ticks):
        t = t0_s + k / RATE_HZ
        afo.step(np.sin(2.0 * math.pi * target_hz * t))
        out[:, k] = afo.frequency_hz
    return out


def test_entrains_to_a_sinusoid_of_known_frequency():
    target_hz = np.array([1.0, 1.0, 0.5, 2.0])
    start_hz = np.array([0.6, 1.5, 0.8, 1.2])
    afo = HopfAFO(4, start_hz, AFOConfig(epsilon=2.0))
    freq = _drive(afo, target_hz, 60.0)
    final = freq[:, -int(5 * RATE_HZ):].mean(axis=1)  # mean over the last 5 s
    np.testing.assert_allclose(final, target_hz, rtol=5e-3)
    # it moved towards the target from both sides, monotonic on average
    early = freq[:, int(10 * RATE_HZ)]
    assert np.all(np.sign(early - start_hz) == np.sign(target_hz - start_hz))
    # the frequency is a state: it holds without input
    # (instantaneously it ripples around the target at twice the input frequency: 1.5 %
    # at epsilon = 2 and 1 Hz; the ripple shrinks with epsilon)
    held = _drive(afo, np.zeros(4), 10.0)
    np.testing.assert_array_equal(held[:, -1], freq[:, -1])
    np.testing.assert_allclose(held[:, -1], target_hz, rtol=0.06)


def test_no_coupling_no_adaptation_and_batch_rows_are_independent():
    afo = HopfAFO(2, 0.7, AFOConfig(epsilon=0.0))
    _drive(afo, np.array([1.0, 2.0]), 5.0)
    np.testing.assert_array_equal(afo.frequency_hz, [0.7, 0.7])
    both = HopfAFO(2, [0.6, 1.5], AFOConfig())
    one = HopfAFO(1, 1.5, AFOConfig())
    f2 = _drive(both, np.array([1.0, 1.3]), 5.0)
    f1 = _drive(one, np.array([1.3]), 5.0)
    np.testing.assert_array_equal(f2[1], f1[0])


def test_frequency_stays_in_its_bounds():
    cfg = AFOConfig(epsilon=20.0, frequency_min_hz=0.5, frequency_max_hz=1.2)
    afo = HopfAFO(2, [0.6, 1.1], cfg)
    freq = _drive(afo, np.array([0.1, 5.0]), 20.0)
    assert freq.min() >= 0.5 and freq.max() <= 1.2
    assert freq[0, -1] == 0.5 and freq[1].max() == 1.2  # both bounds were reached


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match="AFOConfig.substeps"):
        AFOConfig(substeps=0)
    with pytest.raises(ValueError, match="AFOConfig.epsilon"):
        AFOConfig(epsilon=-1.0)
    with pytest.raises(ValueError, match="frequency_hz"):
        HopfAFO(1, 100.0)


def _controller(n: int, config: AFOConfig) -> AFOController:
    rbf = RBFLayer.from_cpg()
    amplitude_rad = np.array([0.4, 0.3, 0.2])

    def pattern(theta):
        return amplitude_rad * np.stack([np.cos(theta), np.sin(theta), np.cos(theta)], axis=1)

    return AFOController(n, fit_pattern_weights(rbf, pattern), [], np.zeros(18),
                         np.array([1, -1, 1, -1, 1, -1]), ControllerConfig(frequency_hz=0.30),
                         afo=config)


def test_controller_plays_the_pattern_and_settles_where_a_slower_servo_settles_lower():
    """Closed loop on the synthetic servo plant (rate limit, lag, transport delay): the
    AFO rises from 0.30 Hz and settles; with the speed limit 30 % lower it settles lower
    (the velocity feedback lags more), the direction the DIL takes too."""
    ctrl = _controller(2, AFOConfig())
    assert ctrl.feedback_joint == 0  # the largest first harmonic: TC, 0.4 rad
    plant = SyntheticServoPlant(2, 18, speed_limit_radps=np.array([3.0, 2.1]), lag=0.5,
                                delay_steps=4)
    pos = plant.positions.copy()
    freq = []
    cmd0 = None
    for k in range(int(120 * RATE_HZ)):
        cmd = ctrl.step(None, pos)
        if k == 0:
            cmd0 = cmd.copy()
        pos = plant.step(cmd).copy()
        freq.append(ctrl.frequency_hz.copy())
    freq = np.array(freq)
    # at phase 0 the fed-back joint's command is at its positive peak (x-aligned harmonic)
    assert cmd0[0, 0] == pytest.approx(0.4, abs=0.03)
    settled = freq[-int(20 * RATE_HZ):].mean(axis=0)
    assert np.all(settled > 0.45)          # it rose from 0.30 Hz
    assert settled[1] < 0.9 * settled[0]   # the weaker servo settles lower
    assert np.all(freq[-int(20 * RATE_HZ):].std(axis=0) < 0.05 * settled)
