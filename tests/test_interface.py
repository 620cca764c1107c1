"""Discontinuous interface x = a (docs/method.md, claim C4): closures, sph-fdm order, SPH baselines.

Measured (explicit Euler, dt = 0.5 x stable step, n = 21, 41, 81, 161; error against
``problem.exact``, and for contact against ``problem.exact_right`` for the right-side value):

=================================  ===============================  ==========================
case, method, kappa                L-inf (n = 161), pairwise orders  interface band (|x-a| < 2h)
=================================  ===============================  ==========================
composite-1d, sph-fdm, 1.2         5.76e-5; 1.90 1.97 1.99          3.90e-5; 2.10 2.11 2.07
composite-1d, sph-fdm, 1.5         8.00e-5; 1.87 1.97 1.99          4.71e-5; 2.11 2.14 2.10
contact-1d,   sph-fdm, 1.2         1.31e-5; 2.38 2.25 2.14          = L-inf (max at x = a)
  (T^+ against exact_right)        1.30e-5; 2.30 2.21 2.13
contact-1d,   sph-fdm, 1.5         1.26e-5; 2.61 2.42 1.68          = L-inf
  same with Crank-Nicolson         4.29e-5; 1.63 1.83 1.92          4.27e-5; 1.62 1.83 1.92
                                   (1.96 at 161 -> 321, 1.98 at 321 -> 641)
=================================  ===============================  ==========================

contact-1d at kappa = 1.5 with explicit Euler dips to 1.68 over 81 -> 161 (temporal and spatial
errors partly cancel; 1.86, 1.93 over 161 -> 321 -> 641), so that combination is checked with
Crank-Nicolson (dt ~ dx, spatial error dominant).

SPH baselines with the Cleary-Monaghan harmonic-mean pair conductivity on composite-1d (n = 21 ..
321): first order at best, the maximum error at the interface particle:
  * cspm (kappa 1.2):            orders 0.84 0.81 0.92 0.96 (second order, 2.02, on dirichlet-1d)
  * sph  at kappa = 1 (= cspm):  orders 0.77 0.82 0.92 0.96 (2.00 on dirichlet-1d)
  * sph  default (raw, kappa 1.2): 0.95 0.41 -0.31 -0.15 (the raw interior stalls anyway)
The particle on x = a belongs to one side (the left), so the pair (a, a + dx) gets
2 k1 k2/(k1 + k2) instead of k2: the interface is effectively shifted by O(dx). (Measured off
the suite: with the interface midway between particles, kappa = 1 gives order 2.0, kappa = 1.2
about 1.1.)
"""
import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from sphfdm import registry
from sphfdm.solver.affine import reduce_system
from sphfdm.solver.boundary import boundary_relations
from sphfdm.solver.interface import InterfaceLayout, interface_closure, interface_relations
from sphfdm.solver.operators import morris_rows
from sphfdm.core.lattice import Lattice
from sphfdm.core.problem import Dirichlet, Field, Interface, Material, Neumann, Problem, ProblemError, Robin
from sphfdm.references.cases.interface import (composite_1d, composite_2d, composite_solution, contact_1d,
                                               contact_solution)
from sphfdm.core.registry import get_case

K1, K2, HC, A = 2.0, 7.0, 3.0, 0.4
LEVELS = [21, 41, 81, 161]


def piecewise(contact: bool):
    """A field piecewise quadratic in x (and quadratic in y) satisfying the interface law at x = A:
    k1 T_x(a-) = k2 T_x(a+) and, with contact, T(a+) = T(a-) + k1 T_x(a-)/h_c. Returns
    (left, right) callables and the conductivity k(x)."""
    def s1(y):
        return 0.8 + 0.5 * y

    def left(x, y):
        d = x - A
        return 0.3 + s1(y) * d - 0.6 * d ** 2 + 0.3 * y - 0.4 * y ** 2

    def right(x, y):
        d = x - A
        jump = K1 * s1(y) / HC if contact else 0.0
        return 0.3 + jump + K1 * s1(y) / K2 * d + 1.1 * d ** 2 + 0.3 * y - 0.4 * y ** 2

    return left, right


