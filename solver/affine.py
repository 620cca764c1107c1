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
from ..core.separable import SeparatedField, TimeFactor, combine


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

    Terms of fields constant in time are summed once at construction. ``modes`` gives the same
    data as products of space and time (``core.separable``), for the forcing of many step times.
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
                self._dynamic.append((f, points, r, w))
            else:
                self._static += np.bincount(r, w * f.at(points, 0.0), minlength=size)

    @property
    def time_dependent(self) -> bool:
        return bool(self._dynamic)

    @cached_property
    def _at_points(self) -> list[tuple[FieldAtPoints, np.ndarray, np.ndarray]]:
        return [(FieldAtPoints(f, points), r, w) for f, points, r, w in self._dynamic]

    def __call__(self, t: float) -> np.ndarray:
        out = self._static.copy()
        for at, r, w in self._at_points:
            out += np.bincount(r, w * at(t), minlength=self.size)
        return out

    def modes(self) -> tuple[list[tuple[TimeFactor | None, np.ndarray]], list[tuple[SeparatedField, np.ndarray]]]:
        """d(t) = sum_k c_k(t) v_k + the remainders: ([(c_k or None for 1, v_k (size,))], the static
        data one mode with c = 1; [(a field's remainder, its rows)]) (``core.separable``)."""
        modes: list[tuple[TimeFactor | None, np.ndarray]] = [(None, self._static)]
        rests = []
        for f, points, r, w in self._dynamic:
            separated = SeparatedField(f, points, w)
            modes += [(factor, np.bincount(r, space, minlength=self.size)) for factor, space in separated.modes]
            if separated.has_rest:
                rests.append((separated, r))
        return modes, rests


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
    source: SeparatedField | None  # q / rho_c over the free nodes (``sph.particle_source``)

    def forcing(self, t: float) -> np.ndarray:
        """b(t) over the free nodes (K/s): ``forcing_block``'s row of the one time, to the bit."""
        return self._forcing_rows(np.array([float(t)]))[0]

    @cached_property
    def _forced_rows(self) -> tuple[np.ndarray, list[tuple[TimeFactor | None, np.ndarray]], list, sp.csr_matrix]:
        """(rows, [(c_k, K[rows] v_k)], the data's remainders, K[rows]): the rows of K with entries
        (the band near data walls), the data's modes through them, and the terms that do not
        separate (``DataVector.modes``)."""
        rows = np.flatnonzero(np.diff(self.K.indptr))
        K = sp.csr_matrix(self.K[rows])
        modes, rests = self.data.modes()
        return rows, [(factor, K @ v) for factor, v in modes], rests, K

    def forcing_block(self, times: np.ndarray) -> np.ndarray:
        """b(t) for every time of ``times``: (len(times), n_free), C-ordered, row k = b(times[k]).
        The data enter as their modes through K's rows with entries, each a product of a time
        factor and a vector over those rows (``core.separable``); the terms that do not separate
        are evaluated at points x times and multiplied by K. Every row's operations are the same
        whatever the number of times, so ``forcing`` of one time gives its row to the bit."""
        return self._forcing_rows(np.asarray(times, dtype=float))

    def _forcing_rows(self, times: np.ndarray) -> np.ndarray:
        """``forcing_block``'s rows for the float array ``times``."""
        b = np.zeros((len(times), len(self.free)))
        if self.K.nnz:
            rows, modes, rests, K = self._forced_rows
            part = combine(modes, times)
            if rests:
                d = np.zeros((len(times), self.data.size))
                for separated, r in rests:
                    values = separated.rest_rows(times)
                    for k in range(len(times)):
                        d[k] += np.bincount(r, values[k], minlength=self.data.size)
                part += (K @ d.T).T
            b[:, rows] = part
        if self.source is not None:
            b += self.source.rows(times)
        return b

    @property
    def forcing_time_dependent(self) -> bool:
        src_dyn = self.source is not None and self.source.time_dependent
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
