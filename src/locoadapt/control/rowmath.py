"""Small products whose rows do not depend on the batch, by construction.

A simulation's numbers must not depend on which other simulations share its batch: a
PI^BB iteration split over a cluster's workers, a chunk of one rollout or the whole
batch must give the same rollouts bit for bit. BLAS cannot promise that. OpenBLAS picks
its kernel from the CPU at run time (``DYNAMIC_ARCH``; ``OPENBLAS_CORETYPE`` overrides
it), multiplies a single row with gemv and several with gemm, and blocks the sums of a
product differently for different shapes, so the last digit of a row can change with the
number of rows beside it (measured: under three of four kernels of OpenBLAS 0.3.31).

These helpers never call BLAS. They compute ``sum_k a[.., k] * b[.., k, ..]`` as an
elementwise product into a C-contiguous buffer whose first axis is ``k``, then sum over
that axis in index order (:func:`ordered_sum`): every output element is the same IEEE
expression ``((a_0 b_0 + a_1 b_1) + a_2 b_2) + ...`` whatever the batch size and the
kernel. numpy's elementwise multiply and add are correctly rounded per element (no fused
multiply-add across the two calls). The products here are small (``k`` is 5 to 40): a
few microseconds per controller tick (``benchmarks/bench_controller.py``).
"""

from __future__ import annotations

import numpy as np


def ordered_sum(p: np.ndarray) -> np.ndarray:
    """Sum of ``p`` over its first axis in index order: ``(p[0] + p[1]) + p[2] + ...``.

    numpy reduces the outermost axis of a C-contiguous array as a sequence of elementwise
    additions ``out += p[k]`` (pairwise summation applies only along a contiguous reduced
    axis, which is what the array becomes when fewer than two elements remain per slice;
    that case uses ``add.accumulate``, sequential by definition).
    ``tests/control/test_rowmath.py`` checks the order against a Python loop."""
    p = np.ascontiguousarray(p, dtype=float)
    if p.ndim == 0:
        raise ValueError("ordered_sum: expected an array with at least one axis")
    if p.shape[0] == 0:
        return np.zeros(p.shape[1:])
    if p[0].size >= 2:
        return np.add.reduce(p, axis=0)
    return np.add.accumulate(p, axis=0)[-1]


def rows_matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` with every row's sums in a fixed order (see the module docstring).

    ``a``: ``(n, K)``. ``b``: ``(K, M)``, shared by all rows, or ``(n, K, M)``, one
    matrix per row. Returns ``(n, M)`` (a new array)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim != 2 or b.ndim not in (2, 3) or b.shape[-2] != a.shape[1]:
        raise ValueError(f"rows_matmul: expected (n, K) @ (K, M) or (n, K, M), got "
                         f"{a.shape} and {b.shape}")
    if b.ndim == 3 and b.shape[0] != a.shape[0]:
        raise ValueError(f"rows_matmul: {a.shape[0]} rows but {b.shape[0]} matrices")
    n, k = a.shape
    bk = b[:, None, :] if b.ndim == 2 else b.transpose(1, 0, 2)  # (K, 1 or n, M)
    p = np.empty((k, n, b.shape[-1]))
    np.multiply(a.T[:, :, None], bk, out=p)
    return ordered_sum(p)


def rows_bmatmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched ``a @ b`` (``(n, P, K) @ (n, K, M) -> (n, P, M)``), sums in a fixed order."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim != 3 or b.ndim != 3 or a.shape[0] != b.shape[0] or a.shape[2] != b.shape[1]:
        raise ValueError(f"rows_bmatmul: expected (n, P, K) @ (n, K, M), got {a.shape} "
                         f"and {b.shape}")
    n, pp, k = a.shape
    p = np.empty((k, n, pp, b.shape[2]))
    np.multiply(a.transpose(2, 0, 1)[..., None], b.transpose(1, 0, 2)[:, :, None, :], out=p)
    return ordered_sum(p)


def rows_dot(a: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``a @ w`` for ``a`` ``(n, K)`` and a vector ``w`` ``(K,)``: ``(n,)``, fixed order."""
    a = np.asarray(a, dtype=float)
    w = np.asarray(w, dtype=float)
    if a.ndim != 2 or w.shape != (a.shape[1],):
        raise ValueError(f"rows_dot: expected (n, K) and (K,), got {a.shape} and {w.shape}")
    p = np.empty((a.shape[1], a.shape[0]))
    np.multiply(a.T, w[:, None], out=p)
    return ordered_sum(p)
