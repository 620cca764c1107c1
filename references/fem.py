"""FEM reference methods ``fem-p1`` and ``fem-p2`` (scikit-fem; discretisation in ``fem_assembly``).

Time stepping of ``M dT/dt + K T = F(t)`` by the theta-scheme (``be``: theta = 1,
``cn``: theta = 1/2, the default):

    (M + theta dt K) T^{m+1} = (M - (1 - theta) dt K) T^m + dt (theta F^{m+1} + (1 - theta) F^m),

with the Dirichlet dofs condensed out: at each new time level they are set to g(t^{m+1}) and
their columns move to the right-hand side. The free-dof block is set up once per run
(``STEP_SOLVER``: factorised by SuperLU, or in 3D preconditioned for CG; below). Initial values: the initial Field *interpolated* at the nodes,
then the Dirichlet dofs set to g(t_start).

Time step (``core.schemes``, rule ``fem-p1`` / ``fem-p2``; L the largest extent, alpha_max =
max k/rho_c, C = ``dt_factor``):

    dt = C (L^2 / alpha_max) (dx / L)^r,   C = 0.05,   r = 1 for CN + P1, 3/4 for CN + P2, 2 for BE,

(for CN + P1 this is the particle methods' rule dt = C dx L / alpha), so the temporal error
(CN ~ dt^2, BE ~ dt) scales like the spatial L2 error (P1 ~ dx^2, P2 ~ dx^3) and their ratio is
the same at every level (BE + P2 excepted, below). The number of steps is the fewest of at most
dt over the span, dt shrunk to land on t_end.

CN + P2 (the rule's ``extrapolated``): Richardson extrapolation in time of two CN runs, ``steps``
steps of dt and 2 ``steps`` of dt/2 (the same theta-scheme, each with its own factorisation),
combined as (4 T_{dt/2} - T_dt) / 3 at t_end (the Dirichlet dofs stay g exactly). CN's global
error expands in even powers of dt, so the combination is fourth order, and r = 3/4 makes
dt^4 ~ dx^3. BE + P2 keeps r = 2 (r = 3 would need ~1e8 steps at n = 161): its temporal error
dominates at fine levels, so ``be`` + P2 is for temporal-order studies, not for references.

Measured (temporal error = L2 difference to a dt/8 rerun, Richardson-corrected; spatial error =
L2 quadrature error of that rerun), constant in n:

* CN + P1, BE + P1 on the eight builtin cases at n = 11, 21, 41, 81, 161 (1D) and 9, 17, 33, 65
  (2D): temporal/spatial <= 0.033 (CN), 0.20 (BE), the maxima on dirichlet-2d and neumann-2d;
* CN + P2 on the ten fixed-domain builtin cases (dirichlet/neumann/robin/mixed-2d at n = 9...65;
  dirichlet, neumann, robin, robin-dirichlet, composite, contact-1d at n = 11...161):
  temporal/spatial <= 0.012 (dirichlet-2d and neumann-2d at n = 9; 0.007-0.009 at n = 17...65).
  C = 0.25 gives up to 5.2 (dirichlet-2d, n = 9); a single CN run at r = 3/2 gives 0.32. Steps of
  dt (the work is 3x that in CN solves): 23 at n = 65 and 38 at n = 129 (2D), 90 at n = 161 (1D).

3D boxes (hexahedra, ``fem_assembly``): the same scheme, dt rule and Richardson step. The step
matrix is solved by ``STEP_SOLVER`` (``core.linear_solve``): SuperLU in 1D and 2D (the factors
and numbers of before) and for 3D blocks of fewer than 16^3 free dofs, and from there
Jacobi-preconditioned CG from the previous step's values to a true relative residual of 1e-10
(Q1) or 1e-13 (Q2, whose node values are far more accurate: ``KRYLOV_RTOL``). The LU's fill-in grows faster than N in 3D: at n = 33 with Q1
(29791 free dofs, 27 nonzeros per row) the factorisation took 8.8-10 s with ``MMD_AT_PLUS_A``
(fill 36x, 327 MB of factors; COLAMD: 22.7 s, 76x), while CG needs ~10 iterations per step at the
schemes' dt (M + theta dt K has a condition number of order 10). Measured whole runs and the
choice against pyamg's smoothed aggregation: docs/solvers.md.

``Solution.volumes`` are the lumped (row-sum) mass weights ∫ phi_i, positive for P1/P2/Q1/Q2 and
summing to the domain size; ``Solution.interpolant`` is a ``FemField`` evaluating T_h anywhere.

Curved and polygonal domains (``fem_assembly`` module doc): triangles P1 / curved P2, the dt
rule's L the longest side of the domain's bounding box, ``band`` the nodes within 2h of the wall
(``references.mesh.wall_band``). On P2 triangles the lumped vertex weights are ~0 (exactly 0 on
straight triangles, +-1e-6 on the curved ones at n = 17): the volumes are then the edge-midpoint
rule, exact for quadratics, and still sum to the area (to the arcs' O(dx^4)).

Interfaces (``fem_assembly`` module doc for the discretisation). ``Solution.nodes`` are the dof
locations, each once: with a contact conductance the interface dofs exist twice (left and right
copies); ``values`` holds the left copy there and ``Solution.interface.T_right`` the right-side value at
every node (equal to ``values`` except at the interface nodes with contact), the volume of an
interface node is the sum of both copies' lumped weights, and ``dofs`` counts both copies.
``Solution.interface.band`` marks the nodes within 2h of x = a at the particle
methods' default kappa (``solver.band``), and ``band`` includes them (boundary and interface band, as the particle
methods). Initial values of the right copies: the right-side limit of the initial field,
2 T0(a + d) - T0(a + 2d) with d = 1e-6 dx (linear extrapolation, error ~ d^2 T0''; the field at
x = a itself is its left value, as ``Problem.exact``). The ``FemField`` of a cracked mesh
returns the left value at points on x = a.

Steady problems (``Problem.steady``, ``steady_dofs``): K T = F with the Dirichlet dofs condensed,
one solve by ``STEP_SOLVER`` (K alone is SPD once a wall is Dirichlet or Robin, which a steady
problem has); the Solution has dt None, 0 steps and the options as given.

Nonlinear problems (``Problem.nonlinear``: radiating walls, k(T), rho_c(T); ``fem_nonlinear``):
the same steady solve and theta-steps (dt rule with ``Problem.alpha_max``, the CN + P2
Richardson step) with the nonlinear terms solved by Newton's method, once (steady: the
Solution's ``steps`` is the iteration count) or once per time step (from T^m). The Newton
corrections use ``NEWTON_SOLVER``; ``Solution.diagnostics`` holds the counts and the first
solve's correction history. Linear problems do not enter this code.

Phase change (``Problem.phase_change``): ``fem-p1``'s moving-front strategy is ``references.fem_stefan``
(enthalpy method, backward Euler only); ``fem-p2`` has none (``references.methods``).
"""
from __future__ import annotations

