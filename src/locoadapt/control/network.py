"""CPG-RBF network with shunting sub-behaviour modules (paper eqs. 4-6).

Indirect ("centralized") encoding: one ``(H, J)`` weight set, ``J`` = joint types per leg
(TC, CF, FT on MORF), is shared by all legs. Legs with phase ``+1`` read the RBF
activations of the CPG output ``o``, legs with phase ``-1`` those of ``-o``: for the
point-symmetric SO(2) cycle ``-o`` is the state exactly half a period later, so the two
tripods play the same pattern in anti-phase with no delay line, and the relation holds
instantly through frequency changes.

Eq. 6 with sub-behaviour modules ``n = 1..N`` (shunting inhibition: RBF output times the
sensory signal of the leg)::

    M[leg, j] = sum_h oP[leg, h] * (W_b0[h, j] + sum_n S[n, leg] * W_bn[h, j])

Weights may also carry a leading batch axis ``(n_sims, H, J)`` (one weight set per
simulation, e.g. the perturbed policies of a PI^BB iteration); calls must then pass
exactly ``n_sims`` CPG outputs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from locoadapt.control.cpg import cpg_cycle, hz_to_phi
from locoadapt.control.rbf import DEFAULT_LEARNING_FREQUENCY_HZ, RBFLayer
from locoadapt.control.rowmath import ordered_sum, rows_bmatmul, rows_matmul


def vector_to_weights(vec: np.ndarray, n_kernels: int, n_joint_types: int) -> np.ndarray:
    """A PI^BB parameter vector ``(H*J,)`` as ``(H, J)`` weights (kernel-major:
    ``vec[h * J + j] = weights[h, j]``; a copy).

    Raises ValueError if ``vec`` does not hold ``n_kernels * n_joint_types`` values."""
    vec = np.asarray(vec, dtype=float)
    expected = int(n_kernels) * int(n_joint_types)
    if vec.ndim != 1 or vec.size != expected:
        raise ValueError(
            f"weights vector: expected {expected} values ({n_kernels} kernels x "
            f"{n_joint_types} joint types), got shape {vec.shape}"
        )
    return vec.reshape(int(n_kernels), int(n_joint_types)).copy()


class CPGRBFNetwork:
    """CPG-RBF network, indirect encoding, with shunting modules (eqs. 4-6).

    Parameters
    ----------
    rbf:
        The RBF layer (``H`` kernels on the CPG output).
    base_weights:
        ``(H, J)`` open-loop weights ``W_b0`` in rad (or ``(n_sims, H, J)``, one set per
        simulation). Copied.
    leg_phase:
        ``(L,)`` of ``+1`` / ``-1``: which CPG state a leg reads (``o`` or ``-o``), e.g.
        the robot's tripod phases.
    module_weights:
        Sequence of ``N`` module weight arrays ``W_bn`` shaped like ``base_weights``
        (batched or not, independently). Copied.

    Calling the network returns joint offsets in rad, ``(n_sims, L, J)``, leg-major;
    ``out.reshape(n_sims, L * J)`` is the leg-major joint vector of the robot spec. The
    controller adds the standing pose.
    """

    def __init__(
        self,
        rbf: RBFLayer,
        base_weights: np.ndarray,
        leg_phase: np.ndarray | Sequence[float],
        module_weights: Sequence[np.ndarray] = (),
    ) -> None:
        if not isinstance(rbf, RBFLayer):
            raise ValueError(f"rbf: expected an RBFLayer, got {type(rbf).__name__}")
        self._rbf = rbf
        h = rbf.n_kernels
        base = self._check_weights(base_weights, "base_weights", h, None)
        n_jt = base.shape[-1]
        modules = tuple(
            self._check_weights(w, f"module_weights[{i}]", h, n_jt)
            for i, w in enumerate(module_weights)
        )
        phase = np.array(leg_phase, dtype=float)
        if phase.ndim != 1 or phase.size < 1 or not np.all(np.abs(phase) == 1.0):
            raise ValueError(f"leg_phase: expected a (L,) array of +1/-1, got {phase}")
        phase.setflags(write=False)
        self._leg_phase = phase
        self._leg_src = (phase < 0).astype(np.intp)  # 0 -> activations of o, 1 -> of -o
        self._base = base
        self._modules = modules
        self._n_jt = n_jt

        # Exponent of eq. 4 for s * o (s = +1, -1), expanded so that one matmul gives
        # both signs:  -|s o - mu|^2 / sigma2 = (2 s o.mu - o0^2 - o1^2 - |mu|^2) / sigma2
        # = z @ lin with z = (o0, o1, o0^2, o1^2, 1); lin is (5, 2H): [sign +1 | sign -1].
        mu, s2 = rbf.means, rbf.sigma2
        lin = np.empty((5, 2 * h))
        lin[0:2, :h] = 2.0 * mu.T / s2
        lin[0:2, h:] = -2.0 * mu.T / s2
        lin[2:4] = -1.0 / s2
        lin[4] = np.tile(-np.einsum("hi,hi->h", mu, mu) / s2, 2)
        self._lin = lin
        self._z: np.ndarray | None = None  # (n, 5) buffer, last column 1

        # all weights side by side, W_all: (..., H, (1+N)*J), so that for both signs s
        # y[n, s, m, j] = sum_h act_s[n, h] W_bm[h, j] is one product of act (n, 2, H).
        blocks = [base, *modules]
        batch = [b.shape[0] for b in blocks if b.ndim == 3]
        if batch and any(b != batch[0] for b in batch):
            raise ValueError(f"module_weights: batch sizes {batch} of the weights differ")
        self._weight_batch = batch[0] if batch else None
        lead = () if self._weight_batch is None else (self._weight_batch,)
        w_all = np.concatenate([np.broadcast_to(b, (*lead, h, n_jt)) for b in blocks], axis=-1)
        # (H, 1, 1, K) shared or (H, n, 1, K) batched: the sum over kernels h comes first
        self._w_all = (w_all[:, None, None, :] if self._weight_batch is None
                       else w_all.transpose(1, 0, 2)[:, :, None, :])
        # per-leg mixing matrix C[n, leg, s, m] (flattened over s, m): out = C @ y, with
        # C = 1 at (src(leg), m=0), S[n, m, leg] at (src(leg), m>0) and 0 on the other sign.
        self._legs = np.arange(phase.size)
        self._coef: np.ndarray | None = None
        self._prod: np.ndarray | None = None  # (H, n, 2, K) product buffer

    @staticmethod
    def _check_weights(w, name: str, h: int, n_jt: int | None) -> np.ndarray:
        w = np.array(w, dtype=float)
        if w.ndim not in (2, 3) or w.shape[-2] != h or (n_jt is not None and w.shape[-1] != n_jt):
            want = f"({h}, {'J' if n_jt is None else n_jt})"
            raise ValueError(
                f"{name}: expected an {want} array (or with a leading n_sims axis), "
                f"got shape {w.shape}"
            )
        if not np.all(np.isfinite(w)):
            raise ValueError(f"{name}: expected finite weights, got NaN or inf")
        w.setflags(write=False)
        return w

    # --- properties ---------------------------------------------------------------
    @property
    def rbf(self) -> RBFLayer:
        """The RBF layer."""
        return self._rbf

    @property
    def n_modules(self) -> int:
        """Number of sub-behaviour modules N."""
        return len(self._modules)

    @property
    def n_legs(self) -> int:
        """Number of legs L (length of ``leg_phase``)."""
        return self._leg_phase.size

    @property
    def n_joint_types(self) -> int:
        """Joints per leg J."""
        return self._n_jt

    @property
    def n_kernels(self) -> int:
        """RBF kernels H."""
        return self._rbf.n_kernels

    @property
    def leg_phase(self) -> np.ndarray:
        """``(L,)`` leg phases (+1 / -1), a copy."""
        return self._leg_phase.copy()

    @property
    def base_weights(self) -> np.ndarray:
        """``W_b0`` (a copy), ``(H, J)`` or ``(n_sims, H, J)``."""
        return self._base.copy()

    @property
    def module_weights(self) -> tuple[np.ndarray, ...]:
        """``(W_b1, ..., W_bN)`` (copies)."""
        return tuple(w.copy() for w in self._modules)

    # --- evaluation ---------------------------------------------------------------
    def _signed_activations(self, cpg_output: np.ndarray) -> np.ndarray:
        """``(n, 2H)``: activations of ``o`` (first H) and ``-o`` (last H), eq. 4."""
        o = np.asarray(cpg_output, dtype=float)
        if o.ndim != 2 or o.shape[1] != 2:
            raise ValueError(f"cpg_output: expected an (n_sims, 2) array, got shape {o.shape}")
        z = self._z
        if z is None or z.shape[0] != o.shape[0]:
            z = self._z = np.ones((o.shape[0], 5))
        z[:, 0:2] = o
        np.square(o, out=z[:, 2:4])
        e = rows_matmul(z, self._lin)
        return np.exp(e, out=e)

    def __call__(self, cpg_output: np.ndarray, signals: np.ndarray | None = None) -> np.ndarray:
        """Motor outputs (eq. 6), rad offsets, ``(n_sims, L, J)`` (a new array).

        ``cpg_output``: ``(n_sims, 2)``. ``signals``: ``(n_sims, n_modules, L)`` sensory
        signals ``S_n`` per module and leg, or ``None`` (all zero: base pattern only).
        """
        a = self._signed_activations(cpg_output)
        n = a.shape[0]
        n_mod, n_legs, n_jt = len(self._modules), self._leg_phase.size, self._n_jt
        if self._weight_batch is not None and n != self._weight_batch:
            raise ValueError(
                f"cpg_output: the weights are batched for {self._weight_batch} sims, got {n}"
            )
        # (H, n, 2, 1) * (H, .., 1, K) summed over h in a fixed order: (n, 2 * (1+N) * J)
        h, k = self._w_all.shape[0], self._w_all.shape[-1]
        prod = self._prod
        if prod is None or prod.shape[1] != n:
            prod = self._prod = np.empty((h, n, 2, k))
        np.multiply(a.reshape(n, 2, h).transpose(2, 0, 1)[..., None], self._w_all, out=prod)
        y = ordered_sum(prod).reshape(n, -1)
        if signals is None or n_mod == 0:
            if signals is not None and np.shape(signals) != (n, 0, n_legs):
                raise ValueError(
                    f"signals: expected shape ({n}, 0, {n_legs}), got {np.shape(signals)}"
                )
            return y.reshape(n, 2, 1 + n_mod, n_jt)[:, self._leg_src, 0, :]
        signals = np.asarray(signals, dtype=float)
        if signals.shape != (n, n_mod, n_legs):
            raise ValueError(
                f"signals: expected shape ({n}, {n_mod}, {n_legs}), got {signals.shape}"
            )
        coef = self._coef
        if coef is None or coef.shape[0] != n:
            coef = self._coef = np.zeros((n, n_legs, 2, 1 + n_mod))
            coef[:, self._legs, self._leg_src, 0] = 1.0
        coef[:, self._legs, self._leg_src, 1:] = signals.transpose(0, 2, 1)
        return rows_bmatmul(
            coef.reshape(n, n_legs, 2 * (1 + n_mod)), y.reshape(n, 2 * (1 + n_mod), n_jt)
        )

    def __repr__(self) -> str:
        return (
            f"CPGRBFNetwork(n_kernels={self.n_kernels}, n_legs={self.n_legs}, "
            f"n_joint_types={self.n_joint_types}, n_modules={self.n_modules})"
        )


def fit_pattern_weights(
    rbf: RBFLayer,
    pattern: Callable[[np.ndarray], np.ndarray],
    frequency_hz: float = DEFAULT_LEARNING_FREQUENCY_HZ,
    n_points: int = 400,
    ridge: float = 1e-6,
) -> np.ndarray:
    """Least-squares ``(H, J)`` weights whose output over one CPG cycle follows ``pattern``.

    ``pattern(theta)`` maps the cycle phase ``theta`` ``(P,)`` in rad (0 at the start
    state ``(A, 0)``, growing by ``2 pi`` per period; ``P = n_points``) to joint offsets
    ``(P, J)`` in rad. The cycle is :func:`~locoadapt.control.cpg.cpg_cycle` at
    ``frequency_hz`` (60 Hz control, ``alpha = 1.01``); ``ridge`` is a Tikhonov term.
    Handy for hand-made gaits (initial weights, tests, demos).
    """
    cycle = cpg_cycle(float(hz_to_phi(frequency_hz)), int(n_points))
    theta = np.arange(int(n_points)) * (2.0 * np.pi / int(n_points))
    target = np.asarray(pattern(theta), dtype=float)
    if target.ndim != 2 or target.shape[0] != int(n_points):
        raise ValueError(
            f"pattern: expected a ({n_points}, J) array for {n_points} phases, got {target.shape}"
        )
    act = rbf(cycle)
    lhs = act.T @ act + ridge * np.eye(rbf.n_kernels)
    return np.linalg.solve(lhs, act.T @ target)
