"""The geometry of a problem: the box of ``extent`` or a curved or polygonal 2D domain.

A ``Domain`` answers every geometric question a method asks: the inside test, the signed distance
(m, negative inside), the nearest wall point and its outward unit normal, the names of the
boundary segments, a sampling of each segment, where a ray leaves the domain, the area, and the
boundary as closed polylines (for meshers). Methods ask it; nothing else tests "is it a box".

Shapes (``shape`` of the case file's ``[domain]`` table) and their boundary segment names:

==============  ==========================================  ===============================
shape           parameters                                  segments
==============  ==========================================  ===============================
box             extent [Lx(, Ly)] from the origin           left, right(, bottom, top)
disk            center, radius                              outer
annulus         center, inner_radius, outer_radius          inner, outer
box-with-hole   extent (the box), center, radius (the hole) left, right, bottom, top, hole
polygon         vertices, counter-clockwise                 edge1 ... edgeN (k: vertex k -> k+1)
==============  ==========================================  ===============================

A segment is a straight ``Line`` (the domain on its left when walked from ``a`` to ``b``) or a
full circle ``Circle`` (the domain inside it, or outside it for a hole). ``fits_lattice`` is true
for the box only: its walls are lattice lines, so the lattice methods of a box (closure particles
on the walls) apply; every other shape is solved on the lattice clipped to the domain.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .errors import ProblemError

SHAPES = ("box", "disk", "annulus", "box-with-hole", "polygon")
"""The ``[domain] shape`` values, in the order of the docs."""


def _pts(points) -> np.ndarray:
    points = np.asarray(points, dtype=float)
    return points.reshape(-1, points.shape[-1]) if points.ndim == 1 else points


@dataclass(frozen=True)
class Line:
    """The straight segment a -> b (m); the domain lies on its left (outward normal to the right)."""

    name: str
    a: tuple[float, float]
    b: tuple[float, float]

    @property
    def length(self) -> float:
        return math.hypot(self.b[0] - self.a[0], self.b[1] - self.a[1])

    def foot(self, points: np.ndarray) -> np.ndarray:
        """The nearest point of the segment to each point (m, 2)."""
        a, b = np.array(self.a), np.array(self.b)
        t = np.clip((points - a) @ (b - a) / max(self.length ** 2, 1e-300), 0.0, 1.0)
        return a + t[:, None] * (b - a)

    def normal(self, feet: np.ndarray) -> np.ndarray:
        """The outward unit normal (constant along the line)."""
        d = (self.b[0] - self.a[0], self.b[1] - self.a[1])
        n = np.array([d[1], -d[0]]) / self.length
        return np.broadcast_to(n, feet.shape).copy()

    def ray(self, points: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Distance s > 0 along each unit direction to the segment (inf when the ray misses)."""
        a, e = np.array(self.a), np.array(self.b) - np.array(self.a)
        denom = directions[:, 0] * (-e[1]) - directions[:, 1] * (-e[0])
        rel = a - points
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (rel[:, 0] * (-e[1]) - rel[:, 1] * (-e[0])) / denom
            t = (directions[:, 0] * rel[:, 1] - directions[:, 1] * rel[:, 0]) / denom
        tol = 1e-12
        hit = (np.abs(denom) > 1e-300) & (s > tol * self.length) & (t >= -tol) & (t <= 1 + tol)
        return np.where(hit, s, np.inf)

    def sample(self, spacing: float) -> np.ndarray:
        """Points at spacing <= ``spacing`` from a to b, both ends included."""
        m = max(1, int(math.ceil(self.length / spacing - 1e-9)))
        t = np.linspace(0.0, 1.0, m + 1)[:, None]
        return np.array(self.a) + t * (np.array(self.b) - np.array(self.a))

    def normal_expression(self) -> tuple[str, str]:
        n = self.normal(np.zeros((1, 2)))[0]
        return repr(float(n[0])), repr(float(n[1]))


