"""Affine node relations and the reduced linear system of the semi-discrete heat equation.

Algebraic nodes (Dirichlet particles, closure particles, ghosts) are affine in the other nodes:
``T_b = sum_j c_j T_j + sum_k w_k f_k(x_k, y_k, t)`` with f_k boundary data fields. Free nodes
obey ``dT_F/dt = L T`` (rows over all nodes) plus a source. Substituting the algebraic relations
gives the reduced system::

    dT_F/dt = A T_F + b(t),   A = L_FF + L_FB G,   b(t) = L_FB H d(t) + s(t)
    T_B     = G T_F + H d(t)

where ``(I - P_BB) T_B = P_BF T_F + d`` defines G and H (algebraic nodes may reference other
algebraic nodes, e.g. a corner built from closed edge particles).
"""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from ..core.problem import Field, FieldAtPoints


Point = tuple[float, ...]
"""A data point (x, y) or, in 3D, (x, y, z), in m (y = 0 in 1D)."""


@dataclass
class Affine:
    """sum(coeffs[j] * T_j) + sum(w * f(point, t) for w, f, point in data)."""

    coeffs: dict[int, float] = field(default_factory=dict)
    data: list[tuple[float, Field, Point]] = field(default_factory=list)

    @classmethod
    def node(cls, j: int) -> "Affine":
        return cls({j: 1.0})

    @classmethod
    def datum(cls, f: Field, x: float, y: float, weight: float = 1.0, z: float | None = None) -> "Affine":
        return cls({}, [(weight, f, (x, y) if z is None else (x, y, z))])

    def value(self, T: np.ndarray, t: float) -> float:
        """The relation evaluated with node values ``T`` at time t (for checks and tests)."""
        nodes = sum(c * T[j] for j, c in self.coeffs.items())
        return float(nodes + sum(w * f.at(np.array([point]), t)[0] for w, f, point in self.data))

    def __add__(self, other: "Affine") -> "Affine":
        coeffs = dict(self.coeffs)
        for j, c in other.coeffs.items():
            coeffs[j] = coeffs.get(j, 0.0) + c
        return Affine(coeffs, self.data + other.data)

    def __sub__(self, other: "Affine") -> "Affine":
        return self + (-1.0) * other

    def __rmul__(self, s: float) -> "Affine":
        return Affine({j: s * c for j, c in self.coeffs.items()},
                      [(s * w, f, point) for w, f, point in self.data])


class DataVector:
    """Evaluates d(t) = sum of weighted data terms per row, each field vectorised once per call.

    Terms of fields constant in time are summed once at construction.
    """

    def __init__(self, size: int, terms: list[tuple[int, float, Field, Point]]):
        self.size = size
        groups: dict[int, list] = defaultdict(list)
        fields: dict[int, Field] = {}
        for row, w, f, point in terms:
            groups[id(f)].append((row, w, point))
            fields[id(f)] = f
        self._static = np.zeros(size)
        self._dynamic = []
        for key, rows in groups.items():
            r, w, points = zip(*rows)
            r, w, points = np.array(r, dtype=int), np.array(w), np.array(points, dtype=float)
            f = fields[key]
            if f.time_dependent:
                self._dynamic.append((FieldAtPoints(f, points), r, w))
            else:
                self._static += np.bincount(r, w * f.at(points, 0.0), minlength=size)

    @property
    def time_dependent(self) -> bool:
        return bool(self._dynamic)

    def __call__(self, t: float) -> np.ndarray:
        out = self._static.copy()
        for at, r, w in self._dynamic:
            out += np.bincount(r, w * at(t), minlength=self.size)
        return out

    def block(self, times: np.ndarray) -> np.ndarray:
        """d(t) for every time of ``times`` at once: (len(times), size); each field is evaluated
        once on (points x times) (``FieldAtPoints.block``), so the rows equal ``__call__``'s bit
        for bit."""
        out = np.tile(self._static, (len(times), 1))
        for at, r, w in self._dynamic:
            values = w[:, None] * at.block(times)
            for k in range(len(times)):
                out[k] += np.bincount(r, values[:, k], minlength=self.size)
        return out


