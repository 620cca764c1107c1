"""fvm (FiPy) on the triangle mesh of a curved domain: the mesh it is given, and its measured
(non-)convergence, the reason ``fvm`` refuses curved domains (``references.methods``)."""
from __future__ import annotations

import numpy as np
from curved_problems import disk_dirichlet, fitted_order, hole_neumann, linf
from sphfdm.references.fvm import make_mesh, solve_fvm
from sphfdm.references.mesh import triangulate


def test_fipy_mesh_is_the_triangle_mesh_with_named_wall_faces():
    """One FiPy cell per triangle, cell volumes summing to the mesh's polygon (1e-12 m^2), and
    the wall faces of each segment exactly the mesh's boundary edges on it."""
    problem = hole_neumann()
    mesh, dx = make_mesh(problem, 17)
    tri = triangulate(problem.domain, dx)
    assert mesh.numberOfCells == len(tri.triangles)
    p = tri.vertices[tri.triangles]
    u, w = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    area = 0.5 * np.abs(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]).sum()
    assert abs(np.sum(mesh.cellVolumes) - area) < 1e-12
    exterior = np.asarray(mesh.exteriorFaces.value)
    tagged = np.zeros(len(exterior), dtype=bool)
    for name in problem.domain.names:
        faces = mesh.wall_faces[name]
        assert faces.sum() == len(tri.segment_edges(name)) and not (tagged & faces).any()
        tagged |= faces
    assert np.array_equal(tagged, exterior)


def test_fvm_does_not_converge_on_the_curved_mesh():
    """The measured finding: FiPy's two-point flux between cell centroids, without a
    non-orthogonality correction, is inconsistent on the triangle mesh, and the L-inf error
    at the cell centroids hardly falls: 1.97e-2, 1.55e-2, 1.19e-2 K on the disk (Dirichlet) at
    n = 9, 17, 33, a least-squares order of 0.36. The test holds the order below 1 (a working
    reference would give ~2), so that a fix shows here and ``fvm``'s refusal can be lifted."""
    problem = disk_dirichlet()
    levels = (9, 17, 33)
    errors = [linf(solve_fvm(problem, n), problem) for n in levels]
    assert fitted_order(levels, errors) < 1.0, errors