import dataclasses
import time
from typing import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from skfem import Basis, CellBasis, Functional, LinearForm, MeshTri1, MeshTri2

from ..core.band import band_mask as nodes_in_band
from ..core.linear_solve import KRYLOV_FROM_3D, Direct, Krylov, SizeRule
from ..core.band import near_line
from ..core.problem import Problem, ProblemError, initial_values, lattice_spacing
from ..core.schemes import scheme_for
from ..core.solution import InterfaceFields, Solution
from .fem_assembly import HEX_INTORDER, Discretisation, InterfaceDofs, assemble, build_basis, evaluate
from .fem_nonlinear import NonlinearSystem
from .mesh import domain_length, wall_band
from .options import FEM_DISCRETISATION, ReferenceOptions


def richardson_steps(disc: Discretisation, T0: np.ndarray, t0: float, dt: float, steps: int,
                     theta: float, order: int = 1, advance=None) -> np.ndarray:
    """(4 T_{dt/2} - T_dt) / 3 from theta-scheme runs with ``steps`` steps of dt and 2 ``steps``
    of dt/2 (module doc: fourth order for CN, whose error expands in even powers of dt);
    ``advance(disc, T0, t0, dt, steps, theta, order)`` the run (default ``theta_steps``)."""
    advance = theta_steps if advance is None else advance
    coarse = advance(disc, T0, t0, dt, steps, theta, order)
    fine = advance(disc, T0, t0, 0.5 * dt, 2 * steps, theta, order)
    return (4.0 * fine - coarse) / 3.0


