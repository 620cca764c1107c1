"""Time integration of the reduced linear system dT/dt = A T + b(t) of the particle methods.

The scheme (``core.schemes``) sets dt and the number of steps; here it is applied:

* forward Euler (no theta), T += dt (A T + b(t_n)), stepped through a stencil split of A
  (``StencilSplit``, ``euler_steps``); its stability limit is computed from the assembled A
  (``stable_dt``);
* the theta-scheme (``be``: theta = 1, ``cn``: theta = 1/2),
  (I - theta dt A) T+ = (I + (1-theta) dt A) T + dt (theta b+ + (1-theta) b), its matrix set up
  once by ``core.linear_solve``: factorised by SuperLU (default options) or, with
  ``krylov=True`` (the 3D lattice), solved each step by ``KRYLOV``, BiCGSTAB with a Jacobi
  preconditioner from the previous T, to the true relative residual ``core.linear_solve.RTOL``
  = 1e-10.

Why Krylov in 3D: the LU of the 57-point 3D operator fills in to ~2100 entries per row (n = 33:
55 s and 1.3 GB for a CN run of sph-fdm), while I - theta dt A is well conditioned at the
schemes' dt: dt = C dx L / alpha gives theta dt |lambda_max| ~ 6 C L / dx (~10 at n = 33), so
10-30 iterations reach the tolerance. Jacobi beats ILU (spilu) and pyamg's smoothed aggregation
there: their setup costs more than their fewer iterations save (``docs/solvers.md``, measured
at n = 17, 33, 65). How the tolerance relates to the discretisation error: ``core.linear_solve``;
tests/test_linear_solve.py checks it against the direct solve.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..core.linear_solve import Direct, Krylov
from ..core.problem import ProblemError
from ..core.schemes import TimeScheme
from ._jit import jit


def stable_dt(A: sp.csr_matrix) -> float:
    """Largest forward-Euler step (s) for dT/dt = A T.

    Gershgorin: when every row has A_ii < 0 and sum_{j != i} |A_ij| <= |A_ii|, all eigenvalues
    lie in discs that fit in |1 + dt z| <= 1 for dt <= 2 / max_i(|A_ii| + R_i). Otherwise the
    largest-magnitude eigenvalues (ARPACK) give dt = min 2 Re(-z)/|z|^2.
    """
    diag = A.diagonal()
    radius = np.asarray(abs(A).sum(axis=1)).ravel() - np.abs(diag)
    if len(diag) == 0:
        return math.inf
    if np.all(diag < 0) and np.all(radius <= -diag * (1 + 1e-12)):
        return 2.0 / float(np.max(-diag + radius))
    k = min(6, A.shape[0] - 2)
    if k < 1:
        z = np.linalg.eigvals(A.toarray())
    else:
        z = spla.eigs(A.astype(float), k=k, which="LM", return_eigenvectors=False, tol=1e-6)
    scale = float(np.max(np.abs(z)))
    if scale == 0.0 or np.any(z.real > 1e-9 * scale):
        raise ProblemError("the assembled operator has growing or neutral stiff modes; no stable explicit step")
    return float(np.min(2.0 * (-z.real) / np.abs(z) ** 2))


STENCIL_RTOL = 1e-12


def stencil_rtol(rows: int) -> float:
    """Relative tolerance for "same weights": max(STENCIL_RTOL, 4 eps N), N the number of rows.
    The node coordinates carry a rounding of eps L, so a pair distance of a few dx carries a
    relative eps L/dx <= eps N and the weights of different interior rows differ by that much
    (measured 1.2e-10 = 0.5 eps L/dx on a 1D lattice of 1e6 particles, 1.7e-14 at 2D n = 317,
    0 at n <= 65): such rows are the same stencil up to the assembly's own rounding."""
    return max(STENCIL_RTOL, 4.0 * np.finfo(float).eps * rows)


