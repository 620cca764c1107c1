"""Time integration of the reduced linear system dT/dt = A T + b(t) of the particle methods.

The scheme (``core.schemes``) sets dt and the number of steps; here it is applied:

* forward Euler (no theta), T += dt (A T + b(t_n)), stepped through a stencil split of A
  (``StencilSplit``, ``euler_steps``; ``explicit_steps``: a whole run, with time-dependent
  forcing evaluated and stepped in blocks of steps); its stability limit is computed from the
  assembled A (``stable_dt``);
* the theta-scheme (``be``: theta = 1, ``cn``: theta = 1/2),
  (I - theta dt A) T+ = (I + (1-theta) dt A) T + dt (theta b+ + (1-theta) b), its matrix set up
  once by ``core.linear_solve``, by the solver its caller picks from ``solver.linear_rule.STEP``
  (SuperLU in 1D and in 2D below 10 000 unknowns; BiCGSTAB + Jacobi from an extrapolated start
  above; BiCGSTAB + Jacobi from the previous T in 3D), a Krylov solve to the true relative
  residual ``core.linear_solve.RTOL`` = 1e-10. A Krylov step's products (each iteration's
  (I - theta dt A) x, the true residual's, and the explicit half (I + (1-theta) dt A) T) go
  through the stencil split as the explicit step does (``shifted_product``: one pass of the
  forward-Euler kernel's row loops, without forcing), not through CSR; the direct solves keep
  the CSR product (1D and small 2D bit for bit).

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

import numba
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..core.linear_solve import Direct, Krylov, LinearSolver, extrapolated
from ..core.problem import ProblemError
from ..core.schemes import TimeScheme
from ._jit import jit
from .linear_rule import KRYLOV_3D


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


MIN_RUN = 8
"""A stencil beyond the first is kept only on its runs of at least MIN_RUN consecutive rows: a
shorter run costs its sweeps' setup per row, and such rows stay in CSR (measured in
docs/performance.md)."""


@dataclass(frozen=True)
class StencilSplit:
    """A split into rows stepped by stencils and the remaining rows in CSR. A stencil is one row
    of ``offsets`` and ``weights`` (stencils x K: column offsets and weights, ignoring entries
    below 1e-12 max|A|); ``stencil_rows`` are the rows it steps and ``row_stencil`` the stencil of
    each. Stepping the stencil rows reads no matrix data.

    The stencils come from the rows of full support (the modal entry count K; rows whose support
    a wall cuts are an O(1/n) band and stay in CSR). The first is that of the middle such row and
    takes every full row with its offsets and weights equal to ``stencil_rtol`` relative (the
    interior of a box lattice: its only stencil). The others group the remaining full rows by
    their offsets (another material's weights in composite-2d; on a cut lattice, the offsets to
    the lattice rows above and below change from row to row), each the weights of the middle row
    of the longest run left in its group, kept on its runs of at least ``MIN_RUN`` rows. Rows use
    the weights of their stencil's reference row, so they differ from their assembled values by
    rounding only (the pair distances of different particles differ in the last bits)."""

    stencil_rows: np.ndarray
    offsets: np.ndarray
    weights: np.ndarray
    rest_rows: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    row_stencil: np.ndarray

    @cached_property
    def runs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(starts, ends, stencil): the stencil rows as runs of consecutive indices with one
        stencil (``stencil_runs``), and the stencil of each run."""
        starts, ends = stencil_runs(self.stencil_rows, self.row_stencil)
        first = np.searchsorted(self.stencil_rows, starts)
        return starts, ends, self.row_stencil[first].astype(np.int64)

    @classmethod
    def of(cls, A: sp.csr_matrix) -> "StencilSplit":
        A = sp.csr_matrix(A)
        A.sort_indices()
        label = np.full(A.shape[0], -1, dtype=np.int64)  # each row's stencil; -1: CSR
        offsets, weights = np.zeros((0, 0), dtype=np.int64), np.zeros((0, 0))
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
            rtol = stencil_rtol(A.shape[0])
            ref = len(cand) // 2
            same = np.all(offs == offs[ref], axis=1) & _same_weights(vals, ref, rtol)
            label[cand[same]] = 0
            refs = [ref] + _further_stencils(cand, offs, vals, ref, np.flatnonzero(~same), rtol, label)
            offsets, weights = offs[refs], vals[refs]
        stencil, rest = np.flatnonzero(label >= 0), np.flatnonzero(label < 0)
        R = A[rest]
        return cls(stencil.astype(np.int64), offsets.astype(np.int64), weights.astype(float),
                   rest.astype(np.int64), R.indptr.astype(np.int64), R.indices.astype(np.int64),
                   R.data.astype(float), label[stencil])


