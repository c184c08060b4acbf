"""Adaptive frequency oscillator (AFO) baseline: a Hopf oscillator that learns its frequency.

Righetti, Buchli & Ijspeert (2006), "Dynamic Hebbian learning in adaptive frequency
oscillators", eq. 3; Buchli et al. (2006) used it to tune a legged robot's gait to its
body's resonance. Per simulation, with feedback ``F(t)`` and coupling ``epsilon``::

    x_dot     = gamma (mu - r^2) x - omega y + epsilon F
    y_dot     = gamma (mu - r^2) y + omega x
    omega_dot = -epsilon F y / r                 r = sqrt(x^2 + y^2)

A periodic ``F`` pulls ``omega`` (rad/s) to one of its frequency components and keeps it
there after ``F`` stops (the frequency is a state, not a coupling effect). For
``F = sin(omega_F t)`` the averaged dynamics have their stable fixed point at
``omega = omega_F`` (tested). The equations are integrated with explicit Euler substeps
(``substeps`` per control tick, ``F`` held over the tick); ``omega`` is clipped to
``[omega_min, omega_max]``.

As a controller (:class:`AFOController`) the oscillator replaces the SO(2) CPG's phase:
the CPG-RBF network reads the SO(2) limit cycle at the learning frequency (eq. 5, the
cycle the RBF means were sampled from) at the AFO's phase, so every learned weight set
drives it unchanged.

Feedback signal. ``F`` is the measured velocity of one joint (the one with the largest
first harmonic in the base pattern), normalised by its commanded amplitude and the
oscillator's frequency, and the network reads the cycle with a phase offset that puts that
joint's commanded first harmonic on ``x``. If the joint follows with gain ``g`` and phase
lag ``delta``, ``F = -g sin(theta - delta)`` and, averaged over a cycle,
``omega_dot = epsilon g cos(delta) / 2``: the frequency rises while the joint lags its
command by less than a quarter period and settles where it lags by 90 degrees, the phase
condition of a driven resonance (velocity in phase with the drive), i.e. where the servo
stops keeping up (a weaker motor lags more and pulls the frequency down). Why not the
others: the joint position itself (``F = g cos(theta - delta)``) gives
``omega_dot = -epsilon g sin(delta) / 2 < 0`` for any lag, so the frequency only falls;
the body's vertical oscillation runs at twice the stride frequency on a tripod gait (two
stance phases per cycle), which averages to no adaptation at the stride frequency; the
signed tracking error leads the command by less than 90 degrees for every lag below 180
degrees, so it settles only where the transport delay alone is half a period (6 Hz at
83 ms). The joint velocity is the finite difference of the measured positions, low-pass
filtered with retention ``velocity_filter`` (0.5: about one tick of lag) against sensor
noise.

Pure numpy, batched over a leading ``n_sims`` axis; never imports mujoco.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from locoadapt.control.controller import ControllerConfig, LocomotionController
from locoadapt.control.cpg import DEFAULT_CONTROL_RATE_HZ, cpg_cycle, hz_to_phi

CYCLE_SAMPLES = 720
"""Samples of the SO(2) cycle the network reads at the AFO's phase (0.5 degree apart)."""


@dataclass(frozen=True)
class AFOConfig:
    """Hopf AFO parameters (Righetti et al. 2006, eq. 3).

    - ``epsilon``: coupling strength of the feedback (1/s for a dimensionless ``F``).
    - ``gamma``: convergence rate of the amplitude to the limit cycle (1/s).
    - ``mu``: squared radius of the limit cycle (dimensionless).
    - ``substeps``: explicit Euler substeps per control tick (``F`` held over the tick).
    - ``frequency_min_hz``, ``frequency_max_hz``: bounds on ``omega / (2 pi)``; the
      defaults are the DIL's phi bounds at 60 Hz (0.2865 Hz, 15 Hz).
    - ``velocity_filter``: low-pass retention on the joint velocity fed back (controller).
    - ``control_rate_hz``: tick rate (Hz).
    """

    epsilon: float = 2.0
    gamma: float = 8.0
    mu: float = 1.0
    substeps: int = 10
    frequency_min_hz: float = 0.03 * DEFAULT_CONTROL_RATE_HZ / (2.0 * math.pi)
    frequency_max_hz: float = 0.25 * DEFAULT_CONTROL_RATE_HZ
    velocity_filter: float = 0.5
    control_rate_hz: float = DEFAULT_CONTROL_RATE_HZ

    def __post_init__(self) -> None:
        def bad(name: str, expected: str) -> ValueError:
            return ValueError(f"AFOConfig.{name}: expected {expected}, got "
                              f"{getattr(self, name)!r}")

        for name in ("gamma", "mu", "control_rate_hz"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise bad(name, "a finite number > 0")
        if not (math.isfinite(self.epsilon) and self.epsilon >= 0):
            raise bad("epsilon", "a finite number >= 0")
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) \
                or self.substeps < 1:
            raise bad("substeps", "an integer >= 1")
        if not 0 < self.frequency_min_hz < self.frequency_max_hz:
            raise bad("frequency_max_hz", f"0 < frequency_min_hz (= {self.frequency_min_hz})"
                      " < frequency_max_hz")
        if not 0 <= self.velocity_filter < 1:
            raise bad("velocity_filter", "a retention in [0, 1)")


