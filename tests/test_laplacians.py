"""The interior Laplacians of ``solver.operators`` (eq5 Morris, eq4 kernel second derivative,
fatehi consistent) on lattices and on jittered (disordered) particle sets."""
import math

import numpy as np
import pytest
import scipy.sparse as sp

from sphfdm.solver.kernels import cubic_d2w, cubic_dw, cubic_laplacian
from sphfdm.solver.operators import LAPLACIANS, eq4_pairs, morris_rows

QUADRATIC_LAPLACIAN = 8.0  # lap (x^2 + 3 y^2 + x y)


def quadratic(p):
    return p[:, 0] ** 2 + 3 * p[:, 1] ** 2 + p[:, 0] * p[:, 1]


def particles(m=25, jitter=0.0, seed=3, dim=2):
    """The lattice of m^dim nodes on the unit square (line), interior nodes jittered by up to
    jitter*dx per axis; returns (points, dx)."""
    dx = 1.0 / (m - 1)
    axis = np.arange(m) * dx
    if dim == 1:
        pts = axis[:, None]
    else:
        gx, gy = np.meshgrid(axis, axis, indexing="xy")
        pts = np.column_stack([gx.ravel(), gy.ravel()])
    rng = np.random.Generator(np.random.PCG64(seed))
    return pts + rng.uniform(-jitter * dx, jitter * dx, size=pts.shape), dx


def interior(pts, dx, kappa):
    """Rows whose whole support (2h, plus the jitter) lies inside the box."""
    wall = np.min(np.minimum(pts, 1.0 - pts), axis=1)
    return np.flatnonzero(wall > 2 * kappa * dx + dx)


def apply(pts, rows, dx, kappa, laplacian, normalize, T, corrected=False):
    r, c, v = morris_rows(pts, rows, kappa * dx, dx ** pts.shape[1], np.ones(len(pts)), normalize, corrected,
                          laplacian=laplacian)
    L = sp.csr_matrix((v, (r, c)), shape=(len(pts), len(pts)))
    return (L @ T)[rows]


def test_kernel_second_derivative_matches_finite_differences():
    h, eps = 0.7, 1e-6
    for dim in (1, 2):
        for r in np.linspace(0.05, 1.95, 39) * h:
            fd = (cubic_dw(r + eps, h, dim) - cubic_dw(r - eps, h, dim)) / (2 * eps)
            assert cubic_d2w(r, h, dim) == pytest.approx(fd, rel=1e-5, abs=1e-9)
            assert cubic_laplacian(r, h, dim) == pytest.approx(fd + (dim - 1) * cubic_dw(r, h, dim) / r, rel=1e-5,
                                                               abs=1e-9)
        assert cubic_d2w(2.0 * h, h, dim) == 0.0


def test_kernel_laplacian_integrates_to_zero_and_its_second_moment_to_2d():
    """int lap W dV = 0 and int lap W r^2 dV = 2 d (so L(|x|^2) -> 2d) for the 2D kernel."""
    h = 1.0
    r = np.linspace(0, 2 * h, 200001)[1:]
    lap = np.array([cubic_laplacian(x, h, 2) for x in r])
    ring = 2 * math.pi * r
    assert np.trapezoid(lap * ring, r) == pytest.approx(0.0, abs=1e-6)
    assert np.trapezoid(lap * r ** 2 * ring, r) == pytest.approx(4.0, rel=1e-6)


@pytest.mark.parametrize("kappa", [1.2, 1.5, 2.0])
@pytest.mark.parametrize("jitter", [0.1, 0.3, 0.45])
def test_fatehi_is_exact_on_quadratics_on_a_disordered_set(kappa, jitter):
    pts, dx = particles(m=25, jitter=jitter)
    rows = interior(pts, dx, kappa)
    assert len(rows) > 20
    L = apply(pts, rows, dx, kappa, "fatehi", True, quadratic(pts))
    assert np.max(np.abs(L - QUADRATIC_LAPLACIAN)) < 1e-9  # rounding: ~1e-12 relative to the weights
    # linear fields and constants give zero, the flags change nothing
    assert np.max(np.abs(apply(pts, rows, dx, kappa, "fatehi", True, 2 + pts[:, 0] - 3 * pts[:, 1]))) < 1e-9
    np.testing.assert_array_equal(L, apply(pts, rows, dx, kappa, "fatehi", False, quadratic(pts), corrected=True))


