"""Cubic B-spline kernel (Eq. 6): normalisation, support, derivative, against a numpy twin."""
import math

import numpy as np
import pytest

from sphfdm.solver.kernels import cubic_dw, cubic_w


def w_twin(r, h, dim):
    """Slow, obvious numpy version of Eq. 6."""
    R = np.asarray(r) / h
    a = 1 / h if dim == 1 else 15 / (7 * math.pi * h * h)
    return a * np.where(R < 1, 2 / 3 - R ** 2 + R ** 3 / 2, np.where(R < 2, (2 - R) ** 3 / 6, 0.0))


@pytest.mark.parametrize("h", [0.1, 1.0, 2.5])
def test_integrates_to_one_in_1d(h):
    # Midpoint rule on 2e5 cells over [-2h, 2h]: quadrature error ~1e-10.
    x = np.linspace(-2 * h, 2 * h, 200_001)
    mid = 0.5 * (x[1:] + x[:-1])
    total = np.sum([cubic_w(abs(m), h, 1) for m in mid[::100]]) * (x[1] - x[0]) * 100
    assert total == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("h", [0.2, 1.0])
def test_integrates_to_one_in_2d(h):
    # Radial integral 2 pi int W r dr by a fine trapezoid rule (error ~1e-8).
    r = np.linspace(0, 2 * h, 40_001)
    f = np.array([cubic_w(v, h, 2) for v in r]) * r
    assert 2 * math.pi * np.trapezoid(f, r) == pytest.approx(1.0, abs=1e-7)


@pytest.mark.parametrize("dim", [1, 2])
def test_support_is_two_h_and_matches_twin(dim):
    h = 0.7
    r = np.linspace(0, 3 * h, 301)
    w = np.array([cubic_w(v, h, dim) for v in r])
    np.testing.assert_allclose(w, w_twin(r, h, dim), rtol=1e-14, atol=1e-15)
    assert np.all(w[r >= 2 * h] == 0) and np.all(w[r < 2 * h - 1e-12] > 0)
    assert cubic_dw(2 * h, h, dim) == 0.0 and cubic_dw(2.5 * h, h, dim) == 0.0


@pytest.mark.parametrize("dim", [1, 2])
def test_derivative_matches_finite_difference(dim):
    h, eps = 0.9, 1e-6
    for r in np.linspace(0.05, 1.95, 39) * h:
        fd = (cubic_w(r + eps, h, dim) - cubic_w(r - eps, h, dim)) / (2 * eps)
        assert cubic_dw(r, h, dim) == pytest.approx(fd, rel=1e-6, abs=1e-9)


def test_gradient_is_antisymmetric():
    """grad_i W_ij = dW/dr (x_i - x_j)/r = -grad_j W_ji for any pair."""
    rng = np.random.default_rng(1)
    h = 0.3
    for _ in range(20):
        xi, xj = rng.uniform(0, 1, 2), rng.uniform(0, 1, 2)
        r = np.linalg.norm(xi - xj)
        gi = cubic_dw(r, h, 2) * (xi - xj) / r
        gj = cubic_dw(r, h, 2) * (xj - xi) / r
        np.testing.assert_allclose(gi, -gj, rtol=0, atol=0)
