"""Fixed-radius neighbour lists by a cell list, returned in CSR form.

``neighbour_lists(points, radius)`` lists, for every point i, the indices j != i with
|x_i - x_j| < radius, sorted ascending. Built once for static particles.

Nothing assumes a lattice: the cells are built from the points' own bounding box, so a jittered
(disordered) set (``solver.disorder``) is searched the same way; the lists are exact (every
pair of the 3^d surrounding cells is tested against the radius).
"""
from __future__ import annotations

import numpy as np

from ._jit import jit


@jit
def _cell_keys(points, lo, cell, ncell):
    n, dim = points.shape
    keys = np.empty(n, dtype=np.int64)
    for i in range(n):
        key = 0
        for d in range(dim):
            c = int((points[i, d] - lo[d]) / cell)
            c = min(max(c, 0), ncell[d] - 1)
            key = key * ncell[d] + c
        keys[i] = key
    return keys


@jit
def _count_or_fill(points, radius, lo, cell, ncell, order, starts, indptr, indices, fill):
    """One pass over the 3^d neighbouring cells of each point; counts (fill=False) or writes."""
    n, dim = points.shape
    r2 = radius * radius
    for i in range(n):
        ci = np.empty(dim, dtype=np.int64)
        for d in range(dim):
            ci[d] = min(max(int((points[i, d] - lo[d]) / cell), 0), ncell[d] - 1)
        count = 0
        pos = indptr[i]
        for off in range(3 ** dim):
            key = 0
            valid = True
            rest = off
            for d in range(dim):
                c = ci[d] + rest % 3 - 1
                rest //= 3
                if c < 0 or c >= ncell[d]:
                    valid = False
                key = key * ncell[d] + c
            if not valid:
                continue
            for s in range(starts[key], starts[key + 1]):
                j = order[s]
                if j == i:
                    continue
                dist2 = 0.0
                for d in range(dim):
                    diff = points[i, d] - points[j, d]
                    dist2 += diff * diff
                if dist2 < r2:
                    if fill:
                        indices[pos] = j
                        pos += 1
                    else:
                        count += 1
        if not fill:
            indptr[i + 1] = count


def neighbour_lists(points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """CSR neighbour lists (indptr, indices) of ``points`` (shape (n, d)) within ``radius``.

    Cells have side ``radius`` so only the 3^d surrounding cells are searched.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    if points.ndim != 2 or radius <= 0:
        raise ValueError("points must be (n, d) and radius positive")
    n, dim = points.shape
    lo = points.min(axis=0) if n else np.zeros(dim)
    span = (points.max(axis=0) - lo) if n else np.zeros(dim)
    ncell = np.maximum(1, np.floor(span / radius).astype(np.int64) + 1)
    keys = _cell_keys(points, lo, radius, ncell)
    order = np.argsort(keys, kind="stable").astype(np.int64)
    starts = np.searchsorted(keys[order], np.arange(int(np.prod(ncell)) + 1)).astype(np.int64)
    indptr = np.zeros(n + 1, dtype=np.int64)
    dummy = np.empty(0, dtype=np.int64)
    _count_or_fill(points, radius, lo, radius, ncell, order, starts, indptr, dummy, False)
    np.cumsum(indptr, out=indptr)
    indices = np.empty(indptr[-1], dtype=np.int64)
    _count_or_fill(points, radius, lo, radius, ncell, order, starts, indptr, indices, True)
    _sort_rows(indptr, indices)
    return indptr, indices


@jit
def _sort_rows(indptr, indices):
    """Sorted rows make the lists comparable and the assembly order deterministic."""
    for i in range(indptr.size - 1):
        indices[indptr[i]:indptr[i + 1]] = np.sort(indices[indptr[i]:indptr[i + 1]])
