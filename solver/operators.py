"""Discrete Laplacians as sparse rows: Morris SPH (raw, moment-normalised, corrected) and FDM.

All builders return COO triplets ``(rows, cols, vals)`` of ``alpha * Laplacian`` over node
indices, so that dT_i/dt = sum_j vals * T_j for each listed row i.

Morris form (paper Eq. 5) on particles of volume V, with Dx_ij = x_j - x_i and r = |Dx|::

    L_i = sum_j w_ij (T_j - T_i),      w_ij = -2 V dW/dr(r_ij) / r_ij  (>= 0)

so that L(x^2) = 2 M_i with the discrete second moment M_i = sum_j w_ij r_ij^2 / (2d).
M_i -> 1 as the lattice sum approaches the integral, but on a lattice at fixed kappa = h/dx it
does not (1D: M = 1 exactly for kappa = 1 and 2, ~1.022 at kappa = 1.2), so the raw operator
has an O(1) consistency error. ``normalize`` divides the weights by M_i.

``corrected`` (the CSPM baseline) also removes the first moment F_i = sum_j w_ij Dx_ij with a
CSPM gradient grad T_i = B_i^-1 sum_j V (T_j - T_i) grad_i W_ij, B_i = sum_j (w_ij/2) Dx Dx^T,
giving c_ij = w_ij (1 - F_i . B_i^-1 Dx_ij / 2) / M_i (exact for linear fields on any support).

Across a discontinuous interface the SPH baselines replace alpha_i by the harmonic-mean pair
conductivity over rho_c_i (Cleary and Monaghan, J. Comput. Phys. 148 (1999) 227), see
``morris_rows``; the FDM rows take alpha of each row particle's own material.
"""
from __future__ import annotations

import numpy as np

from . import defects
from ._jit import jit
from .kernels import SUPPORT, cubic_dw
from .neighbours import neighbour_lists
from .particles import Lattice

Triplets = tuple[np.ndarray, np.ndarray, np.ndarray]


@jit
def _morris_weights(points, rows, indptr, indices, h, volume):
    """w_ij = -2 V W'(r)/r for the neighbours j of each listed row particle i (CSR order)."""
    dim = points.shape[1]
    count = 0
    for i in rows:
        count += indptr[i + 1] - indptr[i]
    out_rows = np.empty(count, dtype=np.int64)
    out_cols = np.empty(count, dtype=np.int64)
    w = np.empty(count)
    pos = 0
    for i in rows:
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            r2 = 0.0
            for d in range(dim):
                diff = points[j, d] - points[i, d]
                r2 += diff * diff
            r = np.sqrt(r2)
            out_rows[pos] = i
            out_cols[pos] = j
            w[pos] = -2.0 * volume * cubic_dw(r, h, dim) / r
            pos += 1
    return out_rows, out_cols, w


def morris_pairs(points: np.ndarray, rows: np.ndarray, h: float, volume: float) -> Triplets:
    """(i, j, w_ij) for every row particle i and its neighbours j among ``points``."""
    indptr, indices = neighbour_lists(points, SUPPORT * h)
    return _morris_weights(np.ascontiguousarray(points, dtype=float), np.asarray(rows, dtype=np.int64),
                           indptr, indices, h, volume)


def second_moment(points: np.ndarray, i: np.ndarray, j: np.ndarray, w: np.ndarray, size: int) -> np.ndarray:
    """M_i = sum_j w_ij |x_j - x_i|^2 / (2d) for every node index < size (0 where no pairs)."""
    dx = points[j] - points[i]
    return np.bincount(i, w * np.einsum("nd,nd->n", dx, dx), minlength=size) / (2 * points.shape[1])


def _first_moment_factor(points, i, j, w, size):
    """1 - F_i . B_i^-1 Dx_ij / 2 per pair (the CSPM first-moment correction)."""
    dim = points.shape[1]
    dx = points[j] - points[i]
    F = np.stack([np.bincount(i, w * dx[:, a], minlength=size) for a in range(dim)], axis=1)
    B = np.zeros((size, dim, dim))
    for a in range(dim):
        for b in range(dim):
            B[:, a, b] = np.bincount(i, 0.5 * w * dx[:, a] * dx[:, b], minlength=size)
    used = np.unique(i)
    Binv_F = np.zeros((size, dim))
    Binv_F[used] = np.linalg.solve(B[used], F[used][:, :, None])[:, :, 0]
    return 1.0 - 0.5 * np.einsum("nd,nd->n", Binv_F[i], dx)


def harmonic_mean(k_i: np.ndarray, k_j: np.ndarray) -> np.ndarray:
    """Cleary-Monaghan pair conductivity k_ij = 2 k_i k_j / (k_i + k_j) (W/(m K))."""
    return 2.0 * k_i * k_j / (k_i + k_j)


def morris_rows(points: np.ndarray, rows: np.ndarray, h: float, volume: float, alpha: np.ndarray,
                normalize: bool, corrected: bool = False, conductivity: np.ndarray | None = None,
                rho_c: np.ndarray | None = None) -> Triplets:
    """alpha * Morris Laplacian rows for the particles ``rows`` (neighbours among all points).

    With ``conductivity`` k and ``rho_c`` per point (a discontinuous medium), the pair term uses
    the Cleary-Monaghan harmonic mean instead of alpha_i::

        dT_i/dt = (1/rho_c_i) sum_j k_ij w'_ij (T_j - T_i),   k_ij = 2 k_i k_j / (k_i + k_j),

    i.e. rho_c_i dT_i/dt = sum_j V_j 2 k_ij (T_i - T_j) (x_i - x_j).grad_i W_ij / r_ij^2 for the raw
    weights w'_ij = w_ij (the corrected/normalised weights of the options otherwise). For
    k_i = k_j it is the alpha_i form above (``alpha`` is then unused).
    """
    size = len(points)
    i, j, w_raw = morris_pairs(points, rows, h, volume)
    w = w_raw * _first_moment_factor(points, i, j, w_raw, size) if corrected else w_raw
    if normalize and not defects.active("no-normalize"):
        w = w / second_moment(points, i, j, w_raw, size)[i]
    if conductivity is None:
        c = alpha[i] * w
    else:
        c = harmonic_mean(conductivity[i], conductivity[j]) / rho_c[i] * w
    diag = np.bincount(i, c, minlength=size)
    rows = np.asarray(rows, dtype=np.int64)
    return (np.concatenate([i, rows]), np.concatenate([j, rows]), np.concatenate([c, -diag[rows]]))


def fdm_rows(lattice: Lattice, rows: np.ndarray, alpha: np.ndarray) -> Triplets:
    """alpha * FDM Laplacian rows: (T_{i-1} - 2T_i + T_{i+1})/dx^2 per axis (3- or 5-point)."""
    rows = np.asarray(rows, dtype=np.int64)
    c = alpha[rows] / lattice.dx ** 2
    r_parts, c_parts, v_parts = [rows], [rows], [-2.0 * lattice.dim * c]
    stride = (1, lattice.shape[0])
    for axis in range(lattice.dim):
        for sign in (-1, 1):
            r_parts.append(rows)
            c_parts.append(rows + sign * stride[axis])
            v_parts.append(c)
    return np.concatenate(r_parts), np.concatenate(c_parts), np.concatenate(v_parts)