class HopfAFO:
    """Batch of ``n_sims`` Hopf adaptive frequency oscillators.

    State (``(n_sims,)`` each, the internal arrays): ``x``, ``y`` (dimensionless) and
    ``omega`` (rad/s). Starts at ``(sqrt(mu), 0)``, phase 0, with ``omega`` from
    ``frequency_hz`` (float or ``(n_sims,)``).
    """

    def __init__(self, n_sims: int, frequency_hz: float | np.ndarray,
                 config: AFOConfig = AFOConfig()) -> None:
        if int(n_sims) < 1:
            raise ValueError(f"n_sims: expected a positive integer, got {n_sims}")
        self.n_sims = n = int(n_sims)
        self.config = config
        f = np.array(np.broadcast_to(np.asarray(frequency_hz, dtype=float), (n,)))
        if not np.all((f >= config.frequency_min_hz) & (f <= config.frequency_max_hz)):
            raise ValueError(f"frequency_hz: expected values in [{config.frequency_min_hz}, "
                             f"{config.frequency_max_hz}] Hz, got {f}")
        self._omega0 = 2.0 * math.pi * f
        self.x = np.full(n, math.sqrt(config.mu))
        self.y = np.zeros(n)
        self.omega = self._omega0.copy()
        self._omega_lo = 2.0 * math.pi * config.frequency_min_hz
        self._omega_hi = 2.0 * math.pi * config.frequency_max_hz

    @property
    def phase(self) -> np.ndarray:
        """``(n_sims,)`` phase ``atan2(y, x)`` in (-pi, pi] rad (increases with time)."""
        return np.arctan2(self.y, self.x)

    @property
    def frequency_hz(self) -> np.ndarray:
        """``(n_sims,)`` learned frequency ``omega / (2 pi)`` (Hz, a copy)."""
        return self.omega / (2.0 * math.pi)

    def step(self, feedback: np.ndarray | float) -> np.ndarray:
        """Advance one control tick with feedback ``F`` (``(n_sims,)`` or a float, held
        over the tick; non-finite values count as 0); returns :attr:`phase`."""
        cfg = self.config
        f = np.array(np.broadcast_to(np.asarray(feedback, dtype=float), (self.n_sims,)))
        f[~np.isfinite(f)] = 0.0
        h = 1.0 / (cfg.control_rate_hz * cfg.substeps)
        x, y, w = self.x, self.y, self.omega
        ef = cfg.epsilon * f
        for _ in range(cfg.substeps):
            r2 = x * x + y * y
            r = np.sqrt(r2)
            g = cfg.gamma * (cfg.mu - r2)
            dx = g * x - w * y + ef
            dy = g * y + w * x
            dw = -ef * y / np.maximum(r, 1e-9)
            x += h * dx
            y += h * dy
            w += h * dw
            np.clip(w, self._omega_lo, self._omega_hi, out=w)
        return self.phase

    def reset(self, ids=None) -> None:
        """Sims ``ids`` (all if None) back to phase 0 on the cycle and the start frequency."""
        sel = slice(None) if ids is None else np.asarray(ids)
        self.x[sel] = math.sqrt(self.config.mu)
        self.y[sel] = 0.0
        self.omega[sel] = self._omega0[sel]


