"""fem-p1 and fem-p2 on the 3D box (hexahedra: trilinear Q1, triquadratic Q2): orders at the nodes
on exact product solutions, the faces by name, nodes, volumes, band and the interpolant.

Orders are L-inf at the nodes between successive levels, with the default scheme and dt rule
(CN; Richardson-extrapolated CN for P2), on the problems of ``box3d_problems``. Bounds from the
issue: P1 >= 1.9, P2 >= 2.7. Measured (n = 5, 9, 17): P1 2.02, 1.95 (sine cube), 2.08, 2.00
(mixed box), 2.04, 2.00 (mixed box with a source); P2 4.96 (sine cube, n = 5, 9; the Q2 node
values are superconvergent), 3.83, 3.55 (mixed box), 3.82 (source, n = 5, 9).
"""
from __future__ import annotations

import numpy as np
import pytest

from box3d_problems import linf_at_nodes, mixed_box, orders, sine_cube
from sphfdm.core.band import band_mask
from sphfdm.core.lattice import Lattice
from sphfdm.core.problem import Dirichlet, Field, Material, Neumann, Problem
from sphfdm.core.registry import get_method
from sphfdm.references.fem import l2_error_quadrature

PROBLEMS = {"sine-cube": sine_cube, "mixed-box": mixed_box, "mixed-box-source": lambda: mixed_box(source=True)}
ORDER_BOUND = {"fem-p1": 1.9, "fem-p2": 2.7}
LEVELS = {("fem-p1", "sine-cube"): (5, 9, 17), ("fem-p1", "mixed-box"): (5, 9, 17),
          ("fem-p1", "mixed-box-source"): (5, 9, 17), ("fem-p2", "sine-cube"): (5, 9),
          ("fem-p2", "mixed-box"): (5, 9, 17), ("fem-p2", "mixed-box-source"): (5, 9)}
"""P2 at n = 17 on the cube has 35937 dofs (about 20 s): the cube and the source case stop at 9."""


@pytest.mark.parametrize("method, case", sorted(LEVELS))
def test_fem_3d_orders_at_the_nodes(method, case):
    problem = PROBLEMS[case]()
    levels = LEVELS[method, case]
    errors = [linf_at_nodes(get_method(method).solve(problem, n), problem) for n in levels]
    assert min(orders(errors, levels)) >= ORDER_BOUND[method], (errors, orders(errors, levels))


@pytest.mark.parametrize("order", [1, 2])
def test_fem_3d_nodes_volumes_band(order):
    problem = sine_cube()
    n = 9
    s = get_method(f"fem-p{order}").solve(problem, n)
    dx = 1.0 / (n - 1)
    assert s.dim == 3 and s.dx == dx
    lattice = Lattice.for_problem(problem, n if order == 1 else 2 * n - 1)  # P2: the nodes of dx/2
    assert np.allclose(np.array(sorted(map(tuple, s.nodes))), np.array(sorted(map(tuple, lattice.nodes))), atol=1e-12)
    assert len(s.nodes) == s.dofs == lattice.size
    assert np.all(s.volumes > 0)
    assert abs(s.volumes.sum() - np.prod(problem.extent)) < 1e-12  # lumped weights sum to the volume
    assert np.array_equal(s.band, band_mask(s.nodes, problem.extent, dx))  # within 2h = 2.4 dx of a wall
    # outside the band: the nodes at >= 2.4 dx from every wall, indices 3..5 of 0..8 (P1), 5..11 of 0..16 (P2)
    assert len(s.band) - s.band.sum() == {1: 3 ** 3, 2: 7 ** 3}[order]


def test_fem_3d_faces_by_name():
    """Each face's datum lands on its own plane: T = 7 on front (z = 0), insulated elsewhere, from
    T0 = 0. The front nodes hold 7 exactly and the field is the 1D FEM solution along z (the
    tensor-product system keeps fields constant in x and y), to 1e-12 (rounding of two LU solves;
    the 1D dt factor is scaled by L_3D / L_1D so that both take the same steps of the same dt)."""
    insulated = Neumann(Field.constant(0.0))
    faces = {f: insulated for f in ("left", "right", "bottom", "top", "back")}
    hot = Dirichlet(Field.constant(7.0))
    problem = Problem("front-hot", (1.0, 0.5, 0.75), Material(1.0, 1.0), {**faces, "front": hot},
                      Field.constant(0.0), 0.01)
    line = Problem("front-hot-1d", (0.75,), Material(1.0, 1.0), {"left": hot, "right": insulated},
                   Field.constant(0.0), 0.01)
    s = get_method("fem-p1").solve(problem, 9)
    s1 = get_method("fem-p1").solve(line, 9, {"dt_factor": 0.05 / 0.75})
    assert s.steps == s1.steps and s.dt == s1.dt
    assert np.all(s.values[np.abs(s.z) < 1e-12] == 7.0)
    profile = np.interp(s.z, s1.x, s1.values)  # s.z are nodes of the 1D mesh
    assert np.max(np.abs(s.values - profile)) < 1e-12


def test_fem_3d_interpolant():
    """The FemField reproduces the node values and converges between them: P2 at generic points
    on the mixed box, measured max error 1.67e-4 (n = 5) and 2.04e-5 (n = 9), order 3.03; L2
    (quadrature) 4.43e-5 and 5.53e-6, order 3.00. Bounds: order >= 2.7 for both."""
    problem = mixed_box()
    points = np.random.default_rng(0).uniform(0, 1, (3000, 3)) * np.array(problem.extent)
    exact = problem.exact(points[:, 0], points[:, 1], problem.t_end, z=points[:, 2])
    linf, l2 = [], []
    for n in (5, 9):
        s = get_method("fem-p2").solve(problem, n)
        assert np.max(np.abs(s.interpolant(s.nodes) - s.values)) < 1e-12
        linf.append(np.max(np.abs(s.interpolant(points) - exact)))
        l2.append(l2_error_quadrature(s, problem.exact))
    assert min(orders(linf, (5, 9)) + orders(l2, (5, 9))) >= 2.7, (linf, l2)
