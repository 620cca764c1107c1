"""FiPy's right-hand side of a linear step as an affine map, read from FiPy by probing.

A linear theta-step's b is affine in T.old and in the data FiPy variables that a step re-sets
(Dirichlet values, Neumann gradients, Robin h T_inf on the wall faces, the source):

    b = R T.old + sum_v D_v v + c.

FiPy would assemble b from all its terms every step (most of a step's time when the data vary:
50 of 60 ms per step on mms-interface-2d at n = 65). ``probe_rhs`` reads R, each D_v and c from
FiPy's own assembly instead, a column class at a time:

* R: the indicator of each class of a distance-2 colouring of the grid's cells
  (``probe_colours``), restricted to the sparsity pattern of FiPy's matrix L;
* the D of a face variable, which the data set on wall (exterior) faces only: the wall faces
  normal to one axis at a time (no two share a cell), each face giving the column of its cell;
  a vector (rank-1) variable in the normal component (e_a on faces normal to axis a);
* the D of a cell variable (the source): all cells at once, as a diagonal;
* c: b with T.old and the probed variables zero.

The map is then checked against FiPy's b for random T.old and random values of every probed
variable (all components on the wall faces; 1e-12 relative). Where it misses (a tangential
component that counts, a source that acts beyond its cell, a term that is not affine) or a face
variable is nonzero off the walls, ``probe_rhs`` returns None and b is assembled every step.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from fipy import FaceVariable

CHECK_RTOL = 1e-12
"""|b_map - b_FiPy| / |b_FiPy| the probed map must meet on random T.old and data."""


def probe_colours(shape: tuple[int, ...]) -> np.ndarray:
    """Distance-2 colouring of the cells of a (nx,), (nx, ny) or (nx, ny, nz) grid (FiPy order,
    x fastest): (i + 2 j + 3 k) mod (2 d + 1), so that no two cells of one colour share a
    neighbour of the 3- / 5- / 7-point stencil (the offsets within one stencil, +-e_a, +-2 e_a,
    +-e_a +- e_b, give i + 2 j + 3 k in +-{1, ..., 6}, never 0 mod 2 d + 1)."""
    index = np.unravel_index(np.arange(int(np.prod(shape))), shape, order="F")
    return sum((axis + 1) * i for axis, i in enumerate(index)) % (2 * len(shape) + 1)


@dataclass(frozen=True)
class WallFaces:
    """A grid's exterior faces: their indices, the axis each is normal to, and its one cell."""

    faces: np.ndarray
    axis: np.ndarray
    cell: np.ndarray

    @classmethod
    def of(cls, mesh) -> "WallFaces":
        faces = np.flatnonzero(np.asarray(mesh.exteriorFaces))
        axis = np.argmax(np.abs(np.asarray(mesh.faceNormals)[:, faces]), axis=0)
        cell = np.max(np.asarray(np.ma.filled(mesh.faceCellIDs, -1), dtype=np.int64)[:, faces], axis=0)
        return cls(faces, axis, cell)


@dataclass(frozen=True)
class AffineRHS:
    """b = R T.old + sum_v D_v v + c (module doc): ``terms`` pairs each probed FiPy variable with
    its D (cells x entries of the variable, a vector variable's components one after another)."""

    R: sp.csr_matrix
    c: np.ndarray
    terms: tuple[tuple[object, sp.csr_matrix], ...] = ()

    def __call__(self, old: np.ndarray) -> np.ndarray:
        b = self.R @ old + self.c
        for variable, D in self.terms:
            b += D @ np.ravel(np.asarray(variable.value, dtype=float))
        return b


def probe_count(dim: int, variables: Sequence = ()) -> int:
    """FiPy assemblies ``probe_rhs`` makes on a grid of dimension ``dim``: c, one per cell colour
    (2 d + 1), one per axis for each face variable and one for each cell variable, the check."""
    return 2 + (2 * dim + 1) + sum(dim if _is_face_variable(v) else 1 for v in variables)


def _is_face_variable(variable) -> bool:
    return isinstance(variable, FaceVariable)


def probe_rhs(rhs_at: Callable[[np.ndarray], np.ndarray], old: np.ndarray, L: sp.spmatrix,
              cell_colours: np.ndarray, variables: Sequence = (), walls: WallFaces | None = None) -> AffineRHS | None:
    """The affine map of FiPy's b (module doc), or None where it misses FiPy's b on the check.

    ``rhs_at(T_old)``: FiPy's b with T = T.old = T_old and the variables' current values;
    ``old``: T.old now; ``L``: FiPy's matrix (its pattern bounds the columns of R);
    ``variables``: the FiPy variables b is probed in (set here, restored after); ``walls``: the
    grid's wall faces, where face variables hold their data."""
    saved = [np.array(v.value, dtype=float) for v in variables]
    if any(_is_face_variable(v) and np.any(np.delete(value, walls.faces, axis=-1)) for v, value in zip(variables, saved)):
        return None
    try:
        for v in variables:
            v.setValue(np.zeros_like(np.asarray(v.value, dtype=float)))
        zero = np.zeros_like(old)
        c = rhs_at(zero)
        pattern = L.tocoo()
        probes = np.column_stack([rhs_at((cell_colours == k).astype(float)) - c for k in range(cell_colours.max() + 1)])
        R = sp.csr_matrix((probes[pattern.row, cell_colours[pattern.col]], (pattern.row, pattern.col)), shape=L.shape)
        terms = []
        for v, value in zip(variables, saved):
            def response(values, v=v):
                v.setValue(values)
                b = rhs_at(zero) - c
                v.setValue(np.zeros_like(values))
                return b
            D = _face_map(response, value.shape, walls, len(c)) if _is_face_variable(v) else \
                sp.diags(response(np.ones(value.shape))).tocsr()
            terms.append((v, D))
        affine = AffineRHS(R, c, tuple(terms))
        rng = np.random.default_rng(0)
        test = rng.uniform(0.5, 1.5, len(old)) * (1.0 + np.abs(old).max())
        for v, value in zip(variables, saved):
            random = rng.uniform(0.5, 1.5, value.shape) * (1.0 + np.abs(value).max())
            if _is_face_variable(v):
                random = _on_walls(random, walls)
            v.setValue(random)
        b = rhs_at(test)
        ok = np.linalg.norm(affine(test) - b) <= CHECK_RTOL * np.linalg.norm(b)
    finally:
        for v, value in zip(variables, saved):
            v.setValue(value)
    return affine if ok else None


def _on_walls(values: np.ndarray, walls: WallFaces) -> np.ndarray:
    """``values`` (a face variable's, (F,) or (d, F)) kept on the wall faces, zero elsewhere."""
    out = np.zeros_like(values)
    out[..., walls.faces] = values[..., walls.faces]
    return out


def _face_map(response: Callable[[np.ndarray], np.ndarray], shape: tuple[int, ...], walls: WallFaces,
              n_cells: int) -> sp.csr_matrix:
    """The matrix (cells x entries of a face variable of ``shape``, (F,) or (d, F) with the
    components one after another) from one response per axis a: 1 (a vector: e_a) on the wall
    faces normal to a, each face's response read at its cell."""
    n_faces = shape[-1]
    rows, cols, vals = [], [], []
    for a in np.unique(walls.axis):
        chosen = walls.axis == a
        faces, cells = walls.faces[chosen], walls.cell[chosen]
        values = np.zeros(shape)
        column = faces if len(shape) == 1 else a * n_faces + faces
        values.reshape(-1)[column] = 1.0
        b = response(values)
        rows.append(cells)
        cols.append(column)
        vals.append(b[cells])
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(n_cells, int(np.prod(shape))))
