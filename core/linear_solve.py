"""Solving one fixed sparse matrix many times: the implicit steps of every time-stepping method.

A theta-scheme step solves M x = rhs with the same M every step and a new right-hand side.
``Direct(...).factor(M)`` and ``Krylov(...).factor(M)`` do the setup once and return a
``Solve``: ``solve(rhs, x0) -> x``, x0 the previous step's field (a Krylov start; a direct
solve ignores it).

* ``Direct``: SuperLU (``scipy.sparse.linalg.splu``) with the caller's exact options (ordering,
  pivot threshold, symmetric mode, relax, panel size), so that a caller that factorised before
  gets the same factors and the same numbers bit for bit (1D and 2D).
* ``Krylov``: preconditioned CG (``cg``, symmetric positive definite M: the FEM and FVM steps)
  or BiCGSTAB / GMRES (``bicgstab``, ``gmres``: the non-symmetric sph-fdm step), with a Jacobi
  (``jacobi``), incomplete-LU (``ilu``, scipy's ``spilu``; ``drop_tol``, ``fill_factor``) or
  algebraic-multigrid preconditioner (one V-cycle of pyamg's smoothed aggregation, ``amg``, or of
  its classical Ruge-Stüben AMG, ``classical-amg``: the 2D particle steady solves), by name in
  ``PRECONDITIONERS``. Which one each method uses, per dimension and size, was measured:
  ``docs/solvers.md``.
* ``Krylov.factor(M, apply)``: a caller may give its own product x -> M x for the matrix it
  passes (the particle steps: their stencil split, ``solver.stepping.shifted_product``, which
  reads shared stencil weights instead of 57 CSR entries per row in 3D); the iterations and the
  true residual then use it, the preconditioner is still built from M. This module imports no
  caller: the caller passes the callable. ``Direct.factor`` accepts and ignores it.
* ``SizeRule`` (direct, or Krylov in 3D from a size: FEM, FVM) and ``DimensionRule`` (a default
  and thresholds per dimension: the particle methods, ``solver.linear_rule``) are those choices.

Time steppers start a Krylov solve where the solver's ``start_order`` says (``extrapolated``): the
previous step's field (order 0), or the polynomial through the last ``start_order + 1`` fields
(order 2, 3T^n - 3T^{n-1} + T^{n-2}: the large 2D and the 3D particle steps, where it cut
BiCGSTAB's iterations from 41 to 11 per step with Jacobi, from 7 to 1.6 with ILU, at 2.6e5
unknowns in 2D, and from 20 to 8.4 with Jacobi at 3D n = 65; docs/solvers.md).

Stopping rule (``Krylov``): the true residual |rhs - M x|_2 <= rtol |rhs|_2 (rtol = ``RTOL`` =
1e-10 unless the caller sets its own), checked after the Krylov method stops (its own test is on
the recursively updated residual); if the true residual misses, the method restarts from x, at
most ``RESTARTS`` times. A solve that does not meet the rule (the method breaks down, exceeds
``MAX_ITERATIONS`` or the restarts) raises ``SolveError`` (a RuntimeError: a failed run) with a
one-line reason; an unconverged answer is never returned.

How the tolerance relates to the discretisation error. One step's solution error is
|x - x*| <= |M^-1| |r| <= kappa(M) rtol |x*| (kappa the 2-norm condition number). At the
schemes' dt the step matrices are well conditioned: theta dt lambda_max grows like 1/dx (dt = C
dx L / alpha, C = 0.05), not like 1/dx^2. Measured kappa at n = 17: 5.3 (sph-fdm, where
|M^-1| <= 1), 3-12 (fem-p1), 5.5 (fvm), and 10-45 for fem-p2 at n = 9. The scheme is stable,
so the step errors add at most: after N steps the solver's share is at most N kappa rtol
relative to max|T|, ~3e-7 at n = 65 (N = 64, kappa ~ 50) in the worst case, against nodal
discretisation errors of 1e-5 to 1e-3 relative. Measured, it is 4e-9 to 1.2e-5 of the
discretisation error at n = 17 (sph-fdm, fem-p1, fvm on dirichlet-3d, mixed-3d, robin-3d).
fem-p2 is the exception: its superconvergent node values are 1e-3 of Q1's error or less, and at
1e-10 the solver's share reached 1 % of it, so it asks 1e-13 (``references.fem.KRYLOV_RTOL``).
``tests/test_linear_solve.py`` holds the 1 % bound on the registry's 3D cases; a step stopped at
1e-4 misses it (0.4 of the discretisation error).

The Krylov iterations run with one BLAS thread: their level-1 operations (dot products, norms
on vectors of 1e4-1e6 entries) are latency-bound, and on a busy two-core machine OpenBLAS's
threads made them 4x slower (measured: BiCGSTAB at 3D n = 33, 0.25 s against 0.93 s per solve).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

Solve = Callable[[np.ndarray, "np.ndarray | None"], np.ndarray]
"""x = M^-1 rhs, from the start x0 (ignored by a direct solve; None: start from 0)."""
Product = Callable[[np.ndarray], np.ndarray]
"""x -> M x: a caller's own product with the matrix it factors (``Krylov.factor``'s ``apply``)."""

RTOL = 1e-10
"""Relative true residual of a Krylov solve (module doc)."""
MAX_ITERATIONS = 1000
"""Krylov iterations per attempt; the 3D steps measured take 2-40 (docs/solvers.md)."""
RESTARTS = 3
"""Attempts from the last iterate when the true residual misses the rule (module doc)."""


KRYLOV_FROM_3D = 16 ** 3
"""Unknowns from which the FEM and FVM steps in 3D use their Krylov solver: below it SuperLU costs
what CG costs (measured at n = 9 and 17, docs/solvers.md) and is exact."""


class SolveError(RuntimeError):
    """A Krylov solve did not meet its stopping rule (a failed run)."""


@dataclass(frozen=True)
class Direct:
    """Sparse LU by SuperLU with these ``splu`` options (None: scipy's default)."""

    permc_spec: str | None = None
    diag_pivot_thresh: float | None = None
    symmetric_mode: bool = False
    relax: int | None = None
    panel_size: int | None = None

    def factor(self, M: sp.spmatrix, apply: Product | None = None) -> Solve:
        """Factorise M once; the solve ignores its start (and ``apply``: the factors are M's)."""
        options = {name: value for name, value in (("permc_spec", self.permc_spec),
                                                    ("diag_pivot_thresh", self.diag_pivot_thresh),
                                                    ("relax", self.relax), ("panel_size", self.panel_size))
                   if value is not None}
        if self.symmetric_mode:
            options["options"] = {"SymmetricMode": True}
        lu = spla.splu(sp.csc_matrix(M), **options)
        return lambda rhs, x0=None: lu.solve(rhs)


METHODS = {"cg": spla.cg, "bicgstab": spla.bicgstab, "gmres": spla.gmres}
"""The Krylov methods by name (scipy.sparse.linalg)."""


def _jacobi(M: sp.csr_matrix) -> spla.LinearOperator:
    inverse = 1.0 / M.diagonal()
    return spla.LinearOperator(M.shape, matvec=lambda v: inverse * v)


def _ilu(M: sp.csr_matrix, drop_tol: float, fill_factor: float) -> spla.LinearOperator:
    factors = spla.spilu(sp.csc_matrix(M), drop_tol=drop_tol, fill_factor=fill_factor)
    return spla.LinearOperator(M.shape, matvec=factors.solve)


def _amg(M: sp.csr_matrix, symmetric: bool) -> spla.LinearOperator:
    import pyamg

    hierarchy = pyamg.smoothed_aggregation_solver(M, symmetry="hermitian" if symmetric else "nonsymmetric",
                                                  max_coarse=500)
    return hierarchy.aspreconditioner(cycle="V")


def _classical_amg(M: sp.csr_matrix) -> spla.LinearOperator:
    """One V-cycle of pyamg's Ruge-Stüben hierarchy of M, with pyamg's defaults (classical
    strength of connection and interpolation, symmetric Gauss-Seidel smoothing): the settings
    measured in docs/solvers.md."""
    import pyamg

    return pyamg.ruge_stuben_solver(M).aspreconditioner(cycle="V")


PRECONDITIONERS: dict[str, Callable[[sp.csr_matrix, "Krylov"], spla.LinearOperator]] = {
    "jacobi": lambda M, krylov: _jacobi(M),
    "ilu": lambda M, krylov: _ilu(M, krylov.drop_tol, krylov.fill_factor),
    "amg": lambda M, krylov: _amg(M, symmetric=krylov.method == "cg"),
    "classical-amg": lambda M, krylov: _classical_amg(M),
}
"""The preconditioners ``Krylov`` takes, by name: each builds its operator from M and the
Krylov's settings (module doc)."""


@dataclass(frozen=True)
class Krylov:
    """A preconditioned Krylov method to the true-residual rule of the module doc."""

    method: Literal["cg", "bicgstab", "gmres"]
    preconditioner: Literal["jacobi", "ilu", "amg", "classical-amg"] = "jacobi"
    rtol: float = RTOL
    start_order: int = 0
    """Order of the start a time stepper gives (``extrapolated``): 0 the previous field."""
    drop_tol: float = 1e-3
    """``ilu``: spilu's drop tolerance."""
    fill_factor: float = 1.0
    """``ilu``: spilu's bound on the fill, relative to nnz(M)."""

    def __post_init__(self):
        if self.preconditioner not in PRECONDITIONERS:
            raise ValueError(f"unknown preconditioner {self.preconditioner!r} (one of {', '.join(PRECONDITIONERS)})")
        if self.method == "cg" and self.preconditioner == "ilu":
            raise ValueError("cg needs a symmetric preconditioner (jacobi, amg or classical-amg), not ilu")

    def factor(self, M: sp.spmatrix, apply: Product | None = None) -> Solve:
        """Build the preconditioner of M once; the solve iterates from x0. ``apply``: the
        caller's product x -> M x (the same matrix up to rounding, faster than the CSR one: the
        particle steps' stencil split, ``solver.stepping.shifted_product``), used for the
        iterations and the true residual; M itself builds the preconditioner."""
        from threadpoolctl import ThreadpoolController

        blas = ThreadpoolController()
        M = sp.csr_matrix(M)
        P = PRECONDITIONERS[self.preconditioner](M, self)
        method = METHODS[self.method]
        op = M if apply is None else spla.LinearOperator(M.shape, matvec=apply, dtype=float)

        def solve(rhs: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
            x = np.zeros_like(rhs) if x0 is None else np.array(x0, dtype=float)
            with blas.limit(limits=1, user_api="blas"):
                size = np.linalg.norm(rhs)
                for _ in range(RESTARTS):
                    x, info = method(op, rhs, x0=x, rtol=self.rtol, atol=0.0, maxiter=MAX_ITERATIONS, M=P)
                    residual = np.linalg.norm(rhs - op @ x)
                    if residual <= self.rtol * size:
                        return x
                    if info != 0 or not np.isfinite(residual):
                        break
            raise SolveError(f"{self.method} ({self.preconditioner}) missed the relative residual {self.rtol:g}: "
                             f"{residual / (size or 1.0):.2e} (scipy info {info}, at most {MAX_ITERATIONS} "
                             f"iterations x {RESTARTS} starts)")
        return solve


LinearSolver = Direct | Krylov
"""A choice of how to solve a fixed matrix many times."""

EXTRAPOLATION = {0: (1.0,), 1: (2.0, -1.0), 2: (3.0, -3.0, 1.0)}
"""Weights of T^n, T^{n-1}, ... in the polynomial extrapolation to T^{n+1}, by order."""


def extrapolate(history: list[np.ndarray], order: int) -> np.ndarray:
    """The polynomial of ``order`` through the last fields (newest first, at least one) at the next
    step, of a lower order where fewer are known; order 0: the newest field itself (not a copy)."""
    order = min(order, len(history) - 1)
    if order == 0:
        return history[0]
    return sum(w * T for w, T in zip(EXTRAPOLATION[order], history))


def extrapolated(solver: LinearSolver, history: list[np.ndarray]) -> np.ndarray:
    """The start of the next step's solve from the last fields (newest first, at least one):
    ``solver.start_order``'s extrapolation (``extrapolate``; always the newest field for a direct
    solve, which ignores its start)."""
    return extrapolate(history, getattr(solver, "start_order", 0))


@dataclass(frozen=True)
class SizeRule:
    """A method's choice by dimension and size: ``direct`` in 1D and 2D and for 3D systems of
    fewer than ``krylov_from`` unknowns, ``krylov`` for the larger 3D ones (the thresholds are
    measured, docs/solvers.md)."""

    direct: Direct
    krylov: Krylov
    krylov_from: int

    def pick(self, dim: int, unknowns: int) -> LinearSolver:
        return self.krylov if dim == 3 and unknowns >= self.krylov_from else self.direct


@dataclass(frozen=True)
class From:
    """``solver`` for the systems of ``dim`` dimensions with at least ``unknowns`` unknowns."""

    dim: int
    unknowns: int
    solver: LinearSolver


@dataclass(frozen=True)
class DimensionRule:
    """A choice by dimension and size: ``default``, unless entries of ``larger`` match (then the
    matching one of the largest threshold). The particle methods' rules: ``solver.linear_rule``."""

    default: LinearSolver
    larger: tuple[From, ...] = ()

    def pick(self, dim: int, unknowns: int) -> LinearSolver:
        matching = [entry for entry in self.larger if entry.dim == dim and unknowns >= entry.unknowns]
        return max(matching, key=lambda entry: entry.unknowns).solver if matching else self.default
