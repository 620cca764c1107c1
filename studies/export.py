"""Export a stored per-node field for ParaView with meshio (VTU or XDMF in XML data format).

Point data: ``T``, ``T_exact`` and ``error`` = T - T_exact when the exact values were stored.
Cells: 1D lines between consecutive nodes; in 2D quads when the nodes form a full tensor
lattice (the particle methods and FVM cell centres), otherwise vertex cells.

meshio writes only to a path, so the file is written in a private temporary folder and then
copied to its place by ``core.files.atomic_write``, like every output.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import meshio
import numpy as np

from ..core.files import atomic_write


def _cells(nodes: np.ndarray) -> list[tuple[str, np.ndarray]]:
    if nodes.shape[1] == 1:
        order = np.argsort(nodes[:, 0])
        return [("line", np.column_stack([order[:-1], order[1:]]))]
    xs, ys = np.unique(nodes[:, 0]), np.unique(nodes[:, 1])
    if len(xs) * len(ys) == len(nodes):
        ix = np.searchsorted(xs, nodes[:, 0])
        iy = np.searchsorted(ys, nodes[:, 1])
        grid = -np.ones((len(ys), len(xs)), dtype=int)
        grid[iy, ix] = np.arange(len(nodes))
        quads = np.column_stack([grid[:-1, :-1].ravel(), grid[:-1, 1:].ravel(),
                                 grid[1:, 1:].ravel(), grid[1:, :-1].ravel()])
        return [("quad", quads)]
    return [("vertex", np.arange(len(nodes))[:, None])]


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
    mesh = meshio.Mesh(points, _cells(nodes), point_data=data)
    if fmt not in ("vtu", "xdmf"):
        raise ValueError(f"unknown export format {fmt!r} (vtu, xdmf)")
    with tempfile.TemporaryDirectory(prefix="sphfdm-export-") as work:
        tmp = Path(work) / f"field.{fmt}"
        mesh.write(tmp, file_format=fmt, **({"data_format": "XML"} if fmt == "xdmf" else {}))
        content = tmp.read_bytes()
    atomic_write(path, lambda fh: fh.write(content))
    return path
