"""Tests of references.fvm with an interface x = a (harmonic face k; contact by the series face
conductance k_eff/dx = 1/(dx/(2k1) + 1/h_c + dx/(2k2)); see the module doc of references.fvm).

Measured (default CN step, C = 0.05; L2 over the cell centres, ``studies.norms.error_norms``):

    composite-1d  n = 11, 21, 41, 81, 161   L2 5.32e-3 1.32e-3 3.28e-4 8.19e-5 2.05e-5
                  pairwise orders 2.015 2.004 2.001 2.000 (run 1.1, 1.2, 2.5, 8.5, 21 s)
    contact-1d    n = 21, 41, 81, 161        L2 7.01e-4 1.75e-4 4.38e-5 1.10e-5
                  pairwise orders 2.000 2.000 2.000 (run 0.4, 0.9, 1.7, 4.6 s)

Interface values (``interpolate`` at x = a for the left limit, ``interpolate_right`` for the
right one) on contact-1d at n = 21...161: 5.8e-4 ... 9.0e-6 (left) and 5.2e-4 ... 8.2e-6
(right), order 2.00. composite-2d has no exact solution; its y-uniform variant (initial field
and exact solution of composite-1d) reproduces the 1D cell values row by row (tested) and so
has the same orders (measured 2.016, 2.004 at n = 11, 21, 41 with C = 0.25).

Tolerances: orders 2 +- 0.15 (issue requirement); interface-value orders >= 1.85 (as the
point-reconstruction test of tests/test_fvm.py); exactness of linear states 1e-12 (rounding
of O(1) data after up to 40 LU solves); 2D-vs-1D and y-antisymmetry 1e-12 (the same operations
in a different order).
"""
from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest
from fipy import CellVariable

from sphfdm.references import fvm
from sphfdm import registry
from sphfdm.core.lattice import Lattice
from sphfdm.core.problem import Field, Interface, Material, Problem, ProblemError
from sphfdm.references.cases.interface import composite_1d, composite_2d, composite_solution, contact_1d
from sphfdm.studies.norms import error_norms, problem_norms
from sphfdm.studies.orders import pairwise_orders
from interface_fields import PiecewiseLinear

LEVELS = {"composite-1d": (11, 21, 41), "contact-1d": (21, 41, 81)}
BUILDERS = {"composite-1d": composite_1d, "contact-1d": contact_1d}


@lru_cache(maxsize=None)
def problem(name: str) -> Problem:
    return BUILDERS[name]()


@lru_cache(maxsize=None)
def solve(name: str, n: int):
    return registry.solve(problem(name), n, "fvm")


@pytest.mark.parametrize("scheme", ["cn", "be"])
@pytest.mark.parametrize("dim, C, top", [(1, 0.0, False), (2, 0.35, False), (2, 0.35, True)])
@pytest.mark.parametrize("h_c", [None, 2.5])
def test_piecewise_linear_steady_states_are_exact(h_c, dim, C, top, scheme):
    """A run started from the exact piecewise-linear steady state stays on it, and both
    reconstructions (left and right limits) are exact at the lattice nodes, x = a included
    (2D: Neumann y-edges, or a Dirichlet top edge, whose datum at x = a is the left value)."""
    pl = PiecewiseLinear(h_c=h_c, C=C)
    p = pl.problem(dim, top)
    n = 11 if dim == 1 else 6
    sol = registry.solve(p, n, "fvm", scheme=scheme, dt_factor=1.0)
    norms = problem_norms(p, sol)
    assert norms["linf"] < 1e-12 and norms["interface_linf"] < 1e-12, norms
    np.testing.assert_array_equal(sol.interface.T_right, sol.values)
    nodes = Lattice.for_problem(p, n).nodes
    y = nodes[:, 1] if dim == 2 else np.zeros(len(nodes))
    np.testing.assert_allclose(sol.interpolant(nodes), pl(nodes[:, 0], y), rtol=0, atol=1e-12)
    np.testing.assert_allclose(sol.interpolant_right(nodes), pl.right_limit(nodes[:, 0], y),
                               rtol=0, atol=1e-12)
    on = np.isclose(nodes[:, 0], pl.a)
    assert on.sum() == (1 if dim == 1 else n)
    jump = sol.interpolant_right(nodes[on]) - sol.interpolant(nodes[on])
    np.testing.assert_allclose(jump, pl.jump, rtol=0, atol=1e-12)


def test_contact_face_coefficient_is_the_series_conductance():
    p = problem("contact-1d")
    iface = fvm.InterfaceCells.for_problem(p, 21)
    dx = 0.05
    assert iface.column == 8
    assert iface.k_eff == pytest.approx(dx / (dx / 2 + 1 / 2.0 + dx / 2), rel=1e-14)
    perfect = fvm.InterfaceCells.for_problem(problem("composite-1d"), 21)
    assert perfect.k_eff == pytest.approx(2 * 1.0 * 10.0 / 11.0, rel=1e-14)  # the harmonic mean
    mesh, _ = fvm.make_mesh(problem("composite-1d"), 21)
    x = np.asarray(mesh.cellCenters.value)[0]
    k = CellVariable(mesh=mesh, value=fvm.cell_materials(problem("composite-1d"), x)[0])
    face = fvm.face_conductivity(mesh, k, perfect)
    assert np.asarray(face.value)[perfect.faces(mesh)] == pytest.approx(perfect.k_eff, rel=1e-14)


