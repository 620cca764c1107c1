"""COO triplets to a CSR operator, part by part, so the 3D assembly holds one copy of its rows.

The row builders of ``solver.operators`` return triplets ``(rows, cols, vals)``; an assembly has
several parts (band rows, interior rows). Concatenating them and converting with scipy holds the
parts, their concatenation, scipy's int32 copies of the indices and the CSR at once: at 128^3
(1.2e8 entries) that alone is about 9 GB. ``csr_from_triplets`` counts and scatters each part
straight into the CSR arrays and releases it, so at most the parts and the CSR are alive.

The result is scipy's: per row, entries sorted by column, duplicates summed, explicit zeros
kept, int32 indices when they fit. Duplicates are summed in the order they were given (scipy's
sort leaves that order unspecified; the particle rows have no duplicates).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ._jit import jit


@jit
def _count(rows, row_of, counts):
    """counts[row_of[r]] += 1 for every r of ``rows``; False if a row has no matrix row."""
    for r in rows:
        target = row_of[r]
        if target < 0:
            return False
        counts[target] += 1
    return True


@jit
def _scatter(rows, cols, vals, row_of, cursor, indices, data):
    """Write each entry at the next free slot of its matrix row."""
    for k in range(rows.size):
        target = row_of[rows[k]]
        p = cursor[target]
        indices[p] = cols[k]
        data[p] = vals[k]
        cursor[target] = p + 1


@jit
def _sort_and_sum(indptr, indices, data):
    """Sort each row by column (stable insertion sort: the rows are short and nearly sorted),
    sum duplicate columns in their order and compact in place; returns the new entry count."""
    out = 0
    start = indptr[0]
    for row in range(indptr.size - 1):
        end = indptr[row + 1]
        for a in range(start + 1, end):
            col, val = indices[a], data[a]
            b = a - 1
            while b >= start and indices[b] > col:
                indices[b + 1] = indices[b]
                data[b + 1] = data[b]
                b -= 1
            indices[b + 1] = col
            data[b + 1] = val
        first = out
        for a in range(start, end):
            if out > first and indices[out - 1] == indices[a]:
                data[out - 1] += data[a]
            else:
                indices[out] = indices[a]
                data[out] = data[a]
                out += 1
        start = end
        indptr[row + 1] = out
    return out


def csr_from_triplets(parts: list, row_of: np.ndarray, shape: tuple[int, int]) -> sp.csr_matrix:
    """The CSR matrix of the triplets in ``parts`` (a list of (rows, cols, vals)), row r of a
    triplet going to matrix row ``row_of[r]``. ``parts`` is emptied as it is read, so each
    part is released once scattered (the caller must hold no other reference to keep that
    saving)."""
    row_of = np.asarray(row_of, dtype=np.int64)
    counts = np.zeros(shape[0], dtype=np.int64)
    for rows, _, _ in parts:
        if not _count(np.asarray(rows, dtype=np.int64), row_of, counts):
            raise ValueError("a triplet row has no matrix row")
    nnz = int(counts.sum())
    index = np.int32 if max(nnz, shape[0], shape[1]) < 2 ** 31 else np.int64
    indptr = np.zeros(shape[0] + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    del counts
    indices = np.empty(nnz, dtype=index)
    data = np.empty(nnz)
    cursor = indptr[:-1].copy()
    while parts:
        rows, cols, vals = parts.pop(0)
        _scatter(np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64), np.asarray(vals, dtype=float),
                 row_of, cursor, indices, data)
        del rows, cols, vals
    del cursor
    kept = _sort_and_sum(indptr, indices, data)
    if kept < nnz:
        indices, data = indices[:kept].copy(), data[:kept].copy()
    L = sp.csr_matrix((data, indices, indptr.astype(index)), shape=shape)
    L.has_canonical_format = True
    return L