def field_of(left, right):
    def f(x, y):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        return np.where(x > A + 1e-12, right(x, y), left(x, y))
    return f


def grad_of(left, right, eps=1e-6):
    f = field_of(left, right)

    def g(x, y):
        # the fields are quadratic: central differences are exact up to rounding
        return (f(x + eps, y) - f(x - eps, y)) / (2 * eps), (f(x, y + eps) - f(x, y - eps)) / (2 * eps)
    return g


NORMAL = {"left": (-1, 0), "right": (1, 0), "bottom": (0, -1), "top": (0, 1)}


def edge_condition(kind, edge, f, g):
    def kk(x):
        return np.where(np.asarray(x) > A + 1e-12, K2, K1)

    def dn(x, y):
        gx, gy = g(x, y)
        nx, ny = NORMAL[edge]
        return nx * gx + ny * gy

    if kind == "dirichlet":
        return Dirichlet(Field.function(lambda x, y, t: f(x, y), "f"))
    if kind == "neumann":
        return Neumann(Field.function(lambda x, y, t: kk(x) * dn(x, y), "q"))
    return Robin(Field.constant(4.0), Field.function(lambda x, y, t: f(x, y) + kk(x) / 4.0 * dn(x, y), "Ti"))


def closure_problem(kinds, extent, contact):
    left, right = piecewise(contact)
    f, g = field_of(left, right), grad_of(left, right)
    prob = Problem("iface-test", extent, Material(K1, 1.0), {e: edge_condition(k, e, f, g) for e, k in kinds.items()},
                   Field.constant(0.0), 1.0, interface=Interface(A, Material(K2, 2.0), HC if contact else None))
    return prob, left, right


def closed_values(prob, n):
    """Values of every node index (lattice + T^+ nodes) when the free nodes carry the field."""
    lat = Lattice.for_problem(prob, n)
    layout = InterfaceLayout.for_problem(prob, lat)
    rel = boundary_relations(prob, lat)
    rel.update(interface_relations(prob, lat, layout))
    free = np.array([i for i in range(lat.size) if i not in rel])
    system = reduce_system(layout.size, free, rel, sp.csr_matrix((len(free), layout.size)))
    return lat, layout, system, free


@pytest.mark.parametrize("contact", [False, True])
@pytest.mark.parametrize("kinds, extent", [
    ({"left": "dirichlet", "right": "dirichlet"}, (1.0,)),
    ({"left": "neumann", "right": "robin"}, (1.0,)),
    ({"left": "dirichlet", "right": "robin", "bottom": "neumann", "top": "robin"}, (1.0, 0.5)),
    ({"left": "neumann", "right": "dirichlet", "bottom": "robin", "top": "neumann"}, (1.0, 0.5)),
    ({"left": "robin", "right": "neumann", "bottom": "dirichlet", "top": "neumann"}, (1.0, 0.5)),
])
def test_interface_closures_exact_for_piecewise_fields(kinds, extent, contact):
    """T^- and T^+ reproduce piecewise-quadratic fields with flux continuity (perfect) and the
    jump q/h_c (contact), in 1D and along the whole 2D interface column, edge points included."""
    prob, left, right = closure_problem(kinds, extent, contact)
    lat, layout, system, free = closed_values(prob, 11)
    x = lat.nodes[:, 0]
    y = lat.nodes[:, 1] if lat.dim == 2 else 0 * x
    T = field_of(left, right)(x, y)
    full = system.full_field(T[free], 0.0, layout.size)
    on_column = layout.nodes
    np.testing.assert_allclose(full[: lat.size], T, atol=1e-12)  # T^- (left limit) on the column
    np.testing.assert_allclose(full[layout.right], right(x[on_column], y[on_column]), atol=1e-12)
    jump = full[layout.right] - full[on_column]
    if contact:
        assert np.all(np.abs(jump[1:-1]) > 0.1)
    else:
        np.testing.assert_array_equal(layout.right, layout.nodes)


