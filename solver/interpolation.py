"""Values between particles: the least-squares quadratic through the nearest particles.

The closures of curved walls (``solver.curved``) read T at points along the wall normal that are
not particles. A value there is taken from the quadratic p(x, y) = c0 + c1 X + c2 Y + c3 X^2 +
c4 XY + c5 Y^2 (X, Y the offsets from the point in units of dx) fitted by weighted least squares
to the ``NEAREST`` particles: the weights w_j with T(point) = sum_j w_j T_j are the first row of
the weighted pseudo-inverse of the Vandermonde matrix. The fit reproduces every quadratic
exactly, so the interpolation error is O(dx^3) for a smooth field, on the lattice and on
jittered particles alike. A closure needs that order: an O(dx^2) error in T1 or T2 would be an
O(dx) error in the wall flux of Eq. 7-8, i.e. a first-order Neumann or Robin condition.

The least-squares weights are 1/(r^2/dx^2 + 1e-3), r the distance to the point: the nearest
particles dominate, and a point that is a particle (a probe of a wall on a lattice line) reads
that particle's value almost exactly, as the box's closures do. Measured with sph-fdm and CN,
L-infinity between n = 65 and 129, against the unweighted fit: hole-neumann-2d 1.94 (errors
2.2x smaller) instead of 1.79, annulus-robin-2d 1.97 instead of 2.02 (errors equal within 8%).
"""
from __future__ import annotations

import numpy as np

NEAREST = 12
"""Particles per interpolation stencil: twice the six coefficients of a quadratic, so that a
one-sided stencil beside a wall stays well conditioned."""


def quadratic_weights(particles: np.ndarray, targets: np.ndarray, dx: float,
                      nearest: int = NEAREST) -> tuple[np.ndarray, np.ndarray]:
    """(indices (m, K), weights (m, K)): T(targets[i]) = sum_k weights[i, k] T[indices[i, k]]."""
    from scipy.spatial import cKDTree

    targets = np.asarray(targets, dtype=float).reshape(-1, 2)
    if len(targets) == 0:
        return np.zeros((0, nearest), dtype=np.int64), np.zeros((0, nearest))
    distance, idx = cKDTree(particles).query(targets, k=nearest)
    rel = (particles[idx] - targets[:, None, :]) / dx
    X, Y = rel[..., 0], rel[..., 1]
    V = np.stack([np.ones_like(X), X, Y, X * X, X * Y, Y * Y], axis=-1)
    root = 1.0 / np.sqrt((distance / dx) ** 2 + 1e-3)
    weights = np.linalg.pinv(V * root[..., None])[:, 0, :] * root
    return idx.astype(np.int64), weights