@pytest.mark.parametrize("name", ["composite-1d", "contact-1d"])
def test_l2_order_is_two(name):
    sols = [solve(name, n) for n in LEVELS[name]]
    errors = [error_norms(s, problem(name).exact, problem(name).exact_right)["l2"] for s in sols]
    orders = pairwise_orders([s.dx for s in sols], errors)
    assert np.all(np.abs(orders - 2.0) <= 0.15), f"{name}: L2 orders {orders} (errors {errors})"


@pytest.mark.parametrize("name", ["composite-1d", "contact-1d"])
def test_interface_limits_are_second_order(name):
    p = problem(name)
    right_exact = p.exact_right or p.exact
    a = np.array([[p.interface.x]])
    zero = np.zeros(1)
    left_err, right_err, dxs = [], [], []
    for n in LEVELS[name]:
        sol = solve(name, n)
        left_err.append(abs(sol.interpolant(a)[0] - p.exact(a[:, 0], zero, p.t_end)[0]))
        right_err.append(abs(sol.interpolant_right(a)[0] - right_exact(a[:, 0], zero, p.t_end)[0]))
        dxs.append(sol.dx)
    for label, errors in (("left", left_err), ("right", right_err)):
        orders = pairwise_orders(dxs, errors)
        assert np.all(orders >= 1.85), f"{name} {label} limit: orders {orders} (errors {errors})"


def test_contact_limits_differ_by_the_jump():
    p, sol = problem("contact-1d"), solve("contact-1d", 41)
    a = np.array([[p.interface.x]])
    jump = sol.interpolant(a)[0] - sol.interpolant_right(a)[0]
    exact_jump = p.exact(a[:, 0], np.zeros(1), p.t_end)[0] - p.exact_right(a[:, 0], np.zeros(1), p.t_end)[0]
    assert jump > 0.1 and jump == pytest.approx(exact_jump, rel=1e-3)
    # off the interface both reconstructions agree
    pts = np.array([[0.1], [0.39], [0.41], [0.9]])
    np.testing.assert_array_equal(sol.interpolant(pts), sol.interpolant_right(pts))


@pytest.mark.parametrize("name", ["composite-1d", "contact-1d"])
def test_problem_norms_report_the_interface_band(name):
    p, n = problem(name), LEVELS[name][1]
    sol = solve(name, n)
    norms = problem_norms(p, sol)
    band = sol.interface.band
    dx = sol.dx
    np.testing.assert_array_equal(band, np.abs(sol.x - p.interface.x) < 2.4 * dx - 1e-9 * dx)
    assert band.sum() == 4  # centres at a -+ dx/2, a -+ 3dx/2
    assert np.all(sol.band[band])
    err = np.abs(sol.values - p.exact(sol.x, sol.y, sol.t))
    right = np.abs(sol.values - (p.exact_right or p.exact)(sol.x, sol.y, sol.t))
    assert norms["interface_linf"] == pytest.approx(np.max(np.maximum(err, right)[band]), rel=1e-14)
    assert 0 < norms["interface_linf"] <= norms["linf"]


def _uniform_composite_2d() -> Problem:
    sol = composite_solution()
    return replace(composite_2d(), name="composite-2d-uniform", exact=sol,
                   initial=Field.function(lambda x, y, t: sol(x, y, 0.0), "composite-1d@t=0", False))


def test_y_uniform_composite_2d_reproduces_the_1d_cells():
    n = 21
    sol2 = registry.solve(_uniform_composite_2d(), n, "fvm")
    sol1 = solve("composite-1d", n)
    rows = sol2.values.reshape(n - 1, n - 1)
    np.testing.assert_allclose(rows, np.broadcast_to(sol1.values, rows.shape), rtol=0, atol=1e-12)
    assert np.sum(sol2.interface.band) == 4 * (n - 1)


def test_composite_2d_runs_and_keeps_the_y_antisymmetry():
    """T_s(x) + X1(x) cos(pi y): the deviation from the (exactly represented) steady state is
    antisymmetric about y = 1/2, and the scheme preserves it; the interface limits coincide."""
    p, n = composite_2d(), 11
    sol = registry.solve(p, n, "fvm", dt_factor=0.25)
    steady = composite_solution().steady(sol.x)
    dev = (sol.values - steady).reshape(n - 1, n - 1)
    assert np.max(np.abs(dev)) > 1e-3
    np.testing.assert_allclose(dev + dev[::-1], 0.0, rtol=0, atol=1e-12)
    norms = problem_norms(p, sol)
    assert norms["linf"] is None and "interface_linf" not in norms
    on = Lattice.for_problem(p, n).nodes
    on = on[np.isclose(on[:, 0], 0.5)]
    np.testing.assert_allclose(sol.interpolant(on), sol.interpolant_right(on),
                               rtol=0, atol=1e-14)


def test_interface_off_a_face_or_too_close_to_a_wall_is_a_clear_error():
    with pytest.raises(ProblemError, match=r"interface x = 0\.4 is not on a lattice node"):
        registry.solve(problem("contact-1d"), 12, "fvm")
    near = replace(problem("contact-1d"), interface=Interface(0.05, Material(1.0, 1.0), 2.0))
    with pytest.raises(ProblemError, match="from a wall"):
        registry.solve(near, 21, "fvm")
