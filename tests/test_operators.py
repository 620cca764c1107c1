"""Interior Laplacians: Morris raw vs normalised (docs/method.md), CSPM correction and FDM rows."""
import math

import numpy as np
import pytest
import scipy.sparse as sp

from sphfdm.solver.operators import fdm_rows, harmonic_mean, morris_pairs, morris_rows, pair_balance, second_moment
from sphfdm.core.lattice import Lattice
from sphfdm.core.registry import get_case


def dw_twin(r, h, dim):
    R = r / h
    a = 1 / h if dim == 1 else 15 / (7 * math.pi * h * h)
    return a / h * np.where(R < 1, -2 * R + 1.5 * R ** 2, np.where(R < 2, -0.5 * (2 - R) ** 2, 0.0))


def lattice(dim, n=21):
    return Lattice.for_problem(get_case("dirichlet-1d" if dim == 1 else "dirichlet-2d"), n)


def operator(lat, rows, kappa, normalize, corrected=False):
    r, c, v = morris_rows(lat.nodes, rows, kappa * lat.dx, lat.volume, np.ones(lat.size), normalize, corrected)
    return sp.csr_matrix((v, (r, c)), shape=(lat.size, lat.size))


def centre(lat):
    return np.array([lat.size // 2])


@pytest.mark.parametrize("dim", [1, 2])
def test_weights_match_numpy_twin(dim):
    lat = lattice(dim)
    h = 1.3 * lat.dx
    i, j, w = morris_pairs(lat.nodes, np.arange(lat.size), h, lat.volume)
    r = np.linalg.norm(lat.nodes[j] - lat.nodes[i], axis=1)
    np.testing.assert_allclose(w, -2 * lat.volume * dw_twin(r, h, dim) / r, rtol=1e-13)
    assert np.all(w >= 0)


def test_raw_moment_factor_1d():
    """Discrete second moment of the Morris weights: 1 at kappa = 1 and 2, ~1.022 at 1.2."""
    lat = lattice(1)
    for kappa, expected, tol in ((1.0, 1.0, 1e-13), (2.0, 1.0, 1e-13), (1.2, 1.022, 5e-4)):
        i, j, w = morris_pairs(lat.nodes, centre(lat), kappa * lat.dx, lat.volume)
        M = second_moment(lat.nodes, i, j, w, lat.size)[centre(lat)][0]
        assert M == pytest.approx(expected, abs=tol)
    # Independent closed form at kappa = 1.2: pairs at r = dx, 2dx (R = 1/1.2, 2/1.2).
    h = 1.2
    closed = sum(-2 * dw_twin(np.float64(s), h, 1) * s for s in (1.0, 2.0))
    i, j, w = morris_pairs(lat.nodes / lat.dx, centre(lat), h, 1.0)
    assert second_moment(lat.nodes / lat.dx, i, j, w, lat.size)[centre(lat)][0] == pytest.approx(closed, rel=1e-13)


@pytest.mark.parametrize("dim", [1, 2])
@pytest.mark.parametrize("kappa", [1.2, 1.5])
def test_normalised_is_exact_on_quadratics_and_raw_is_off_by_the_moment(dim, kappa):
    lat = lattice(dim)
    x = lat.nodes[:, 0]
    y = lat.nodes[:, 1] if dim == 2 else np.zeros(lat.size)
    rows = centre(lat)
    norm = operator(lat, rows, kappa, True)
    raw = operator(lat, rows, kappa, False)
    fields = {"x2": (x ** 2, 2.0), "lin": (3 * x - 2, 0.0), "one": (np.ones_like(x), 0.0)}
    if dim == 2:
        fields.update({"y2": (y ** 2, 2.0), "xy": (x * y, 0.0), "mix": (x ** 2 + 3 * y ** 2 - x * y, 8.0)})
    i, j, w = morris_pairs(lat.nodes, rows, kappa * lat.dx, lat.volume)
    M = second_moment(lat.nodes, i, j, w, lat.size)[rows][0]
    for T, lap in fields.values():
        assert (norm @ T)[rows][0] == pytest.approx(lap, abs=1e-9)  # sign check: x^2 -> +2
        assert (raw @ T)[rows][0] == pytest.approx(lap * M, abs=1e-9)  # raw = M x exact (lattice isotropy)


@pytest.mark.parametrize("dim", [1, 2])
def test_cspm_is_exact_on_linear_fields_at_truncated_particles(dim):
    lat = lattice(dim)
    near = np.flatnonzero(lat.near_boundary(2.4 * lat.dx) & ~lat.on_boundary())
    L = operator(lat, near, 1.2, True, corrected=True)
    x = lat.nodes[:, 0]
    y = lat.nodes[:, 1] if dim == 2 else np.zeros(lat.size)
    np.testing.assert_allclose((L @ (2 * x - 3 * y + 1))[near], 0.0, atol=1e-9)
    # the uncorrected truncated operator is not: a first-moment error of order 1/h
    L_plain = operator(lat, near, 1.2, True)
    assert np.max(np.abs((L_plain @ (2 * x + 1))[near])) > 1.0


@pytest.mark.parametrize("dim", [1, 2])
def test_fdm_rows_exact_on_quadratics(dim):
    lat = lattice(dim)
    rows = np.flatnonzero(~lat.on_boundary())
    r, c, v = fdm_rows(lat, rows, np.full(lat.size, 2.0))
    L = sp.csr_matrix((v, (r, c)), shape=(lat.size, lat.size))
    x = lat.nodes[:, 0]
    T = x ** 2 + (lat.nodes[:, 1] ** 2 if dim == 2 else 0)
    np.testing.assert_allclose((L @ T)[rows], 2.0 * 2.0 * dim, rtol=1e-9)  # alpha = 2


@pytest.mark.parametrize("seed", range(3))
def test_pair_balance_has_the_bits_of_the_bincount_it_replaces(seed):
    """``pair_balance`` (the nonlinear heat balance's jitted pair sum) sums in pair order with the
    operations of np.bincount(row, c * harmonic_mean(k_i, k_j) * (T_j - T_i)): the same bits
    (exact equality; 5000 random pairs over 300 particles, rows repeated and out of order)."""
    rng = np.random.default_rng(seed)
    n, pairs = 300, 5000
    i = rng.integers(0, n, pairs)
    j = rng.integers(0, n, pairs)
    row = rng.integers(0, 250, pairs)
    c, k, T = rng.uniform(1e2, 1e4, pairs), rng.uniform(0.5, 60.0, n), rng.uniform(250.0, 900.0, n)
    expected = np.bincount(row, c * harmonic_mean(k[i], k[j]) * (T[j] - T[i]), minlength=250)
    assert pair_balance(row, i, j, c, k, T, 250).view(np.int64).tolist() == expected.view(np.int64).tolist()