def test_fatehi_is_exact_in_1d_and_independent_of_the_volume():
    pts, dx = particles(m=41, jitter=0.3, dim=1)
    rows = interior(pts, dx, 1.2)
    T = 1 + pts[:, 0] + 5 * pts[:, 0] ** 2
    L = apply(pts, rows, dx, 1.2, "fatehi", True, T)
    assert np.max(np.abs(L - 10.0)) < 1e-9
    r, c, v = morris_rows(pts, rows, 1.2 * dx, 3.7 * dx, np.ones(len(pts)), True, laplacian="fatehi")
    L2 = (sp.csr_matrix((v, (r, c)), shape=(len(pts),) * 2) @ T)[rows]
    np.testing.assert_allclose(L2, L, rtol=1e-10)


@pytest.mark.parametrize("laplacian", ["eq5", "eq4"])
@pytest.mark.parametrize("kappa", [1.2, 1.5, 2.0])
def test_normalised_eq5_and_eq4_are_exact_on_the_lattice(laplacian, kappa):
    pts, dx = particles(m=25, jitter=0.0)
    rows = interior(pts, dx, kappa)
    L = apply(pts, rows, dx, kappa, laplacian, True, quadratic(pts))
    assert np.max(np.abs(L - QUADRATIC_LAPLACIAN)) < 1e-10


def test_raw_eq5_and_eq4_have_the_lattice_moment_error():
    """Raw operators on the lattice: L(q) = 8 M with M the operator's own second moment, so the
    error is the O(1) moment error at fixed kappa (eq5 at kappa = 1.2: 2 % too large in 1D)."""
    pts, dx = particles(m=25, jitter=0.0)
    rows = interior(pts, dx, 1.2)
    e5 = apply(pts, rows, dx, 1.2, "eq5", False, quadratic(pts)) - QUADRATIC_LAPLACIAN
    e4 = apply(pts, rows, dx, 1.2, "eq4", False, quadratic(pts)) - QUADRATIC_LAPLACIAN
    assert 1e-3 < np.max(np.abs(e5)) < 0.2 and np.ptp(e5) < 1e-9
    assert 1e-3 < np.max(np.abs(e4)) < 1.0 and np.ptp(e4) < 1e-9


def test_eq5_and_eq4_are_inconsistent_on_a_disordered_set():
    """Jitter breaks the lattice symmetry that cancels the first moment sum_j w_ij Dx_ij: the
    error of eq5/eq4 on a quadratic is O(E |grad T| / h) and grows under refinement, while the
    consistent operator stays exact."""
    errors = {}
    for m in (17, 33, 65):
        pts, dx = particles(m=m, jitter=0.2)
        rows = interior(pts, dx, 1.2)
        for lap in ("eq5", "eq4"):
            for normalize in (False, True):
                L = apply(pts, rows, dx, 1.2, lap, normalize, quadratic(pts))
                errors[lap, normalize, m] = np.max(np.abs(L - QUADRATIC_LAPLACIAN))
    for lap in ("eq5", "eq4"):
        for normalize in (False, True):
            assert errors[lap, normalize, 17] > 1.0
            assert errors[lap, normalize, 65] > 2.0 * errors[lap, normalize, 17]  # ~ 1/dx


def test_eq4_weights_are_the_kernel_laplacian_and_conserve_constants():
    pts, dx = particles(m=17, jitter=0.2)
    rows = interior(pts, dx, 1.5)
    i, j, w = eq4_pairs(pts, rows, 1.5 * dx, dx * dx)
    r = np.linalg.norm(pts[j] - pts[i], axis=1)
    np.testing.assert_allclose(w, [dx * dx * cubic_laplacian(x, 1.5 * dx, 2) for x in r], rtol=1e-13)
    for lap in LAPLACIANS:
        assert np.max(np.abs(apply(pts, rows, dx, 1.5, lap, True, np.full(len(pts), 3.25)))) < 1e-8


def test_unknown_laplacian_is_an_error():
    pts, dx = particles(m=17)
    with pytest.raises(ValueError, match="unknown laplacian"):
        morris_rows(pts, np.array([100]), 1.2 * dx, dx * dx, np.ones(len(pts)), True, laplacian="eq6")