class AFOController(LocomotionController):
    """The combined controller with the CPG's phase and frequency from a :class:`HopfAFO`
    fed by one joint's measured velocity (see the module docstring for the choice).

    Arguments as :class:`~locoadapt.control.controller.LocomotionController`, plus
    ``afo`` (:class:`AFOConfig`). ``config.frequency_hz`` is the AFO's start frequency;
    with ``config.observe_error`` the DIL runs as an observer (its filtered error is
    reported, it sets nothing). ``config.adapt_frequency`` is ignored: the AFO always
    adapts.
    """

    def __init__(self, n_sims: int, base_weights: np.ndarray,
                 module_weights: Sequence[np.ndarray], standing_pose: np.ndarray,
                 leg_phase: np.ndarray, config: ControllerConfig | None = None,
                 joint_limits: tuple[np.ndarray, np.ndarray] | None = None,
                 afo: AFOConfig | None = None) -> None:
        super().__init__(n_sims, base_weights, module_weights, standing_pose, leg_phase,
                         config, joint_limits)
        cfg = self.config
        afo = afo or AFOConfig(control_rate_hz=cfg.control_rate_hz)
        if afo.control_rate_hz != cfg.control_rate_hz:
            raise ValueError(f"afo.control_rate_hz {afo.control_rate_hz} Hz differs from the "
                             f"controller's {cfg.control_rate_hz} Hz")
        self.afo = HopfAFO(n_sims, cfg.frequency_hz, afo)
        phi_learn = float(hz_to_phi(cfg.learning_frequency_hz, cfg.control_rate_hz))
        self._cycle = cpg_cycle(phi_learn, CYCLE_SAMPLES, cfg.alpha)  # (K, 2), 0 = phase 0
        # the base pattern's first harmonic per joint over the cycle (modules off)
        k = CYCLE_SAMPLES
        offsets = np.empty((k, n_sims, standing_pose.size))
        for i in range(k):
            o = np.broadcast_to(self._cycle[i], (n_sims, 2))
            offsets[i] = self.network(np.ascontiguousarray(o), None).reshape(n_sims, -1)
        basis = np.exp(-2j * math.pi * np.arange(k) / k)
        harmonic = np.tensordot(basis, offsets, axes=(0, 0)) * (2.0 / k)  # (n, J) complex
        amp = np.abs(harmonic)
        self.feedback_joint = int(np.argmax(amp.mean(axis=0)))
        """Index of the joint whose velocity is fed back."""
        j = self.feedback_joint
        self._amp_rad = np.maximum(amp[:, j], 1e-6)
        self._phase_offset = np.angle(harmonic[:, j])
        self._last_pos: np.ndarray | None = None
        self._vel = np.zeros(n_sims)
        self.feedback = np.zeros(n_sims)
        """``(n_sims,)`` the feedback ``F`` of the last tick (dimensionless)."""

    @property
    def frequency_hz(self) -> np.ndarray:
        """(n_sims,) the AFO's learned frequency (Hz)."""
        return self.afo.frequency_hz

    @property
    def phi(self) -> np.ndarray:
        """(n_sims,) the AFO's frequency as an SO(2) phi (rad/tick)."""
        return hz_to_phi(self.afo.frequency_hz, self.config.control_rate_hz)

    def _feedback(self, joint_pos: np.ndarray | None) -> np.ndarray:
        if joint_pos is None:
            return np.zeros(self.n_sims)
        pos = np.asarray(joint_pos, dtype=float)[:, self.feedback_joint]
        if self._last_pos is None:
            self._last_pos = pos.copy()
        raw = (pos - self._last_pos) * self.config.control_rate_hz
        raw[~np.isfinite(raw)] = 0.0
        self._last_pos = np.where(np.isfinite(pos), pos, self._last_pos)
        a = self.afo.config.velocity_filter
        self._vel += (1.0 - a) * (raw - self._vel)
        return self._vel / (self._amp_rad * self.afo.omega)

    def step(self, signals: np.ndarray | None = None,
             joint_pos: np.ndarray | None = None) -> np.ndarray:
        """One control tick: the DIL observer (if any), the AFO with this tick's feedback,
        the network at the AFO's phase; returns the (n, L*J) joint targets (rad)."""
        if self.dil is not None and joint_pos is not None:
            self.dil.step(self.commands, joint_pos)
        self.feedback = self._feedback(joint_pos)
        phase = self.afo.step(self.feedback)
        k = CYCLE_SAMPLES
        u = np.mod(phase - self._phase_offset, 2.0 * math.pi) * (k / (2.0 * math.pi))
        i0 = np.floor(u).astype(np.int64) % k
        frac = (u - np.floor(u))[:, None]
        o = self._cycle[i0] * (1.0 - frac) + self._cycle[(i0 + 1) % k] * frac
        offsets = self.network(o, signals)
        commands = self.standing_pose + offsets.reshape(self.n_sims, -1)
        if self.joint_limits is not None:
            np.clip(commands, self.joint_limits[0], self.joint_limits[1], out=commands)
        self.commands = commands
        return commands
