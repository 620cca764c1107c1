"""Fixed-radius neighbour lists by a cell list, returned in CSR form.

``neighbour_lists(points, radius)`` lists, for every point i, the indices j != i with
|x_i - x_j| < radius, sorted ascending (so the assembly order is deterministic). Built once for
static particles, in O(N) time and memory.

Nothing assumes a lattice: the cells are built from the points' own bounding box, so a jittered
(disordered) set (``solver.disorder``) is searched the same way; the lists are exact (every
point of every cell that may hold a neighbour is tested against the radius).
"""
from __future__ import annotations

import numpy as np

from ._jit import jit


@jit
def _cell_keys(points, lo, cell, ncell):
    """Cell key of every point, the last axis most significant (the lattice's flat order)."""
    n, dim = points.shape
    keys = np.empty(n, dtype=np.int64)
    for i in range(n):
        key = 0
        for d in range(dim - 1, -1, -1):
            c = int((points[i, d] - lo[d]) / cell)
            c = min(max(c, 0), ncell[d] - 1)
            key = key * ncell[d] + c
        keys[i] = key
    return keys


REACH = 2
"""Cells per radius: cells of side radius / REACH (a hair larger), so a neighbour lies at most
REACH cells away along each axis; of the (2 REACH + 1)^d cells around a point, those whose box
is farther than the radius are skipped. Smaller cells test fewer candidates than the 3^d
cells of side radius (373 per point in 3D at kappa = 1.2)."""
_MARGIN = 1e-9
"""Relative slack of the cell side and of the box distances, far above rounding, so that no
cell holding a neighbour is skipped and the strict test |x_i - x_j| < radius alone decides."""


@jit
def _search(points, radius, lo, cell, ncell, order, starts, capacity):
    """Neighbours of every point in index order, each row sorted: (indptr, indices).

    Candidates are read from a copy of the points sorted by cell, so the candidates of a cell
    are consecutive in memory; the output grows geometrically from ``capacity``."""
    n, dim = points.shape
    r2 = radius * radius
    sorted_points = np.empty((n, dim))
    for s in range(n):
        for d in range(dim):
            sorted_points[s, d] = points[order[s], d]
    span = 2 * REACH + 1
    offsets = np.empty((span ** dim, dim), dtype=np.int64)
    for off in range(span ** dim):
        rest = off
        for d in range(dim - 1, -1, -1):  # the last axis slowest, as the keys
            offsets[off, d] = rest % span - REACH
            rest //= span
    indptr = np.zeros(n + 1, dtype=np.int64)
    indices = np.empty(max(capacity, 16), dtype=np.int64)
    ci = np.empty(dim, dtype=np.int64)
    pos = 0
    slack = _MARGIN * cell
    for i in range(n):
        for d in range(dim):
            ci[d] = min(max(int((points[i, d] - lo[d]) / cell), 0), ncell[d] - 1)
        first = pos
        for off in range(span ** dim):
            key = 0
            gap2 = 0.0
            valid = True
            for d in range(dim - 1, -1, -1):
                c = ci[d] + offsets[off, d]
                if c < 0 or c >= ncell[d]:
                    valid = False
                    break
                x = points[i, d]
                low = lo[d] + c * cell - slack
                high = low + cell + 2.0 * slack
                gap = low - x if x < low else (x - high if x > high else 0.0)
                gap2 += gap * gap
                key = key * ncell[d] + c
            if not valid or gap2 > r2:
                continue
            if pos + starts[key + 1] - starts[key] > indices.size:
                grown = np.empty(2 * indices.size + starts[key + 1] - starts[key], dtype=np.int64)
                for a in range(pos):  # a loop, not a slice copy: numba compiles a slice copy's shape-error
                    grown[a] = indices[a]  # message (string formatting), 2.3 of this kernel's 3.7 s to compile
                indices = grown
            for s in range(starts[key], starts[key + 1]):
                j = order[s]
                if j == i:
                    continue
                dist2 = 0.0
                for d in range(dim):
                    diff = points[i, d] - sorted_points[s, d]
                    dist2 += diff * diff
                if dist2 < r2:
                    indices[pos] = j
                    pos += 1
        for a in range(first + 1, pos):  # insertion sort: the runs of consecutive cells come nearly sorted
            j = indices[a]
            b = a - 1
            while b >= first and indices[b] > j:
                indices[b + 1] = indices[b]
                b -= 1
            indices[b + 1] = j
        indptr[i + 1] = pos
    return indptr, indices[:pos].copy()


def neighbour_lists(points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """CSR neighbour lists (indptr, indices) of ``points`` (shape (n, d)) within ``radius``:
    one pass over the cells of side about radius / ``REACH`` around each point."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    if points.ndim != 2 or radius <= 0:
        raise ValueError("points must be (n, d) and radius positive")
    n, dim = points.shape
    lo = points.min(axis=0) if n else np.zeros(dim)
    span = (points.max(axis=0) - lo) if n else np.zeros(dim)
    cell = radius / REACH * (1.0 + _MARGIN)
    ncell = np.maximum(1, np.floor(span / cell).astype(np.int64) + 1)
    keys = _cell_keys(points, lo, cell, ncell)
    order = np.argsort(keys, kind="stable").astype(np.int64)
    starts = np.searchsorted(keys[order], np.arange(int(np.prod(ncell)) + 1)).astype(np.int64)
    # a first guess of the pair count: the ball's share of the (2 REACH)^d cells' points
    ball = (2.0, np.pi, 4.0 * np.pi / 3.0)[dim - 1] if 1 <= dim <= 3 else 1.0
    per_point = ball * REACH ** dim * n / max(1, int(np.prod(ncell)))
    return _search(points, radius, lo, cell, ncell, order, starts, int(1.1 * n * per_point) + n)