def test_interface_formula_is_the_spec_formula():
    """T_I = (k1(4T-1 - T-2) + k2(4T+1 - T+2)) / (3(k1 + k2)); h_c -> inf recovers it."""
    from sphfdm.solver.affine import Affine
    nodes = [Affine.node(j) for j in range(4)]
    T = np.array([0.7, -0.2, 1.3, 2.9])  # T-1, T-2, T+1, T+2
    value = lambda rel: sum(c * T[j] for j, c in rel.coeffs.items())  # noqa: E731
    perfect, same = interface_closure(K1, K2, 0.1, None, *nodes)
    expected = (K1 * (4 * T[0] - T[1]) + K2 * (4 * T[2] - T[3])) / (3 * (K1 + K2))
    assert value(perfect) == pytest.approx(expected, rel=1e-14) and same is perfect
    minus, plus = interface_closure(K1, K2, 0.1, 1e12, *nodes)
    assert value(minus) == pytest.approx(expected, rel=1e-9) and value(plus) == pytest.approx(expected, rel=1e-9)
    # contact law with the one-sided derivatives: -k1 T'(a-) = h_c (T- - T+) = -k2 T'(a+)
    minus, plus = interface_closure(K1, K2, 0.1, HC, *nodes)
    tm, tp = value(minus), value(plus)
    d_minus = (3 * tm - 4 * T[0] + T[1]) / 0.2
    d_plus = (-3 * tp + 4 * T[2] - T[3]) / 0.2
    assert -K1 * d_minus == pytest.approx(HC * (tm - tp), rel=1e-12)
    assert -K2 * d_plus == pytest.approx(HC * (tm - tp), rel=1e-12)


def _errors(problem, method, levels, **options):
    """(L-inf incl. the right-side value at the interface, interface-band L-inf) per level."""
    linf, band = [], []
    for n in levels:
        sol = registry.solve(problem, n, method, **options)
        err = np.abs(sol.values - problem.exact(sol.x, sol.y, sol.t))
        e = err.max()
        if problem.exact_right is not None:
            e = max(e, np.abs(sol.interface.T_right - problem.exact_right(sol.x, sol.y, sol.t)).max())
        linf.append(e)
        band.append(err[sol.interface.band].max())
        assert sol.interface.band.sum() > 0 and np.all(sol.band[sol.interface.band])
    linf, band = np.array(linf), np.array(band)
    return linf, band, np.log2(linf[:-1] / linf[1:]), np.log2(band[:-1] / band[1:])


@pytest.mark.parametrize("builder, kappa, scheme", [
    (composite_1d, 1.2, "explicit"), (composite_1d, 1.5, "explicit"),
    (contact_1d, 1.2, "explicit"), (contact_1d, 1.5, "cn"),
])
def test_sph_fdm_second_order_across_the_interface(builder, kappa, scheme):
    """SPEC C4: sph-fdm L-inf and interface-band L-inf orders >= 1.8 over the finest pair."""
    problem = builder()
    linf, band, p, pb = _errors(problem, "sph-fdm", LEVELS, kappa=kappa, scheme=scheme)
    print(f"\n{problem.name} kappa={kappa} {scheme}: linf {linf} orders {p.round(2)}; "
          f"interface band {band} orders {pb.round(2)}")
    assert p[-1] >= 1.8 and pb[-1] >= 1.8, (linf, band)
    assert np.all(np.diff(linf) < 0)


def test_contact_values_are_two_sided():
    problem = contact_1d()
    sol = registry.solve(problem, 41, "sph-fdm")
    i = int(np.argmin(np.abs(sol.x - 0.4)))
    jump = sol.values[i] - sol.interface.T_right[i]
    exact_jump = problem.exact(0.4, 0.0, sol.t) - problem.exact_right(0.4, 0.0, sol.t)
    assert jump == pytest.approx(float(exact_jump), rel=5e-3)
    others = np.arange(len(sol.x)) != i
    np.testing.assert_array_equal(sol.interface.T_right[others], sol.values[others])


