"""The geometry of a case file: ``dim``, ``extent`` and the ``[domain]`` table into a ``Domain``,
and the points where the case's fields are sampled by the reader's checks.

``[domain]`` (docs/formats.md) gives ``shape`` and that shape's keys (``SHAPE_KEYS``); when it is
absent, or ``shape = "box"``, the domain is the box of ``extent`` exactly as before (no Domain is
passed to the Problem, so its definition and its store key are unchanged). ``dim`` is 1, 2 or 3
(the 3D box of ``extent = [Lx, Ly, Lz]``, faces left/right, bottom/top, front/back); a curved or
polygonal domain is 2D only (with dim = 3 it is refused in one line, until it is supported).
``extent`` is the box of a box-with-hole; for a disk, an annulus or a polygon it may be omitted
and is then the size of the domain's bounding box (xmax - xmin, ymax - ymin), only informational
(the Problem's ``extent``); if given it must be that size.

Sample points (a tuple of coordinate arrays: (x, y) in 1D and 2D, y = 0 in 1D; (x, y, z) in 3D):
on the box, a grid of ``samples`` points per axis including the edges, and each edge sampled at
``samples`` points (as the checks always did), each face of a 3D box on a ``samples`` x
``samples`` grid of its plane, its edges and corners included; on any other domain, the grid over
the bounding box filtered by ``Domain.inside`` together with every wall's samples
(``Domain.sample``), and each wall sampled at ``samples`` points along it.

Errors are the reader's one-line ``CaseFileError`` naming the key (``reader.fail``).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .domain import SHAPES, Annulus, Box, BoxWithHole, Disk, Domain, Polygon
from .errors import ProblemError
from .lattice import INWARD

SHAPE_KEYS: dict[str, tuple[str, ...]] = {
    "box": (),
    "disk": ("center", "radius"),
    "annulus": ("center", "inner_radius", "outer_radius"),
    "box-with-hole": ("center", "radius"),
    "polygon": ("vertices",),
}
"""Each shape's keys of ``[domain]`` besides ``shape`` (all required)."""
EXTENT_IS_BOX = {"box", "box-with-hole"}
"""The shapes whose ``extent`` is required: it is their box."""
_BUILD = {
    "disk": lambda extent, v: Disk(v["center"], v["radius"]),
    "annulus": lambda extent, v: Annulus(v["center"], v["inner_radius"], v["outer_radius"]),
    "box-with-hole": lambda extent, v: BoxWithHole(extent, v["center"], v["radius"]),
    "polygon": lambda extent, v: Polygon(v["vertices"]),
}
_ERROR_KEY = {"disk": "radius", "annulus": "inner_radius", "box-with-hole": "center", "polygon": "vertices"}
"""The key a shape's own refusal (from core.domain) is reported under."""


def domain_shape(reader, data: dict) -> str:
    """The ``[domain] shape`` ("box" when there is no [domain] table)."""
    if "domain" not in data:
        return "box"
    table = data["domain"]
    if not isinstance(table, dict):
        raise reader.fail("domain", "must be a table: [domain] shape = \"...\"")
    shape = table.get("shape")
    if not isinstance(shape, str) or shape not in SHAPES:
        problem = "missing shape" if shape is None else f"unknown shape {_text(shape)}"
        raise reader.fail("domain.shape", f"{problem} (one of {', '.join(SHAPES)})")
    return shape


def read_geometry(reader, data: dict) -> tuple[int, tuple[float, ...], Domain | None]:
    """(dim, extent, domain): domain None for the box of ``extent`` (module doc)."""
    shape = domain_shape(reader, data)
    dim = data.get("dim")
    if shape != "box" and type(dim) is int and dim != 2:
        raise reader.fail("dim", f"dim = {dim} with a {shape} [domain] is not supported: curved and polygonal "
                                 "domains are 2D (dim = 2)")
    if type(dim) is not int or dim not in (1, 2, 3):
        raise reader.fail("dim", f"must be the integer 1, 2 or 3, got {_text(dim)}")
    if shape == "box" and "domain" in data:
        _keys(reader, data["domain"], shape)
    if shape in EXTENT_IS_BOX - {"box"} and "extent" not in data:
        raise reader.fail("extent", f"missing: the box of a {shape} domain is extent = [Lx, Ly] (m, from the origin)")
    if shape in EXTENT_IS_BOX or "extent" in data:
        extent = _extent(reader, data, dim)
    if shape == "box":
        return dim, extent, None
    values = _keys(reader, data["domain"], shape)
    try:
        domain = _BUILD[shape](extent if shape in EXTENT_IS_BOX else None, values)
    except ProblemError as err:
        raise reader.fail(f"domain.{_ERROR_KEY[shape]}", str(err).removeprefix("domain: ")) from None
    xmin, ymin, xmax, ymax = domain.bounds
    size = (xmax - xmin, ymax - ymin)
    if shape not in EXTENT_IS_BOX:
        if "extent" in data and not all(math.isclose(a, b, rel_tol=1e-12) for a, b in zip(extent, size)):
            raise reader.fail("extent", f"a {shape} domain's extent is the size of its bounding box, "
                                        f"{list(size)} m: omit extent or give that")
        extent = size
    return dim, extent, domain


