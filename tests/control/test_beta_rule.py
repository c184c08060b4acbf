"""Beta rules of the DIL (``DILConfig.beta_rule``): the "boost" rule keeps phi within
``[phi_min, phi_max]`` (with anti-windup) and, on the synthetic servo loop of
``test_dil.py``, rises faster from 0.30 Hz to the same settled frequency. Measured here:
0.99 Hz after 10 s with "boost" (k = 10) against 0.55 Hz with fixed beta; within 5 % of the
settled 1.02 Hz (1.01 Hz fixed) from 5.5 s on (43.7 s fixed), peak 1.037 Hz."""

from __future__ import annotations

import numpy as np
import pytest
from test_dil import NOMINAL, T_EVENT_S, _closed_loop, _tick, _window

from locoadapt.control.cpg import hz_to_phi, phi_to_hz
from locoadapt.control.dil import BETA_RULES, DILConfig, DualIntegralLearner


@pytest.mark.parametrize("error_rad, bound", [(0.0, "phi_max"), (5.0, "phi_min")])
def test_boost_rule_keeps_the_phi_bounds(error_rad, bound):
    """No error at all (the boost's largest push up, with a huge gain) drives phi to
    phi_max; a huge error to phi_min; never past them, and the integral stops there."""
    cfg = DILConfig(beta_rule="boost", beta_rule_gain=1000.0)
    dil = DualIntegralLearner(3, hz_to_phi(0.30), cfg)
    predicted = np.zeros((3, 18))
    phis, integrals = [], []
    for _ in range(3000):
        dil.step(predicted, predicted + error_rad)
        phis.append(dil.phi.copy())
        integrals.append(dil.integral)
    phis = np.array(phis)
    assert phis.min() >= cfg.phi_min and phis.max() <= cfg.phi_max
    assert np.all(phis[-1] == getattr(cfg, bound))
    assert np.all(integrals[-1] == integrals[-100])          # anti-windup at the bound
    assert np.all(dil.beta >= cfg.beta)


def test_boost_rule_sets_beta_from_the_deficit_only():
    cfg = DILConfig(beta_rule="boost", beta_rule_gain=10.0)
    e = np.array([0.0, 0.5 * cfg.beta, cfg.beta, 3 * cfg.beta])
    np.testing.assert_allclose(BETA_RULES["boost"](e, cfg),
                               cfg.beta + 10.0 * np.array([cfg.beta, 0.5 * cfg.beta, 0, 0]))
    assert BETA_RULES["fixed"](e, cfg) == cfg.beta
    with pytest.raises(ValueError, match="beta_rule"):
        DILConfig(beta_rule="nope")


def test_boost_rule_rises_faster_to_the_same_settled_frequency():
    fixed = _closed_loop()["f"][:, NOMINAL]
    boost = _closed_loop(DILConfig(beta_rule="boost"))["f"][:, NOMINAL]
    assert boost[_tick(10)] > fixed[_tick(10)] + 0.2
    settled_fixed = _window(fixed, 90, T_EVENT_S).mean()
    settled_boost = _window(boost, 90, T_EVENT_S).mean()
    assert settled_boost == pytest.approx(settled_fixed, rel=0.02)
    assert np.all(phi_to_hz(DILConfig().phi_min) <= boost)