def test_harmonic_mean_sph_baselines_are_first_order_at_the_interface():
    """The finding (see the module doc): harmonic-mean SPH is at best first order on
    composite-1d, its error largest at the interface, while the same operator is second order
    without the interface (cspm on dirichlet-1d)."""
    problem = composite_1d()
    for method, opts in (("cspm", {}), ("sph", {"kappa": 1.0})):
        linf, band, p, _ = _errors(problem, method, LEVELS, **opts)
        print(f"\ncomposite-1d {method} {opts}: linf {linf} orders {p.round(2)}")
        assert 0.7 <= p[-1] <= 1.2, (method, linf)
        assert band[-1] == linf[-1]  # the maximum is in the interface band
    raw = _errors(problem, "sph", LEVELS)[2]
    assert raw[-1] < 1.0
    control = _errors(dataclasses.replace(get_case("dirichlet-1d"), interface=Interface(0.5, Material(1.0, 1.0))),
                      "cspm", LEVELS)[2]
    assert control[-1] >= 1.9


def test_harmonic_mean_reduces_to_morris_for_equal_conductivities():
    prob = dataclasses.replace(get_case("dirichlet-1d"), interface=Interface(0.5, Material(1.0, 1.0)))
    plain = get_case("dirichlet-1d")
    for method in ("sph", "cspm"):
        a = registry.solve(prob, 41, method)
        b = registry.solve(plain, 41, method)
        np.testing.assert_allclose(a.values, b.values, rtol=0, atol=1e-13)
        assert a.interface is not None and b.interface is None


def test_harmonic_mean_pair_term_conserves_energy():
    """rho_c_i V dT_i/dt = sum_j V^2 k_ij w_ij (T_j - T_i)/V: the matrix rho_c_i c_ij is symmetric."""
    lat = Lattice.for_problem(composite_1d(), 21)
    k = np.where(lat.nodes[:, 0] > 0.5, 10.0, 1.0)
    rc = np.where(lat.nodes[:, 0] > 0.5, 3.0, 1.0)
    rows = np.arange(lat.size)
    r, c, v = morris_rows(lat.nodes, rows, 1.2 * lat.dx, lat.volume, k / rc, False, conductivity=k, rho_c=rc)
    M = sp.csr_matrix((v * rc[r], (r, c)), shape=(lat.size, lat.size)).toarray()
    np.testing.assert_allclose(M, M.T, atol=1e-9 * np.abs(M).max())
    np.testing.assert_allclose(M.sum(axis=1), 0.0, atol=1e-9 * np.abs(M).max())


def test_unsupported_combinations_are_clear_errors():
    with pytest.raises(ProblemError, match="does not support case .composite-1d.: mirror particles have no interface"):
        registry.solve(composite_1d(), 21, "sph-ghost")
    for method in ("sph", "cspm"):
        with pytest.raises(ProblemError, match="contact conductance"):
            registry.solve(contact_1d(), 21, method)
    with pytest.raises(ProblemError, match=r"interface x = 0\.4 is not on a lattice node.*dx = 0\.0625"):
        registry.solve(contact_1d(), 17, "sph-fdm")
    near_wall = dataclasses.replace(composite_1d(), interface=Interface(0.1, Material(10.0, 1.0)))
    with pytest.raises(ProblemError, match="from a wall"):
        registry.solve(near_wall, 21, "sph-fdm")


