"""The particles of a curved or polygonal domain: the lattice of spacing dx clipped to the domain.

Nodes x = x_min + i dx, y = y_min + j dx over the domain's bounding box (``Domain.bounds``), kept
when they lie inside the domain by more than ``DROP`` dx. Dropping the nodes closer to the wall
than that bounds the wall distance of every axis stencil from below (theta >= DROP in the
Shortley-Weller stencils of ``solver.curved``), which keeps the explicit step from collapsing
as a wall passes just beside a node; the dropped strip is covered by the wall points.

Each particle carries a quadrature volume: dx^2 inside, the area of its dual cell
[x - dx/2, x + dx/2] x [y - dx/2, y + dx/2] cut by the domain near the wall, and the cut areas of
the dual cells of dropped nodes added to the nearest particle, so that the volumes sum to the
domain's area (up to the polygon that stands for the arcs, edges of dx/32: an area error of
O(dx^2 / 1000)). The cut areas are computed by shapely's polygon intersection.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .band import band_radius, inside
from .domain import Domain

DROP = 0.25
"""Lattice nodes within DROP dx of the wall are not particles (module doc)."""


@dataclass(frozen=True, eq=False)
class CutLattice:
    """The clipped lattice: ``nodes`` (m, 2) the particles' lattice positions, ``grid`` their
    (i, j) lattice indices, ``shape`` (nx, ny) of the bounding lattice and ``origin`` its node
    (0, 0); ``lookup[i + nx j]`` is the particle at lattice node (i, j), or -1."""

    domain: Domain
    dx: float
    origin: tuple[float, float]
    shape: tuple[int, int]
    grid: np.ndarray
    nodes: np.ndarray
    lookup: np.ndarray

    @classmethod
    def for_domain(cls, domain: Domain, dx: float) -> "CutLattice":
        xmin, ymin, xmax, ymax = domain.bounds
        shape = tuple(int(np.floor((hi - lo) / dx + 1e-9)) + 1 for lo, hi in ((xmin, xmax), (ymin, ymax)))
        i, j = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="xy")
        ij = np.column_stack([i.ravel(), j.ravel()])
        points = np.array([xmin, ymin]) + ij * dx
        keep = domain.signed_distance(points) < -DROP * dx
        lookup = -np.ones(len(points), dtype=np.int64)
        lookup[keep] = np.arange(int(keep.sum()))
        return cls(domain, dx, (xmin, ymin), shape, ij[keep], points[keep], lookup)

    @property
    def dim(self) -> int:
        return 2

    @property
    def size(self) -> int:
        return len(self.nodes)

    @property
    def lattice_nodes(self) -> np.ndarray:
        """The particles' lattice positions (``nodes``; the jitter of ``solver.disorder`` moves copies)."""
        return self.nodes

    @property
    def volume(self) -> float:
        """The SPH particle volume dx^2 (the sums' weight; ``volumes`` are the quadrature's)."""
        return self.dx ** 2

    def neighbour(self, axis: int, sign: int) -> np.ndarray:
        """The particle one lattice step along ``axis`` in direction ``sign`` from each particle
        (-1 where that node is not a particle or is off the bounding lattice)."""
        step = self.grid.copy()
        step[:, axis] += sign
        on = (step[:, axis] >= 0) & (step[:, axis] < self.shape[axis])
        flat = step[:, 0] + self.shape[0] * step[:, 1]
        return np.where(on, self.lookup[np.where(on, flat, 0)], -1)

    def wall_distance(self, points: np.ndarray | None = None) -> np.ndarray:
        """Distance (m) from each particle (or point inside) to the wall."""
        return -self.domain.signed_distance(self.nodes if points is None else points)

    def near_boundary(self, radius: float) -> np.ndarray:
        """Particles whose distance to the wall is < radius (``core.band.inside``)."""
        return inside(self.wall_distance(), radius, self.dx)

    def band(self, kappa: float) -> np.ndarray:
        """The band of the norms: particles within 2h of the wall (``core.band``)."""
        return self.near_boundary(band_radius(self.dx, kappa))

    @property
    def volumes(self) -> np.ndarray:
        return cut_volumes(self)


def cut_volumes(lattice: CutLattice) -> np.ndarray:
    """The quadrature volume of each particle (module doc), m^2."""
    import shapely
    from scipy.spatial import cKDTree

    dx, domain = lattice.dx, lattice.domain
    rings = domain.rings(dx / 32)
    region = shapely.Polygon(rings[0].points, [r.points for r in rings[1:]])
    nx, ny = lattice.shape
    i, j = np.meshgrid(np.arange(nx + 2) - 1, np.arange(ny + 2) - 1, indexing="xy")
    centres = np.array(lattice.origin) + np.column_stack([i.ravel(), j.ravel()]) * dx
    sd = domain.signed_distance(centres)
    whole = sd < -dx / np.sqrt(2)
    cut = ~whole & (sd < dx / np.sqrt(2))
    areas = np.zeros(len(centres))
    areas[whole] = dx * dx
    areas[cut] = _cut_areas(region, centres[cut], np.column_stack([i.ravel(), j.ravel()])[cut], dx)
    owner = -np.ones(len(centres), dtype=np.int64)
    ii, jj = i.ravel(), j.ravel()
    on = (ii >= 0) & (ii < nx) & (jj >= 0) & (jj < ny)
    owner[on] = lattice.lookup[ii[on] + nx * jj[on]]
    orphan = (owner < 0) & (areas > 0)
    if orphan.any():
        owner[orphan] = cKDTree(lattice.nodes).query(centres[orphan])[1]
    take = owner >= 0
    return np.bincount(owner[take], areas[take], minlength=lattice.size)


TILE = 8
"""Cells per tile side in ``_cut_areas``."""


def _cut_areas(region, centres: np.ndarray, cells: np.ndarray, dx: float) -> np.ndarray:
    """Area of each dual cell (centre, side dx) inside ``region`` (a shapely polygon). The region
    is first cut into tiles of TILE x TILE cells, so that each cell meets only its tile's piece
    of the boundary polygon (a few hundred vertices instead of the whole ring)."""
    import shapely

    tiles, which = np.unique(np.floor_divide(cells, TILE), axis=0, return_inverse=True)
    which = which.ravel()
    lo = centres - (cells - tiles[which] * TILE) * dx - dx / 2
    corner = np.zeros((len(tiles), 2))
    corner[which] = lo
    pieces = shapely.intersection(shapely.box(corner[:, 0], corner[:, 1], corner[:, 0] + TILE * dx,
                                              corner[:, 1] + TILE * dx), region)
    boxes = shapely.box(centres[:, 0] - dx / 2, centres[:, 1] - dx / 2, centres[:, 0] + dx / 2, centres[:, 1] + dx / 2)
    return shapely.area(shapely.intersection(boxes, pieces[which]))
