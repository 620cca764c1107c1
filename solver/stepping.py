"""Time schemes for the reduced linear system dT/dt = A T + b(t), registered by name.

* ``explicit``: forward Euler, T += dt (A T + b(t_n)); dt = C * dt_stable with the stability
  limit computed from the assembled A (``stable_dt``), C = ``dt_factor`` <= 1.
* ``be`` (theta = 1) and ``cn`` (theta = 1/2): (I - theta dt A) T+ = (I + (1-theta) dt A) T
  + dt (theta b+ + (1-theta) b), factorised once (splu). dt = C * dx * L / alpha_max, i.e.
  dt proportional to dx (L the largest extent, so C is dimensionless).

The number of steps is ceil((t_end - t_start)/dt) and dt is shrunk to land on t_end exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ._jit import jit
from .problem import ProblemError



@dataclass(frozen=True)
class TimeScheme:
    """A time scheme by name: forward Euler (``theta`` None) or the theta-scheme with that theta."""

    name: str
    theta: float | None
    summary: str

    @property
    def implicit(self) -> bool:
        return self.theta is not None


SCHEMES: dict[str, TimeScheme] = {s.name: s for s in (
    TimeScheme("explicit", None, "forward Euler at a fraction of the stable step"),
    TimeScheme("be", 1.0, "backward Euler (theta = 1), first order, L-stable"),
    TimeScheme("cn", 0.5, "Crank-Nicolson (theta = 1/2), second order"),
)}
DEFAULT_DT_FACTOR = {"explicit": 0.5, "be": 0.05, "cn": 0.05}
"""The particle methods' default dt factor per scheme (module doc)."""


def time_scheme(name: str, allowed: tuple[str, ...] = tuple(SCHEMES)) -> TimeScheme:
    """The scheme called ``name`` if it is one of ``allowed``, else a ProblemError listing them."""
    if name not in allowed:
        raise ProblemError(f"unknown time scheme {name!r}; choose one of {list(allowed)}")
    return SCHEMES[name]


def checked_dt_factor(value: float | None, default: float) -> float:
    """The dt factor C (``default`` when None), checked to be a positive finite number."""
    C = default if value is None else float(value)
    if not (math.isfinite(C) and C > 0):
        raise ProblemError(f"dt factor must be positive, got {value!r}")
    return C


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


@dataclass(frozen=True)
class StencilSplit:
    """A split into rows that share one stencil (the interior of a static lattice: same column
    offsets, weights equal to 1e-12 relative) and the remaining rows in CSR. Stepping the stencil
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

    @classmethod
    def of(cls, A: sp.csr_matrix) -> "StencilSplit":
        A = sp.csr_matrix(A)
        A.sort_indices()
        lengths = np.diff(A.indptr)
        is_stencil = np.zeros(A.shape[0], dtype=bool)
        offsets = weights = np.zeros(0)
        if A.nnz:
            modal = np.bincount(lengths).argmax()
            cand = np.flatnonzero(lengths == modal)
            pos = A.indptr[cand][:, None] + np.arange(modal)[None, :]
            offs = A.indices[pos] - cand[:, None]
            vals = A.data[pos]
            ref = len(cand) // 2
            tol = STENCIL_RTOL * np.max(np.abs(vals[ref]))
            same = np.all(offs == offs[ref], axis=1) & np.all(np.abs(vals - vals[ref]) <= tol, axis=1)
            is_stencil[cand[same]] = True
            offsets, weights = offs[ref], vals[ref]
        rest = np.flatnonzero(~is_stencil)
        R = A[rest]
        return cls(np.flatnonzero(is_stencil).astype(np.int64), offsets.astype(np.int64),
                   weights.astype(float), rest.astype(np.int64), R.indptr.astype(np.int64),
                   R.indices.astype(np.int64), R.data.astype(float))


@jit
def _euler_steps(st_rows, offsets, weights, rest_rows, indptr, indices, data, T, b, dt, steps):
    """``steps`` forward-Euler steps with constant forcing b; returns the new T."""
    nxt = np.empty_like(T)
    cur = T.copy()
    for _ in range(steps):
        for p in range(st_rows.size):
            i = st_rows[p]
            acc = b[i]
            for k in range(offsets.size):
                acc += weights[k] * cur[i + offsets[k]]
            nxt[i] = cur[i] + dt * acc
        for p in range(rest_rows.size):
            i = rest_rows[p]
            acc = b[i]
            for q in range(indptr[p], indptr[p + 1]):
                acc += data[q] * cur[indices[q]]
            nxt[i] = cur[i] + dt * acc
        cur, nxt = nxt, cur
    return cur


def euler_steps(split: StencilSplit, T: np.ndarray, b: np.ndarray, dt: float, steps: int) -> np.ndarray:
    """Forward Euler T <- T + dt (A T + b), ``steps`` times, A given by its stencil split."""
    return _euler_steps(split.stencil_rows, split.offsets, split.weights, split.rest_rows,
                        split.indptr, split.indices, split.data, np.asarray(T, dtype=float),
                        np.asarray(b, dtype=float), float(dt), int(steps))


def choose_dt(scheme: str, dt_factor: float | None, A: sp.csr_matrix, dx: float, length: float,
              alpha_max: float, span: float) -> tuple[float, int]:
    """(dt, steps) for ``scheme`` with the rules in the module doc."""
    C = checked_dt_factor(dt_factor, DEFAULT_DT_FACTOR[time_scheme(scheme).name])
    if scheme == "explicit":
        if C > 1.0:
            raise ProblemError(f"dt factor {C} exceeds the explicit stability limit (must be <= 1)")
        target = C * stable_dt(A)
    else:
        target = C * dx * length / alpha_max
    return steps_for(span, target)


MAX_STEP_COUNT = 1e15
"""Beyond any run (and beyond exact int64 step counters): refused even with --max-steps."""


def steps_for(span: float, target: float) -> tuple[float, int]:
    """(dt, steps): the fewest steps of at most ``target`` over ``span`` (at least one; a relative
    1e-12 slack so that an exact multiple is not rounded up), dt = span / steps."""
    ratio = span / target
    if not (math.isfinite(ratio) and ratio < MAX_STEP_COUNT):
        raise ProblemError(f"{ratio:.3g} time steps of {target:.3g} s over {span:.3g} s: more than a run can take")
    steps = max(1, math.ceil(ratio * (1 - 1e-12)))
    return span / steps, steps


def integrate(A: sp.csr_matrix, forcing: Callable[[float], np.ndarray], forcing_varies: bool,
              T0: np.ndarray, t0: float, dt: float, steps: int, scheme: str) -> np.ndarray:
    """Advance T0 from t0 by ``steps`` steps of size dt; returns T at t0 + steps*dt."""
    T = np.array(T0, dtype=float)
    A = sp.csr_matrix(A)
    if scheme == "explicit":
        split = StencilSplit.of(A)
        if not forcing_varies:
            return euler_steps(split, T, forcing(t0), dt, steps)
        for k in range(steps):
            T = euler_steps(split, T, forcing(t0 + k * dt), dt, 1)
        return T
    theta = time_scheme(scheme).theta
    I = sp.identity(A.shape[0], format="csc")
    lu = spla.splu(sp.csc_matrix(I - theta * dt * A))
    B = sp.csr_matrix(I + (1.0 - theta) * dt * A)
    b_old = forcing(t0)
    for k in range(steps):
        b_new = forcing(t0 + (k + 1) * dt) if forcing_varies else b_old
        T = lu.solve(B @ T + dt * (theta * b_new + (1.0 - theta) * b_old))
        b_old = b_new
    return T
