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

Interior Laplacians (option ``laplacian``, ``LAPLACIANS``), all in the difference form
L_i = sum_j c_ij (T_j - T_i), so a constant field never changes:

* ``eq5`` -- the Morris / Brookshaw form above (paper Eq. 5), raw or normalised: the default,
  and the only operator of the boundary bands.
* ``eq4`` -- the paper's Eq. 4, the kernel's second derivative, summed over the axes:
  c_ij = V lap W(r_ij), lap W = W'' + (d-1) W'/r (``kernels.cubic_laplacian``). Eq. 4 as printed
  is sum_j V T_j lap W_ij (self term j = i included); it differs from the difference form by
  T_i sum_j V lap W_ij, which vanishes for the continuous integral but not for the particle sum
  (on the 2D lattice at kappa = 1.2 it is O(1/h^2)), so the literal form would not even keep a
  constant field constant. ``normalize`` divides by the operator's own second moment
  M_i = sum_j c_ij r_ij^2 / (2d) (the same rule as for eq5, so L(x^2) = 2 on a lattice) and
  ``corrected`` removes its first moment the same way. Note lap W < 0 for R < 8/9 in 2D (R < 1 in 3D), so at
  kappa = 1.2 the nearest lattice neighbours (R = 0.83) get negative weights: the operator is
  not an M-matrix and may have growing modes (the explicit step then refuses to run).
* ``fatehi`` -- the consistent second derivative of Fatehi and Manzari, "Error estimation in
  smoothed particle hydrodynamics and a new scheme for second derivatives", Comput. Math. Appl.
  61 (2011) 482-498, in the form this project implements (derived here; the paper's text was
  not available to check term by term). With e_ij = (x_i - x_j)/r_ij, grad_i W_ij = W'(r_ij) e_ij
  and the first-order corrected gradient
  G_i = C_i^-1 sum_j V (T_j - T_i) grad_i W_ij, C_i = sum_j V grad_i W_ij (x_j - x_i)^T::

      lap T_i = Bh_i : sum_j 2 V W'(r_ij) e_ij e_ij^T [ (T_i - T_j)/r_ij - e_ij . G_i ]

  The bracket vanishes for every linear field; the symmetric correction tensor Bh_i (d(d+1)/2
  unknowns) is solved per particle so that the operator returns tr H for each quadratic
  T = x^T H x / 2, including the O(h) error the corrected gradient makes on quadratics. The
  operator is therefore exact on all polynomials of degree <= 2 on any particle set with a
  non-singular C_i and moment system (tested on jittered lattices to ~1e-10). ``normalize``
  and ``corrected`` have no effect with it (it is already consistent). In pair form
  c_ij = -P_ij/r_ij - V q_i . C_i^-1 grad_i W_ij with P_ij = 2 V W'(r_ij) e_ij . Bh_i e_ij and
  q_i = sum_j P_ij e_ij.

