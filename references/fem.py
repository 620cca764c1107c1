"""FEM reference methods ``fem-p1`` and ``fem-p2`` (scikit-fem; discretisation in ``fem_assembly``).

Time stepping of ``M dT/dt + K T = F(t)`` by the theta-scheme (``be``: theta = 1,
``cn``: theta = 1/2, the default):

    (M + theta dt K) T^{m+1} = (M - (1 - theta) dt K) T^m + dt (theta F^{m+1} + (1 - theta) F^m),

with the Dirichlet dofs condensed out: at each new time level they are set to g(t^{m+1}) and
their columns move to the right-hand side. The free-dof block is factorised once per run
(``scipy.sparse.linalg.splu``). Initial values: the initial Field *interpolated* at the nodes,
then the Dirichlet dofs set to g(t_start).

Default time step (L the largest extent, alpha_max = max k/rho_c, C = ``dt_factor``):

    dt = C (L^2 / alpha_max) (dx / L)^r,   C = 0.05,   r = 1 for CN + P1, 3/2 for CN + P2, 2 for BE,

(for CN + P1 this is the SPH methods' rule dt = C dx L / alpha), so the temporal error
(CN ~ dt^2, BE ~ dt) scales like the spatial L2 error (P1 ~ dx^2, P2 ~ dx^3) and their ratio is
the same at every level. Measured on all eight builtin cases at n = 11, 21, 41, 81, 161 (1D) and
9, 17, 33, 65 (2D), temporal error = L2 difference to a dt/8 rerun (Richardson-corrected),
spatial error = L2 quadrature error of that rerun: temporal/spatial <= 0.033 (CN + P1),
0.32 (CN + P2), 0.20 (BE + P1), the maxima on dirichlet-2d and neumann-2d, constant in n.
BE with P2 uses r = 2 too (r = 3 would need ~1e8 steps at n = 161): its temporal error then
dominates at fine levels, so ``be`` + P2 is for temporal-order studies, not for references.
The number of steps is ceil(span / dt) and dt is shrunk to land on t_end.

``Solution.volumes`` are the lumped (row-sum) mass weights ∫ phi_i, positive for P1/P2/Q1/Q2 and
summing to the domain size; ``extra["interpolate"]`` is a ``FemField`` evaluating T_h anywhere.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from skfem import Basis, CellBasis, Functional, LinearForm

from solver.particles import Lattice
from solver.problem import Problem, ProblemError, lattice_spacing
from solver.registry import register
from solver.solution import Solution
from solver.problem import initial_values

from .fem_assembly import Discretisation, assemble, build_basis, split_xy

THETA = {"be": 1.0, "cn": 0.5}
DT_EXPONENT = {("cn", 1): 1.0, ("cn", 2): 1.5, ("be", 1): 2.0, ("be", 2): 2.0}
DEFAULT_DT_FACTOR = 0.05
BAND_RADIUS = 2.4
"""Band = nodes closer than 2.4 dx to the boundary: 2h at the SPH default kappa = h/dx = 1.2."""


def choose_dt(scheme: str, order: int, dt_factor: float | None, dx: float, length: float,
              alpha_max: float, span: float) -> tuple[float, int, float]:
    """(dt, steps, C) by the rule in the module docstring."""
    if scheme not in THETA:
        raise ProblemError(f"FEM time scheme must be one of {sorted(THETA)}, got {scheme!r}")
    C = DEFAULT_DT_FACTOR if dt_factor is None else float(dt_factor)
    if not (math.isfinite(C) and C > 0):
        raise ProblemError(f"dt factor must be positive, got {dt_factor!r}")
    target = C * length ** 2 / alpha_max * (dx / length) ** DT_EXPONENT[scheme, order]
    steps = max(1, math.ceil(span / target * (1 - 1e-12)))
    return span / steps, steps, C


def theta_steps(disc: Discretisation, T0: np.ndarray, t0: float, dt: float, steps: int,
                theta: float) -> np.ndarray:
    """Advance the full dof vector T0 by ``steps`` theta-steps; returns T at t0 + steps dt."""
    free, fixed = disc.free_dofs, disc.dirichlet_dofs
    A = (disc.mass + theta * dt * disc.stiffness).tocsr()
    B_free = (disc.mass - (1.0 - theta) * dt * disc.stiffness).tocsr()[free]
    A_fixed = A[free][:, fixed]
    # M + theta dt K is symmetric positive definite (M SPD, K symmetric PSD), so SuperLU runs in
    # symmetric mode on a minimum-degree ordering of A^T + A without pivoting (2-3x less fill
    # and time than the default COLAMD at 1e5 dofs)
    lu = spla.splu(sp.csc_matrix(A[free][:, free]), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                   options={"SymmetricMode": True})
    T = np.array(T0, dtype=float)
    g = disc.dirichlet_values(t0)
    T[fixed] = g
    F_old = disc.load(t0)[free]
    F_new = F_old
    for m in range(1, steps + 1):
        t = t0 + m * dt
        if disc.dirichlet_varies:
            g = disc.dirichlet_values(t)
        if disc.load_varies:
            F_new = disc.load(t)[free]
        rhs = B_free @ T + dt * (theta * F_new + (1.0 - theta) * F_old) - A_fixed @ g
        T[free] = lu.solve(rhs)
        T[fixed] = g
        F_old = F_new
    return T


@dataclass(frozen=True, eq=False)
class FemField:
    """The finite-element field T_h = Σ values_i phi_i at one time (callable on points)."""

    basis: CellBasis
    values: np.ndarray

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """T_h at ``points`` (m, d) inside the mesh -> (m,)."""
        pts = np.asarray(points, dtype=float).reshape(-1, self.basis.mesh.dim())
        return self.basis.probes(pts.T) @ self.values

    def l2_distance(self, reference: Callable, t: float) -> float:
        """sqrt(∫ (T_h - T_ref(x, y, t))^2) by Gauss quadrature of order 2 maxdeg + 4 (exact
        for the polynomial part of the integrand, so the quadrature error is negligible)."""
        quad = Basis(self.basis.mesh, self.basis.elem, intorder=2 * self.basis.elem.maxdeg + 4)

        @Functional
        def squared(w):
            return (w.u - reference(*split_xy(w.x), t)) ** 2

        return float(np.sqrt(squared.assemble(quad, u=quad.interpolate(self.values))))


def l2_error_quadrature(solution: Solution, exact: Callable) -> float:
    """True L2 error ||T_h - T_exact||_{L2(domain)} at ``solution.t`` of a FEM Solution."""
    return solution.extra["interpolate"].l2_distance(exact, solution.t)


def make_solution(problem: Problem, n: int, order: int, basis: CellBasis, values: np.ndarray,
                  dt: float, steps: int, wall_s: float, options: dict) -> Solution:
    """Wrap FEM dof values at t_end as a Solution (nodes = all dof locations)."""
    dx = lattice_spacing(problem, n)
    nodes = np.ascontiguousarray(basis.doflocs.T)
    volumes = LinearForm(lambda v, w: v).assemble(basis)
    band = Lattice.for_problem(problem, n).wall_distance(nodes) < (BAND_RADIUS - 1e-9) * dx
    return Solution(method=f"fem-p{order}", case=problem.name, n=n,
                    nodes=nodes, values=values, t=problem.t_end, dx=dx, dt=dt, steps=steps,
                    dofs=int(basis.N), wall_s=wall_s, options=options, band=band, volumes=volumes,
                    extra={"interpolate": FemField(basis, values)})


def solve_fem(problem: Problem, n: int, order: int, scheme: str = "cn",
              dt_factor: float | None = None) -> Solution:
    """Solve ``problem`` with Lagrange P``order`` (Q``order`` in 2D) elements on dx = 1/(n-1)."""
    start = time.perf_counter()
    basis = build_basis(problem, n, order)
    disc = assemble(problem, basis)
    span = problem.t_end - problem.t_start
    dt, steps, C = choose_dt(scheme, order, dt_factor, lattice_spacing(problem, n),
                             max(problem.extent), disc.alpha_max, span)
    T0 = initial_values(problem, basis.doflocs.T)
    T = theta_steps(disc, T0, problem.t_start, dt, steps, THETA[scheme])
    return make_solution(problem, n, order, basis, T, dt, steps, time.perf_counter() - start,
                         {"scheme": scheme, "dt_factor": C})


def _register(order: int, summary: str) -> None:
    def solve(problem: Problem, n: int, scheme: str, dt_factor: float | None) -> Solution:
        return solve_fem(problem, n, order, scheme, dt_factor)

    register(f"fem-p{order}", {"scheme": "cn", "dt_factor": None}, summary)(solve)


_register(1, "FEM reference: P1 (1D) / Q1 (2D) Lagrange elements, theta-scheme (scikit-fem)")
_register(2, "FEM reference: P2 (1D) / Q2 (2D) Lagrange elements, theta-scheme (scikit-fem)")
