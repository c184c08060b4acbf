"""The combined locomotion controller (paper section 2.3, Figure 1).

SO(2) CPG (eq. 1-2) -> CPG-RBF network with the open-loop base pattern and the
closed-loop sub-behaviour modules (eq. 4-6) -> joint targets; optionally the Dual Integral
Learner (eq. 3) adapts the CPG's phi online from the tracking error between the network's
own delayed output (the forward model) and the measured joint positions.

Pure numpy, vectorised over ``n_sims``: one :meth:`LocomotionController.step` call computes
the commands of every simulation of a batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from locoadapt.control.cpg import SO2CPG, hz_to_phi, phi_to_hz
from locoadapt.control.dil import DILConfig, DualIntegralLearner
from locoadapt.control.network import CPGRBFNetwork
from locoadapt.control.rbf import RBFLayer


@dataclass(frozen=True)
class ControllerConfig:
    """Controller settings.

    Attributes:
        frequency_hz: CPG frequency at the start (fixed mode: for the whole run).
        adapt_frequency: True to let the DIL adapt phi online (section 2.3).
        observe_error: with a fixed frequency, still run the DIL as an observer, so that
            :attr:`LocomotionController.filtered_error` reports the error it would see.
        dil: DIL parameters (eq. 3).
        n_kernels: RBF kernels H (paper: 20).
        sigma2: RBF variance (paper: 0.04).
        learning_frequency_hz: frequency at which the RBF means are sampled (eq. 5; 0.30 Hz).
        control_rate_hz: controller rate (60 Hz).
        alpha: SO(2) amplitude parameter (1.01).
    """

    frequency_hz: float = 0.30
    adapt_frequency: bool = False
    observe_error: bool = False
    dil: DILConfig = field(default_factory=DILConfig)
    n_kernels: int = 20
    sigma2: float = 0.04
    learning_frequency_hz: float = 0.30
    control_rate_hz: float = 60.0
    alpha: float = 1.01


class LocomotionController:
    """CPG + CPG-RBF network (+ DIL) for ``n_sims`` simulations.

    Args:
        n_sims: batch size.
        base_weights: ``(H, J)`` or ``(n_sims, H, J)`` open-loop weights W_b0 (rad).
        module_weights: sequence of module weights W_bn, each like ``base_weights``.
        standing_pose: ``(L*J,)`` joint angles (rad) the network's offsets are added to.
        leg_phase: ``(L,)`` +1/-1 tripod phases.
        config: :class:`ControllerConfig`.
        joint_limits: ``(lower, upper)`` arrays ``(L*J,)`` (rad) the commands are clipped
            to (the servos' position limits), or None.
    """

    def __init__(
        self,
        n_sims: int,
        base_weights: np.ndarray,
        module_weights: Sequence[np.ndarray],
        standing_pose: np.ndarray,
        leg_phase: np.ndarray,
        config: ControllerConfig | None = None,
        joint_limits: tuple[np.ndarray, np.ndarray] | None = None,
    ):
        self.config = cfg = config or ControllerConfig()
        self.n_sims = n_sims
        rbf = RBFLayer.from_cpg(
            n_kernels=cfg.n_kernels, sigma2=cfg.sigma2,
            frequency_hz=cfg.learning_frequency_hz, control_rate_hz=cfg.control_rate_hz,
            alpha=cfg.alpha,
        )
        self.network = CPGRBFNetwork(rbf, base_weights, leg_phase, module_weights)
        self.standing_pose = np.asarray(standing_pose, dtype=float)
        self._phi0 = hz_to_phi(cfg.frequency_hz, cfg.control_rate_hz)
        self.cpg = SO2CPG(n_sims, phi=self._phi0, alpha=cfg.alpha)
        self.dil = (
            DualIntegralLearner(n_sims, self._phi0, cfg.dil)
            if cfg.adapt_frequency or cfg.observe_error else None
        )
        self.commands = np.tile(self.standing_pose, (n_sims, 1))
        self.joint_limits = joint_limits

    @property
    def n_modules(self) -> int:
        return self.network.n_modules

    @property
    def phi(self) -> np.ndarray:
        """(n_sims,) current CPG frequency parameter."""
        return self.cpg.phi

    @property
    def frequency_hz(self) -> np.ndarray:
        """(n_sims,) current nominal CPG frequency (Hz), phi * f_control / (2 pi)."""
        return phi_to_hz(self.cpg.phi, self.config.control_rate_hz)

    def set_frequency_hz(self, frequency_hz: np.ndarray | float, reset_dil: bool = False
                         ) -> None:
        """Give every simulation its own CPG frequency (Hz, (n_sims,) or a scalar), e.g.
        the matched controller's per-trial frequency. ``reset_dil``: the DIL restarts from
        it too (its phi_0); otherwise the DIL keeps its own state (a fixed controller that
        only observes the error)."""
        phi = hz_to_phi(np.broadcast_to(np.asarray(frequency_hz, dtype=float),
                                        (self.n_sims,)), self.config.control_rate_hz)
        self.cpg.phi = phi
        if reset_dil and self.dil is not None:
            self.dil.reset(phi0=self.cpg.phi)

    @property
    def filtered_error(self) -> np.ndarray:
        """(n_sims,) the DIL's low-pass filtered tracking error (0 without a DIL)."""
        return np.zeros(self.n_sims) if self.dil is None else self.dil.filtered_error.copy()

    def step(
        self, signals: np.ndarray | None = None, joint_pos: np.ndarray | None = None
    ) -> np.ndarray:
        """One control tick. ``signals`` (n, n_modules, L) module inputs S_n; ``joint_pos``
        (n, L*J) measured joint positions (rad, needed with the DIL). Returns the
        (n, L*J) joint targets (rad) to send now."""
        if self.dil is not None and joint_pos is not None:
            # eq. 3: the DIL compares the commands it sent (its forward model, delayed by
            # Delta_S inside the learner) with the measured joints, then sets phi
            phi = self.dil.step(self.commands, joint_pos)
            if self.config.adapt_frequency:
                self.cpg.phi = phi
        o = self.cpg.step()
        offsets = self.network(o, signals)
        commands = self.standing_pose + offsets.reshape(self.n_sims, -1)
        if self.joint_limits is not None:
            np.clip(commands, self.joint_limits[0], self.joint_limits[1], out=commands)
        self.commands = commands
        return commands