def _same_weights(vals: np.ndarray, ref: int, rtol: float) -> np.ndarray:
    """Rows of ``vals`` equal to row ``ref`` to ``rtol`` of its largest magnitude."""
    return np.all(np.abs(vals - vals[ref]) <= rtol * np.max(np.abs(vals[ref])), axis=1)


def _further_stencils(cand: np.ndarray, offs: np.ndarray, vals: np.ndarray, first: int, left: np.ndarray,
                      rtol: float, label: np.ndarray) -> list[int]:
    """The stencils after the first (``StencilSplit`` doc) among the full rows ``cand[left]``
    (their offsets ``offs``, weights ``vals``; ``first`` the first stencil's reference row):
    labels their rows in ``label`` (in place) and returns the index into ``cand`` of each one's
    reference row. Rows are grouped by a hash of their offsets (a fixed random linear form,
    wrapping in int64; a collision only puts rows with other offsets in one group, where the
    offset comparison separates them). A class is a stencil if it has the first's offsets
    (another material) or its weights (the same operator, rows numbered otherwise: a cut
    lattice); a box lattice's truncated rows of the modal count near a wall (3D at small n) have
    neither and stay in CSR, as before. A group stops when its longest run left is shorter than
    MIN_RUN or its reference row's class has no such run."""
    refs: list[int] = []
    if left.size == 0:
        return refs
    form = np.random.default_rng(0).integers(1, 2**62, size=offs.shape[1], dtype=np.int64)
    key = offs[left] @ form
    order = np.argsort(key, kind="stable")
    bounds = np.flatnonzero(np.diff(key[order])) + 1
    for members in np.split(left[order], bounds):
        while members.size >= MIN_RUN:
            rows = cand[members]
            run_starts, run_ends = stencil_runs(rows)
            r = int(np.argmax(run_ends - run_starts))
            if run_ends[r] - run_starts[r] < MIN_RUN:
                break
            first_of_run = int(np.searchsorted(rows, run_starts[r]))
            ref = int(members[first_of_run + (run_ends[r] - run_starts[r] - 1) // 2])
            same = np.all(offs[members] == offs[ref], axis=1) & _same_weights(
                vals[members], int(np.searchsorted(members, ref)), rtol)
            starts, ends = stencil_runs(rows[same])
            keep = [np.arange(a, b) for a, b in zip(starts, ends) if b - a >= MIN_RUN]
            if not keep:
                break
            pair = vals[[first, ref]]
            if np.array_equal(offs[ref], offs[first]) or _same_weights(pair, 0, rtol)[1]:
                label[np.concatenate(keep)] = len(refs) + 1
                refs.append(ref)
            members = members[~same]
    return refs


def stencil_runs(rows: np.ndarray, labels: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(starts, ends): the sorted ``rows`` as maximal runs [start, end) of consecutive indices
    (with ``labels``, one per row: of consecutive indices and one label)."""
    if rows.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    step = np.diff(rows) != 1
    if labels is not None:
        step |= np.diff(labels) != 0
    breaks = np.flatnonzero(step) + 1
    starts = rows[np.concatenate([[0], breaks])]
    ends = rows[np.concatenate([breaks - 1, [rows.size - 1]])] + 1
    return starts.astype(np.int64), ends.astype(np.int64)


CHUNK = 1024
"""Stencil rows are updated in blocks of at most CHUNK consecutive rows: the accumulator (8 kB)
and the rows of T the stencil reads stay in L1/L2 while the k loop sweeps the block."""


contracted_jit = numba.njit(cache=True, fastmath={"contract"}, nogil=True)
"""``solver._jit.jit`` with FMA contraction allowed and no other fastmath flag (no reassociation,
no finite-math or signed-zero assumptions), for the forward-Euler kernel only: a multiply and the
add that consumes it become one ``vfmadd``, rounded once. Each row still sums its terms in the
order of the row-by-row loop; each term differs from mul + add by at most the product's rounding
(half an ulp of |w_k T_k|), so a step differs from the uncontracted one by at most about
(K + 2) eps (|T_i| + dt (|b_i| + sum_k |w_k| |T_{i+o_k}|)) (tests/test_stepping_kernel.py).
Measured at 2D kappa = 1.2 against the uncontracted kernel: 1.6x at a load average of 6.5 on the
2 cores (fewer floating-point instructions per update), 1.00-1.03x at 2-3, where the loads bound
the loop (docs/performance.md)."""


@jit
def _rest_rows_step(rest_rows, indptr, indices, data, cur, nxt, b, dt):
    """nxt_i = cur_i + dt (b_i + sum_q data_q cur_{indices_q}) for the CSR rows ``rest_rows``
    (row p of indptr/indices/data; b empty: b_i = 0), compiled without contraction (``jit``):
    bitwise equal to the row-by-row twin's CSR pass."""
    forced = b.size > 0
    for p in range(rest_rows.size):
        i = rest_rows[p]
        s = b[i] if forced else 0.0
        for q in range(indptr[p], indptr[p + 1]):
            s += data[q] * cur[indices[q]]
        nxt[i] = cur[i] + dt * s


@contracted_jit
def _stencil_rows_step(starts, ends, run_stencil, offsets, weights, cur, nxt, b, dt, acc):
    """nxt_i = cur_i + dt (b_i + sum_k w_k cur_{i+o_k}) for the stencil rows (b empty: b_i = 0),
    the runs [starts[r], ends[r]) of consecutive indices, run r by stencil run_stencil[r] (a row
    of ``offsets``, ``weights``); ``acc`` a scratch of CHUNK entries.

    Within a block of a run the update is a constant-coefficient convolution, written with the k
    loop outside and the row loop inside, eight stencil entries per sweep (then four, then one:
    each sweep loads and stores the accumulator once, so wider sweeps move less through L1), over
    unit-stride views indexed from 0 (so numba emits no negative-index wraparound) and LLVM
    vectorises it (AVX2 vfmadd231pd/vfmadd213pd, checked). The arithmetic per row is that of a
    row-by-row loop in the same order (acc = b_i, acc += w_k T_{i+o_k} for k = 0, 1, ..., then
    T_i + dt acc), each multiply-add fused (``contracted_jit``: contraction only, no
    reassociation: half the floating-point instructions, 1.6x under load in 2D); the results
    differ from the uncontracted row-by-row twin by rounding within ``contracted_jit``'s bound."""
    forced = b.size > 0
    K = offsets.shape[1]
    for r in range(starts.size):
        off = offsets[run_stencil[r]]
        w = weights[run_stencil[r]]
        i0 = starts[r]
        while i0 < ends[r]:
            m = min(CHUNK, ends[r] - i0)
            a = acc[:m]
            if forced:
                bb = b[i0:i0 + m]
                for j in range(m):
                    a[j] = bb[j]
            else:
                for j in range(m):
                    a[j] = 0.0
            k = 0
            while k + 8 <= K:
                w0, w1, w2, w3 = w[k], w[k + 1], w[k + 2], w[k + 3]
                w4, w5, w6, w7 = w[k + 4], w[k + 5], w[k + 6], w[k + 7]
                s0 = cur[i0 + off[k]:i0 + off[k] + m]
                s1 = cur[i0 + off[k + 1]:i0 + off[k + 1] + m]
                s2 = cur[i0 + off[k + 2]:i0 + off[k + 2] + m]
                s3 = cur[i0 + off[k + 3]:i0 + off[k + 3] + m]
                s4 = cur[i0 + off[k + 4]:i0 + off[k + 4] + m]
                s5 = cur[i0 + off[k + 5]:i0 + off[k + 5] + m]
                s6 = cur[i0 + off[k + 6]:i0 + off[k + 6] + m]
                s7 = cur[i0 + off[k + 7]:i0 + off[k + 7] + m]
                for j in range(m):
                    a[j] = (((((((a[j] + w0 * s0[j]) + w1 * s1[j]) + w2 * s2[j]) + w3 * s3[j])
                              + w4 * s4[j]) + w5 * s5[j]) + w6 * s6[j]) + w7 * s7[j]
                k += 8
            while k + 4 <= K:
                w0, w1, w2, w3 = w[k], w[k + 1], w[k + 2], w[k + 3]
                s0 = cur[i0 + off[k]:i0 + off[k] + m]
                s1 = cur[i0 + off[k + 1]:i0 + off[k + 1] + m]
                s2 = cur[i0 + off[k + 2]:i0 + off[k + 2] + m]
                s3 = cur[i0 + off[k + 3]:i0 + off[k + 3] + m]
                for j in range(m):
                    a[j] = (((a[j] + w0 * s0[j]) + w1 * s1[j]) + w2 * s2[j]) + w3 * s3[j]
                k += 4
            while k < K:
                w0 = w[k]
                s0 = cur[i0 + off[k]:i0 + off[k] + m]
                for j in range(m):
                    a[j] = a[j] + w0 * s0[j]
                k += 1
            c = cur[i0:i0 + m]
            o = nxt[i0:i0 + m]
            for j in range(m):
                o[j] = c[j] + dt * a[j]
            i0 += m


@contracted_jit
def _euler_steps_runs(starts, ends, run_stencil, offsets, weights, rest_rows, indptr, indices, data,
                      T, B, dt, steps):
    """``steps`` forward-Euler steps; step s adds the forcing row B[s % len(B)] (one row: constant
    forcing; a block of rows: one per step). Returns the new T. The stencil rows (runs
    [starts[r], ends[r]) by stencil run_stencil[r]) by ``_stencil_rows_step`` (FMA-contracted,
    within ``contracted_jit``'s bound of the uncontracted row-by-row twin); the CSR rows by
    ``_rest_rows_step`` (not contracted: bitwise equal to the twin's)."""
    nxt = np.empty_like(T)
    cur = T.copy()
    acc = np.empty(CHUNK)
    for step in range(steps):
        b = B[step % B.shape[0]]
        _stencil_rows_step(starts, ends, run_stencil, offsets, weights, cur, nxt, b, dt, acc)
        _rest_rows_step(rest_rows, indptr, indices, data, cur, nxt, b, dt)
        cur, nxt = nxt, cur
    return cur


@contracted_jit
def _shifted_product_runs(starts, ends, run_stencil, offsets, weights, rest_rows, indptr, indices, data, x, c):
    """y = x + c (A x), A by its split (the arguments of ``_euler_steps_runs``): one forward-Euler
    step of size c without forcing, by the same two passes."""
    y = np.empty_like(x)
    acc = np.empty(CHUNK)
    none = np.empty(0)
    _stencil_rows_step(starts, ends, run_stencil, offsets, weights, x, y, none, c, acc)
    _rest_rows_step(rest_rows, indptr, indices, data, x, y, none, c)
    return y


def euler_steps(split: StencilSplit, T: np.ndarray, b: np.ndarray, dt: float, steps: int) -> np.ndarray:
    """Forward Euler T <- T + dt (A T + b), ``steps`` times, A given by its stencil split; b is
    one forcing vector (constant), or a block of rows (steps, len(T)), row s for step s."""
    starts, ends, stencil = split.runs
    return _euler_steps_runs(starts, ends, stencil, split.offsets, split.weights, split.rest_rows,
                             split.indptr, split.indices, split.data, np.asarray(T, dtype=float),
                             np.ascontiguousarray(np.atleast_2d(b), dtype=float), float(dt), int(steps))


def shifted_product(split: StencilSplit, c: float) -> Callable[[np.ndarray], np.ndarray]:
    """x -> x + c (A x), A given by its stencil split: the implicit step's matrix I - theta dt A
    (c = -theta dt) and its explicit half I + (1 - theta) dt A as products that read the shared
    stencil weights instead of A's CSR entries (57 per row in 3D: ~700 B per row and product
    against ~24 B). Equal to the CSR product of the assembled matrix to rounding
    (tests/test_stepping_kernel.py states the bound)."""
    starts, ends, stencil = split.runs
    arrays = (starts, ends, stencil, split.offsets, split.weights, split.rest_rows, split.indptr,
              split.indices, split.data)
    c = float(c)
    return lambda x: _shifted_product_runs(*arrays, np.ascontiguousarray(x, dtype=float), c)


FORCING_CHUNK = 64
"""Time-dependent forcing is evaluated for at most this many step times at once (``_forcings``)."""
FORCING_BLOCK_BYTES = 3 * 2 ** 20
"""The size a block of forcing rows is kept near (``forcing_chunk``): a block that stays in cache
while the kernel reads it. Measured on 2D runs of 16 641-66 049 unknowns: blocks of 8-16 rows
(1-4 MB) took 0.70-0.96 of the time of 64 rows (hole-neumann-2d sph n=257: 12.3 against 17.6 s;
4 rows 16.4 s), the same bits whatever the block."""


def forcing_chunk(unknowns: int) -> int:
    """Step times per forcing block: ``FORCING_BLOCK_BYTES`` of rows, 8 to ``FORCING_CHUNK``."""
    return max(8, min(FORCING_CHUNK, FORCING_BLOCK_BYTES // (8 * max(unknowns, 1))))


def _forcings(forcing: Callable[[float], np.ndarray], t0: float, dt: float, first: int,
              count: int) -> np.ndarray:
    """b(t0 + k dt) for k = first .. first + count - 1, as the rows of one array: through
    ``forcing.block`` (one evaluation of every data field on points x times) when the forcing is
    a ``ReducedSystem``'s, else one call per step. Both compute the same times t0 + k dt."""
    block = getattr(getattr(forcing, "__self__", None), "forcing_block", None)
    if block is not None:
        try:
            return block(t0 + np.arange(first, first + count) * dt)
        except (TypeError, ValueError):
            pass
    return np.array([forcing(t0 + k * dt) for k in range(first, first + count)], dtype=float)


def explicit_steps(A: sp.csr_matrix, forcing: Callable[[float], np.ndarray], forcing_varies: bool,
                   T: np.ndarray, t0: float, dt: float, steps: int) -> np.ndarray:
    """Forward Euler from T at t0, ``steps`` steps of dt (s), of dT/dt = A T + b(t): one kernel
    call in all with constant forcing, else one per ``forcing_chunk`` steps with the block of their
    forcing rows (no Python, copy or allocation per step)."""
    split = StencilSplit.of(A)
    if not forcing_varies:
        return euler_steps(split, T, forcing(t0), dt, steps)
    chunk = forcing_chunk(len(T))
    for first in range(0, steps, chunk):
        count = min(chunk, steps - first)
        T = euler_steps(split, T, _forcings(forcing, t0, dt, first, count), dt, count)
    return T


KRYLOV = KRYLOV_3D
"""The theta-scheme step of the 3D lattice (module doc; measured against ILU and AMG in
docs/solvers.md); every size's choice is ``solver.linear_rule.STEP``."""


def integrate(A: sp.csr_matrix, forcing: Callable[[float], np.ndarray], forcing_varies: bool,
              T0: np.ndarray, t0: float, dt: float, steps: int, scheme: TimeScheme,
              krylov: bool = False, solver: LinearSolver | None = None) -> np.ndarray:
    """Advance T0 from t0 by ``steps`` steps of size dt with ``scheme`` (forward Euler, or the
    theta-scheme at ``scheme.step_theta()``, by ``solver``, else by LU or with ``krylov`` by
    ``KRYLOV``; a Krylov solve starts from ``core.linear_solve.extrapolated``); returns T at
    t0 + steps*dt. A Krylov step that misses its tolerance raises ``core.linear_solve.SolveError``
    (a RuntimeError)."""
    T = np.array(T0, dtype=float)
    A = sp.csr_matrix(A)
    if not scheme.implicit:
        return explicit_steps(A, forcing, forcing_varies, T, t0, dt, steps)
    theta = scheme.step_theta()
    I = sp.identity(A.shape[0], format="csc")
    solver = solver or (KRYLOV if krylov else Direct())
    if isinstance(solver, Krylov):
        split = StencilSplit.of(A)
        solve = solver.factor(I - theta * dt * A, apply=shifted_product(split, -theta * dt))
        explicit_half = shifted_product(split, (1.0 - theta) * dt)
    else:
        solve = solver.factor(I - theta * dt * A)
        explicit_half = sp.csr_matrix(I + (1.0 - theta) * dt * A).__matmul__
    b_old = forcing(t0)
    history = [T]  # the last fields, newest first: the Krylov start
    for k in range(steps):
        b_new = forcing(t0 + (k + 1) * dt) if forcing_varies else b_old
        T = solve(explicit_half(T) + dt * (theta * b_new + (1.0 - theta) * b_old), extrapolated(solver, history))
        history = [T, *history[:2]]
        b_old = b_new
    return T
