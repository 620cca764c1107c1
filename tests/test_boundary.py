"""Closures (Eq. 7-8) are exact for quadratic fields, in 1D and along 2D edges and corners."""
import numpy as np
import pytest
import scipy.sparse as sp

from sphfdm.solver.affine import reduce_system
from sphfdm.solver.boundary import boundary_relations
from sphfdm.solver.ghosts import GhostValues, ghost_points
from sphfdm.core.lattice import INWARD, Lattice
from sphfdm.core.problem import Dirichlet, Field, Material, Neumann, Problem, Robin

K, H = 2.5, 4.0
NORMAL = {"left": (-1, 0), "right": (1, 0), "bottom": (0, -1), "top": (0, 1)}


def quadratic(x, y, t=0.0):
    return 0.3 + 0.7 * x - 1.1 * x ** 2 + 0.4 * y + 0.9 * y ** 2 - 0.5 * x * y


def grad(x, y):
    return 0.7 - 2.2 * x - 0.5 * y, 0.4 + 1.8 * y - 0.5 * x


def dn(edge, x, y, gradient=grad):
    gx, gy = gradient(x, y)
    nx, ny = NORMAL[edge]
    return nx * gx + ny * gy


def condition(kind, edge, field=quadratic, gradient=grad):
    """Data that make ``field`` (with ``gradient``) satisfy the condition exactly on ``edge``."""
    if kind == "dirichlet":
        return Dirichlet(Field.function(lambda x, y, t: field(x, y), "q"))
    if kind == "neumann":  # k dT/dn = q_in
        return Neumann(Field.function(lambda x, y, t: K * dn(edge, x, y, gradient), "q"))
    # -k dT/dn = h (T - T_inf)  =>  T_inf = T + k/h dT/dn
    return Robin(Field.constant(H),
                 Field.function(lambda x, y, t: field(x, y) + K / H * dn(edge, x, y, gradient), "q"))


def problem(kinds: dict, extent):
    return Problem("closure-test", extent, Material(K, 1.0),
                   {e: condition(k, e) for e, k in kinds.items()}, Field.constant(0.0), 1.0)


def boundary_values(prob, lat, order):
    rel = boundary_relations(prob, lat, order=order)
    free = np.array([i for i in range(lat.size) if i not in rel])
    system = reduce_system(lat.size, free, rel, sp.csr_matrix((len(free), lat.size)))
    x, y = lat.nodes[:, 0], (lat.nodes[:, 1] if lat.dim == 2 else 0 * lat.nodes[:, 0])
    T = quadratic(x, y)
    return system.full_field(T[free], 0.0, lat.size), T, np.array(sorted(rel))


@pytest.mark.parametrize("left", ["dirichlet", "neumann", "robin"])
@pytest.mark.parametrize("right", ["dirichlet", "neumann", "robin"])
def test_quadratic_closures_exact_in_1d(left, right):
    prob = problem({"left": left, "right": right}, (1.0,))
    lat = Lattice.for_problem(prob, 11)
    got, T, b = boundary_values(prob, lat, "quadratic")
    np.testing.assert_allclose(got[b], T[b], atol=1e-12)


@pytest.mark.parametrize("kinds", [
    {"left": "neumann", "right": "robin", "bottom": "neumann", "top": "robin"},
    {"left": "dirichlet", "right": "robin", "bottom": "neumann", "top": "robin"},
    {"left": "robin", "right": "neumann", "bottom": "robin", "top": "dirichlet"},
    {"left": "dirichlet", "right": "dirichlet", "bottom": "dirichlet", "top": "dirichlet"},
])
def test_quadratic_closures_exact_on_2d_edges_and_corners(kinds):
    prob = problem(kinds, (1.0, 0.5))
    lat = Lattice.for_problem(prob, 11)
    got, T, b = boundary_values(prob, lat, "quadratic")
    assert len(b) == 2 * (11 + 6) - 4  # every edge particle, corners included
    np.testing.assert_allclose(got[b], T[b], atol=1e-12)


def test_two_point_closures_are_only_first_order():
    """Exact for linear fields, not for quadratics (the sph baseline)."""
    prob = problem({"left": "neumann", "right": "robin"}, (1.0,))
    lat = Lattice.for_problem(prob, 11)
    got, T, b = boundary_values(prob, lat, "two-point")
    assert np.max(np.abs(got[b] - T[b])) > 1e-3


def test_ghost_values_reflect_linear_fields_exactly():
    """Mirror ghosts: Neumann/Robin reflections are exact for linear fields; Dirichlet odd."""
    def linear(x, y, t=0.0):
        return 0.2 + 0.6 * x - 0.3 * y

    def linear_grad(x, y):
        return 0.6 + 0 * x, -0.3 + 0 * y

    kinds = {"left": "neumann", "right": "robin", "bottom": "dirichlet", "top": "neumann"}
    prob = Problem("ghost-test", (1.0, 1.0), Material(K, 1.0),
                   {e: condition(k, e, linear, linear_grad) for e, k in kinds.items()}, Field.constant(0.0), 1.0)
    lat = Lattice.for_problem(prob, 11)
    pts = ghost_points(lat, 2.4 * lat.dx)
    values = GhostValues(prob, lat)
    T = linear(lat.nodes[:, 0], lat.nodes[:, 1])
    for p in pts:
        rel = values.value(p)
        assert rel.value(T, 0.0) == pytest.approx(linear(*p), abs=1e-12)
    # two layers of 11 per edge, and per corner the 3 points within 2.4 dx of it ((-2,-2) is not)
    assert len(pts) == 4 * 2 * 11 + 4 * 3


def test_inward_table_points_into_the_domain():
    assert INWARD == {"left": (0, 1), "right": (0, -1), "bottom": (1, 1), "top": (1, -1), "front": (2, 1), "back": (2, -1)}