KRYLOV_RTOL = {1: 1e-10, 2: 1e-13}
"""The CG tolerance per degree, tied to the discretisation error (docs/solvers.md): the Q2 node
values are superconvergent, their error at 3D n = 9 is 1e-6 to 1e-8, 1e-3 of Q1's or less, and at
1e-10 the solver's share reached 1 % of it (robin-3d); 1e-13 gives 2e-6 of it."""
STEP_SOLVER = {order: SizeRule(direct=Direct(permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, symmetric_mode=True),
                               krylov=Krylov("cg", "jacobi", rtol=rtol), krylov_from=KRYLOV_FROM_3D)
               for order, rtol in KRYLOV_RTOL.items()}
"""The free block's solver per degree. M + theta dt K is symmetric positive definite (M SPD, K
symmetric PSD), so SuperLU runs in symmetric mode on a minimum-degree ordering of A^T + A without
pivoting (2-3x less fill and time than the default COLAMD at 1e5 dofs); in 3D from 16^3 free
dofs, CG (below that both cost the same: docs/solvers.md; module doc)."""


NEWTON_SOLVER = {order: SizeRule(direct=Direct(permc_spec="MMD_AT_PLUS_A"),
                                 krylov=Krylov("gmres", "amg", rtol=rtol), krylov_from=KRYLOV_FROM_3D)
                 for order, rtol in KRYLOV_RTOL.items()}
"""The Newton corrections' solver per degree (``fem_nonlinear``): the Jacobian is not symmetric
with k(T) or rho_c(T), so SuperLU with partial pivoting (scipy's threshold 1) on the step
solver's ordering, and in 3D from 16^3 free dofs GMRES with pyamg's smoothed aggregation to the
step solver's tolerances (a steady Jacobian is as ill-conditioned as K: BiCGSTAB with Jacobi
broke down on it at n = 17, measured)."""


def theta_steps(disc: Discretisation, T0: np.ndarray, t0: float, dt: float, steps: int,
                theta: float, order: int = 1) -> np.ndarray:
    """Advance the full dof vector T0 of degree ``order`` by ``steps`` theta-steps; returns T at
    t0 + steps dt."""
    free, fixed = disc.free_dofs, disc.dirichlet_dofs
    A = (disc.mass + theta * dt * disc.stiffness).tocsr()
    B_free = (disc.mass - (1.0 - theta) * dt * disc.stiffness).tocsr()[free]
    A_fixed = A[free][:, fixed]
    solve = STEP_SOLVER[order].pick(disc.basis.mesh.dim(), len(free)).factor(A[free][:, free])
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
        T[free] = solve(rhs, T[free])
        T[fixed] = g
        F_old = F_new
    return T


def steady_dofs(disc: Discretisation, guess: np.ndarray, t: float, order: int = 1) -> np.ndarray:
    """The steady dof vector: K T = F with the Dirichlet dofs condensed (T = g there, their
    columns moved to the right-hand side), by one solve with the step solver of the degree
    (``STEP_SOLVER``: SuperLU in 1D/2D, CG from ``guess`` in 3D from 16^3 free dofs)."""
    free, fixed = disc.free_dofs, disc.dirichlet_dofs
    K = disc.stiffness.tocsr()
    T = np.array(guess, dtype=float)
    T[fixed] = disc.dirichlet_values(t)
    rhs = disc.load(t)[free] - K[free][:, fixed] @ T[fixed]
    solve = STEP_SOLVER[order].pick(disc.basis.mesh.dim(), len(free)).factor(K[free][:, free])
    T[free] = solve(rhs, T[free])
    return T