@pytest.mark.parametrize("method, where", [("sph-fdm", "lattice node"), ("fem-p1", "mesh node")])
def test_an_interface_off_the_nodes_is_named_as_given(method, where):
    """x = 0.999999999 was reported as "x = 1 is not on a lattice node" (printed with %g, six
    digits), which reads as a contradiction: the message prints the value given, and a/dx to 12
    digits (dx = 1/(n - 1))."""
    problem = dataclasses.replace(composite_1d(), extent=(2.0,), interface=Interface(0.999999999, Material(10.0, 1.0)))
    with pytest.raises(ProblemError, match=rf"interface x = 0\.999999999 is not on a {where}: a/dx = 19\.99999998 "):
        registry.solve(problem, 21, method)


def test_composite_2d_runs_bounded_and_reaches_the_1d_steady_profile():
    problem = composite_2d()
    sol = registry.solve(problem, 17, "sph-fdm")
    assert np.all(np.isfinite(sol.values))
    assert sol.values.min() >= -1e-12 and sol.values.max() <= 1 + 1e-12
    inner = (sol.x > 0) & (sol.x < 1)
    assert 0 < sol.values[inner].min() and sol.values[inner].max() < 1
    steady = registry.solve(dataclasses.replace(problem, t_end=1.0), 17, "sph-fdm")
    np.testing.assert_allclose(steady.values, composite_solution().steady(steady.x), atol=1e-9)


def test_contact_2d_reaches_the_two_sided_steady_profile():
    """A 2D contact slab (insulated y edges, the edge rule at the column ends) at steady state."""
    ref = contact_solution(a=0.5)
    problem = dataclasses.replace(composite_2d(), interface=Interface(0.5, Material(1.0, 1.0), 2.0),
                                  boundaries={"left": Dirichlet(Field.constant(1.0)),
                                              "right": Dirichlet(Field.constant(0.0)),
                                              "bottom": Neumann(Field.constant(0.0)),
                                              "top": Neumann(Field.constant(0.0))}, t_end=3.0)
    sol = registry.solve(problem, 17, "sph-fdm")
    np.testing.assert_allclose(sol.values, ref.steady(sol.x), atol=1e-9)
    np.testing.assert_allclose(sol.interface.T_right, ref.steady(sol.x, right_limit=True), atol=1e-9)


def test_composite_1d_extruded_to_2d_keeps_second_order():
    """The composite-1d solution on the unit square (insulated y edges: the edge rule meets the
    interface column): sph-fdm L-inf orders 1.87, 1.96 over n = 17, 33, 65 (L-inf 3.5e-4 at 65);
    interface band 2.06, 2.12 (2.6e-4 at 65)."""
    ref = composite_solution()
    problem = dataclasses.replace(composite_2d(), initial=Field.function(lambda x, y, t: ref(x, y, 0.0), "c1d", False),
                                  exact=ref)
    linf, band = [], []
    for n in (17, 33, 65):
        sol = registry.solve(problem, n, "sph-fdm")
        err = np.abs(sol.values - ref(sol.x, sol.y, sol.t))
        linf.append(err.max())
        band.append(err[sol.interface.band].max())
    p = np.log2(np.array(linf[:-1]) / np.array(linf[1:]))
    pb = np.log2(np.array(band[:-1]) / np.array(band[1:]))
    print(f"\ncomposite-1d extruded to 2D: linf {np.array(linf)} orders {p.round(2)}; interface band {np.array(band)} {pb.round(2)}")
    assert p[-1] >= 1.8 and pb[-1] >= 1.8


def test_interface_column_stays_left_despite_rounding():
    """At n = 11, 7 dx = 0.7000000000000001 > 0.7: the column must still count as left."""
    from sphfdm.solver.interface import node_materials
    prob = dataclasses.replace(composite_1d(), interface=Interface(0.7, Material(10.0, 1.0)))
    lat = Lattice.for_problem(prob, 11)
    assert lat.nodes[7, 0] > 0.7
    k, _ = node_materials(prob, lat.nodes[:, 0], lat.dx)
    np.testing.assert_array_equal(k, [1.0] * 8 + [10.0] * 3)
    assert InterfaceLayout.for_problem(prob, lat).column == 7
