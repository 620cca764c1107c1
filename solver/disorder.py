"""Disordered particles: the lattice with its interior particles jittered (options ``jitter``, ``seed``).

With jitter E (a fraction of dx, 0 <= E < 0.5) every particle that the lattice rules do not need
is moved by an offset drawn uniformly from [-E dx, E dx) on each axis, from
``numpy.random.Generator(PCG64(seed))``. One offset is drawn for every lattice node, in node order,
whether the node moves or not, so a particle's offset depends only on the seed, the level and
its index, and the same seed gives the same particles bit for bit. E = 0 returns the lattice
itself (not a copy with zero offsets), so the results are exactly today's. E < 0.5 keeps every
particle inside its own lattice cell: no two particles can coincide, and the trapezoid volumes
and band tests of ``core.lattice.Lattice`` still index the cell a particle was placed in.

Which particles stay on the lattice (``fixed_nodes``): every particle within the band of
``core.band`` (closer than 2h to a wall or to the interface, at the run's kappa), which holds
the boundary particles, and in addition the particles the lattice operators read:

* the particles of the boundary and interface closures (Eq. 7-8: s = dx and 2 dx along the
  normal), which at kappa <= 1 lie outside the 2h band;
* for ``sph-fdm``, the particles one lattice step beyond its FDM band (distance < 2h + dx): the
  5-point stencil of a band particle reads them as lattice values. Moving them by delta would
  put an O(delta |grad T| / dx^2) = O(E |grad T| / dx) error into the FDM rows, which grows
  under refinement.

For the SPH baselines at kappa > 1 this is exactly the 2h band; for ``sph-fdm`` it is the band
widened by one spacing.

Particle volumes: V = dx^d for every particle, jittered or not (not the Shepard estimate
1/sum_j W_ij). The jitter moves each particle inside its own cell without adding or removing any,
so the number density, and the volume each particle represents on average, is still 1/dx^d;
1/sum_j W_ij would add the kernel-sum error of the particle set (an O(1) relative error at fixed
kappa that does not vanish under refinement, and a halved volume near the walls for the truncated
baselines), and it would change the jitter = 0 results, which must stay today's bit for bit. The
consistent (``fatehi``) Laplacian is exact on quadratics whatever the volumes, and the
normalised eq5/eq4 operators divide a uniform V out, so the choice only matters for the raw
operators. The error norms keep the lattice trapezoid weights.
"""
from __future__ import annotations

import numpy as np

from ..core.band import band_mask, inside, wall_distance
from ..core.lattice import Lattice
from ..core.problem import Problem, ProblemError

MAX_JITTER = 0.5
"""Jitter must be below this fraction of dx (particles stay in their own cells)."""


def check_jitter(jitter: float, seed: int) -> tuple[float, int]:
    """(jitter, seed) if 0 <= jitter < 0.5 and seed is a non-negative integer, else a one-line
    ProblemError naming the option."""
    if isinstance(jitter, bool) or not isinstance(jitter, (int, float)) or not np.isfinite(jitter) \
            or not 0.0 <= jitter < MAX_JITTER:
        raise ProblemError(f"option 'jitter': must be a fraction of dx with 0 <= jitter < {MAX_JITTER}, "
                           f"got {jitter!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ProblemError(f"option 'seed': must be a non-negative integer, got {seed!r}")
    return float(jitter), int(seed)


def fixed_nodes(problem: Problem, lattice: Lattice, kappa: float, band_fdm: bool) -> np.ndarray:
    """The nodes that stay on the lattice (module doc): the 2h band at ``kappa`` and the
    particles the closures (and, with ``band_fdm``, the FDM stencils) read."""
    nodes, dx = lattice.lattice_nodes, lattice.dx
    lines = () if problem.interface is None else (problem.interface.x,)
    keep = band_mask(nodes, lattice.extent, dx, kappa, lines)
    reach = 2.0 * dx + 0.5 * dx  # the closure particles at s = dx and 2 dx (half a cell of slack)
    if band_fdm:
        reach = max(reach, 2.0 * kappa * dx + dx)
    distance = wall_distance(nodes, lattice.extent)
    for a in lines:
        distance = np.minimum(distance, np.abs(nodes[:, 0] - a))
    return keep | inside(distance, reach, dx)


def offsets(lattice: Lattice, jitter: float, seed: int) -> np.ndarray:
    """Uniform offsets in [-jitter dx, jitter dx) per axis, one row per node (node order)."""
    rng = np.random.Generator(np.random.PCG64(seed))
    a = jitter * lattice.dx
    return rng.uniform(-a, a, size=lattice.lattice_nodes.shape)


def jittered(lattice: Lattice, keep: np.ndarray, jitter: float, seed: int) -> Lattice:
    """``lattice`` with the nodes outside ``keep`` moved by ``offsets`` (the lattice itself at 0)."""
    if jitter == 0.0:
        return lattice
    move = offsets(lattice, jitter, seed)
    move[np.asarray(keep, dtype=bool)] = 0.0
    return lattice.moved(lattice.lattice_nodes + move)


def disordered(problem: Problem, lattice: Lattice, kappa: float, band_fdm: bool, jitter: float,
               seed: int) -> Lattice:
    """The particle set of a run: ``lattice`` jittered outside ``fixed_nodes``."""
    jitter, seed = check_jitter(jitter, seed)
    if jitter == 0.0:
        return lattice
    return jittered(lattice, fixed_nodes(problem, lattice, kappa, band_fdm), jitter, seed)