def _extent(reader, data: dict, dim: int) -> tuple[float, ...]:
    extent = data.get("extent")
    if not isinstance(extent, list) or len(extent) != dim:
        raise reader.fail("extent", f"must be a list of {dim} length(s), got {_text(extent)}")
    return tuple(reader.number({"L": L}, "L", f"extent[{i}]", positive=True) for i, L in enumerate(extent))


def _keys(reader, table: dict, shape: str) -> dict[str, Any]:
    """The parsed keys of ``[domain]`` for ``shape``; an unknown or foreign key is refused."""
    allowed = SHAPE_KEYS[shape]
    for key in sorted(table):
        if key != "shape" and key not in allowed:
            known = {k for keys in SHAPE_KEYS.values() for k in keys}
            reason = (f"not a key of a {shape} domain (its keys: {', '.join(('shape',) + allowed)})" if key in known
                      else f"unknown key (allowed: {', '.join(['shape', *sorted(known)])})")
            raise reader.fail(f"domain.{key}", reason)
    values: dict[str, Any] = {}
    for key in allowed:
        where = f"domain.{key}"
        if key == "center":
            values[key] = _point(reader, table.get(key), where)
        elif key == "vertices":
            vertices = table.get(key)
            if not isinstance(vertices, list):
                raise reader.fail(where, "missing list of [x, y] points" if vertices is None
                                  else f"must be a list of [x, y] points, got {_text(vertices)}")
            values[key] = [_point(reader, p, f"{where}[{i}]") for i, p in enumerate(vertices)]
        else:
            values[key] = reader.number(table, key, where, positive=True)
    return values


def _point(reader, value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise reader.fail(where, "missing point [x, y]" if value is None else f"must be a point [x, y], got {_text(value)}")
    return tuple(reader.number({"c": c}, "c", f"{where}[{i}]") for i, c in enumerate(value))


def _text(value: Any, limit: int = 60) -> str:
    text = repr(value).replace("\n", " ")
    return text if len(text) <= limit else text[:limit - 3] + "..."


# --- sample points ----------------------------------------------------------------------------

def field_points(extent: tuple[float, ...], domain: Domain | None, samples: int) -> tuple[np.ndarray, ...]:
    """The points where a field of the case is checked, (x, y) or (x, y, z) (module doc)."""
    if domain is None:
        axes = [np.linspace(0.0, L, samples) for L in extent]
        if len(extent) == 1:
            return axes[0], np.zeros(samples)
        return tuple(g.ravel() for g in np.meshgrid(*axes))
    xmin, ymin, xmax, ymax = domain.bounds
    gx, gy = np.meshgrid(np.linspace(xmin, xmax, samples), np.linspace(ymin, ymax, samples))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    points = np.vstack([grid[domain.inside(grid)]] + [_along(domain, name, samples) for name in domain.names])
    return points[:, 0], points[:, 1]


def wall_points(extent: tuple[float, ...], domain: Domain | None, edge: str,
                samples: int) -> tuple[np.ndarray, ...]:
    """(x, y) of ``samples`` points along the wall ``edge`` (one point for an end of a 1D slab);
    (x, y, z) of a ``samples`` x ``samples`` grid on a face of the 3D box."""
    if domain is None:
        if len(extent) == 1:
            return np.array([0.0 if edge == "left" else extent[0]]), np.zeros(1)
        if len(extent) == 3:
            return _face_points(extent, edge, samples)
        s = np.linspace(0.0, 1.0, samples)
        Lx, Ly = extent
        return {"left": (0 * s, s * Ly), "right": (0 * s + Lx, s * Ly),
                "bottom": (s * Lx, 0 * s), "top": (s * Lx, 0 * s + Ly)}[edge]
    points = _along(domain, edge, samples)
    return points[:, 0], points[:, 1]


def _face_points(extent: tuple[float, ...], face: str, samples: int) -> tuple[np.ndarray, ...]:
    """(x, y, z) of a grid over the face ``face`` of the 3D box (its plane x, y or z = 0 or L)."""
    axis, inward = INWARD[face]
    axes = [np.linspace(0.0, L, samples) for L in extent]
    axes[axis] = np.array([0.0 if inward > 0 else extent[axis]])
    return tuple(g.ravel() for g in np.meshgrid(*axes))


def _along(domain: Domain, name: str, samples: int) -> np.ndarray:
    return domain.sample(name, domain.segment(name).length / (samples - 1))


def region(extent: tuple[float, ...], domain: Domain | None) -> Domain:
    """The Domain of the case (the box of ``extent`` when ``domain`` is None)."""
    return Box(extent) if domain is None else domain
