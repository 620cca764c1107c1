"""Mirror (ghost) particles for the ``sph-ghost`` baseline.

Every lattice point outside the box within the kernel support of a particle gets a ghost whose
value is reflected across the first violated wall (x walls first, then y, then z in 3D), so a
ghost beyond an edge is reflected twice and one beyond a 3D corner three times. With p' the
mirror point, d the distance of the ghost to the wall and f the foot of the perpendicular on the
wall (sign conventions of ``core.problem``):
  * Dirichlet: T(p) = 2 g(f) - T(p')                     (odd reflection about g)
  * Neumann:   T(p) = T(p') + 2 d q(f) / k               (T(-s) = T(s) - 2 s dT/ds, dT/ds = -q/k)
  * Robin:     T(p) = T(p') - 2 d h (T(f) - T_inf(f)) / k
"""
from __future__ import annotations

import math

import numpy as np

from ..core.lattice import Lattice
from ..core.problem import Dirichlet, Neumann, Problem, Robin
from .affine import Affine


def ghost_points(lattice: Lattice, radius: float) -> np.ndarray:
    """Lattice-aligned points outside the box within ``radius`` of it, shape (m, d)."""
    margin = int(math.ceil(radius / lattice.dx))
    axes = [np.arange(-margin, m + margin) * lattice.dx for m in lattice.shape]
    grids = np.meshgrid(*axes[::-1], indexing="ij")  # x fastest, as the lattice's flat order
    pts = np.column_stack([g.ravel() for g in grids[::-1]])
    tol = 1e-9 * lattice.dx
    outside = np.zeros(len(pts), dtype=bool)
    gap = np.zeros(len(pts))
    for axis, L in enumerate(lattice.extent):
        below = np.maximum(0.0, -pts[:, axis])
        above = np.maximum(0.0, pts[:, axis] - L)
        outside |= (below > tol) | (above > tol)
        gap += (below + above) ** 2
    keep = outside & (np.sqrt(gap) < radius - tol)
    return pts[keep]


class GhostValues:
    """Affine value of any lattice-aligned point, real (a node) or ghost (reflected)."""

    def __init__(self, problem: Problem, lattice: Lattice):
        self.problem = problem
        self.lattice = lattice

    def _node_or_reflect(self, p: np.ndarray) -> Affine:
        lat = self.lattice
        ij = np.rint(p / lat.dx).astype(int)
        if all(0 <= ij[a] < lat.shape[a] for a in range(lat.dim)):
            return Affine.node(lat.index(*ij))
        return self.value(p)

    def value(self, p: np.ndarray) -> Affine:
        lat, prob = self.lattice, self.problem
        tol = 1e-9 * lat.dx
        for axis, (low, high) in enumerate((("left", "right"), ("bottom", "top"), ("front", "back"))[: lat.dim]):
            L = lat.extent[axis]
            if p[axis] < -tol:
                edge, wall = low, 0.0
            elif p[axis] > L + tol:
                edge, wall = high, L
            else:
                continue
            mirror = p.copy()
            mirror[axis] = 2.0 * wall - p[axis]
            foot = p.copy()
            foot[axis] = wall
            d = abs(p[axis] - wall)
            fx, fy = foot[0], (foot[1] if lat.dim >= 2 else 0.0)
            fz = foot[2] if lat.dim == 3 else None
            cond, k = prob.boundaries[edge], prob.material.k
            inner = self._node_or_reflect(mirror)
            if isinstance(cond, Dirichlet):
                return Affine.datum(cond.value, fx, fy, 2.0, fz) - inner
            if isinstance(cond, Neumann):
                return inner + Affine.datum(cond.flux_in, fx, fy, 2.0 * d / k, fz)
            if isinstance(cond, Robin):
                c = 2.0 * d * float(cond.h(fx, fy, prob.t_start, fz)) / k
                return inner - c * self._node_or_reflect(foot) + Affine.datum(cond.T_inf, fx, fy, c, fz)
            raise TypeError(f"unknown condition {cond!r}")
        raise ValueError(f"point {p} is inside the domain, not a ghost")