@dataclass(frozen=True, eq=False)
class FemField:
    """The finite-element field T_h = Σ values_i phi_i at one time (callable on points)."""

    basis: CellBasis
    values: np.ndarray

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """T_h at ``points`` (m, d) inside the mesh -> (m,) (the left value on a contact
        interface; ``_probes_tensor``)."""
        pts = np.asarray(points, dtype=float).reshape(-1, self.basis.mesh.dim())
        probes = _probes_triangles if isinstance(self.basis.mesh, MeshTri1) else _probes_tensor
        return probes(self.basis, pts.T) @ self.values

    def l2_distance(self, reference: Callable, t: float) -> float:
        """sqrt(∫ (T_h - T_ref(x, y, t))^2) by Gauss quadrature of order 2 maxdeg + 4 (on
        hexahedra ``HEX_INTORDER`` + 4, the 2D rule's points per axis), exact for the polynomial
        part of the integrand, so the quadrature error is negligible."""
        elem = self.basis.elem
        quad = Basis(self.basis.mesh, elem, intorder=HEX_INTORDER.get(type(elem), 2 * elem.maxdeg) + 4)

        @Functional
        def squared(w):
            return (w.u - evaluate(reference, w.x, t)) ** 2

        return float(np.sqrt(squared.assemble(quad, u=quad.interpolate(self.values))))


def _probes_at(basis: CellBasis, x: np.ndarray, cells: np.ndarray, X: np.ndarray) -> sp.coo_matrix:
    """The (points x dofs) matrix of the basis functions of element ``cells[i]`` at its reference
    point ``X[:, i]`` (scikit-fem's ``probes`` from the located cells on)."""
    phis = np.array([basis.elem.gbasis(basis.mapping, X[:, :, None], k, tind=cells)[0]
                     for k in range(basis.Nbfun)]).flatten()
    rows = np.tile(np.arange(x.shape[1], dtype=np.int32), basis.Nbfun)
    cols = basis.element_dofs[:, cells].flatten()
    return sp.coo_matrix((phis, (rows, cols)), shape=(x.shape[1], basis.N))


CANDIDATES = 12
"""Triangles (nearest centroids) tried for each point by ``_probes_triangles``."""


def _probes_triangles(basis: CellBasis, x: np.ndarray) -> sp.coo_matrix:
    """``basis.probes`` on the triangle mesh of a curved domain (scikit-fem has no element finder
    for the quadratic ``MeshTri2``). Of the ``CANDIDATES`` triangles with the nearest centroids, a
    point takes the one whose straight triangle holds it best (the largest smallest barycentric
    coordinate, so a point just outside, e.g. between a chord and its arc, takes its neighbour);
    its reference point is the barycentric guess, refined by Newton's method on the element's
    own map (exact at once for P1, converging quadratically on the curved P2 elements), without
    clipping to the reference triangle, so that a point between the wall and a coarse curved
    edge is evaluated by the nearest element's polynomial."""
    from scipy.spatial import cKDTree

    mesh = basis.mesh
    corners = mesh.p[:, mesh.t]  # (2, 3, elements)
    k = min(CANDIDATES, mesh.nelements)
    _, near = cKDTree(corners.mean(axis=1).T).query(x.T, k=k)
    near = near.reshape(x.shape[1], k)
    a, b, c = (corners[:, i][:, near] for i in range(3))  # (2, points, k)
    det = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    rel = x[:, :, None] - a
    l1 = (rel[0] * (c[1] - a[1]) - rel[1] * (c[0] - a[0])) / det
    l2 = ((b[0] - a[0]) * rel[1] - (b[1] - a[1]) * rel[0]) / det
    best = np.argmax(np.minimum(np.minimum(l1, l2), 1.0 - l1 - l2), axis=1)
    pick = np.arange(x.shape[1])
    cells = near[pick, best]
    X = np.array([l1[pick, best], l2[pick, best]])
    if isinstance(mesh, MeshTri2):
        for _ in range(NEWTON_ITERATIONS):
            step = np.einsum("ijk,jk->ik", basis.mapping.invDF(X[:, :, None], tind=cells)[..., 0],
                             x - basis.mapping.F(X[:, :, None], tind=cells)[..., 0])
            X = X + step
            if np.max(np.abs(step)) < 1e-13:
                break
    return _probes_at(basis, x, cells, X)


