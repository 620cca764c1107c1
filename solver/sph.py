"""The particle methods on a static lattice: ``sph-fdm`` (the paper's) and its SPH baselines.

Each method is one choice of interior operator, boundary-band operator and boundary treatment:

============  =============================  ==============  ==============================
method        operator away from the band    band (< 2h)     boundary particles
============  =============================  ==============  ==============================
sph-fdm       Morris, normalised by default  FDM stencil     Eq. 7-8 quadratic closures
sph           Morris, raw by default         Morris (cut)    two-point (first-order) closures
sph-ghost     Morris, raw by default         Morris + ghosts Dirichlet held; others integrated
cspm          corrected + normalised Morris  same (cut)      Eq. 7-8 quadratic closures
============  =============================  ==============  ==============================

The operator is assembled once, the closures are folded in (``solver.affine``) and the reduced
system dT/dt = A T + b(t) is stepped by ``solver.stepping``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp

from . import stepping
from .affine import Affine, ReducedSystem, reduce_system
from .boundary import boundary_relations
from .ghosts import GhostValues, ghost_points
from .kernels import SUPPORT
from .operators import fdm_rows, morris_rows
from .particles import Lattice
from .problem import Problem, ProblemError
from .registry import register
from .solution import Solution


@dataclass(frozen=True)
class Variant:
    """What distinguishes one particle method from another."""

    band_fdm: bool
    boundary: Literal["quadratic", "two-point", "ghost"]
    corrected: bool = False


VARIANTS = {
    "sph-fdm": Variant(band_fdm=True, boundary="quadratic"),
    "sph": Variant(band_fdm=False, boundary="two-point"),
    "sph-ghost": Variant(band_fdm=False, boundary="ghost"),
    "cspm": Variant(band_fdm=False, boundary="quadratic", corrected=True),
}


def check_resolution(lattice: Lattice, kappa: float) -> None:
    """Every axis must hold a full kernel support (4h) and the three closure particles."""
    if not (np.isfinite(kappa) and kappa > 0):
        raise ProblemError(f"kappa = h/dx must be positive, got {kappa!r}")
    for m in lattice.shape:
        if m - 1 < max(4.0 * kappa, 2):
            raise ProblemError(f"n too small for the kernel support: an axis has {m} particles but "
                               f"needs at least {int(np.ceil(4 * kappa)) + 1} at kappa = {kappa}")


def build_system(problem: Problem, lattice: Lattice, variant: Variant, kappa: float,
                 normalize: bool) -> ReducedSystem:
    """Assemble alpha * Laplacian rows of the free particles and fold in the boundary relations."""
    h = kappa * lattice.dx
    points = lattice.nodes
    relations: dict[int, Affine]
    if variant.boundary == "ghost":
        relations = boundary_relations(problem, lattice, dirichlet_only=True)
        ghosts = ghost_points(lattice, SUPPORT * h)
        values = GhostValues(problem, lattice)
        for g, p in enumerate(ghosts):
            relations[lattice.size + g] = values.value(p)
        points = np.vstack([points, ghosts])
    else:
        relations = boundary_relations(problem, lattice, order=variant.boundary)
    n_ext = len(points)
    free = np.array([i for i in range(lattice.size) if i not in relations], dtype=np.int64)
    alpha = np.full(n_ext, problem.material.alpha)
    if variant.band_fdm:
        band = lattice.near_boundary(SUPPORT * h)[free]
        parts = [fdm_rows(lattice, free[band], alpha),
                 morris_rows(points, free[~band], h, lattice.volume, alpha, normalize)]
    else:
        parts = [morris_rows(points, free, h, lattice.volume, alpha, normalize, variant.corrected)]
    rows, cols, vals = (np.concatenate(p) for p in zip(*parts))
    pos = -np.ones(n_ext, dtype=np.int64)
    pos[free] = np.arange(len(free))
    L = sp.csr_matrix((vals, (pos[rows], cols)), shape=(len(free), n_ext))
    return reduce_system(n_ext, free, relations, L, _source(problem, lattice, free))


def _source(problem: Problem, lattice: Lattice, free: np.ndarray):
    """q/rho_c at the free particles as a callable of t (None without a source)."""
    if problem.source is None:
        return None
    x = lattice.nodes[free, 0]
    y = lattice.nodes[free, 1] if lattice.dim == 2 else np.zeros(len(free))
    q, rc = problem.source, problem.material.rho_c

    def source(t: float) -> np.ndarray:
        return q(x, y, t) / rc

    source.time_dependent = q.time_dependent
    return source


def initial_values(problem: Problem, points: np.ndarray) -> np.ndarray:
    y = points[:, 1] if points.shape[1] == 2 else np.zeros(len(points))
    T0 = problem.initial(points[:, 0], y, problem.t_start)
    if not np.all(np.isfinite(T0)):
        raise ProblemError("the initial field gives a non-finite value")
    return T0


def solve_particles(problem: Problem, n: int, name: str, kappa: float, normalize: bool,
                    scheme: str, dt_factor: float | None) -> Solution:
    """Solve ``problem`` with the particle method ``name`` (see the module table)."""
    start = time.perf_counter()
    lattice = Lattice.for_problem(problem, n)
    check_resolution(lattice, kappa)
    system = build_system(problem, lattice, VARIANTS[name], kappa, normalize)
    span = problem.t_end - problem.t_start
    dt, steps = stepping.choose_dt(scheme, dt_factor, system.A, lattice.dx, max(problem.extent),
                                   problem.material.alpha, span)
    T0 = initial_values(problem, lattice.nodes)[system.free]
    T = stepping.integrate(system.A, system.forcing, system.forcing_time_dependent, T0,
                           problem.t_start, dt, steps, scheme)
    values = system.full_field(T, problem.t_end, lattice.size)
    options = {"kappa": kappa, "normalize": normalize, "scheme": scheme,
               "dt_factor": stepping.DEFAULT_DT_FACTOR[scheme] if dt_factor is None else dt_factor}
    return Solution(method=name, case=problem.name, n=n, nodes=lattice.nodes, values=values,
                    t=problem.t_end, dx=lattice.dx, dt=dt, steps=steps, dofs=lattice.size,
                    wall_s=time.perf_counter() - start, options=options,
                    band=lattice.near_boundary(SUPPORT * kappa * lattice.dx), volumes=lattice.volumes)


def _solve_phase_change(problem: Problem, n: int, name: str, options: dict) -> Solution:
    """Moving fronts: front tracking for sph-fdm, the enthalpy baseline for sph."""
    if name == "sph-fdm":
        from .stefan import solve_front_tracking
        return solve_front_tracking(problem, n, **options)
    if name == "sph":
        from .enthalpy import solve_enthalpy
        return solve_enthalpy(problem, n, **options)
    raise ProblemError(f"method {name!r} does not support phase change (use sph-fdm or sph)")


def _register(name: str, normalize: bool, summary: str) -> None:
    defaults = {"kappa": 1.2, "normalize": normalize, "scheme": "explicit", "dt_factor": None}

    def solve(problem: Problem, n: int, **options) -> Solution:
        if problem.phase_change is not None:
            return _solve_phase_change(problem, n, name, options)
        if problem.interface is not None:
            raise ProblemError(f"method {name!r} does not support interfaces yet")
        return solve_particles(problem, n, name, **options)

    register(name, defaults, summary)(solve)


_register("sph-fdm", True, "SPH interior + FDM boundary band + Eq. 7-8 closures (the paper's method)")
_register("sph", False, "SPH with the kernel truncated at the boundary, two-point closures")
_register("sph-ghost", False, "SPH with mirror (ghost) particles outside the boundary")
_register("cspm", True, "corrected (CSPM) Laplacian everywhere, Eq. 7-8 closures")
