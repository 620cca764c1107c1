"""The body-fitted triangle mesh of a curved or polygonal domain (the FEM and FVM references off the box).

Mesher: Shewchuk's Triangle (the ``triangle`` wheel, a self-contained compiled extension: no system
libraries). gmsh's pip wheel loads system GL/X libraries that a fresh machine may lack, and
scikit-fem's own initialisers mesh only a few fixed shapes (a square, a circle) by refinement, so
the mesh size could not follow dx. Triangle is deterministic: the same domain and dx give the same
mesh, vertex by vertex.

Vertices: the particle lattice inside, a body-fitted layer at the wall. The lattice nodes of
``core.cut_lattice.CutLattice`` deeper than ``DROP`` dx = 0.5 dx in the domain are vertices, and
every lattice square whose four corners are vertices is split along its diagonal from (i, j) to
(i + 1, j + 1) (the diagonal is a constrained segment), so that the interior is the uniform
right-triangle mesh on which P1 is the five-point Laplacian (with a consistent mass) and its nodal
error has no mesh noise, as on the box, whose vertices are the lattice too. The boundary is the
closed polylines of ``Domain.rings(dx)`` (every edge at most dx long, its vertices on the wall,
each edge on one segment), one point inside each hole (``Domain.hole_points``); Triangle fills
the layer between the wall and the lattice with a constrained Delaunay mesh.

Why the lattice inside: on a Delaunay mesh of Triangle's own points (area bound 0.65 dx^2, mean
edge 1.01 dx) the L-inf error of P1 at the nodes carries the mesh's irregularity (the
h^2 |log h| of unstructured meshes): pairwise orders 1.74, 1.82, 1.77, 1.94 at n = 9...129 on
the unit disk (Bessel mode, Dirichlet); on this mesh 2.01, 2.00, 2.00, 2.00, with 2-4x smaller
errors, when the error peaks inside. Where it peaks in the wall layer (most of the curved cases:
the layer is Triangle's irregular mesh, rebuilt at each level, not nested), the pairwise orders
still scatter (1.1-2.6 at n = 9...129) and the least-squares order is 1.85-1.9 (tests). Nested
levels (the mesh at 2^k c cells per m refined k times, boundary midpoints moved onto the wall)
were tried and are worse (fitted P1 orders 1.54-1.64 on the same cases at n = 9...129). P2's
error sits in the wall layer on either mesh.

Switches: ``p`` (a planar straight-line graph), ``q30`` (no angle below 30 degrees in the layer),
``a`` (a largest area of ``MAX_AREA`` dx^2 = 0.65 dx^2, above the lattice triangles' dx^2/2, so
that the lattice is kept; it bounds the layer's triangles, h <= ~dx), ``Y`` (no Steiner points
on segments: every boundary vertex is a ring point on the wall, each boundary edge keeps its
segment, and the lattice diagonals stay whole), ``Q`` (quiet).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.band import DEFAULT_KAPPA, band_radius, inside
from ..core.cut_lattice import CutLattice
from ..core.domain import Domain

MAX_AREA = 0.65
"""The largest triangle area in units of dx^2 (module doc)."""
DROP = 0.5
"""Lattice nodes closer to the wall than DROP dx are not vertices (the wall layer's room)."""
MIN_ANGLE = 30
"""Triangle's quality bound (degrees)."""
_MARKER = 2
"""Triangle reserves the boundary markers 0 and 1: segment k is marker k + 2 (0: a diagonal)."""


@dataclass(frozen=True, eq=False)
class TriangleMesh:
    """``vertices`` (m, 2) in m, ``triangles`` (k, 3) vertex ids counter-clockwise, ``edges``
    (b, 2) the boundary edges and ``edge_segments`` (b,) the index of the wall segment
    (``domain.segments``) each lies on."""

    domain: Domain
    dx: float
    vertices: np.ndarray
    triangles: np.ndarray
    edges: np.ndarray
    edge_segments: np.ndarray

    def segment_edges(self, name: str) -> np.ndarray:
        """The boundary edges (b, 2) on the segment ``name``."""
        return self.edges[self.edge_segments == self.domain.names.index(name)]


def triangulate(domain: Domain, dx: float) -> TriangleMesh:
    """The mesh of the module doc at mesh size dx (m)."""
    import triangle

    points, segments, markers, offset = [], [], [], 0
    for ring in domain.rings(dx):
        m = len(ring.points)
        ids = offset + np.arange(m)
        points.append(ring.points)
        segments.append(np.column_stack([ids, np.roll(ids, -1)]))
        markers.append(ring.segments + _MARKER)
        offset += m
    nodes, diagonals = _lattice(domain, dx, offset)
    graph = {"vertices": np.vstack(points + [nodes]), "segments": np.vstack(segments + [diagonals]),
             "segment_markers": np.concatenate(markers + [np.zeros(len(diagonals), dtype=np.int64)])[:, None]
             .astype(np.int32)}
    if domain.hole_points():
        graph["holes"] = np.array(domain.hole_points(), dtype=float)
    area = np.format_float_positional(MAX_AREA * dx * dx, trim="-")  # Triangle reads no exponents
    out = triangle.triangulate(graph, f"pq{MIN_ANGLE}a{area}YQ")
    marker = np.asarray(out["segment_markers"], dtype=np.int64).ravel()
    wall = marker >= _MARKER
    return TriangleMesh(domain, dx, np.asarray(out["vertices"], dtype=float),
                        np.asarray(out["triangles"], dtype=np.int64),
                        np.asarray(out["segments"], dtype=np.int64)[wall], marker[wall] - _MARKER)


def _lattice(domain: Domain, dx: float, offset: int) -> tuple[np.ndarray, np.ndarray]:
    """The lattice vertices (deeper than DROP dx) and the diagonals (i, j) -> (i + 1, j + 1) of the
    lattice squares whose corners are all vertices, as vertex ids from ``offset`` on."""
    lattice = CutLattice.for_domain(domain, dx)
    keep = -domain.signed_distance(lattice.nodes) > DROP * dx
    nx, ny = lattice.shape
    grid = lattice.grid[keep]
    ids = -np.ones(nx * ny, dtype=np.int64)
    ids[grid[:, 0] + nx * grid[:, 1]] = offset + np.arange(len(grid))
    i, j = grid[:, 0], grid[:, 1]
    inner = (i + 1 < nx) & (j + 1 < ny)
    corners = [ids[np.where(inner, (i + a) + nx * (j + b), 0)] for a, b in ((0, 0), (1, 0), (1, 1), (0, 1))]
    full = inner & np.all(np.array(corners) >= 0, axis=0)
    return lattice.nodes[keep], np.column_stack([corners[0][full], corners[2][full]])


def project_to_wall(domain: Domain, points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Each point (m, 2) moved to the nearest point of its wall segment (index per point)."""
    out = np.array(points, dtype=float)
    for k, segment in enumerate(domain.segments):
        on = segments == k
        if on.any():
            out[on] = segment.foot(out[on])
    return out


def wall_band(domain: Domain, nodes: np.ndarray, dx: float, kappa: float = DEFAULT_KAPPA) -> np.ndarray:
    """The nodes within 2h of the wall (``core.band``; the band of the kernel-free methods)."""
    return inside(-domain.signed_distance(nodes), band_radius(dx, kappa), dx)


def domain_length(domain: Domain) -> float:
    """The largest side of the bounding box (m): the length L of the references' dt rules."""
    xmin, ymin, xmax, ymax = domain.bounds
    return max(xmax - xmin, ymax - ymin)