@dataclass(frozen=True)
class Circle:
    """The full circle of ``center`` and ``radius`` (m); ``contains`` the domain (disk, outer rim
    of an annulus) or excludes it (a hole, the inner rim of an annulus)."""

    name: str
    center: tuple[float, float]
    radius: float
    contains: bool = True

    @property
    def length(self) -> float:
        return 2.0 * math.pi * self.radius

    def _radial(self, points: np.ndarray) -> np.ndarray:
        rel = points - np.array(self.center)
        r = np.hypot(rel[:, 0], rel[:, 1])
        unit = np.where(r[:, None] > 0, rel / np.where(r > 0, r, 1.0)[:, None], np.array([1.0, 0.0]))
        return unit

    def foot(self, points: np.ndarray) -> np.ndarray:
        return np.array(self.center) + self.radius * self._radial(points)

    def normal(self, feet: np.ndarray) -> np.ndarray:
        """Radial: outward of the domain is away from the centre for ``contains``, towards it else."""
        return (1.0 if self.contains else -1.0) * self._radial(feet)

    def ray(self, points: np.ndarray, directions: np.ndarray) -> np.ndarray:
        rel = points - np.array(self.center)
        b = np.einsum("ij,ij->i", rel, directions)
        c = np.einsum("ij,ij->i", rel, rel) - self.radius ** 2
        disc = b * b - c
        root = np.sqrt(np.maximum(disc, 0.0))
        tol = 1e-12 * self.radius
        s1, s2 = -b - root, -b + root
        s = np.where(s1 > tol, s1, np.where(s2 > tol, s2, np.inf))
        return np.where(disc >= 0, s, np.inf)

    def sample(self, spacing: float) -> np.ndarray:
        """Points at arc spacing <= ``spacing``, counter-clockwise for ``contains`` (the domain on
        the left), clockwise for a hole; the closing point is not repeated."""
        m = max(8, int(math.ceil(self.length / spacing - 1e-9)))
        angles = 2.0 * math.pi * np.arange(m) / m
        if not self.contains:
            angles = -angles
        return np.array(self.center) + self.radius * np.column_stack([np.cos(angles), np.sin(angles)])

    def normal_expression(self) -> tuple[str, str]:
        cx, cy = self.center
        sign = "" if self.contains else "-"
        r = f"hypot(x - ({cx!r}), y - ({cy!r}))"
        return f"{sign}(x - ({cx!r}))/{r}", f"{sign}(y - ({cy!r}))/{r}"


Segment = Line | Circle


@dataclass(frozen=True)
class Ring:
    """One closed boundary polyline: edge k runs from points[k] to points[k + 1 mod m] and lies
    on segment ``segments[k]`` (an index into ``Domain.segments``)."""

    points: np.ndarray
    segments: np.ndarray