@dataclass(frozen=True, eq=False)
class ReducedSystem:
    """dT_F/dt = A T_F + b(t) on the free nodes, and the map back to every node."""

    A: sp.csr_matrix
    free: np.ndarray
    algebraic: np.ndarray
    G: sp.csr_matrix
    H: sp.csr_matrix
    K: sp.csr_matrix
    data: DataVector
    source: object  # callable t -> array over free nodes, or None

    def forcing(self, t: float) -> np.ndarray:
        b = self.K @ self.data(t) if self.K.nnz else np.zeros(len(self.free))
        if self.source is not None:
            b = b + self.source(t)
        return b

    @cached_property
    def _forced_rows(self) -> tuple[np.ndarray, sp.csr_matrix]:
        """(rows, K[rows]): the rows of K with entries (the band near data walls)."""
        rows = np.flatnonzero(np.diff(self.K.indptr))
        return rows, sp.csr_matrix(self.K[rows])

    def forcing_block(self, times: np.ndarray) -> np.ndarray:
        """b(t) for every time of ``times``: (len(times), n_free), C-ordered, row k = b(times[k])
        (``DataVector.block``). K is applied to its rows with entries only and the product
        scattered into the rows, so no dense (n_free, len(times)) array is built or transposed;
        each row's sum runs over the same entries in the same order as ``forcing``'s."""
        b = np.zeros((len(times), len(self.free)))
        if self.K.nnz:
            rows, K = self._forced_rows
            b[:, rows] = (K @ self.data.block(times).T).T
        if self.source is not None:
            b += self.source.block(times)
        return b

    @property
    def forcing_time_dependent(self) -> bool:
        src_dyn = self.source is not None and getattr(self.source, "time_dependent", True)
        return (self.K.nnz > 0 and self.data.time_dependent) or src_dyn

    def full_field(self, T_free: np.ndarray, t: float, size: int) -> np.ndarray:
        """Values on the first ``size`` nodes (the real particles; ghosts dropped) at time t."""
        full = np.empty(len(self.free) + len(self.algebraic))
        full[self.free] = T_free
        full[self.algebraic] = self.G @ T_free + self.H @ self.data(t)
        return full[:size]


def reduce_system(n_ext: int, free: np.ndarray, relations: dict[int, Affine],
                  L: sp.csr_matrix, source=None) -> ReducedSystem:
    """Fold the algebraic ``relations`` into the operator ``L`` (rows: free nodes, cols: n_ext).

    Every node index in [0, n_ext) must be either free or have a relation.
    """
    algebraic = np.array(sorted(relations), dtype=int)
    is_free = np.zeros(n_ext, dtype=bool)
    is_free[free] = True
    if len(free) + len(algebraic) != n_ext or is_free[algebraic].any():
        raise ValueError("every node must be free or algebraic, not both")
    del is_free
    pos_f = -np.ones(n_ext, dtype=int)
    pos_f[free] = np.arange(len(free))
    pos_b = -np.ones(n_ext, dtype=int)
    pos_b[algebraic] = np.arange(len(algebraic))
    nb, nf = len(algebraic), len(free)
    rows_f, cols_f, vals_f, rows_b, cols_b, vals_b, terms = [], [], [], [], [], [], []
    for r, node in enumerate(algebraic):
        rel = relations[node]
        for j, c in rel.coeffs.items():
            if pos_f[j] >= 0:
                rows_f.append(r); cols_f.append(pos_f[j]); vals_f.append(c)
            else:
                rows_b.append(r); cols_b.append(pos_b[j]); vals_b.append(c)
        terms += [(r, w, f, point) for w, f, point in rel.data]
    P_bf = sp.csr_matrix((vals_f, (rows_f, cols_f)), shape=(nb, nf))
    P_bb = sp.csr_matrix((vals_b, (rows_b, cols_b)), shape=(nb, nb))
    H = neumann_series(P_bb)
    G = sp.csr_matrix(H @ P_bf)
    L = sp.csr_matrix(L)
    L_ff = L[:, free]
    L_fb = L[:, algebraic]
    A = sp.csr_matrix(L_ff + L_fb @ G)
    A.sum_duplicates()
    A.sort_indices()
    K = sp.csr_matrix(L_fb @ H)
    return ReducedSystem(A, free, algebraic, G, H, K, DataVector(nb, terms), source)


def neumann_series(P_bb: sp.csr_matrix, max_depth: int = 64) -> sp.csr_matrix:
    """(I - P_bb)^-1 = I + P + P^2 + ... , finite because relations form a DAG (P nilpotent)."""
    nb = P_bb.shape[0]
    total = sp.identity(nb, format="csr")
    term = total
    for _ in range(max_depth):
        term = sp.csr_matrix(P_bb @ term)
        term.eliminate_zeros()
        if term.nnz == 0:
            return total
        total = total + term
    raise ValueError("algebraic node relations are cyclic (a closure references itself)")
