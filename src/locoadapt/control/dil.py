"""Dual Integral Learner for CPG frequency adaptation (paper eq. 3).

Per control tick and simulation::

    d(n)   = LP_s(f(n - delay_steps)) - LP_s(s(n))          (n, J)   rad
    r(n)   = reduce_j |d_j(n)|                              (n,)     raw_error
    E(n)   = LP_e(r(n))                                     (n,)     filtered_error
    e(n)   = E(n) - beta
    I(n)   = I(n-1) + e(n)                                  integral of e
    x_f(n) = A_f x_f(n-1) + B_f e(n) + C_f I(n)
    x_s(n) = A_s x_s(n-1) + B_s e(n) + C_s I(n)
    phi(n) = clip(phi_0 - (x_f(n) + x_s(n)), phi_min, phi_max)

``f`` is the forward model (the CPG-RBF output, i.e. the joint targets that were sent),
``s`` the measured joint positions, ``LP_s`` a low-pass filter with ``a = signal_filter``
and ``LP_e`` one with ``a = error_filter`` (``y += (1 - a)(x - y)``).

Sign. The paper writes ``e = (f - s) + beta`` and calls the bias a positive error that
raises the frequency; the behaviour it describes is: the frequency rises while the
tracking error is below ``beta`` and falls while it is above. With ``phi = phi_0 - x``
that needs ``e = error - beta`` (x falls, phi rises, when the error is small). The
equilibrium is the frequency at which the filtered error equals ``beta``.

Filtering the difference. ``LP_s`` is linear and both filters start at 0, so
``LP_s(f) - LP_s(s) = LP_s(f - s)``: one filter on the difference is used (it is
identical and cheaper).

Anti-windup. When ``phi`` is clipped at ``phi_max`` the integral does not take negative
``e`` (which would push phi further up); at ``phi_min`` it does not take positive ``e``.
The learner states ``x_f``, ``x_s`` stay bounded anyway (retention < 1), so phi leaves
the bound as soon as the error changes sign.

Delay line. ``delay_steps`` must match the ticks between a target entering :meth:`step`
as ``predicted`` and its effect showing in ``measured`` (the tests' synthetic loop: 4
ticks transport delay + 1 tick lag = 5). After a (re)start the delay line is filled with
the first prediction; for ``start_delay_steps`` ticks phi stays phi_0.

Beta rules (opt-in, ``beta_rule``; :data:`BETA_RULES`). The paper leaves "an adaptation
rule for beta" to future work. ``"fixed"`` (default) is eq. 3 as above. ``"boost"``
raises the set point while the error is below it, by ``beta_rule_gain`` (k) times the
deficit::

    beta(n) = beta + k * max(0, beta - E(n))
    e(n)    = E(n) - beta(n) = (1 + k) (E(n) - beta)   if E(n) < beta
                             = E(n) - beta              otherwise

so the frequency rises (1 + k) times faster from a low frequency where the error is far
below beta (on MORF at 0.30 Hz it is 57 % of beta), while the settled point (E = beta)
and everything above it (a slower motor raising the error lowers the frequency at the
fixed-beta rate) are those of fixed beta. The cost: the integral gathered during the fast
rise is unwound at the fixed-beta rate, so the frequency can overshoot its settled value
before it comes back. Any rule only sets beta: phi stays clipped to
``[phi_min, phi_max]`` with the same anti-windup (tested). With a rule other than
``"fixed"`` every tick takes the explicit update.

NaN. A joint whose forward-model or measured value is not finite this tick is counted
with an absolute error of ``nan_error_rad`` (default 1 rad: large, so the frequency falls)
and its signal filter holds its last value; no NaN reaches the learner or phi.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np

from locoadapt.control.cpg import DEFAULT_CONTROL_RATE_HZ, phi_to_hz
from locoadapt.control.rowmath import rows_dot, rows_matmul


@dataclass(frozen=True)
class DILConfig:
    """Parameters of the Dual Integral Learner (eq. 3).

    The learner gains are the paper's (``a_*`` retention, ``b_*`` learning rate,
    ``c_*`` integral rate; constraints ``a_f < a_s``, ``b_f > b_s``, ``c_f > c_s``).

    - ``beta``: error bias (rad). With ``error_reduction="mean"`` it is the mean absolute
      per-joint tracking error (rad) at which the frequency settles; with ``"sum"`` it is
      the sum over all joints (rad), i.e. ``J`` times stricter per joint.
    - ``delay_steps``: forward-model system delay Delta_S (control ticks; 5 = 83 ms at
      60 Hz, as in the authors' earlier code).
    - ``signal_filter``: low-pass retention on the forward model and measured positions
      (authors: 0.9).
    - ``error_filter``: low-pass retention on the reduced error. 0.99 (time constant
      ~100 ticks = 1.7 s at 60 Hz) smooths the within-stride ripple of the error and
      reacts within a few seconds to a sudden rise of the error (a blocked joint, a
      weaker motor). The authors' earlier code used 0.996 (~4 s); on the synthetic plant
      of the tests both settle alike (same frequency, within a few seconds), 0.996 with a
      little less ripple and a slower first reaction.
    - ``phi_min``: lower bound on phi (rad/tick), 0.03 ~ 0.29 Hz at 60 Hz (authors).
    - ``phi_max``: upper bound on phi (rad/tick), 0.5 pi = 15 Hz at 60 Hz: far above any
      gait, it only keeps the SO(2) oscillator in its quasi-periodic range (0, pi).
    - ``start_delay_steps``: ticks after a (re)start during which phi stays phi_0 and the
      learner does not update (the filters and the delay line do).
    - ``error_reduction``: ``"mean"`` or ``"sum"`` over joints (see ``beta``).
    - ``error_gain``: multiplies the reduced error before filtering: the unit of the error
      against ``beta`` (1.0 = plain mean / sum). A robot calibration, not a learner gain:
      see :data:`locoadapt.experiments.course.MORF_DIL` for MORF's value and how it was
      chosen.
    - ``nan_error_rad``: absolute error counted for a non-finite joint value (rad).
    - ``control_rate_hz``: tick rate (Hz), for :attr:`DualIntegralLearner.frequency_hz`.
    - ``beta_rule``: how beta adapts, a name in :data:`BETA_RULES` (``"fixed"``: eq. 3).
    - ``beta_rule_gain``: the rule's gain k (``"boost"``: the deficit multiplier,
      dimensionless).
    """

    a_f: float = 0.35
    a_s: float = 0.7
    b_f: float = 0.2
    b_s: float = 0.02
    c_f: float = 0.001
    c_s: float = 0.0001
    beta: float = 0.02
    delay_steps: int = 5
    signal_filter: float = 0.9
    error_filter: float = 0.99
    phi_min: float = 0.03
    phi_max: float = 0.5 * math.pi
    start_delay_steps: int = 10
    error_reduction: Literal["mean", "sum"] = "mean"
    error_gain: float = 1.0
    nan_error_rad: float = 1.0
    control_rate_hz: float = DEFAULT_CONTROL_RATE_HZ
    beta_rule: str = "fixed"
    beta_rule_gain: float = 10.0

    def __post_init__(self) -> None:
        def bad(field: str, expected: str) -> ValueError:
            return ValueError(
                f"DILConfig.{field}: expected {expected}, got {getattr(self, field)!r}"
            )

        for name in ("a_f", "a_s"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise bad(name, "a retention in [0, 1)")
        if not self.a_f < self.a_s:
            raise bad("a_f", f"a_f < a_s (= {self.a_s}): the fast learner forgets faster")
        if not self.b_f > self.b_s:
            raise bad("b_f", f"b_f > b_s (= {self.b_s}): the fast learner learns faster")
        if not self.c_f > self.c_s:
            raise bad("c_f", f"c_f > c_s (= {self.c_s})")
        for name in ("b_s", "c_s"):
            if not getattr(self, name) >= 0.0:
                raise bad(name, "a non-negative rate")
        if not (math.isfinite(self.beta) and self.beta >= 0.0):
            raise bad("beta", "a non-negative error bias in rad")
        if not (isinstance(self.delay_steps, int | np.integer) and self.delay_steps >= 0):
            raise bad("delay_steps", "a non-negative integer number of control ticks")
        if not (
            isinstance(self.start_delay_steps, int | np.integer) and self.start_delay_steps >= 0
        ):
            raise bad("start_delay_steps", "a non-negative integer number of control ticks")
        for name in ("signal_filter", "error_filter"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise bad(name, "a low-pass retention in [0, 1)")
        if not 0.0 < self.phi_min:
            raise bad("phi_min", "phi_min > 0 rad/tick")
        if not self.phi_min < self.phi_max < math.pi:
            raise bad("phi_max", f"phi_min (= {self.phi_min}) < phi_max < pi rad/tick")
        if not (self.error_gain > 0 and math.isfinite(self.error_gain)):
            raise bad("error_gain", "a finite number > 0")
        if self.error_reduction not in ("mean", "sum"):
            raise bad("error_reduction", "'mean' or 'sum'")
        if not (math.isfinite(self.nan_error_rad) and self.nan_error_rad >= 0.0):
            raise bad("nan_error_rad", "a non-negative error in rad")
        if not self.control_rate_hz > 0:
            raise bad("control_rate_hz", "a positive rate in Hz")
        if self.beta_rule not in BETA_RULES:
            raise bad("beta_rule", f"one of {', '.join(BETA_RULES)}")
        if not (math.isfinite(self.beta_rule_gain) and self.beta_rule_gain >= 0.0):
            raise bad("beta_rule_gain", "a finite number >= 0")


def _fixed_beta(filtered_error: np.ndarray, cfg: DILConfig) -> np.ndarray | float:
    """eq. 3: ``beta(n) = beta``."""
    return cfg.beta


def _boost_beta(filtered_error: np.ndarray, cfg: DILConfig) -> np.ndarray | float:
    """``beta(n) = beta + k max(0, beta - E(n))`` (module docstring)."""
    return cfg.beta + cfg.beta_rule_gain * np.maximum(0.0, cfg.beta - filtered_error)


BETA_RULES: Mapping[str, Callable[[np.ndarray, DILConfig], np.ndarray | float]] = {
    "fixed": _fixed_beta,
    "boost": _boost_beta,
}
"""``--beta-rule NAME``: the set point beta(n) from this tick's filtered error E(n)."""