class Domain:
    """A problem's region (module doc). Subclasses give ``shape``, ``segments``, ``_sd`` and
    ``_inside`` (and ``describe`` for the problem hash)."""

    shape: str
    dim: int = 2
    fits_lattice: bool = False
    segments: tuple[Segment, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        """The boundary segment names, in the order of the module table."""
        return tuple(s.name for s in self.segments)

    def segment(self, name: str) -> Segment:
        return self.segments[self.names.index(name)]

    # -- geometry ------------------------------------------------------------------------
    def signed_distance(self, points) -> np.ndarray:
        """Distance (m) to the boundary, negative inside, positive outside."""
        points = _pts(points)
        dist = np.min([np.hypot(*(points - s.foot(points)).T) for s in self.segments], axis=0)
        return np.where(self._inside(points), -dist, dist)

    def inside(self, points) -> np.ndarray:
        """Strictly inside (a point on the boundary is not)."""
        return self.signed_distance(points) < 0

    def nearest(self, points) -> tuple[np.ndarray, np.ndarray]:
        """(segment index, nearest boundary point) for each point; ties go to the first segment."""
        points = _pts(points)
        feet = np.stack([s.foot(points) for s in self.segments])
        dist = np.hypot(feet[..., 0] - points[:, 0], feet[..., 1] - points[:, 1])
        which = np.argmin(dist, axis=0)
        return which, feet[which, np.arange(len(points))]

    def normal(self, points, segments: np.ndarray | None = None) -> np.ndarray:
        """The outward unit normal at the nearest wall point of each point (or on the given
        ``segments``, indices per point, for points known to lie on them)."""
        points = _pts(points)
        if segments is None:
            segments, points = self.nearest(points)
        out = np.empty_like(points)
        for k, s in enumerate(self.segments):
            mask = segments == k
            if mask.any():
                out[mask] = s.normal(s.foot(points[mask]))
        return out

    def ray_exit(self, points, directions) -> tuple[np.ndarray, np.ndarray]:
        """(distance, segment index) where each ray point + s direction (unit) first meets the
        boundary; inf and -1 when it never does."""
        points, directions = _pts(points), _pts(directions)
        s = np.stack([seg.ray(points, directions) for seg in self.segments])
        which = np.argmin(s, axis=0)
        dist = s[which, np.arange(len(points))]
        return dist, np.where(np.isfinite(dist), which, -1)

    def sample(self, name: str, spacing: float) -> np.ndarray:
        """Points along the segment ``name`` at spacing <= ``spacing`` (m)."""
        return self.segment(name).sample(spacing)

    def rings(self, spacing: float) -> list[Ring]:
        """The boundary as closed polylines, the outer one first and counter-clockwise, holes
        clockwise, each edge at most ``spacing`` long."""
        raise NotImplementedError

    def hole_points(self) -> list[tuple[float, float]]:
        """One point inside each hole (for meshers)."""
        return []

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the domain (m)."""
        raise NotImplementedError

    @property
    def area(self) -> float:
        raise NotImplementedError

    def min_width(self) -> float:
        """The narrowest part of the domain (m): no kernel support or closure may need more."""
        raise NotImplementedError

    def normal_expression(self, name: str) -> tuple[str, str]:
        """The outward normal of segment ``name`` as expression texts in x, y (``core.expressions``)."""
        return self.segment(name).normal_expression()

    def describe(self) -> str:
        raise NotImplementedError

    def _inside(self, points: np.ndarray) -> np.ndarray:
        raise NotImplementedError


BOX_FACES = {1: ("left", "right"), 2: ("left", "right", "bottom", "top"),
             3: ("left", "right", "bottom", "top", "front", "back")}
"""The box's boundary names by dimension: x = 0, Lx (left, right), y (bottom, top), z (front, back)."""


def _box_lines(Lx: float, Ly: float) -> tuple[Line, ...]:
    return (Line("left", (0.0, Ly), (0.0, 0.0)), Line("right", (Lx, 0.0), (Lx, Ly)),
            Line("bottom", (0.0, 0.0), (Lx, 0.0)), Line("top", (Lx, Ly), (0.0, Ly)))


def _line_rings(lines: Sequence[Line], order: Sequence[int], spacing: float) -> Ring:
    points, segs = [], []
    for k in order:
        p = lines[k].sample(spacing)[:-1]
        points.append(p)
        segs.append(np.full(len(p), k))
    return Ring(np.vstack(points), np.concatenate(segs))


def _circle_ring(circle: Circle, index: int, spacing: float) -> Ring:
    p = circle.sample(spacing)
    return Ring(p, np.full(len(p), index))


class Box(Domain):
    """[0, Lx] (x [0, Ly] (x [0, Lz])): the default domain, ``extent`` from the origin. Its faces
    in 3D are left/right (x), bottom/top (y), front/back (z)."""

    shape = "box"
    fits_lattice = True

    def __init__(self, extent: Sequence[float]):
        self.extent = tuple(float(L) for L in extent)
        self.dim = len(self.extent)
        if self.dim == 2:
            self.segments = _box_lines(*self.extent)

    @property
    def names(self) -> tuple[str, ...]:
        return BOX_FACES[self.dim]

    def signed_distance(self, points) -> np.ndarray:
        points = _pts(points)
        q = np.abs(points - np.array(self.extent) / 2) - np.array(self.extent) / 2
        outside = np.sqrt(np.sum(np.maximum(q, 0.0) ** 2, axis=1))
        return outside + np.minimum(np.max(q, axis=1), 0.0)

    def _inside(self, points):
        return self.signed_distance(points) < 0

    def rings(self, spacing):
        return [_line_rings(self.segments, (2, 1, 3, 0), spacing)]

    @property
    def bounds(self):
        return (0.0, 0.0) + self.extent if self.dim == 2 else (0.0, 0.0, self.extent[0], 0.0)

    @property
    def area(self):
        return float(np.prod(self.extent))

    def min_width(self):
        return min(self.extent)

    def describe(self):
        return f"box(extent={list(self.extent)})"


class Disk(Domain):
    shape = "disk"

    def __init__(self, center: Sequence[float], radius: float):
        self.center, self.radius = (float(center[0]), float(center[1])), float(radius)
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ProblemError(f"domain: disk radius must be a positive number of m, got {radius!r}")
        self.segments = (Circle("outer", self.center, self.radius),)

    def signed_distance(self, points):
        points = _pts(points)
        return np.hypot(*(points - np.array(self.center)).T) - self.radius

    def _inside(self, points):
        return self.signed_distance(points) < 0

    def rings(self, spacing):
        return [_circle_ring(self.segments[0], 0, spacing)]

    @property
    def bounds(self):
        cx, cy, R = *self.center, self.radius
        return (cx - R, cy - R, cx + R, cy + R)

    @property
    def area(self):
        return math.pi * self.radius ** 2

    def min_width(self):
        return 2 * self.radius

    def describe(self):
        return f"disk(center={list(self.center)},radius={self.radius!r})"


class Annulus(Domain):
    shape = "annulus"

    def __init__(self, center: Sequence[float], inner_radius: float, outer_radius: float):
        self.center = (float(center[0]), float(center[1]))
        self.inner_radius, self.outer_radius = float(inner_radius), float(outer_radius)
        if not (math.isfinite(self.outer_radius) and 0 < self.inner_radius < self.outer_radius):
            raise ProblemError(f"domain: annulus needs 0 < inner_radius < outer_radius, got "
                               f"{inner_radius!r} and {outer_radius!r}")
        self.segments = (Circle("inner", self.center, self.inner_radius, contains=False),
                         Circle("outer", self.center, self.outer_radius))

    def signed_distance(self, points):
        points = _pts(points)
        r = np.hypot(*(points - np.array(self.center)).T)
        return np.maximum(r - self.outer_radius, self.inner_radius - r)

    def _inside(self, points):
        return self.signed_distance(points) < 0

    def rings(self, spacing):
        return [_circle_ring(self.segments[1], 1, spacing), _circle_ring(self.segments[0], 0, spacing)]

    def hole_points(self):
        return [self.center]

    @property
    def bounds(self):
        cx, cy, R = *self.center, self.outer_radius
        return (cx - R, cy - R, cx + R, cy + R)

    @property
    def area(self):
        return math.pi * (self.outer_radius ** 2 - self.inner_radius ** 2)

    def min_width(self):
        return self.outer_radius - self.inner_radius

    def describe(self):
        return (f"annulus(center={list(self.center)},inner_radius={self.inner_radius!r},"
                f"outer_radius={self.outer_radius!r})")


class BoxWithHole(Domain):
    shape = "box-with-hole"

    def __init__(self, extent: Sequence[float], center: Sequence[float], radius: float):
        self.extent = (float(extent[0]), float(extent[1]))
        self.center, self.radius = (float(center[0]), float(center[1])), float(radius)
        Lx, Ly = self.extent
        cx, cy, R = *self.center, self.radius
        if not (math.isfinite(R) and R > 0):
            raise ProblemError(f"domain: the hole's radius must be a positive number of m, got {radius!r}")
        gap = min(cx - R, Lx - cx - R, cy - R, Ly - cy - R)
        if not gap > 0:
            raise ProblemError(f"domain: the hole (center {list(self.center)}, radius {R!r}) touches or leaves "
                               f"the box {list(self.extent)}")
        self.segments = _box_lines(Lx, Ly) + (Circle("hole", self.center, R, contains=False),)

    def signed_distance(self, points):
        points = _pts(points)
        box = Box(self.extent).signed_distance(points)
        return np.maximum(box, self.radius - np.hypot(*(points - np.array(self.center)).T))

    def _inside(self, points):
        return self.signed_distance(points) < 0

    def rings(self, spacing):
        return [_line_rings(self.segments[:4], (2, 1, 3, 0), spacing), _circle_ring(self.segments[4], 4, spacing)]

    def hole_points(self):
        return [self.center]

    @property
    def bounds(self):
        return (0.0, 0.0) + self.extent

    @property
    def area(self):
        return self.extent[0] * self.extent[1] - math.pi * self.radius ** 2

    def min_width(self):
        Lx, Ly = self.extent
        cx, cy, R = *self.center, self.radius
        return min(cx - R, Lx - cx - R, cy - R, Ly - cy - R)

    def describe(self):
        return f"box-with-hole(extent={list(self.extent)},center={list(self.center)},radius={self.radius!r})"


def _segments_cross(p1, p2, q1, q2) -> bool:
    """Whether the closed segments p1p2 and q1q2 share a point."""
    def orient(a, b, c):
        v = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        return 0 if abs(v) < 1e-14 else (1 if v > 0 else -1)

    def on(a, b, c):
        return min(a[0], b[0]) - 1e-14 <= c[0] <= max(a[0], b[0]) + 1e-14 and \
            min(a[1], b[1]) - 1e-14 <= c[1] <= max(a[1], b[1]) + 1e-14

    o1, o2, o3, o4 = orient(p1, p2, q1), orient(p1, p2, q2), orient(q1, q2, p1), orient(q1, q2, p2)
    if o1 != o2 and o3 != o4:
        return True
    return any(o == 0 and on(a, b, c) for o, a, b, c in
               ((o1, p1, p2, q1), (o2, p1, p2, q2), (o3, q1, q2, p1), (o4, q1, q2, p2)))


class Polygon(Domain):
    """A simple polygon, vertices counter-clockwise; edge k runs from vertex k to vertex k + 1."""

    shape = "polygon"

    def __init__(self, vertices: Sequence[Sequence[float]]):
        v = [(float(p[0]), float(p[1])) for p in vertices]
        if len(v) < 3:
            raise ProblemError(f"domain: a polygon needs at least 3 vertices, got {len(v)}")
        if not all(math.isfinite(c) for p in v for c in p):
            raise ProblemError("domain: polygon vertices must be finite numbers")
        m = len(v)
        if any(math.hypot(v[k][0] - v[(k + 1) % m][0], v[k][1] - v[(k + 1) % m][1]) == 0 for k in range(m)):
            raise ProblemError("domain: the polygon repeats a vertex (an edge of length 0)")
        for i in range(m):
            for j in range(i + 1, m):
                if j == i + 1 or (i == 0 and j == m - 1):
                    continue
                if _segments_cross(v[i], v[(i + 1) % m], v[j], v[(j + 1) % m]):
                    raise ProblemError(f"domain: the polygon is self-intersecting (edge{i + 1} meets edge{j + 1})")
        signed = 0.5 * sum(v[k][0] * v[(k + 1) % m][1] - v[(k + 1) % m][0] * v[k][1] for k in range(m))
        if signed <= 0:
            raise ProblemError("domain: the polygon's vertices must be counter-clockwise (they are clockwise)")
        self.vertices = tuple(v)
        self._area = signed
        self.segments = tuple(Line(f"edge{k + 1}", v[k], v[(k + 1) % m]) for k in range(m))

    def _inside(self, points):
        x, y = points[:, 0], points[:, 1]
        inside = np.zeros(len(points), dtype=bool)
        for s in self.segments:
            (x1, y1), (x2, y2) = s.a, s.b
            crosses = (y1 > y) != (y2 > y)
            with np.errstate(divide="ignore", invalid="ignore"):
                xc = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            inside ^= crosses & (x < xc)
        return inside

    def rings(self, spacing):
        return [_line_rings(self.segments, range(len(self.segments)), spacing)]

    @property
    def bounds(self):
        xs, ys = zip(*self.vertices)
        return (min(xs), min(ys), max(xs), max(ys))

    @property
    def area(self):
        return self._area

    def min_width(self):
        """The smallest distance between two non-adjacent edges, and the shortest edge."""
        m = len(self.segments)
        best = min(s.length for s in self.segments)
        for i in range(m):
            for j in range(i + 2, m):
                if i == 0 and j == m - 1:
                    continue
                a = np.array([self.segments[j].a, self.segments[j].b])
                b = np.array([self.segments[i].a, self.segments[i].b])
                d1 = np.hypot(*(a - self.segments[i].foot(a)).T).min()
                d2 = np.hypot(*(b - self.segments[j].foot(b)).T).min()
                best = min(best, d1, d2)
        return best

    def describe(self):
        return f"polygon(vertices={[list(p) for p in self.vertices]})"