NEWTON_ITERATIONS = 20
"""At most this many Newton steps for the reference point in a curved P2 element."""


def _probes_tensor(basis: CellBasis, x: np.ndarray) -> sp.coo_matrix:
    """``basis.probes`` for the tensor meshes of ``fem_assembly``: the cell of a point is found
    by index arithmetic (a point on a mesh line x = x_i takes the cell on its left, so the left
    copy on a contact interface), the rest is scikit-fem's ``probes``. scikit-fem's own element
    finders cannot handle the duplicated interface vertices (1D) and are slow on quads (10.6 of
    the 14 s of the composite-2d reference, measured: a search over a triangle split)."""
    mesh = basis.mesh
    corners = mesh.p[:, mesh.t]  # (dim, corners, elements)
    low = corners.min(axis=1)
    h = float(np.min(corners.max(axis=1)[0] - low[0]))
    cell = np.rint(low / h).astype(np.int64)  # (dim, elements)
    shape = cell.max(axis=1) + 1
    table = np.full(tuple(shape), -1, dtype=np.int64)
    table[tuple(cell)] = np.arange(mesh.nelements)
    lo, hi = mesh.p.min(axis=1)[:, None], mesh.p.max(axis=1)[:, None]
    if np.any((x < lo - 1e-9 * h) | (x > hi + 1e-9 * h)):
        raise ValueError("Point is outside of the mesh.")
    idx = np.clip(np.ceil(x / h - 1e-9).astype(np.int64) - 1, 0, (shape - 1)[:, None])
    cells = table[tuple(idx)]
    return _probes_at(basis, x, cells, basis.mapping.invF(x[:, :, np.newaxis], tind=cells)[..., 0])


def l2_error_quadrature(solution: Solution, exact: Callable) -> float:
    """True L2 error ||T_h - T_exact||_{L2(domain)} at ``solution.t`` of a FEM Solution."""
    return solution.interpolant.l2_distance(exact, solution.t)


