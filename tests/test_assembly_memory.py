"""The lean assembly path equals the array path it replaced: the fused Morris/Eq. 4 rows against
the pair arrays (kernel_pairs + second_moment), the part-by-part CSR against scipy's COO route."""
import numpy as np
import pytest
import scipy.sparse as sp

from sphfdm.solver.operators import eq4_pairs, morris_pairs, morris_rows, second_moment
from sphfdm.solver.triplets import csr_from_triplets


def pair_path(points, rows, h, volume, alpha, normalize, laplacian):
    """The rows as the pair arrays give them: w_ij per pair, M_i by bincount, then alpha_i w_ij."""
    i, j, w_raw = (morris_pairs if laplacian == "eq5" else eq4_pairs)(points, rows, h, volume)
    w = w_raw / second_moment(points, i, j, w_raw, len(points))[i] if normalize else w_raw
    c = alpha[i] * w
    diag = np.bincount(i, c, minlength=len(points))
    return np.concatenate([i, rows]), np.concatenate([j, rows]), np.concatenate([c, -diag[rows]])


def jittered_lattice(dim, m, seed):
    g = np.arange(m) / (m - 1)
    pts = np.stack(np.meshgrid(*([g] * dim), indexing="ij"), -1).reshape(-1, dim)
    return pts + np.random.default_rng(seed).uniform(-0.2, 0.2, pts.shape) / (m - 1), 1.0 / (m - 1)


@pytest.mark.parametrize("laplacian", ["eq5", "eq4"])
@pytest.mark.parametrize("normalize", [False, True])
@pytest.mark.parametrize("dim, m", [(1, 400), (2, 40), (3, 11)])
def test_fused_rows_equal_the_pair_arrays(dim, m, normalize, laplacian):
    # 1D and 2D bit for bit (the same arithmetic in the same order). 3D to 1e-13 relative to the
    # largest weight: numpy's einsum sums the three squares of |dx|^2 in another order, one
    # rounding of M_i (about 1e-16 relative) apart.
    pts, dx = jittered_lattice(dim, m, seed=dim)
    rows = np.flatnonzero(np.random.default_rng(5).uniform(size=len(pts)) < 0.6)
    alpha = np.random.default_rng(6).uniform(0.5, 2.0, len(pts))
    args = (pts, rows, 1.2 * dx, dx ** dim, alpha, normalize)
    expected = pair_path(*args, laplacian)
    got = morris_rows(*args, laplacian=laplacian)
    np.testing.assert_array_equal(got[0], expected[0])
    np.testing.assert_array_equal(got[1], expected[1])
    if dim < 3:
        np.testing.assert_array_equal(got[2], expected[2])
    else:
        np.testing.assert_allclose(got[2], expected[2], rtol=0, atol=1e-13 * np.abs(expected[2]).max())


def random_parts(seed, n_rows, n_cols, duplicates):
    rng = np.random.default_rng(seed)
    parts = []
    for size in (500, 1, 2000):
        rows = rng.integers(0, n_rows, size)
        cols = rng.integers(0, n_cols, size) if duplicates else None
        if not duplicates:  # distinct (row, col) pairs, as the particle rows have
            flat = rng.choice(n_rows * n_cols, size, replace=False)
            rows, cols = flat // n_cols, flat % n_cols
        vals = rng.normal(size=size)
        vals[::17] = 0.0  # explicit zeros are kept, as scipy keeps them
        parts.append((rows.astype(np.int64), cols.astype(np.int64), vals))
    return parts


@pytest.mark.parametrize("seed", [0, 1])
def test_csr_from_triplets_equals_scipy_without_duplicates(seed):
    # exactly scipy's matrix: the same indptr, indices (and their dtype) and data, bit for bit
    n_ext, n_rows, n_cols = 300, 200, 300
    parts = random_parts(seed, n_ext, n_cols, duplicates=False)
    row_of = np.random.default_rng(9).permutation(n_ext)
    row_of[row_of >= n_rows] = -1
    parts = [(r[row_of[r] >= 0], c[row_of[r] >= 0], v[row_of[r] >= 0]) for r, c, v in parts]
    rows, cols, vals = (np.concatenate(p) for p in zip(*parts))
    expected = sp.csr_matrix((vals, (row_of[rows], cols)), shape=(n_rows, n_cols))
    got = csr_from_triplets(list(parts), row_of, (n_rows, n_cols))
    for name in ("indptr", "indices", "data"):
        np.testing.assert_array_equal(getattr(got, name), getattr(expected, name))
        assert getattr(got, name).dtype == getattr(expected, name).dtype


def test_csr_from_triplets_sums_duplicates_and_empties_its_input():
    # with duplicates the sum order may differ from scipy's: equal to 1e-15 relative per entry
    parts = random_parts(3, 50, 40, duplicates=True)
    rows, cols, vals = (np.concatenate(p) for p in zip(*parts))
    expected = sp.csr_matrix((vals, (rows, cols)), shape=(50, 40))
    given = list(parts)
    got = csr_from_triplets(given, np.arange(50), (50, 40))
    assert given == []
    np.testing.assert_array_equal(got.indptr, expected.indptr)
    np.testing.assert_array_equal(got.indices, expected.indices)
    np.testing.assert_allclose(got.data, expected.data, rtol=1e-15, atol=1e-15)


def test_csr_from_triplets_refuses_a_row_without_a_matrix_row():
    with pytest.raises(ValueError, match="no matrix row"):
        csr_from_triplets([(np.array([0, 1]), np.array([0, 0]), np.ones(2))], np.array([0, -1]), (1, 1))
