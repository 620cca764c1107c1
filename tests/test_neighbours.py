"""Cell-list neighbour lists equal a brute-force search."""
import numpy as np
import pytest

from sphfdm.solver.neighbours import neighbour_lists


def brute(points, radius):
    diff = points[:, None, :] - points[None, :, :]
    d2 = np.sum(diff * diff, axis=-1)
    np.fill_diagonal(d2, np.inf)
    return [np.flatnonzero(row < radius * radius) for row in d2]


@pytest.mark.parametrize("dim", [1, 2])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_points(dim, seed):
    pts = np.random.default_rng(seed).uniform(0, 1, (300, dim))
    indptr, indices = neighbour_lists(pts, 0.13)
    for i, expected in enumerate(brute(pts, 0.13)):
        np.testing.assert_array_equal(indices[indptr[i]:indptr[i + 1]], expected)


@pytest.mark.parametrize("kappa", [1.0, 1.2, 1.5, 2.0])
def test_lattice_points_at_exact_support_distance(kappa):
    # On a lattice many pairs sit at r == 2h exactly when 2 kappa is an integer: W(2h) = 0, and
    # the strict '<' must agree with the brute force either way.
    dx = 0.05
    g = np.arange(21) * dx
    X, Y = np.meshgrid(g, g)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    indptr, indices = neighbour_lists(pts, 2 * kappa * dx)
    for i, expected in enumerate(brute(pts, 2 * kappa * dx)):
        np.testing.assert_array_equal(indices[indptr[i]:indptr[i + 1]], expected)