def node_layout(basis: CellBasis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(primary, right, owner): ``primary`` the dof of each Solution node (the left copy on a
    contact interface), ``right`` the dof holding each node's right-side value, ``owner`` the
    node of every dof."""
    twins = InterfaceDofs.of(basis)
    owner_dof = np.arange(basis.N)
    if twins is not None:
        owner_dof[twins.right] = twins.left
    primary = np.flatnonzero(owner_dof == np.arange(basis.N))
    node_of = node_of_dof(primary, basis.N)
    owner = node_of[owner_dof]
    right = primary.copy()
    if twins is not None:
        right[node_of[twins.left]] = twins.right
    return primary, right, owner


def node_of_dof(primary: np.ndarray, dofs: int) -> np.ndarray:
    """The Solution node of every dof (-1 for the right copies of an interface)."""
    node_of = np.full(dofs, -1, dtype=np.int64)
    node_of[primary] = np.arange(len(primary))
    return node_of


def initial_dofs(problem: Problem, basis: CellBasis, dx: float) -> np.ndarray:
    """The initial field interpolated at the dofs; right interface copies take the right-side
    limit by linear extrapolation from x = a + d, a + 2d, d = 1e-6 dx (module doc)."""
    T0 = initial_values(problem, basis.doflocs.T)
    twins = InterfaceDofs.of(basis)
    if twins is not None:
        d = 1e-6 * dx
        pts = basis.doflocs[:, twins.right].T
        near, far = pts.copy(), pts.copy()
        near[:, 0] += d
        far[:, 0] += 2 * d
        T0[twins.right] = 2.0 * initial_values(problem, near) - initial_values(problem, far)
    return T0


def make_solution(problem: Problem, n: int, order: int, basis: CellBasis, values: np.ndarray,
                  dt: float | None, steps: int, wall_s: float, options: ReferenceOptions,
                  diagnostics: dict | None = None) -> Solution:
    """Wrap FEM dof values at t_end as a Solution (nodes = the dof locations, each once; module
    doc for interfaces); ``options`` the resolved options instance, ``diagnostics`` the Newton
    counts of a nonlinear run."""
    dx = lattice_spacing(problem, n)
    primary, right, owner = node_layout(basis)
    nodes = np.ascontiguousarray(basis.doflocs[:, primary].T)
    lumped = LinearForm(lambda v, w: v).assemble(basis)
    volumes = np.bincount(owner, weights=lumped, minlength=len(primary))
    lines = () if problem.interface is None else (problem.interface.x,)
    interface = None if problem.interface is None else InterfaceFields(
        T_right=values[right].copy(), band=near_line(nodes, problem.interface.x, dx))
    band = nodes_in_band(nodes, problem.extent, dx, lines=lines) if problem.domain.fits_lattice else \
        wall_band(problem.domain, nodes, dx)
    return Solution(method=f"fem-p{order}", case=problem.name, n=n,
                    nodes=nodes, values=values[primary].copy(), t=problem.t_end, dx=dx, dt=dt,
                    steps=steps, dofs=int(basis.N), wall_s=wall_s, options=options,
                    band=band, volumes=volumes,
                    interface=interface, interpolant=FemField(basis, values), diagnostics=diagnostics or {},
                    cells=None if problem.domain.fits_lattice else node_of_dof(primary, basis.N)[basis.element_dofs.T])


def solve_fem(problem: Problem, n: int, order: int,
              options: ReferenceOptions = ReferenceOptions()) -> Solution:
    """Solve ``problem`` with Lagrange P``order`` (Q``order`` in 2D) elements on dx = 1/(n-1),
    with the time scheme and dt factor of ``options`` (the Solution carries them resolved).

    Interfaces (perfect or imperfect contact) are handled (module doc); a phase change is the
    moving-front strategy's (``references.fem_stefan``)."""
    if problem.phase_change is not None:
        raise ProblemError("solve_fem solves fixed domains; a phase change is fem-p1's moving-front strategy "
                           "(references.fem_stefan)")
    start = time.perf_counter()
    basis = build_basis(problem, n, order)
    disc = assemble(problem, basis)
    dx = lattice_spacing(problem, n)
    nonlinear = NonlinearSystem(problem, disc, NEWTON_SOLVER[order]) if problem.nonlinear else None
    if problem.steady:
        guess = initial_dofs(problem, basis, dx)
        if nonlinear is None:
            T = steady_dofs(disc, guess, problem.t_start, order)
            return make_solution(problem, n, order, basis, T, None, 0, time.perf_counter() - start, options)
        T = nonlinear.steady(guess)
        return make_solution(problem, n, order, basis, T, None, nonlinear.log.iterations[0],
                             time.perf_counter() - start, options, nonlinear.log.summary())
    discretisation = FEM_DISCRETISATION[order]
    scheme = scheme_for(options.scheme, discretisation)
    length = max(problem.extent) if problem.domain.fits_lattice else domain_length(problem.domain)
    step = scheme.step(discretisation, options.dt_factor, span=problem.t_end - problem.t_start, dx=dx,
                       length=length, alpha_max=disc.alpha_max)
    T0 = initial_dofs(problem, basis, dx)
    run = theta_steps
    if nonlinear is not None:
        def run(_disc, T, t0, dt, steps, theta, _order):
            return nonlinear.theta_steps(T, t0, dt, steps, theta)
    if scheme.rule(discretisation).extrapolated:
        T = richardson_steps(disc, T0, problem.t_start, step.dt, step.steps, scheme.theta, order, advance=run)
    else:
        T = run(disc, T0, problem.t_start, step.dt, step.steps, scheme.theta, order)
    return make_solution(problem, n, order, basis, T, step.dt, step.steps, time.perf_counter() - start,
                         dataclasses.replace(options, scheme=scheme.name, dt_factor=step.factor),
                         {} if nonlinear is None else nonlinear.log.summary())
