"""Nonlinear problems for the particle methods on the box lattice: radiating walls, k(T), rho_c(T)
(docs/method.md, "Nonlinear problems").

The equation rho_c(T) dT/dt = div(k(T) grad T) + q is discretised with the variant's own rows,
taken once with k = 1: the geometric pair weights c_ij of the band FDM stencils and of the
interior SPH rows, all in difference form L_i = sum_j c_ij (T_j - T_i). Each evaluation
multiplies them by the pair conductivity of the current field::

    rho_c(T_i) dT_i/dt = R_i(T) = sum_j c_ij k_ij (T_j - T_i) + q_i,
    k_ij = 2 k(T_i) k(T_j) / (k(T_i) + k(T_j))

the Cleary-Monaghan harmonic mean for the SPH pairs; for the FDM stencil (c = 1/dx^2 to the
lattice neighbours) it is the face conductivity of the conservative flux difference
(k_{i+1/2} (T_{i+1} - T_i) - k_{i-1/2} (T_i - T_{i-1})) / dx^2. For a constant k it is the
linear operator (up to rounding; linear problems never come here).

Wall relations: the variant's (``ParticleVariant.nonlinear_walls``). ``sph-fdm``, ``sph`` and
``cspm``: the wall particles are algebraic, each the root of its Eq. 7-8 (or two-point) closure
with k(T0) at the wall, found by Newton's method per wall particle (``solver.nonlinear_walls``).
``sph-ghost``: the wall particles are free (integrated) and the mirror ghosts beyond the walls are
the algebraic points, each set from its mirror and from the wall value at its foot
(``solver.ghosts.MirrorClosures``); the pairs then run over the particles and the ghosts.
Dirichlet particles take their data in both.

Solving. Steady: Newton's method on R(T_F) = 0 over the free particles with the analytic
Jacobian (pair terms with dk/dT; the walls by implicit differentiation of their closures,
dT0/dT_m = -(k(T0) a_m / dx) / (dF/dT0), folded in as ``solver.affine`` folds the linear
closures), one sparse solve per iteration, until |dT|_inf <= ``NEWTON_RTOL`` max|T_F| or the
residual is rounding noise (``ROUNDING``); a step
whose field is not physical (a wall T <= 0, k <= 0) is halved, at most ``BACKTRACKS`` times.
Transient: forward Euler at C dt_stable, dt_stable that of the frozen operator (alpha_max over
``Problem.temperature_span`` times the k = 1 rows, the walls linearised at the initial field;
for walls that stiffen as they heat, sph-ghost's radiating mirrors, the smaller of that and the
same operator linearised at the uniform field at the span's top), with T checked to stay in the
span (a variable material, or stiffening walls); or the theta-scheme (be, cn) with the same
Newton iteration per step.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse as sp

from ..core.lattice import Lattice, check_resolution
from ..core.linear_solve import LinearSolver
from ..core.problem import FieldAtPoints, Problem, ProblemError, check_span, initial_values
from ..core.schemes import TimeScheme, scheme_for
from ..core.solution import Solution
from . import disorder, linear_rule, stepping
from .affine import neumann_series
from .operators import harmonic_mean, pair_balance
from .nonlinear_walls import NonlinearWalls
from .options import DISCRETISATION, ParticleOptions
from .variants import ParticleVariant, RowContext, band_mask

NEWTON_RTOL = 1e-10
"""Steady and implicit Newton: stop when |dT|_inf <= NEWTON_RTOL max|T| (with quadratic
convergence the error left is about the square of that, far below rounding)."""
NEWTON_MAX = 30
"""Newton iterations before a steady solve or an implicit step is a ProblemError."""
BACKTRACKS = 8
"""Halvings of a Newton step whose field is not physical (docs/method.md)."""
ROUNDING = 64
"""Newton also stops when |G|_inf <= ROUNDING eps max|diag dG/dT| max|T|, the rounding of G
itself (in 3D the last update's BiCGSTAB solve breaks down on such a right-hand side)."""


def nonlinear_reason(problem: Problem) -> str | None:
    """Why the particle methods cannot solve ``problem``'s nonlinearity, or None (one line)."""
    if not problem.nonlinear:
        return None
    what = ", ".join(problem.nonlinear)
    if not problem.domain.fits_lattice:
        return (f"the particle methods' nonlinear solver ({what}) runs on the box lattice; on a "
                f"{problem.domain.shape} domain (solver.curved) they solve linear problems only")
    if problem.interface is not None:
        return f"the particle methods' nonlinear solver ({what}) takes one medium (no interface)"
    if problem.phase_change is not None:
        return f"the moving-front solvers are linear; this problem has {what}"
    return None


def _checked(material, law, T: np.ndarray, t: float) -> np.ndarray:
    """law(T) (k_of or rho_c_of), or the ProblemError of ``Material.check_positive`` naming the
    first temperature where it is not positive."""
    values = law(T)
    if material.variable and not np.all(values > 0):  # False for NaN too
        material.check_positive(T, f"at t = {t:g} s")
    return values


@dataclass(eq=False)
class NonlinearSystem:
    """R(T_F) and its Jacobian on the free particles of a nonlinear problem (module doc)."""

    problem: Problem
    free: np.ndarray
    walls: NonlinearWalls
    row: np.ndarray  # the pairs' row particle as a position in ``free``
    i: np.ndarray    # the row particle (node index)
    j: np.ndarray    # its neighbour (node index)
    c: np.ndarray    # the k = 1 weight, 1/m^2
    source: FieldAtPoints | None
    T: np.ndarray    # the last full field: the wall Newton's start
    pos: np.ndarray = field(init=False)   # node -> position in ``free`` (-1: a wall particle)
    bpos: np.ndarray = field(init=False)  # node -> position in ``walls.algebraic`` (-1: free)

    def __post_init__(self) -> None:
        self.pos = -np.ones(len(self.T), dtype=np.int64)
        self.pos[self.free] = np.arange(len(self.free))
        self.bpos = -np.ones(len(self.T), dtype=np.int64)
        self.bpos[self.walls.algebraic] = np.arange(len(self.walls.algebraic))

    @property
    def size(self) -> int:
        return len(self.free)

    def field(self, T_F: np.ndarray, t: float, sensitivities: bool = False):
        """The full field (a new array) with free values T_F at time t, and with ``sensitivities``
        G = dT_walls/dT_F (sparse, walls by ``walls.algebraic``); the wall starts are kept only
        when every closure succeeded."""
        T = self.T.copy()
        T[self.free] = T_F
        triplets = self.walls.fill(T, t, sensitivities)
        self.T = T
        if not sensitivities:
            return T, None
        return T, self._fold(triplets)

    def _fold(self, triplets) -> sp.csr_matrix:
        """G = (I - P_bb)^-1 P_bf from the closures' sensitivities (a DAG: faces, edges, corners)."""
        nb, nf = len(self.walls.algebraic), self.size
        if triplets is None:
            return sp.csr_matrix((nb, nf))
        r, c, v = triplets
        to_free = self.pos[c] >= 0
        P_bf = sp.csr_matrix((v[to_free], (self.bpos[r[to_free]], self.pos[c[to_free]])), shape=(nb, nf))
        P_bb = sp.csr_matrix((v[~to_free], (self.bpos[r[~to_free]], self.bpos[c[~to_free]])), shape=(nb, nb))
        return sp.csr_matrix(neumann_series(P_bb) @ P_bf)

    def residual(self, T_F: np.ndarray, t: float, jacobian: bool = False):
        """(R, dR/dT_F or None, T): the heat balance R (W/m^3) at the free particles, its
        Jacobian (sparse) with ``jacobian``, and the full field."""
        T, G = self.field(T_F, t, jacobian)
        material = self.problem.material
        k = _checked(material, material.k_of, T, t)
        R = pair_balance(self.row, self.i, self.j, self.c, k, T, self.size)
        if self.source is not None:
            R = R + self.source(t)
        if not jacobian:
            return R, None, T
        ki, kj = k[self.i], k[self.j]
        K = harmonic_mean(ki, kj)
        dT = T[self.j] - T[self.i]
        dk = material.dk_dT(T)
        total = (ki + kj) ** 2
        dK_i = 2.0 * kj * kj / total * dk[self.i]
        dK_j = 2.0 * ki * ki / total * dk[self.j]
        return R, self._jacobian(self.c * (K + dK_j * dT), self.c * (-K + dK_i * dT), G), T

    def _jacobian(self, off: np.ndarray, diag: np.ndarray, G: sp.csr_matrix) -> sp.csr_matrix:
        """dR/dT_F from the pair derivatives by the neighbour (``off``) and by the row particle
        (``diag``), the walls folded in through G."""
        n, nb = self.size, len(self.walls.algebraic)
        free_col = self.pos[self.j] >= 0
        J = sp.csr_matrix((np.concatenate([off[free_col], diag]),
                           (np.concatenate([self.row[free_col], self.row]),
                            np.concatenate([self.pos[self.j[free_col]], self.row]))), shape=(n, n))
        J_B = sp.csr_matrix((off[~free_col], (self.row[~free_col], self.bpos[self.j[~free_col]])), shape=(n, nb))
        return sp.csr_matrix(J + J_B @ G)

    def rate(self, T_F: np.ndarray, t: float) -> np.ndarray:
        """dT_F/dt = R / rho_c(T_F) (K/s)."""
        R, _, _ = self.residual(T_F, t)
        material = self.problem.material
        return R / _checked(material, material.rho_c_of, T_F, t)

    def frozen_operator(self, alpha_max: float, T_F: np.ndarray, t: float) -> sp.csr_matrix:
        """alpha_max times the k = 1 operator with the walls linearised at T_F: the operator the
        explicit step's stability limit is taken from (module doc)."""
        _, G = self.field(T_F, t, sensitivities=True)
        return alpha_max * self._jacobian(self.c, -self.c, G)


def build_system(problem: Problem, lattice: Lattice, variant: ParticleVariant, options: ParticleOptions,
                 T_start: np.ndarray) -> NonlinearSystem:
    """The variant's k = 1 rows as pairs, its closures and the source (module doc); ``T_start``
    (all particles) starts the wall Newton."""
    walls, points = variant.nonlinear_walls(problem, lattice, options.kappa * lattice.dx)
    is_free = np.ones(lattice.size, dtype=bool)
    is_free[walls.algebraic[walls.algebraic < lattice.size]] = False
    free = np.flatnonzero(is_free).astype(np.int64)
    ctx = RowContext(problem, lattice, points, free, options.kappa, np.ones(len(points)), options.normalize,
                     options.laplacian)
    parts = variant.rows(ctx)
    i = np.concatenate([p[0] for p in parts])
    j = np.concatenate([p[1] for p in parts])
    c = np.concatenate([p[2] for p in parts])
    pair = i != j  # difference form: the diagonal is minus the row's pair sum
    i, j, c = i[pair], j[pair], c[pair]
    pos = -np.ones(len(points), dtype=np.int64)
    pos[free] = np.arange(len(free))
    source = None if problem.source is None else FieldAtPoints(problem.source, lattice.nodes[free])
    T = np.zeros(len(points))  # the ghosts (points beyond the particles) are set before they are read
    T[: lattice.size] = T_start
    return NonlinearSystem(problem, free, walls, pos[i], i, j, c, source, T)


def newton(system: NonlinearSystem, T_F: np.ndarray, t: float, solver: LinearSolver,
           equation: Callable | None = None) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """Newton's method on ``equation``(T_F) -> (G, dG/dT_F), R = 0 of the steady problem by
    default, from T_F (module doc); returns T_F and the history of (|dT|_inf, |G|_inf) per
    iteration (the residual before the step). ``solver`` solves each Newton matrix (a
    ``solver.linear_rule`` choice)."""
    if equation is None:
        def equation(X):
            R, J, _ = system.residual(X, t, jacobian=True)
            return R, J
    X = np.array(T_F, dtype=float)
    G, J = equation(X)
    history = []
    for _ in range(NEWTON_MAX):
        if np.max(np.abs(G)) <= ROUNDING * np.finfo(float).eps * np.max(np.abs(J.diagonal())) * np.max(np.abs(X)):
            return X, history  # G is rounding noise: no solve can reduce it (a Krylov solve breaks down)
        dX = solver.factor(J)(-G, np.zeros_like(X))
        scale = 1.0
        for attempt in range(BACKTRACKS + 1):
            trial = X + scale * dX
            try:
                G_new, J_new = equation(trial)
                break
            except ProblemError:
                if attempt == BACKTRACKS:
                    raise
                scale *= 0.5
        history.append((float(np.max(np.abs(scale * dX))), float(np.max(np.abs(G)))))
        X, G, J = trial, G_new, J_new
        if scale == 1.0 and history[-1][0] <= NEWTON_RTOL * max(float(np.max(np.abs(X))), 1e-300):
            return X, history
    raise ProblemError(f"Newton's method did not converge in {NEWTON_MAX} iterations at t = {t:g} s "
                       f"(last |dT| = {history[-1][0]:.3g} K)")


def _stable_dt(system: NonlinearSystem, alpha_max: float, T_F: np.ndarray, t: float,
               span: tuple[float, float] | None) -> float:
    """The forward-Euler limit of the frozen operator at the initial field T_F, and, for walls
    that stiffen as they heat (``stiffening``: sph-ghost's radiating mirrors), also at the uniform
    field at the top of ``span`` (module doc)."""
    dt = stepping.stable_dt(system.frozen_operator(alpha_max, T_F, t))
    if system.walls.stiffening:
        dt = min(dt, stepping.stable_dt(system.frozen_operator(alpha_max, np.full_like(T_F, span[1]), t)))
    return dt


def _explicit(system: NonlinearSystem, T: np.ndarray, t0: float, dt: float, steps: int,
              span: tuple[float, float] | None) -> np.ndarray:
    """``steps`` forward-Euler steps; with ``span`` T must stay in it (module doc)."""
    for k in range(steps):
        T = T + dt * system.rate(T, t0 + k * dt)
        if span is not None:
            check_span(T, span, t0 + (k + 1) * dt)
    return T


def _theta(system: NonlinearSystem, T: np.ndarray, t0: float, dt: float, steps: int, theta: float,
           solver: LinearSolver, span: tuple[float, float] | None) -> tuple[np.ndarray, int]:
    """``steps`` theta-scheme steps, each solved by ``newton``; returns T and the iterations."""
    material = system.problem.material
    identity = sp.identity(system.size, format="csr")
    old = system.rate(T, t0)
    iterations = 0
    for k in range(steps):
        t = t0 + (k + 1) * dt

        def equation(X, T=T, old=old, t=t):
            R, J, _ = system.residual(X, t, jacobian=True)
            rc = _checked(material, material.rho_c_of, X, t)
            f = R / rc
            df = sp.diags(1.0 / rc) @ J - sp.diags(R * material.drho_c_dT(X) / rc ** 2)
            return X - T - dt * (theta * f + (1.0 - theta) * old), sp.csr_matrix(identity - theta * dt * df)

        T, history = newton(system, T, t, solver, equation)
        iterations += len(history)
        old = system.rate(T, t)
        if span is not None:
            check_span(T, span, t)
    return T, iterations


def solve_nonlinear(problem: Problem, n: int, variant: ParticleVariant, options: ParticleOptions) -> Solution:
    """Solve a nonlinear ``problem`` (steady or transient) with the particle ``variant`` on the box
    lattice (module doc). A steady Solution's ``steps`` is the Newton iteration count."""
    start = time.perf_counter()
    lattice = Lattice.for_problem(problem, n)
    check_resolution(lattice, options.kappa)
    lattice = disorder.disordered(problem, lattice, options.kappa, variant.band_fdm, options.jitter, options.seed)
    T_start = initial_values(problem, lattice.nodes)
    system = build_system(problem, lattice, variant, options, T_start)
    T = T_start[system.free]
    diagnostics = {}
    if problem.steady:
        T, history = newton(system, T, problem.t_start, linear_rule.STEADY.pick(lattice.dim, len(T)))
        dt, steps, factor = None, len(history), None
        diagnostics = {"newton_iterations": steps, "newton_updates": [h[0] for h in history],
                       "newton_residuals": [h[1] for h in history]}
    else:
        scheme: TimeScheme = scheme_for(options.scheme, DISCRETISATION)
        alpha_max = problem.alpha_max()
        span = problem.temperature_span() if problem.material.variable or system.walls.stiffening else None
        step = scheme.step(DISCRETISATION, options.dt_factor, span=problem.t_end - problem.t_start, dx=lattice.dx,
                           length=max(problem.extent), alpha_max=alpha_max,
                           stable=lambda: _stable_dt(system, alpha_max, T, problem.t_start, span))
        if scheme.implicit:
            T, iterations = _theta(system, T, problem.t_start, step.dt, step.steps, scheme.step_theta(),
                                   linear_rule.STEP.pick(lattice.dim, len(T)), span)
            diagnostics = {"newton_iterations": iterations}
        else:
            T = _explicit(system, T, problem.t_start, step.dt, step.steps, span)
        dt, steps, factor = step.dt, step.steps, step.factor
    full, _ = system.field(T, problem.t_end)
    diagnostics["wall_newton_max"] = system.walls.max_iterations
    return Solution(method=variant.name, case=problem.name, n=n, nodes=lattice.nodes, values=full[: lattice.size].copy(),
                    t=problem.t_end, dx=lattice.dx, dt=dt, steps=steps, dofs=lattice.size,
                    wall_s=time.perf_counter() - start, options=dataclasses.replace(options, dt_factor=factor),
                    band=band_mask(problem, lattice, options.kappa), volumes=lattice.volumes,
                    diagnostics=diagnostics)