The volumes V are dx^d for every particle, also on a jittered set (``solver.disorder`` says why).
"""
from __future__ import annotations

import numpy as np

from ..core import defects
from ..core.band import SUPPORT
from ..core.lattice import Lattice
from ._jit import jit
from .kernels import cubic_dw, cubic_laplacian
from .neighbours import neighbour_lists

Triplets = tuple[np.ndarray, np.ndarray, np.ndarray]

LAPLACIANS = ("eq5", "eq4", "fatehi")
"""The interior Laplacians of the module doc (``eq5`` is the default)."""


@jit
def _squared_distance(points, i, j):
    """|x_j - x_i|^2, the squares summed axis by axis in order (the arithmetic both row passes share)."""
    r2 = 0.0
    for d in range(points.shape[1]):
        diff = points[j, d] - points[i, d]
        r2 += diff * diff
    return r2


@jit
def _kernel_pairs(points, rows, indptr, indices, h):
    """(i, j, r_ij, W'(r_ij), lap W(r_ij)) for the neighbours j of each listed row particle i."""
    dim = points.shape[1]
    count = 0
    for i in rows:
        count += indptr[i + 1] - indptr[i]
    out_rows = np.empty(count, dtype=np.int64)
    out_cols = np.empty(count, dtype=np.int64)
    dist = np.empty(count)
    dw = np.empty(count)
    lap = np.empty(count)
    pos = 0
    for i in rows:
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            r2 = _squared_distance(points, i, j)
            r = np.sqrt(r2)
            out_rows[pos] = i
            out_cols[pos] = j
            dist[pos] = r
            dw[pos] = cubic_dw(r, h, dim)
            lap[pos] = cubic_laplacian(r, h, dim)
            pos += 1
    return out_rows, out_cols, dist, dw, lap


@jit
def _weighted_rows(points, rows, indptr, indices, h, volume, alpha, normalize, eq4):
    """(i, j, c) of alpha_i * the eq5 (or, with ``eq4``, the Eq. 4) difference-form rows of the
    listed particles, the weights divided by M_i with ``normalize``: the pairs row by row, then
    the diagonals -sum_j c_ij in the order of ``rows``.

    One pass per row, in the arithmetic order of ``kernel_pairs``, ``second_moment`` and
    ``morris_rows`` (the same values, bit for bit), without their pair-length arrays."""
    dim = points.shape[1]
    count = 0
    for i in rows:
        count += indptr[i + 1] - indptr[i]
    m = rows.size
    out_rows = np.empty(count + m, dtype=np.int64)
    out_cols = np.empty(count + m, dtype=np.int64)
    out_vals = np.empty(count + m)
    pos = 0
    for k in range(m):
        i = rows[k]
        first = pos
        moment = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            r2 = _squared_distance(points, i, j)
            r = np.sqrt(r2)
            if eq4:
                w = volume * cubic_laplacian(r, h, dim)
            else:
                w = -2.0 * volume * cubic_dw(r, h, dim) / r
            moment += w * r2
            out_rows[pos] = i
            out_cols[pos] = j
            out_vals[pos] = w
            pos += 1
        scale = moment / (2 * dim)
        diag = 0.0
        for p in range(first, pos):
            w = out_vals[p] / scale if normalize else out_vals[p]
            c = alpha[i] * w
            out_vals[p] = c
            diag += c
        out_rows[count + k] = i
        out_cols[count + k] = i
        out_vals[count + k] = -diag
    return out_rows, out_cols, out_vals


def kernel_pairs(points: np.ndarray, rows: np.ndarray, h: float):
    """(i, j, r, W'(r), lap W(r)) for every row particle i and its neighbours j among ``points``."""
    indptr, indices = neighbour_lists(points, SUPPORT * h)
    return _kernel_pairs(np.ascontiguousarray(points, dtype=float), np.asarray(rows, dtype=np.int64),
                         indptr, indices, h)


def morris_pairs(points: np.ndarray, rows: np.ndarray, h: float, volume: float) -> Triplets:
    """(i, j, w_ij) of the Morris form, w_ij = -2 V W'(r_ij)/r_ij, for every row particle i and
    its neighbours j among ``points``."""
    i, j, r, dw, _ = kernel_pairs(points, rows, h)
    return i, j, -2.0 * volume * dw / r


def morris_csr(lattice: Lattice, h: float,
               normalize: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(indptr, i, j, w): the Morris pairs (i, j, w_ij) of every particle of ``lattice`` stably
    sorted by row i, w divided by M_i with ``normalize``, and the CSR row pointer of that order;
    the 1D moving-front solvers step them in their own kernels."""
    N = lattice.size
    i, j, w = morris_pairs(lattice.nodes, np.arange(N), h, lattice.volume)
    if normalize and not defects.active("no-normalize"):  # gate self-test hook, as in morris_rows
        w = w / second_moment(lattice.nodes, i, j, w, N)[i]
    order = np.argsort(i, kind="stable")
    i, j, w = i[order], j[order], w[order]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(i, minlength=N))]).astype(np.int64)
    return indptr, i, j, w


def eq4_pairs(points: np.ndarray, rows: np.ndarray, h: float, volume: float) -> Triplets:
    """(i, j, c_ij) of paper Eq. 4 in difference form: c_ij = V lap W(r_ij) (module doc)."""
    i, j, _, _, lap = kernel_pairs(points, rows, h)
    return i, j, volume * lap


def _sym_basis(dim: int) -> list[tuple[int, int]]:
    return [(a, b) for a in range(dim) for b in range(a, dim)]


def fatehi_pairs(points: np.ndarray, rows: np.ndarray, h: float, volume: float) -> Triplets:
    """(i, j, c_ij) of the consistent (Fatehi-Manzari) Laplacian of the module doc: exact for
    every quadratic field at each row particle."""
    size, dim = points.shape
    i, j, r, dw, _ = kernel_pairs(points, rows, h)
    dx = points[j] - points[i]
    e = -dx / r[:, None]
    grad = dw[:, None] * e
    used = np.unique(i)

    def row_sum(values):
        return np.bincount(i, values, minlength=size)

    C = np.zeros((size, dim, dim))
    for a in range(dim):
        for b in range(dim):
            C[:, a, b] = row_sum(volume * grad[:, a] * dx[:, b])
    Cinv = np.zeros_like(C)
    Cinv[used] = np.linalg.inv(C[used])
    basis = _sym_basis(dim)
    K = np.zeros((size, len(basis), len(basis)))
    trace = np.array([1.0 if a == b else 0.0 for a, b in basis])
    for m, (a, b) in enumerate(basis):
        Q = 0.5 * dx[:, a] ** 2 if a == b else dx[:, a] * dx[:, b]  # x^T H x / 2 for the basis H
        s = np.stack([row_sum(volume * Q * grad[:, c]) for c in range(dim)], axis=1)
        dG = np.einsum("nab,nb->na", Cinv, s)
        bracket = -Q / r - np.einsum("nd,nd->n", e, dG[i])
        for col, (c, d) in enumerate(basis):
            S = row_sum(2.0 * volume * dw * e[:, c] * e[:, d] * bracket)
            K[:, m, col] = S * (1.0 if c == d else 2.0)
    bh = np.zeros((size, len(basis)))
    bh[used] = np.linalg.solve(K[used], np.broadcast_to(trace, (len(used), len(basis)))[:, :, None])[:, :, 0]
    Bh = np.zeros((size, dim, dim))
    for col, (c, d) in enumerate(basis):
        Bh[:, c, d] = bh[:, col]
        Bh[:, d, c] = bh[:, col]
    P = 2.0 * volume * dw * np.einsum("nc,ncd,nd->n", e, Bh[i], e)
    q = np.stack([row_sum(P * e[:, c]) for c in range(dim)], axis=1)
    c_ij = -P / r - volume * np.einsum("na,nab,nb->n", q[i], Cinv[i], grad)
    return i, j, c_ij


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


@jit
def _pair_balance(row, i, j, c, k, T, out):
    for p in range(row.size):
        k_i, k_j = k[i[p]], k[j[p]]
        out[row[p]] += c[p] * (2.0 * k_i * k_j / (k_i + k_j)) * (T[j[p]] - T[i[p]])


def pair_balance(row: np.ndarray, i: np.ndarray, j: np.ndarray, c: np.ndarray, k: np.ndarray, T: np.ndarray,
                 size: int) -> np.ndarray:
    """sum over the pairs p of row[p] of c_p k_ij (T_j - T_i), k_ij the ``harmonic_mean`` of k at
    the pair's particles i[p], j[p] (W/m^3 for c in 1/m^2): a nonlinear problem's heat balance
    (``solver.nonlinear``). The pairs are summed in order with the operations of
    ``np.bincount(row, c * harmonic_mean(k[i], k[j]) * (T[j] - T[i]), size)``, so the sums are the
    same to the bit, without that expression's five temporaries of the pairs' length."""
    out = np.zeros(size)
    _pair_balance(row, i, j, c, k, T, out)
    return out


def morris_rows(points: np.ndarray, rows: np.ndarray, h: float, volume: float, alpha: np.ndarray,
                normalize: bool, corrected: bool = False, conductivity: np.ndarray | None = None,
                rho_c: np.ndarray | None = None, laplacian: str = "eq5") -> Triplets:
    """alpha * SPH Laplacian rows for the particles ``rows`` (neighbours among all points).

    ``laplacian`` picks the pair weights (module doc): ``eq5`` (Morris, the default), ``eq4``
    (both with ``normalize`` and ``corrected`` as described) or ``fatehi`` (consistent; the two
    flags have no effect).

    With ``conductivity`` k and ``rho_c`` per point (a discontinuous medium), the pair term uses
    the Cleary-Monaghan harmonic mean instead of alpha_i::

        dT_i/dt = (1/rho_c_i) sum_j k_ij w'_ij (T_j - T_i),   k_ij = 2 k_i k_j / (k_i + k_j),

    i.e. rho_c_i dT_i/dt = sum_j V_j 2 k_ij (T_i - T_j) (x_i - x_j).grad_i W_ij / r_ij^2 for the raw
    weights w'_ij = w_ij (the corrected/normalised weights of the options otherwise). For
    k_i = k_j it is the alpha_i form above (``alpha`` is then unused).
    """
    size = len(points)
    normalize = normalize and not defects.active("no-normalize")  # gate self-test hook
    if laplacian in ("eq5", "eq4") and not corrected and conductivity is None:
        indptr, indices = neighbour_lists(points, SUPPORT * h)
        return _weighted_rows(np.ascontiguousarray(points, dtype=float), np.asarray(rows, dtype=np.int64),
                              indptr, indices, h, volume, np.asarray(alpha, dtype=float), normalize,
                              laplacian == "eq4")
    if laplacian == "fatehi":
        i, j, w = fatehi_pairs(points, rows, h, volume)
    elif laplacian in ("eq5", "eq4"):
        i, j, w_raw = (morris_pairs if laplacian == "eq5" else eq4_pairs)(points, rows, h, volume)
        w = w_raw * _first_moment_factor(points, i, j, w_raw, size) if corrected else w_raw
        if normalize:
            w = w / second_moment(points, i, j, w_raw, size)[i]
    else:
        raise ValueError(f"unknown laplacian {laplacian!r}; choose one of {list(LAPLACIANS)}")
    if conductivity is None:
        c = alpha[i] * w
    else:
        c = harmonic_mean(conductivity[i], conductivity[j]) / rho_c[i] * w
    diag = np.bincount(i, c, minlength=size)
    rows = np.asarray(rows, dtype=np.int64)
    return (np.concatenate([i, rows]), np.concatenate([j, rows]), np.concatenate([c, -diag[rows]]))


def fdm_rows(lattice: Lattice, rows: np.ndarray, alpha: np.ndarray) -> Triplets:
    """alpha * FDM Laplacian rows: (T_{i-1} - 2T_i + T_{i+1})/dx^2 per axis (3-, 5- or 7-point);
    the neighbours along axis a are the flat indices -+ the stride of a (1, nx, nx ny)."""
    rows = np.asarray(rows, dtype=np.int64)
    c = alpha[rows] / lattice.dx ** 2
    r_parts, c_parts, v_parts = [rows], [rows], [-2.0 * lattice.dim * c]
    stride = np.cumprod((1,) + tuple(lattice.shape[:-1]))
    for axis in range(lattice.dim):
        for sign in (-1, 1):
            r_parts.append(rows)
            c_parts.append(rows + sign * stride[axis])
            v_parts.append(c)
    return np.concatenate(r_parts), np.concatenate(c_parts), np.concatenate(v_parts)
