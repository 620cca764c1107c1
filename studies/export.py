"""Export a stored per-node field for ParaView with meshio (VTU or XDMF in XML data format).

Point data: ``T``, ``T_exact`` and ``error`` = T - T_exact when the exact values were stored.
Cells: the field's own triangles when it stores them (``extra__triangles``: (K, 3) node indices
of P1 triangles, or (K, 6) of P2 ones in VTK's order: the corners, then the midpoints of the edges
0-1, 1-2, 2-0); else 1D lines between consecutive nodes; in 2D quads when the nodes form a full
tensor lattice (the particle methods and FVM cell centres on a box), otherwise vertex cells: the
particles of a curved domain, and the nodes of a field stored without its mesh, as a point cloud.

meshio writes only to a path, so the file is written in a private temporary folder and then
copied to its place by ``core.files.atomic_write``, like every output.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import meshio
import numpy as np

from ..core.files import atomic_write

TRIANGLES = {3: "triangle", 6: "triangle6"}
"""meshio's cell type of a stored triangle array by its number of nodes per triangle."""


def _cells(nodes: np.ndarray, extra: dict | None = None) -> list[tuple[str, np.ndarray]]:
    triangles = (extra or {}).get("triangles")
    if triangles is not None:
        triangles = np.asarray(triangles)
        if (triangles.ndim == 2 and triangles.shape[1] in TRIANGLES and triangles.dtype.kind in "iu"
                and triangles.size and triangles.min() >= 0 and triangles.max() < len(nodes)):
            return [(TRIANGLES[triangles.shape[1]], triangles.astype(np.int64))]
        print(f"sphfdm: warning: the stored triangles (shape {triangles.shape}) do not index the {len(nodes)} "
              "nodes: the field is written without them", file=sys.stderr)
    if nodes.shape[1] == 1:
        order = np.argsort(nodes[:, 0])
        return [("line", np.column_stack([order[:-1], order[1:]]))]
    axes = [np.unique(nodes[:, a]) for a in range(nodes.shape[1])]
    if np.prod([len(a) for a in axes]) == len(nodes):
        grid = -np.ones(tuple(len(a) for a in reversed(axes)), dtype=int)  # (y, x) or (z, y, x)
        grid[tuple(np.searchsorted(a, nodes[:, i]) for i, a in reversed(list(enumerate(axes))))] = np.arange(len(nodes))
        return [_lattice_cells(grid)]
    return [("vertex", np.arange(len(nodes))[:, None])]


def _lattice_cells(grid: np.ndarray) -> tuple[str, np.ndarray]:
    """The lattice's cells as VTK quads (2D grid (y, x)) or hexahedra (3D grid (z, y, x)), in VTK's
    vertex order (counter-clockwise around the bottom face, then the top face)."""
    quad = [(slice(None, -1), slice(None, -1)), (slice(None, -1), slice(1, None)),
            (slice(1, None), slice(1, None)), (slice(1, None), slice(None, -1))]
    if grid.ndim == 2:
        return "quad", np.column_stack([grid[j, i].ravel() for j, i in quad])
    layers = (slice(None, -1), slice(1, None))
    return "hexahedron", np.column_stack([grid[k, j, i].ravel() for k in layers for j, i in quad])


def write_field(path: str | Path, field: dict, fmt: str) -> Path:
    """Write ``field`` (nodes, values, exact) as ``fmt`` in {"vtu", "xdmf"}; returns the path."""
    path = Path(path)
    nodes = np.asarray(field["nodes"], dtype=float)
    points = np.zeros((len(nodes), 3))
    points[:, : nodes.shape[1]] = nodes
    data = {"T": np.asarray(field["values"], dtype=float)}
    if field.get("exact") is not None:
        data["T_exact"] = np.asarray(field["exact"], dtype=float)
        data["error"] = data["T"] - data["T_exact"]
    mesh = meshio.Mesh(points, _cells(nodes, field.get("extra")), point_data=data)
    if fmt not in ("vtu", "xdmf"):
        raise ValueError(f"unknown export format {fmt!r} (vtu, xdmf)")
    with tempfile.TemporaryDirectory(prefix="sphfdm-export-") as work:
        tmp = Path(work) / f"field.{fmt}"
        mesh.write(tmp, file_format=fmt, **({"data_format": "XML"} if fmt == "xdmf" else {}))
        content = tmp.read_bytes()
    atomic_write(path, lambda fh: fh.write(content))
    return path
