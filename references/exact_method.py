"""The ``exact`` method: the case's exact solution sampled on the particle lattice at t_end (on a
curved or polygonal domain, the particles of ``core.cut_lattice.CutLattice``, with its cut-cell
volumes and band). In 3D the exact solution is called with ``z=`` (``core.problem.Field``), on
the 3D lattice with its trapezoid volumes and band (an interface is refused in 3D by ``Problem``)."""
from __future__ import annotations

import time

import numpy as np

from ..core.band import DEFAULT_KAPPA, near_line
from ..core.cut_lattice import CutLattice
from ..core.lattice import Lattice
from ..core.problem import Problem, ProblemError, lattice_spacing
from ..core.solution import InterfaceFields, Solution
from ..solver.variants import band_mask


def solve_exact(problem: Problem, n: int, kappa: float = DEFAULT_KAPPA) -> Solution:
    """Sample ``problem.exact`` at the lattice nodes; ``kappa`` only sets the reported band."""
    if problem.exact is None:
        raise ProblemError(f"case {problem.name!r} has no exact solution")
    start = time.perf_counter()
    if not problem.domain.fits_lattice:
        return _solve_cut(problem, n, kappa, start)
    lattice = Lattice.for_problem(problem, n)
    if lattice.dim == 3:
        x, y, z = lattice.nodes.T
        values = np.asarray(problem.exact(x, y, problem.t_end, z=z), dtype=float)
    else:
        y = lattice.nodes[:, 1] if lattice.dim == 2 else np.zeros(lattice.size)
        values = np.asarray(problem.exact(lattice.nodes[:, 0], y, problem.t_end), dtype=float)
    interface = None
    if problem.interface is not None:
        right = problem.exact_right or problem.exact
        interface = InterfaceFields(T_right=np.asarray(right(lattice.nodes[:, 0], y, problem.t_end), dtype=float),
                                    band=near_line(lattice.nodes, problem.interface.x, lattice.dx, kappa))
    return Solution(method="exact", case=problem.name, n=n, nodes=lattice.nodes, values=values,
                    t=problem.t_end, dx=lattice.dx, dt=None if problem.steady else 0.0, steps=0, dofs=lattice.size,
                    wall_s=time.perf_counter() - start, options={"kappa": kappa},
                    band=band_mask(problem, lattice, kappa), volumes=lattice.volumes, interface=interface)


def _solve_cut(problem: Problem, n: int, kappa: float, start: float) -> Solution:
    """``problem.exact`` at the particles of the lattice clipped to a curved or polygonal domain."""
    lattice = CutLattice.for_domain(problem.domain, lattice_spacing(problem, n))
    values = np.asarray(problem.exact(lattice.nodes[:, 0], lattice.nodes[:, 1], problem.t_end), dtype=float)
    return Solution(method="exact", case=problem.name, n=n, nodes=lattice.nodes, values=values,
                    t=problem.t_end, dx=lattice.dx, dt=None if problem.steady else 0.0, steps=0, dofs=lattice.size,
                    wall_s=time.perf_counter() - start, options={"kappa": kappa},
                    band=lattice.band(kappa), volumes=lattice.volumes)
