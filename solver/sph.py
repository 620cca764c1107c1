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

Discontinuous interface x = a (on a lattice column): ``sph-fdm`` treats it as an internal
first-type boundary (closures of ``solver.interface``, FDM band within 2h of it on each side);
``sph`` and ``cspm`` keep their operator with the Cleary-Monaghan harmonic-mean pair
conductivity and no interface closure (perfect contact only: h_c is a ProblemError);
``sph-ghost`` raises a ProblemError.

Disorder and interior operators (options ``jitter``, ``seed``, ``laplacian``): the particles
outside the lattice region of ``solver.disorder.fixed_nodes`` (the 2h band, the closure particles,
and for ``sph-fdm`` one spacing beyond its FDM band) are jittered; the band rows keep the
operators of the table (FDM on the lattice for ``sph-fdm``, Morris for the baselines) and the
interior rows, away from the 2h band, use ``laplacian`` (``solver.operators``: ``eq5`` Morris,
the default, ``eq4`` the paper's kernel second derivative, ``fatehi`` the consistent one).
With the defaults (no jitter, eq5) the assembly is exactly the original one.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp

from ..core import defects
from . import disorder, stepping
from ..core.band import band_mask as nodes_in_band, near_line
from .affine import Affine, ReducedSystem, reduce_system
from .boundary import boundary_relations
from .ghosts import GhostValues, ghost_points
from .interface import InterfaceLayout, interface_column, interface_relations, node_materials
from ..core.band import SUPPORT
from .operators import LAPLACIANS, fdm_rows, morris_rows
from .particles import Lattice, check_resolution
from ..core.problem import Problem, ProblemError, initial_values
from ..core.solution import InterfaceFields, Solution


@dataclass(frozen=True)
class Variant:
    """What distinguishes one particle method from another."""

    band_fdm: bool
    boundary: Literal["quadratic", "two-point", "ghost"]
    corrected: bool = False


SPH_FDM = Variant(band_fdm=True, boundary="quadratic")
SPH = Variant(band_fdm=False, boundary="two-point")
SPH_GHOST = Variant(band_fdm=False, boundary="ghost")
CSPM = Variant(band_fdm=False, boundary="quadratic", corrected=True)
VARIANTS = {"sph-fdm": SPH_FDM, "sph": SPH, "sph-ghost": SPH_GHOST, "cspm": CSPM}
"""The variants of the module table by method name (``solver.methods`` makes each a Method)."""


@dataclass(frozen=True, eq=False)
class Assembly:
    """The reduced system and where the interface values live (``layout``, sph-fdm only)."""

    system: ReducedSystem
    size: int
    layout: InterfaceLayout | None = None


def interface_reason(problem: Problem, variant: Variant) -> str | None:
    """Why a particle variant cannot solve ``problem``'s interface, or None."""
    if problem.interface is None:
        return None
    if variant.boundary == "ghost":
        return "mirror particles have no interface counterpart (use sph-fdm, sph or cspm)"
    if not variant.band_fdm and problem.interface.h_c is not None:
        return ("its harmonic-mean pair form has no contact resistance, so a contact conductance h_c "
                "is not supported (use sph-fdm)")
    return None


def _check_interface(problem: Problem, variant: Variant) -> None:
    reason = interface_reason(problem, variant)
    if reason is not None:
        raise ProblemError(f"interface not supported: {reason}")


def assemble(problem: Problem, lattice: Lattice, variant: Variant, kappa: float, normalize: bool,
             laplacian: str = "eq5") -> Assembly:
    """Assemble alpha * Laplacian rows of the free particles and fold in the boundary relations.

    With an interface x = a: ``sph-fdm`` closes the interface column by ``solver.interface`` and
    gives every particle within 2h of it the FDM stencil of its own side (a right-side stencil
    reads T^+); the SPH baselines have no interface closure and use the harmonic-mean pair
    conductivity (``solver.operators.morris_rows``). Each particle has its own material's alpha
    (the interface column counts as left).

    ``lattice`` may be disordered (``solver.disorder``): the SPH rows read the moved ``nodes``,
    the FDM rows, closures and ghosts the lattice. ``laplacian`` is the operator of the interior
    rows (free particles outside the 2h band); the band rows of the baselines keep Morris.
    """
    _check_interface(problem, variant)
    if laplacian not in LAPLACIANS:
        raise ProblemError(f"option 'laplacian': {laplacian!r} is not one of {list(LAPLACIANS)}")
    h = kappa * lattice.dx
    points = lattice.nodes
    k_nodes, rc_nodes = node_materials(problem, lattice.lattice_nodes[:, 0], lattice.dx)
    layout = None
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
    if problem.interface is not None:
        if variant.band_fdm:
            layout = InterfaceLayout.for_problem(problem, lattice)
            relations.update(interface_relations(problem, lattice, layout))
            n_ext = layout.size
        else:
            interface_column(problem, lattice, min_cells=1)
    free = np.array([i for i in range(lattice.size) if i not in relations], dtype=np.int64)
    alpha = np.full(n_ext, problem.material.alpha)
    if problem.interface is not None:
        alpha[: lattice.size] = k_nodes / rc_nodes
    if variant.band_fdm and not defects.active("no-fdm-band"):
        near = lattice.near_boundary(SUPPORT * h)
        if layout is not None:
            near |= lattice.near_interface(layout.a, SUPPORT * h)
        band = near[free]
        f_rows, f_cols, f_vals = fdm_rows(lattice, free[band], alpha)
        if layout is not None and layout.contact:
            right_side = f_rows % lattice.shape[0] > layout.column
            f_cols = np.where(right_side, layout.side_map()[f_cols], f_cols)
        parts = [(f_rows, f_cols, f_vals),
                 morris_rows(points, free[~band], h, lattice.volume, alpha, normalize, laplacian=laplacian)]
    else:
        materials = {} if problem.interface is None else {"conductivity": k_nodes, "rho_c": rc_nodes}
        if laplacian == "eq5":
            parts = [morris_rows(points, free, h, lattice.volume, alpha, normalize, variant.corrected, **materials)]
        else:
            inner = ~band_mask(problem, lattice, kappa)[free]
            parts = [morris_rows(points, free[~inner], h, lattice.volume, alpha, normalize, variant.corrected,
                                 **materials),
                     morris_rows(points, free[inner], h, lattice.volume, alpha, normalize, variant.corrected,
                                 laplacian=laplacian, **materials)]
    rows, cols, vals = (np.concatenate(p) for p in zip(*parts))
    pos = -np.ones(n_ext, dtype=np.int64)
    pos[free] = np.arange(len(free))
    L = sp.csr_matrix((vals, (pos[rows], cols)), shape=(len(free), n_ext))
    system = reduce_system(n_ext, free, relations, L, _source(problem, lattice, free, rc_nodes))
    return Assembly(system, n_ext, layout)


def build_system(problem: Problem, lattice: Lattice, variant: Variant, kappa: float,
                 normalize: bool, laplacian: str = "eq5") -> ReducedSystem:
    """The reduced system of ``assemble``."""
    return assemble(problem, lattice, variant, kappa, normalize, laplacian).system


def _source(problem: Problem, lattice: Lattice, free: np.ndarray, rho_c: np.ndarray):
    """q/rho_c at the free particles (rho_c of each particle's material) as a callable of t
    (None without a source)."""
    if problem.source is None:
        return None
    x = lattice.nodes[free, 0]
    y = lattice.nodes[free, 1] if lattice.dim == 2 else np.zeros(len(free))
    q, rc = problem.source, rho_c[free]

    def source(t: float) -> np.ndarray:
        return q(x, y, t) / rc

    def block(times: np.ndarray) -> np.ndarray:
        return (q(x[:, None], y[:, None], times[None, :]) / rc[:, None]).T

    source.time_dependent = q.time_dependent
    source.block = block
    return source


def band_mask(problem: Problem, lattice: Lattice, kappa: float) -> np.ndarray:
    """Nodes within 2h of a boundary or of the interface (``solver.band``; lattice positions)."""
    lines = () if problem.interface is None else (problem.interface.x,)
    return nodes_in_band(lattice.lattice_nodes, lattice.extent, lattice.dx, kappa, lines)


def solve_particles(problem: Problem, n: int, name: str, kappa: float, normalize: bool,
                    scheme: str, dt_factor: float | None, jitter: float = 0.0, seed: int = 0,
                    laplacian: str = "eq5") -> Solution:
    """Solve ``problem`` with the particle method ``name`` (see the module table).

    ``jitter`` (a fraction of dx, 0 <= jitter < 0.5) and ``seed`` disorder the interior particles
    (``solver.disorder``); ``laplacian`` is the interior operator (``solver.operators``). The
    Solution's nodes are the particles' positions.

    With an interface, ``Solution.interface`` holds the right-side value at every node (T^+ at
    the interface column with contact, the node value elsewhere) and the interface band.
    """
    start = time.perf_counter()
    lattice = Lattice.for_problem(problem, n)
    check_resolution(lattice, kappa)
    lattice = disorder.disordered(problem, lattice, kappa, VARIANTS[name].band_fdm, jitter, seed)
    built = assemble(problem, lattice, VARIANTS[name], kappa, normalize, laplacian)
    system = built.system
    span = problem.t_end - problem.t_start
    alpha_max = problem.material.alpha
    if problem.interface is not None:
        alpha_max = max(alpha_max, problem.interface.right.alpha)
    dt, steps = stepping.choose_dt(scheme, dt_factor, system.A, lattice.dx, max(problem.extent),
                                   alpha_max, span)
    T0 = initial_values(problem, lattice.nodes)[system.free]
    T = stepping.integrate(system.A, system.forcing, system.forcing_time_dependent, T0,
                           problem.t_start, dt, steps, scheme)
    full = system.full_field(T, problem.t_end, built.size)
    values = full[: lattice.size]
    interface = None
    if problem.interface is not None:
        interface = InterfaceFields(
            T_right=(built.layout.right_values(lattice, full) if built.layout is not None else values.copy()),
            band=near_line(lattice.lattice_nodes, problem.interface.x, lattice.dx, kappa))
    options = {"kappa": kappa, "normalize": normalize, "scheme": scheme,
               "dt_factor": stepping.DEFAULT_DT_FACTOR[scheme] if dt_factor is None else dt_factor}
    if jitter:  # the disorder options are recorded when used, so lattice runs keep their records
        options.update(jitter=float(jitter), seed=int(seed))
    if laplacian != "eq5":
        options["laplacian"] = laplacian
    return Solution(method=name, case=problem.name, n=n, nodes=lattice.nodes, values=values,
                    t=problem.t_end, dx=lattice.dx, dt=dt, steps=steps, dofs=lattice.size,
                    wall_s=time.perf_counter() - start, options=options,
                    band=band_mask(problem, lattice, kappa), volumes=lattice.volumes, interface=interface)
