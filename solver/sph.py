"""The particle methods on a static lattice: assemble a variant's operator and step it in time.

The variant (``solver.variants``: ``sph-fdm``, the paper's, and its SPH baselines) supplies the
boundary relations, the band rows and the interior rows; ``assemble`` folds the relations into
the operator (``solver.affine``) and the reduced system dT/dt = A T + b(t) is stepped by
``solver.stepping`` with the dt of the time scheme (``core.schemes``, rule ``particle``), or, for
a steady problem, solved at rest by ``solver.steady`` (A T + b = 0, no time step: dt None, 0 steps).

Disorder and interior operators (options ``jitter``, ``seed``, ``laplacian``): the particles
outside the lattice region of ``solver.disorder.fixed_nodes`` (the 2h band, the closure particles,
and for ``sph-fdm`` one spacing beyond its FDM band) are jittered; the band rows keep the
operators of the variant (FDM on the lattice for ``sph-fdm``, Morris for the baselines) and the
interior rows, away from the 2h band, use ``laplacian`` (``solver.operators``: ``eq5`` Morris,
the default, ``eq4`` the paper's kernel second derivative, ``fatehi`` the consistent one).
With the defaults (no jitter, eq5) the assembly is exactly the lattice one.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from ..core.band import near_line
from ..core.lattice import Lattice, check_resolution
from ..core.problem import Problem, ProblemError, initial_values
from ..core.schemes import scheme_for
from ..core.separable import SeparatedField
from ..core.solution import InterfaceFields, Solution
from . import disorder, linear_rule, stepping
from .affine import ReducedSystem, reduce_system
from .interface import InterfaceLayout, node_materials
from .operators import LAPLACIANS
from .options import DISCRETISATION, ParticleOptions
from .steady import steady_state
from .triplets import csr_from_triplets
from .variants import ParticleVariant, RowContext, band_mask


@dataclass(frozen=True, eq=False)
class Assembly:
    """The reduced system and where the interface values live (``layout``, sph-fdm only)."""

    system: ReducedSystem
    size: int
    layout: InterfaceLayout | None = None


def assemble(problem: Problem, lattice: Lattice, variant: ParticleVariant, kappa: float, normalize: bool,
             laplacian: str = "eq5") -> Assembly:
    """Assemble alpha * Laplacian rows of the free particles and fold in the boundary relations,
    each part from ``variant``. Each particle has its own material's alpha (the interface column
    counts as left).

    ``lattice`` may be disordered (``solver.disorder``): the SPH rows read the moved ``nodes``,
    the FDM rows, closures and ghosts the lattice. ``laplacian`` is the operator of the interior
    rows (free particles outside the 2h band).
    """
    reason = variant.interface_reason(problem)
    if reason is not None:
        raise ProblemError(f"interface not supported: {reason}")
    if laplacian not in LAPLACIANS:
        raise ProblemError(f"option 'laplacian': {laplacian!r} is not one of {list(LAPLACIANS)}")
    k_nodes, rc_nodes = node_materials(problem, lattice.lattice_nodes[:, 0], lattice.dx)
    relations, points = variant.boundary(problem, lattice, kappa * lattice.dx)
    n_ext = len(points)
    layout = None
    if problem.interface is not None:
        layout, closed = variant.interface(problem, lattice)
        relations.update(closed)
        if layout is not None:
            n_ext = layout.size
    algebraic = np.zeros(lattice.size, dtype=bool)
    algebraic[[node for node in relations if node < lattice.size]] = True
    free = np.flatnonzero(~algebraic).astype(np.int64)
    alpha = np.full(n_ext, problem.material.alpha)
    materials = {}
    if problem.interface is not None:
        alpha[: lattice.size] = k_nodes / rc_nodes
        materials = {"conductivity": k_nodes, "rho_c": rc_nodes}
    parts = variant.rows(RowContext(problem, lattice, points, free, kappa, alpha, normalize, laplacian, layout,
                                    materials))
    pos = -np.ones(n_ext, dtype=np.int64)
    pos[free] = np.arange(len(free))
    L = csr_from_triplets(parts, pos, (len(free), n_ext))  # empties parts: one copy of the rows at a time
    system = reduce_system(n_ext, free, relations, L, particle_source(problem, lattice.nodes[free], rc_nodes[free]))
    return Assembly(system, n_ext, layout)


def particle_source(problem: Problem, points: np.ndarray, rho_c: np.ndarray):
    """q/rho_c at the particles ``points`` (m, d; rho_c per particle, J/(m^3 K)), K/s, as modes of
    space and time (``core.separable``: its ``rows`` of many times; None without a source)."""
    if problem.source is None:
        return None
    return SeparatedField(problem.source, points, 1.0 / rho_c)


def solve_particles(problem: Problem, n: int, variant: ParticleVariant, options: ParticleOptions) -> Solution:
    """Solve ``problem`` with the particle ``variant`` and its ``options`` (module doc).

    ``jitter`` (a fraction of dx, 0 <= jitter < 0.5) and ``seed`` disorder the interior particles
    (``solver.disorder``); ``laplacian`` is the interior operator (``solver.operators``). The
    Solution's nodes are the particles' positions; it carries ``options`` with the dt factor used.

    With an interface, ``Solution.interface`` holds the right-side value at every node (T^+ at
    the interface column with contact, the node value elsewhere) and the interface band.
    """
    start = time.perf_counter()
    lattice = Lattice.for_problem(problem, n)
    check_resolution(lattice, options.kappa)
    lattice = disorder.disordered(problem, lattice, options.kappa, variant.band_fdm, options.jitter, options.seed)
    built = assemble(problem, lattice, variant, options.kappa, options.normalize, options.laplacian)
    system = built.system
    T0 = initial_values(problem, lattice.nodes)[system.free]
    if problem.steady:
        T = steady_state(system, T0, problem.t_start, dim=lattice.dim)
        dt, steps, factor = None, 0, None
    else:
        scheme = scheme_for(options.scheme, DISCRETISATION)
        alpha_max = problem.material.alpha
        if problem.interface is not None:
            alpha_max = max(alpha_max, problem.interface.right.alpha)
        step = scheme.step(DISCRETISATION, options.dt_factor, span=problem.t_end - problem.t_start, dx=lattice.dx,
                           length=max(problem.extent), alpha_max=alpha_max,
                           stable=lambda: stepping.stable_dt(system.A))
        T = stepping.integrate(system.A, system.forcing, system.forcing_time_dependent, T0,
                               problem.t_start, step.dt, step.steps, scheme,
                               solver=linear_rule.STEP.pick(lattice.dim, system.A.shape[0]))
        dt, steps, factor = step.dt, step.steps, step.factor
    full = system.full_field(T, problem.t_end, built.size)
    values = full[: lattice.size]
    interface = None
    if problem.interface is not None:
        interface = InterfaceFields(
            T_right=(built.layout.right_values(lattice, full) if built.layout is not None else values.copy()),
            band=near_line(lattice.lattice_nodes, problem.interface.x, lattice.dx, options.kappa))
    return Solution(method=variant.name, case=problem.name, n=n, nodes=lattice.nodes, values=values,
                    t=problem.t_end, dx=lattice.dx, dt=dt, steps=steps, dofs=lattice.size,
                    wall_s=time.perf_counter() - start, options=dataclasses.replace(options, dt_factor=factor),
                    band=band_mask(problem, lattice, options.kappa), volumes=lattice.volumes, interface=interface)