@dataclass(frozen=True)
class StencilSplit:
    """A split into rows that share one stencil (the interior of a static lattice: same column
    offsets, ignoring entries below 1e-12 max|A|, and weights equal to ``stencil_rtol``
    relative) and the remaining rows in CSR. Stepping the stencil
    rows reads no matrix data. The stencil rows use the weights of one reference row, so they
    differ from their assembled values by rounding only (the pair distances of different
    particles differ in the last bits)."""

    stencil_rows: np.ndarray
    offsets: np.ndarray
    weights: np.ndarray
    rest_rows: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray

    @cached_property
    def runs(self) -> tuple[np.ndarray, np.ndarray]:
        """The stencil rows as runs of consecutive indices (``stencil_runs``)."""
        return stencil_runs(self.stencil_rows)

    @classmethod
    def of(cls, A: sp.csr_matrix) -> "StencilSplit":
        A = sp.csr_matrix(A)
        A.sort_indices()
        is_stencil = np.zeros(A.shape[0], dtype=bool)
        offsets = weights = np.zeros(0)
        if A.nnz:
            # classify on the entries above STENCIL_RTOL max|A| (the pairs at exactly 2h have
            # weights ~1e-27 max|A| or none, depending on the rounding of their distance)
            scale = float(np.max(np.abs(A.data)))
            P = A.copy()
            P.data[np.abs(P.data) <= STENCIL_RTOL * scale] = 0.0
            P.eliminate_zeros()
            lengths = np.diff(P.indptr)
            modal = np.bincount(lengths).argmax()
            cand = np.flatnonzero(lengths == modal)
            pos = P.indptr[cand][:, None] + np.arange(modal)[None, :]
            offs = P.indices[pos] - cand[:, None]
            vals = P.data[pos]
            ref = len(cand) // 2
            tol = stencil_rtol(A.shape[0]) * np.max(np.abs(vals[ref]))
            same = np.all(offs == offs[ref], axis=1) & np.all(np.abs(vals - vals[ref]) <= tol, axis=1)
            is_stencil[cand[same]] = True
            offsets, weights = offs[ref], vals[ref]
        rest = np.flatnonzero(~is_stencil)
        R = A[rest]
        return cls(np.flatnonzero(is_stencil).astype(np.int64), offsets.astype(np.int64),
                   weights.astype(float), rest.astype(np.int64), R.indptr.astype(np.int64),
                   R.indices.astype(np.int64), R.data.astype(float))