# columns of the per-sim learner state matrix (see DualIntegralLearner)
_FE, _I, _XF, _XS, _PHI0, _RAW, _ONE = range(7)


class DualIntegralLearner:
    """Batch of ``n_sims`` Dual Integral Learners adapting the CPG ``phi`` (eq. 3).

    Parameters
    ----------
    n_sims:
        Batch size.
    phi0:
        Initial / reference frequency parameter phi_0 in rad/tick, float or ``(n_sims,)``.
    config:
        :class:`DILConfig`.

    Attributes (all ``(n_sims,)``): ``phi`` (rad/tick; the array :meth:`step` returns,
    updated in place), and, as read-only copies, ``raw_error`` (this tick's reduced
    error before the error filter, rad), ``filtered_error`` (rad), ``x_f``, ``x_s``
    (learner states, rad/tick), ``integral`` (sum of e, rad * ticks), ``phi0``.

    Implementation: the per-sim scalars live in one ``(n_sims, 7)`` matrix
    ``[E, I, x_f, x_s, phi_0, r, 1]``; away from the bounds and after the start delay,
    eq. 3 with the error filter is one affine map, applied as a single matrix product
    (in :meth:`step`). Near a bound or during the start delay the equations are
    applied one by one (:meth:`_explicit_update`), with anti-windup; both give the same
    numbers (tested).
    """

    def __init__(
        self, n_sims: int, phi0: float | np.ndarray, config: DILConfig = DILConfig()
    ) -> None:
        if not isinstance(config, DILConfig):
            raise ValueError(f"config: expected a DILConfig, got {type(config).__name__}")
        if int(n_sims) < 1:
            raise ValueError(f"n_sims: expected a positive integer, got {n_sims}")
        n = self.n_sims = int(n_sims)
        self.config = config
        phi0 = np.array(np.broadcast_to(np.asarray(phi0, dtype=float), (n,)))
        self._check_phi0(phi0)
        self._s = np.zeros((n, 7))
        self._s[:, _PHI0] = phi0
        self._s[:, _ONE] = 1.0
        self.phi = phi0.copy()
        self._k_signal = 1.0 - config.signal_filter
        self._k_error = 1.0 - config.error_filter
        self._m = self._affine_map(config)
        self._age = np.zeros(n, dtype=np.int64)  # ticks since (re)start
        self._all_started = config.start_delay_steps == 0
        self._sat_hi = np.zeros(n, dtype=bool)
        self._sat_lo = np.zeros(n, dtype=bool)
        self._any_sat = False
        self._n_joints: int | None = None
        self._fresh = np.ones(n, dtype=bool)  # delay line to fill with the next prediction
        self._any_fresh = True
        self.force_explicit = False
        """Always use the explicit (slow) update; for tests."""
        self._beta_rule = BETA_RULES[config.beta_rule]
        self._ruled = config.beta_rule != "fixed"
        self.beta = np.full(n, config.beta)
        """``(n_sims,)`` this tick's set point beta(n) (rad; beta unless a beta rule)."""

    def _check_phi0(self, phi0: np.ndarray) -> None:
        cfg = self.config
        if not np.all((phi0 >= cfg.phi_min) & (phi0 <= cfg.phi_max)):
            raise ValueError(
                f"phi0: expected values in [phi_min, phi_max] = [{cfg.phi_min}, "
                f"{cfg.phi_max}] rad/tick, got {phi0}"
            )

    @staticmethod
    def _affine_map(cfg: DILConfig) -> np.ndarray:
        """``(7, 5)`` matrix M: ``[E, I, x_f, x_s, phi_0, r, 1] @ M`` =
        ``[E', I', x_f', x_s', phi_0 - x_f' - x_s']`` (error filter + eq. 3, unclipped)."""
        unit = np.eye(7)
        ae, ke = cfg.error_filter, 1.0 - cfg.error_filter
        v_fe = ae * unit[_FE] + ke * unit[_RAW]
        v_e = v_fe - cfg.beta * unit[_ONE]
        v_i = unit[_I] + v_e
        v_xf = cfg.a_f * unit[_XF] + cfg.b_f * v_e + cfg.c_f * v_i
        v_xs = cfg.a_s * unit[_XS] + cfg.b_s * v_e + cfg.c_s * v_i
        v_phi = unit[_PHI0] - v_xf - v_xs
        return np.stack([v_fe, v_i, v_xf, v_xs, v_phi], axis=1)

    def _allocate(self, n_joints: int) -> None:
        d = self.config.delay_steps
        self._n_joints = n_joints
        self._delay = np.zeros((d + 1, self.n_sims, n_joints))
        self._head = 0
        self._diff = np.zeros((self.n_sims, n_joints))  # LP_s(f delayed - s)
        self._diff_next = np.zeros((self.n_sims, n_joints))
        self._tmp = np.empty((self.n_sims, n_joints))
        scale = 1.0 / n_joints if self.config.error_reduction == "mean" else 1.0
        self._w_reduce = np.full(n_joints, scale * self.config.error_gain)

    # --- read-only views of the state ------------------------------------------------
    @property
    def raw_error(self) -> np.ndarray:
        """``(n_sims,)`` this tick's reduced absolute error before the error filter (rad)."""
        return self._s[:, _RAW].copy()

    @property
    def filtered_error(self) -> np.ndarray:
        """``(n_sims,)`` low-pass filtered reduced error E (rad); settles at ``beta``."""
        return self._s[:, _FE].copy()

    @property
    def integral(self) -> np.ndarray:
        """``(n_sims,)`` integral (sum over ticks) of ``e = E - beta``."""
        return self._s[:, _I].copy()

    @property
    def x_f(self) -> np.ndarray:
        """Fast learner state ``(n_sims,)`` (a copy)."""
        return self._s[:, _XF].copy()

    @property
    def x_s(self) -> np.ndarray:
        """Slow learner state ``(n_sims,)`` (a copy)."""
        return self._s[:, _XS].copy()

    @property
    def phi0(self) -> np.ndarray:
        """``(n_sims,)`` reference frequency parameters phi_0 (rad/tick, a copy)."""
        return self._s[:, _PHI0].copy()

    @property
    def frequency_hz(self) -> np.ndarray:
        """``(n_sims,)`` CPG frequency in Hz from ``phi`` (linear map, see
        :func:`~locoadapt.control.cpg.phi_to_hz`)."""
        return phi_to_hz(self.phi, self.config.control_rate_hz)

    # --- update ----------------------------------------------------------------------
    def step(self, predicted: np.ndarray, measured: np.ndarray) -> np.ndarray:
        """One tick: forward model ``predicted`` (the joint targets sent this tick, rad)
        and ``measured`` joint positions (rad), both ``(n_sims, J)``; returns the new
        ``phi`` ``(n_sims,)`` rad/tick (the :attr:`phi` array itself, updated in place)."""
        predicted = np.asarray(predicted, dtype=float)
        measured = np.asarray(measured, dtype=float)
        if (
            predicted.ndim != 2
            or predicted.shape[0] != self.n_sims
            or predicted.shape != measured.shape
        ):
            raise ValueError(
                f"predicted, measured: expected two ({self.n_sims}, J) arrays, "
                f"got {predicted.shape} and {measured.shape}"
            )
        if self._n_joints != predicted.shape[1]:
            if self._n_joints is not None:
                raise ValueError(
                    f"predicted: expected {self._n_joints} joints, got {predicted.shape[1]}"
                )
            self._allocate(predicted.shape[1])

        # forward model through the system delay (ring buffer of delay_steps + 1 slots)
        buf = self._delay
        if self._any_fresh:  # a (re)started sim: its past predictions are this one
            buf[:, self._fresh] = predicted[self._fresh]
            self._fresh[:] = False
            self._any_fresh = False
        buf[self._head] = predicted
        self._head = (self._head + 1) % buf.shape[0]
        delayed = buf[self._head]

        # LP_s on the difference, |.|, reduce over joints (into the state's r column)
        tmp, old, new = self._tmp, self._diff, self._diff_next
        st = self._s
        np.subtract(delayed, measured, out=tmp)
        tmp -= old
        tmp *= self._k_signal
        np.add(old, tmp, out=new)
        np.abs(new, out=tmp)
        st[:, _RAW] = rows_dot(tmp, self._w_reduce)

        if self._all_started and not (self._any_sat or self.force_explicit or self._ruled):
            # fast path: error filter + eq. 3 as one affine map; commit only if no sim
            # leaves [phi_min, phi_max] (a NaN fails the comparison too)
            out = rows_matmul(st, self._m)
            phi_raw = out[:, 4]
            if phi_raw.min() >= self.config.phi_min and phi_raw.max() <= self.config.phi_max:
                st[:, :4] = out[:, :4]
                self.phi[:] = phi_raw
                self._diff, self._diff_next = new, old
                return self.phi

        raw = st[:, _RAW]
        if not np.all(np.isfinite(raw)):  # non-finite joints: hold, count nan_error_rad
            bad = ~np.isfinite(new)
            new[bad] = old[bad]
            np.abs(new, out=tmp)
            tmp[bad] = self.config.nan_error_rad
            raw[:] = rows_dot(tmp, self._w_reduce)
        self._diff, self._diff_next = new, old

        active = None
        if not self._all_started:
            self._age += 1
            active = self._age > self.config.start_delay_steps
            if active.all():
                self._all_started = True
                active = None
        self._explicit_update(active)
        return self.phi

    def _explicit_update(self, active: np.ndarray | None) -> None:
        """Error filter and eq. 3 term by term, with anti-windup and, if ``active`` is
        given, learner updates only for sims past the start delay."""
        cfg = self.config
        s = self._s
        fe = s[:, _FE]
        fe += self._k_error * (s[:, _RAW] - fe)
        if self._ruled:
            self.beta[:] = self._beta_rule(fe, cfg)
        e = fe - self.beta
        if active is not None:
            e = np.where(active, e, 0.0)
        # anti-windup: no integration that pushes phi further past a bound
        push_out = (self._sat_hi & (e < 0.0)) | (self._sat_lo & (e > 0.0))
        s[:, _I] += np.where(push_out, 0.0, e)
        x_f = cfg.a_f * s[:, _XF] + cfg.b_f * e + cfg.c_f * s[:, _I]
        x_s = cfg.a_s * s[:, _XS] + cfg.b_s * e + cfg.c_s * s[:, _I]
        if active is not None:
            x_f = np.where(active, x_f, s[:, _XF])
            x_s = np.where(active, x_s, s[:, _XS])
        s[:, _XF] = x_f
        s[:, _XS] = x_s
        phi_raw = s[:, _PHI0] - (x_f + x_s)
        self._clip(phi_raw)
        if active is not None:
            self.phi[~active] = s[~active, _PHI0]

    def _clip(self, phi_raw: np.ndarray) -> None:
        cfg = self.config
        np.clip(phi_raw, cfg.phi_min, cfg.phi_max, out=self.phi)
        np.greater(phi_raw, cfg.phi_max, out=self._sat_hi)
        np.less(phi_raw, cfg.phi_min, out=self._sat_lo)
        self._any_sat = bool(self._sat_hi.any() or self._sat_lo.any())

    def reset(self, ids=None, phi0: float | np.ndarray | None = None) -> None:
        """Restart sims ``ids`` (all if ``None``): phi back to phi_0 (optionally a new
        ``phi0``), learner states, integral and filters cleared, the delay line refilled
        from the next prediction, the start delay restarted."""
        sel = slice(None) if ids is None else np.asarray(ids)
        s = self._s
        if phi0 is not None:
            new = np.array(np.broadcast_to(np.asarray(phi0, dtype=float), s[sel, _PHI0].shape))
            self._check_phi0(new)
            s[sel, _PHI0] = new
        self.phi[sel] = s[sel, _PHI0]
        s[sel, _FE] = s[sel, _I] = s[sel, _XF] = s[sel, _XS] = s[sel, _RAW] = 0.0
        self._age[sel] = 0
        self._sat_hi[sel] = False
        self._sat_lo[sel] = False
        self._any_sat = bool(self._sat_hi.any() or self._sat_lo.any())
        self._all_started = self.config.start_delay_steps == 0
        self._fresh[sel] = True
        self._any_fresh = True
        if self._n_joints is not None:
            self._diff[sel] = 0.0
