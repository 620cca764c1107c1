"""FiPy's right-hand side as a probed affine map (references/fvm_rhs.py): the map read from a
known affine b is that b, and a b the probes cannot describe (not affine, a face datum acting
beyond its cell, data off the walls) is refused, so that FiPy assembles b every step."""
import numpy as np
import pytest
import scipy.sparse as sp
from fipy import CellVariable, FaceVariable, Grid2D

from sphfdm.references.fvm_rhs import WallFaces, probe_colours, probe_count, probe_rhs

SHAPE = (6, 5)


@pytest.fixture
def grid():
    mesh = Grid2D(nx=SHAPE[0], ny=SHAPE[1], dx=0.2, dy=0.2)
    A = sp.diags([-1.0, 4.0, -1.0], [-1, 0, 1], shape=(mesh.numberOfCells,) * 2).tocsr()
    walls = WallFaces.of(mesh)
    source = CellVariable(mesh=mesh, value=0.3)
    value = FaceVariable(mesh=mesh, value=0.0)
    value.setValue(np.where(np.asarray(mesh.exteriorFaces), 0.7, 0.0))
    grad = FaceVariable(mesh=mesh, rank=1, value=0.0)
    grad.setValue(np.asarray(mesh.faceNormals) * np.asarray(mesh.exteriorFaces) * 0.2)
    return mesh, A, walls, source, value, grad


def _wall_term(mesh, walls, face_values):
    """Each wall face's value into its cell, weighted by the face index (a known D)."""
    b = np.zeros(mesh.numberOfCells)
    np.add.at(b, walls.cell, (1.0 + walls.faces) * face_values[walls.faces])
    return b


def test_the_map_of_an_affine_rhs_is_that_rhs(grid):
    mesh, A, walls, source, value, grad = grid
    normals = np.asarray(mesh.faceNormals)

    def rhs_at(old):
        return (A @ old + 2.0 * np.asarray(source.value) + _wall_term(mesh, walls, np.asarray(value.value))
                + _wall_term(mesh, walls, np.sum(np.asarray(grad.value) * normals, axis=0)) + 1.5)

    old = np.linspace(0.0, 1.0, mesh.numberOfCells)
    affine = probe_rhs(rhs_at, old, A, probe_colours(SHAPE), (source, value, grad), walls)
    assert affine is not None
    assert np.allclose(affine(old), rhs_at(old), rtol=1e-14, atol=0)
    assert abs(affine.R - A).max() == 0 and np.all(affine.c == 1.5)
    assert float(source.value[0]) == 0.3  # the variables are restored
    assert probe_count(2, (source, value, grad)) == 2 + 5 + 1 + 2 + 2


@pytest.mark.parametrize("defect", ["quadratic source", "face beyond its cell", "data off the walls",
                                    "tangential gradient"])
def test_a_rhs_the_probes_cannot_describe_is_refused(grid, defect):
    mesh, A, walls, source, value, grad = grid
    g = np.asarray(grad.value)
    neighbour = np.roll(walls.cell, 1)

    def rhs_at(old):
        s = np.asarray(source.value)
        b = A @ old + (s ** 2 if defect == "quadratic source" else s)
        v = np.asarray(value.value)
        b = b + _wall_term(mesh, walls, v)
        if defect == "face beyond its cell":
            np.add.at(b, neighbour, 0.1 * v[walls.faces])
        gv = np.asarray(grad.value)
        normal = gv[1] if defect == "tangential gradient" else np.sum(gv * np.asarray(mesh.faceNormals), axis=0)
        return b + _wall_term(mesh, walls, normal)

    if defect == "data off the walls":
        value.setValue(0.7)
    affine = probe_rhs(rhs_at, np.zeros(mesh.numberOfCells), A, probe_colours(SHAPE), (source, value, grad), walls)
    assert affine is None
    assert np.array_equal(np.asarray(grad.value), g)