def stencil_runs(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(starts, ends): the sorted ``rows`` as maximal runs [start, end) of consecutive indices."""
    if rows.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    breaks = np.flatnonzero(np.diff(rows) != 1) + 1
    starts = rows[np.concatenate([[0], breaks])]
    ends = rows[np.concatenate([breaks - 1, [rows.size - 1]])] + 1
    return starts.astype(np.int64), ends.astype(np.int64)


CHUNK = 1024
"""Stencil rows are updated in blocks of at most CHUNK consecutive rows: the accumulator (8 kB)
and the rows of T the stencil reads stay in L1/L2 while the k loop sweeps the block."""


@jit
def _euler_steps_runs(starts, ends, offsets, weights, rest_rows, indptr, indices, data, T, b, dt,
                      steps):
    """``steps`` forward-Euler steps with constant forcing b; returns the new T.

    The stencil rows come as runs [starts[r], ends[r]) of consecutive indices. Within a block of
    a run the update is a constant-coefficient convolution, written with the k loop outside and
    the row loop inside, four stencil entries per sweep, over unit-stride views indexed from 0
    (so numba emits no negative-index wraparound) and LLVM vectorises it (AVX2 vmulpd/vaddpd,
    checked). The arithmetic per row is that of a row-by-row loop in the same order (acc = b_i,
    acc += w_k T_{i+o_k} for k = 0, 1, ..., then T_i + dt acc; no fastmath, so no reassociation
    and no FMA contraction): for the same split the results are bitwise equal."""
    nxt = np.empty_like(T)
    cur = T.copy()
    acc = np.empty(CHUNK)
    K = offsets.size
    for _ in range(steps):
        for r in range(starts.size):
            i0 = starts[r]
            while i0 < ends[r]:
                m = min(CHUNK, ends[r] - i0)
                bb = b[i0:i0 + m]
                for j in range(m):
                    acc[j] = bb[j]
                k = 0
                while k + 4 <= K:
                    w0, w1, w2, w3 = weights[k], weights[k + 1], weights[k + 2], weights[k + 3]
                    s0 = cur[i0 + offsets[k]:i0 + offsets[k] + m]
                    s1 = cur[i0 + offsets[k + 1]:i0 + offsets[k + 1] + m]
                    s2 = cur[i0 + offsets[k + 2]:i0 + offsets[k + 2] + m]
                    s3 = cur[i0 + offsets[k + 3]:i0 + offsets[k + 3] + m]
                    for j in range(m):
                        acc[j] = (((acc[j] + w0 * s0[j]) + w1 * s1[j]) + w2 * s2[j]) + w3 * s3[j]
                    k += 4
                while k < K:
                    w0 = weights[k]
                    s0 = cur[i0 + offsets[k]:i0 + offsets[k] + m]
                    for j in range(m):
                        acc[j] = acc[j] + w0 * s0[j]
                    k += 1
                c = cur[i0:i0 + m]
                o = nxt[i0:i0 + m]
                for j in range(m):
                    o[j] = c[j] + dt * acc[j]
                i0 += m
        for p in range(rest_rows.size):
            i = rest_rows[p]
            s = b[i]
            for q in range(indptr[p], indptr[p + 1]):
                s += data[q] * cur[indices[q]]
            nxt[i] = cur[i] + dt * s
        cur, nxt = nxt, cur
    return cur


def euler_steps(split: StencilSplit, T: np.ndarray, b: np.ndarray, dt: float, steps: int) -> np.ndarray:
    """Forward Euler T <- T + dt (A T + b), ``steps`` times, A given by its stencil split."""
    starts, ends = split.runs
    return _euler_steps_runs(starts, ends, split.offsets, split.weights, split.rest_rows,
                             split.indptr, split.indices, split.data, np.asarray(T, dtype=float),
                             np.asarray(b, dtype=float), float(dt), int(steps))


FORCING_CHUNK = 64
"""Time-dependent forcing is evaluated for this many step times at once (``_forcings``)."""


def _forcings(forcing: Callable[[float], np.ndarray], t0: float, dt: float, first: int, count: int):
    """b(t0 + k dt) for k = first .. first + count - 1, as rows: through ``forcing.block`` (one
    evaluation of every data field on points x times) when the fields take array times, else one
    call per step. Both compute the same times t0 + k dt."""
    block = getattr(getattr(forcing, "__self__", None), "forcing_block", None)
    if block is not None:
        try:
            return block(t0 + np.arange(first, first + count) * dt)
        except (TypeError, ValueError):
            pass
    return [forcing(t0 + k * dt) for k in range(first, first + count)]


KRYLOV = Krylov("bicgstab", "jacobi")
"""The theta-scheme step of the 3D lattice (module doc; measured against ILU and AMG in
docs/solvers.md)."""


def integrate(A: sp.csr_matrix, forcing: Callable[[float], np.ndarray], forcing_varies: bool,
              T0: np.ndarray, t0: float, dt: float, steps: int, scheme: TimeScheme,
              krylov: bool = False) -> np.ndarray:
    """Advance T0 from t0 by ``steps`` steps of size dt with ``scheme`` (forward Euler, or the
    theta-scheme at ``scheme.step_theta()``, by LU or with ``krylov`` by ``KRYLOV``); returns T
    at t0 + steps*dt. A Krylov step that misses its tolerance raises ``core.linear_solve.SolveError``
    (a RuntimeError)."""
    T = np.array(T0, dtype=float)
    A = sp.csr_matrix(A)
    if not scheme.implicit:
        split = StencilSplit.of(A)
        if not forcing_varies:
            return euler_steps(split, T, forcing(t0), dt, steps)
        for first in range(0, steps, FORCING_CHUNK):
            for b in _forcings(forcing, t0, dt, first, min(FORCING_CHUNK, steps - first)):
                T = euler_steps(split, T, b, dt, 1)
        return T
    theta = scheme.step_theta()
    I = sp.identity(A.shape[0], format="csc")
    solve = (KRYLOV if krylov else Direct()).factor(I - theta * dt * A)
    B = sp.csr_matrix(I + (1.0 - theta) * dt * A)
    b_old = forcing(t0)
    for k in range(steps):
        b_new = forcing(t0 + (k + 1) * dt) if forcing_varies else b_old
        T = solve(B @ T + dt * (theta * b_new + (1.0 - theta) * b_old), T)
        b_old = b_new
    return T
