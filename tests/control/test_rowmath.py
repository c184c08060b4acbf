"""Fixed-order products (control/rowmath.py): the same bits as a sequential Python loop,
for any number of rows, one included; the products are the true products."""

from __future__ import annotations

import numpy as np
import pytest

from locoadapt.control.rowmath import ordered_sum, rows_bmatmul, rows_dot, rows_matmul


def _loop_sum(p: np.ndarray) -> np.ndarray:
    acc = np.array(p[0], dtype=float, copy=True)
    for k in range(1, p.shape[0]):
        acc = acc + p[k]
    return acc


@pytest.mark.parametrize("shape", [(40, 1), (40, 2), (9, 1, 1), (200, 3), (20, 1, 2, 9),
                                   (20, 8, 2, 9), (5, 1, 40), (1, 4), (2, 1)])
def test_ordered_sum_is_the_sequential_sum(shape):
    """Long enough (40, 200 terms) that numpy's pairwise summation would differ."""
    p = np.random.default_rng(0).lognormal(0, 3, shape)
    np.testing.assert_array_equal(ordered_sum(p), _loop_sum(p))


def test_pairwise_summation_would_differ():
    """The premise of the test above: numpy's own 1-D sum is not the sequential sum."""
    p = np.random.default_rng(0).lognormal(0, 3, 200)
    assert p.sum() != _loop_sum(p[:, None])[0]


@pytest.mark.parametrize("n", [1, 2, 7])
def test_products_are_products_and_row_independent(n):
    rng = np.random.default_rng(n)
    a, b, bb = rng.normal(size=(n, 40)), rng.normal(size=(40, 18)), rng.normal(size=(n, 40, 18))
    np.testing.assert_allclose(rows_matmul(a, b), a @ b, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rows_matmul(a, bb), np.einsum("nk,nkm->nm", a, bb),
                               rtol=1e-12, atol=1e-12)
    c = rng.normal(size=(n, 6, 5))
    d = rng.normal(size=(n, 5, 3))
    np.testing.assert_allclose(rows_bmatmul(c, d), c @ d, rtol=1e-12, atol=1e-12)
    w = rng.normal(size=40)
    np.testing.assert_allclose(rows_dot(a, w), a @ w, rtol=1e-12, atol=1e-12)
    for i in range(n):   # each row alone gives the same bits as in the batch
        np.testing.assert_array_equal(rows_matmul(a[i:i + 1], b), rows_matmul(a, b)[i:i + 1])
        np.testing.assert_array_equal(rows_matmul(a[i:i + 1], bb[i:i + 1]),
                                      rows_matmul(a, bb)[i:i + 1])
        np.testing.assert_array_equal(rows_bmatmul(c[i:i + 1], d[i:i + 1]),
                                      rows_bmatmul(c, d)[i:i + 1])
        np.testing.assert_array_equal(rows_dot(a[i:i + 1], w), rows_dot(a, w)[i:i + 1])


def test_shapes_are_checked():
    with pytest.raises(ValueError, match="rows_matmul"):
        rows_matmul(np.ones((2, 3)), np.ones((4, 5)))
    with pytest.raises(ValueError, match="rows_dot"):
        rows_dot(np.ones((2, 3)), np.ones(4))
    with pytest.raises(ValueError, match="rows_bmatmul"):
        rows_bmatmul(np.ones((2, 3, 4)), np.ones((3, 4, 5)))
