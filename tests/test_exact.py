"""Tests of the builtin cases' exact solutions: eigenvalues, PDE, boundary and interface conditions,
Stefan law.

Tolerances used below:
  * eigen/similarity equations: |sum of terms| <= 1e-12 * max(1, sum |terms|);
  * PDE rho_c T_t = k lap T by central differences (dx = dy = 1e-4, dt = 1e-4 or 1e-4 t):
    max |residual| <= 1e-5 * max |k lap T| over the sample;
  * analytic gradient vs central differences (step 1e-6): 1e-7 * (1 + max |grad|);
  * boundary and interface conditions: 1e-12 (absolute, O(1) data); Stefan condition 1e-10 rel.
"""

from __future__ import annotations

import ast
import math
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.special import erf, erfc

from sphfdm.core.registry import cases, get_case
from sphfdm.references import cases as case_package
from sphfdm.references.cases.common import flux_into_body
from sphfdm.references.cases.interface import (composite_eigenvalue, composite_solution, contact_eigenvalue,
                                               contact_solution)
from sphfdm.references.cases.separable import SeparableSolution, robin_dirichlet_eigenvalue, robin_eigenvalue
from sphfdm.references.cases.stefan import (stefan_lambda, stefan_one_phase, stefan_one_phase_lambda,
                                            stefan_two_phase)

RNG_SEED = 20180517
PI = math.pi

BUILTIN_EXACT = {name: (lambda name=name: get_case(name).exact)
                 for name, case in cases().items()
                 if case.origin == "builtin" and case.tags.exact and hasattr(case.problem().exact, "grad")}
"""Exact solutions of the builtin cases by name (the registry's problems carry them)."""


# ---------------------------------------------------------------------------------------------
# Eigenvalue and similarity equations, written independently as lists of terms summing to zero
# ---------------------------------------------------------------------------------------------

def robin_terms(biot: float) -> Callable[[float], list[float]]:
    return lambda lam: [lam * math.tan(lam), -biot]


def robin_dirichlet_terms(biot: float) -> Callable[[float], list[float]]:
    return lambda b: [b / math.tan(b), biot]


def composite_terms(k1: float, rc1: float, k2: float, rc2: float,
                    a: float, length: float) -> Callable[[float], list[float]]:
    s1, s2 = math.sqrt(k1 / rc1), math.sqrt(k2 / rc2)
    return lambda b: [k1 / s1 / math.tan(b * a / s1), k2 / s2 / math.tan(b * (length - a) / s2)]


def contact_terms(k: float, h_c: float, a: float, length: float) -> Callable[[float], list[float]]:
    return lambda b: [k * b * math.cos(b * a) * math.cos(b * (length - a)),
                      h_c * math.sin(b * length)]


def stefan_terms(k_s: float, rc_s: float, k_l: float, rc_l: float, latent: float,
                 T_w: float, T_m: float, T_i: float) -> Callable[[float], list[float]]:
    nu = math.sqrt((k_s / rc_s) / (k_l / rc_l))
    st = rc_s * (T_m - T_w) / latent
    weight = (k_l / k_s) * nu * (T_i - T_m) / (T_m - T_w)
    return lambda lam: [math.exp(-lam ** 2) / math.erf(lam),
                        -weight * math.exp(-(nu * lam) ** 2) / math.erfc(nu * lam),
                        -lam * math.sqrt(math.pi) / st]


def one_phase_terms(st: float) -> Callable[[float], list[float]]:
    return lambda lam: [math.sqrt(math.pi) * lam * math.exp(lam ** 2) * math.erf(lam), -st]


STEFAN_1D = dict(k_s=2.0, rc_s=1.0, k_l=1.0, rc_l=1.0, latent=2.0, T_w=-1.0, T_m=0.0, T_i=0.5)

# (id, computed root, equation terms, the value docs/cases.md prints or None)
EIGEN_CASES = [
    ("robin-Bi1", lambda: robin_eigenvalue(1.0), robin_terms(1.0), 0.860334),
    ("robin-Bi0.05", lambda: robin_eigenvalue(0.05), robin_terms(0.05), None),
    ("robin-Bi30", lambda: robin_eigenvalue(30.0), robin_terms(30.0), None),
    ("robin-dirichlet-Bi1", lambda: robin_dirichlet_eigenvalue(1.0),
     robin_dirichlet_terms(1.0), 2.028758),
    ("robin-dirichlet-Bi0.05", lambda: robin_dirichlet_eigenvalue(0.05),
     robin_dirichlet_terms(0.05), None),
    ("robin-dirichlet-Bi30", lambda: robin_dirichlet_eigenvalue(30.0),
     robin_dirichlet_terms(30.0), None),
    ("composite-1d", lambda: composite_eigenvalue(1, 1, 10, 1, 0.5, 1),
     composite_terms(1, 1, 10, 1, 0.5, 1), 5.554795),
    ("composite-reversed", lambda: composite_eigenvalue(10, 1, 1, 1, 0.5, 1),
     composite_terms(10, 1, 1, 1, 0.5, 1), None),
    ("composite-rc", lambda: composite_eigenvalue(2, 3, 0.5, 0.25, 0.3, 2),
     composite_terms(2, 3, 0.5, 0.25, 0.3, 2), None),
    ("composite-equal-poles", lambda: composite_eigenvalue(1, 1, 4, 1, 1 / 3, 1),
     composite_terms(1, 1, 4, 1, 1 / 3, 1), None),
    ("contact-1d", lambda: contact_eigenvalue(1, 2, 0.4, 1), contact_terms(1, 2, 0.4, 1),
     3.014468),
    ("contact-right", lambda: contact_eigenvalue(1, 2, 0.7, 1), contact_terms(1, 2, 0.7, 1), None),
    ("contact-stiff", lambda: contact_eigenvalue(1, 50, 0.2, 1), contact_terms(1, 50, 0.2, 1),
     None),
    ("contact-weak", lambda: contact_eigenvalue(3, 0.1, 0.9, 2), contact_terms(3, 0.1, 0.9, 2),
     None),
    ("contact-quarter", lambda: contact_eigenvalue(1, 2, 0.25, 1), contact_terms(1, 2, 0.25, 1),
     None),
    ("stefan-1d", lambda: stefan_lambda(**STEFAN_1D), stefan_terms(**STEFAN_1D), 0.396642),
    ("stefan-other", lambda: stefan_lambda(0.5, 2.0, 3.0, 1.5, 0.7, -2.0, 1.0, 4.0),
     stefan_terms(0.5, 2.0, 3.0, 1.5, 0.7, -2.0, 1.0, 4.0), None),
    ("stefan-hot-liquid", lambda: stefan_lambda(1, 1, 1, 1, 1, -1, 0, 30),
     stefan_terms(1, 1, 1, 1, 1, -1, 0, 30), None),
    ("stefan-1phase-1d", lambda: stefan_one_phase_lambda(1.0), one_phase_terms(1.0), 0.620063),
    ("one-phase-St0.1", lambda: stefan_one_phase_lambda(0.1), one_phase_terms(0.1), None),
    ("one-phase-St5", lambda: stefan_one_phase_lambda(5.0), one_phase_terms(5.0), None),
]


def _residual(terms: Callable[[float], list[float]], x: float) -> float:
    """|sum of terms| relative to their magnitudes (absolute when all terms are below 1)."""
    parts = terms(x)
    return abs(sum(parts)) / max(1.0, sum(abs(p) for p in parts))


@pytest.mark.parametrize("compute, terms, printed", [c[1:] for c in EIGEN_CASES],
                         ids=[c[0] for c in EIGEN_CASES])
def test_root_satisfies_equation_and_matches_the_printed_value(compute, terms, printed):
    root = compute()
    assert root > 0.0
    assert _residual(terms, root) <= 1e-12
    if printed is not None:
        assert round(root, 6) == printed


@pytest.mark.parametrize("compute, terms", [c[1:3] for c in EIGEN_CASES],
                         ids=[c[0] for c in EIGEN_CASES])
def test_root_is_smallest_positive(compute, terms):
    """Scan (0, root) finely: every sign change there must be a pole, not a root."""
    root = compute()
    f = lambda x: sum(terms(x))  # noqa: E731
    grid = np.linspace(root * 1e-6, root * (1.0 - 1e-6), 40001)
    values = np.array([f(x) for x in grid])
    for i in np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:])):
        x0 = brentq(f, grid[i], grid[i + 1], xtol=1e-15)
        assert abs(f(x0)) > 1e3, f"earlier root at {x0} (root {root})"
    # and the root is a genuine crossing, not a pole
    assert np.sign(f(root * (1 - 1e-7))) != np.sign(f(root * (1 + 1e-7)))
    assert abs(f(root * (1 - 1e-7))) < 1e-3


def test_contact_symmetric_interface_gives_continuous_mode():
    """a = L/2: beta = pi/L with the mode sin(pi x/L) (no jump, zero flux at a)."""
    assert contact_eigenvalue(1.0, 2.0, 0.5, 1.0) == PI
    sol = contact_solution(a=0.5)
    x = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(sol.mode(x), np.sin(PI * x), atol=1e-14)


def test_stefan_lambda_reduces_to_one_phase():
    lam2 = stefan_lambda(1.0, 1.0, 3.0, 2.0, 1.0, -1.0, 0.0, 0.0)
    assert lam2 == pytest.approx(stefan_one_phase_lambda(1.0), rel=1e-13)
    assert stefan_one_phase().lam == pytest.approx(0.620063, abs=5e-7)


@pytest.mark.parametrize("call", [
    lambda: robin_eigenvalue(0.0),
    lambda: robin_dirichlet_eigenvalue(-1.0),
    lambda: composite_eigenvalue(1, 1, 10, 1, 1.0, 1.0),
    lambda: contact_eigenvalue(1, 0.0, 0.4, 1),
    lambda: stefan_lambda(2, 1, 1, 1, 2, 0.5, 0.0, 0.5),
    lambda: stefan_one_phase(T_w=0.0),
])
def test_invalid_parameters_raise(call):
    with pytest.raises(ValueError):
        call()


# ---------------------------------------------------------------------------------------------
# Formulas of the docs/cases.md table, the PDE and the gradient
# ---------------------------------------------------------------------------------------------

LAM1, BETA1 = robin_eigenvalue(1.0), robin_dirichlet_eigenvalue(1.0)
TABLE_FORMULAS = {
    "dirichlet-1d": lambda x, y, t: np.exp(-PI ** 2 * t) * np.sin(PI * x),
    "neumann-1d": lambda x, y, t: 1 - x / 2 + np.exp(-PI ** 2 * t) * np.cos(PI * x),
    "robin-1d": lambda x, y, t: 0.5 + np.cos(LAM1 * x) * np.exp(-LAM1 ** 2 * t),
    "robin-dirichlet-1d": lambda x, y, t: np.sin(BETA1 * x) * np.exp(-BETA1 ** 2 * t),
    "dirichlet-2d": lambda x, y, t: np.sin(PI * x) * np.sin(PI * y) * np.exp(-2 * PI ** 2 * t),
    "neumann-2d": lambda x, y, t: (1 - x / 2 + y / 4
                                   + np.cos(PI * x) * np.cos(PI * y) * np.exp(-2 * PI ** 2 * t)),
    "robin-2d": lambda x, y, t: (0.5 + np.cos(LAM1 * x) * np.cos(LAM1 * y)
                                 * np.exp(-2 * LAM1 ** 2 * t)),
    "mixed-2d": lambda x, y, t: (np.sin(BETA1 * x) * np.cos(LAM1 * y)
                                 * np.exp(-(BETA1 ** 2 + LAM1 ** 2) * t)),
}
T_END = {"dirichlet-1d": 0.1, "neumann-1d": 0.1, "robin-1d": 0.1, "robin-dirichlet-1d": 0.1,
         "dirichlet-2d": 0.05, "neumann-2d": 0.05, "robin-2d": 0.05, "mixed-2d": 0.05}


@pytest.mark.parametrize("name", sorted(TABLE_FORMULAS))
def test_matches_the_table_formula(name):
    rng = np.random.default_rng(RNG_SEED)
    x, y = rng.random(50), rng.random(50)
    sol = BUILTIN_EXACT[name]()
    for t in (0.0, 0.5 * T_END[name], T_END[name]):
        np.testing.assert_allclose(sol(x, y, t), TABLE_FORMULAS[name](x, y, t),
                                   rtol=1e-14, atol=1e-14)


def pde_residual(T, x, y, t, k, rc, h=1e-4, ht=1e-4):
    """(max |rc T_t - k lap T|, max |k lap T|) by central differences."""
    t_t = (T(x, y, t + ht) - T(x, y, t - ht)) / (2 * ht)
    c = T(x, y, t)
    lap = ((T(x + h, y, t) - 2 * c + T(x - h, y, t))
           + (T(x, y + h, t) - 2 * c + T(x, y - h, t))) / h ** 2
    return np.max(np.abs(rc * t_t - k * lap)), np.max(np.abs(k * lap))


def grad_error(sol, x, y, t, h=1e-6):
    """max |analytic grad - central differences| and the scale 1 + max |grad|."""
    gx, gy = sol.grad(x, y, t)
    fx = (sol(x + h, y, t) - sol(x - h, y, t)) / (2 * h)
    fy = (sol(x, y + h, t) - sol(x, y - h, t)) / (2 * h)
    err = max(np.max(np.abs(gx - fx)), np.max(np.abs(gy - fy)))
    return err, 1.0 + max(np.max(np.abs(gx)), np.max(np.abs(gy)))


HOMOGENEOUS = {name: BUILTIN_EXACT[name] for name in TABLE_FORMULAS}
HOMOGENEOUS["custom-alpha"] = lambda: SeparableSolution(0.3, 1.0, 2.0, "sin", 2.0, "cos", 3.0,
                                                        k=2.0, rho_c=0.5)


@pytest.mark.parametrize("name", sorted(HOMOGENEOUS))
def test_homogeneous_pde_and_gradient(name):
    rng = np.random.default_rng(RNG_SEED)
    sol = HOMOGENEOUS[name]()
    x, y = rng.uniform(0.01, 0.99, 40), rng.uniform(0.01, 0.99, 40)
    for t in (0.01, 0.05):
        res, scale = pde_residual(sol, x, y, t, sol.k, sol.rho_c)
        assert res <= 1e-5 * scale
        err, gscale = grad_error(sol, x, y, t)
        assert err <= 1e-7 * gscale


# ---------------------------------------------------------------------------------------------
# Boundary conditions of the homogeneous cases (docs/cases.md table, written out independently)
# ---------------------------------------------------------------------------------------------

# edge -> ("dirichlet", value) | ("neumann", q_in) | ("robin", (Bi, T_inf)); k = 1, h = Bi k
BOUNDARY_DATA = {
    "dirichlet-1d": {"left": ("dirichlet", 0.0), "right": ("dirichlet", 0.0)},
    "neumann-1d": {"left": ("neumann", 0.5), "right": ("neumann", -0.5)},
    "robin-1d": {"left": ("neumann", 0.0), "right": ("robin", (1.0, 0.5))},
    "robin-dirichlet-1d": {"left": ("dirichlet", 0.0), "right": ("robin", (1.0, 0.0))},
    "dirichlet-2d": {e: ("dirichlet", 0.0) for e in ("left", "right", "bottom", "top")},
    "neumann-2d": {"left": ("neumann", 0.5), "right": ("neumann", -0.5),
                   "bottom": ("neumann", -0.25), "top": ("neumann", 0.25)},
    "robin-2d": {"left": ("neumann", 0.0), "bottom": ("neumann", 0.0),
                 "right": ("robin", (1.0, 0.5)), "top": ("robin", (1.0, 0.5))},
    "mixed-2d": {"left": ("dirichlet", 0.0), "bottom": ("neumann", 0.0),
                 "right": ("robin", (1.0, 0.0)), "top": ("robin", (1.0, 0.0))},
}


def edge_points(edge: str, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return {"left": (0.0 * s, s), "right": (1.0 + 0.0 * s, s),
            "bottom": (s, 0.0 * s), "top": (s, 1.0 + 0.0 * s)}[edge]


@pytest.mark.parametrize("name", sorted(BOUNDARY_DATA))
def test_boundary_conditions(name):
    sol = BUILTIN_EXACT[name]()
    s = np.random.default_rng(RNG_SEED).random(30)
    for edge, (kind, data) in BOUNDARY_DATA[name].items():
        x, y = edge_points(edge, s)
        q_in = flux_into_body(sol, edge, k=1.0)
        for t in (0.0, 0.013, T_END[name]):
            if kind == "dirichlet":
                np.testing.assert_allclose(sol(x, y, t), data, atol=1e-12)
            elif kind == "neumann":
                np.testing.assert_allclose(q_in(x, y, t), data, atol=1e-12)
            else:
                biot, t_inf = data
                # -k dT/dn = h (T - T_inf)  <=>  q_in + h (T - T_inf) = 0
                np.testing.assert_allclose(q_in(x, y, t) + biot * (sol(x, y, t) - t_inf), 0.0,
                                           atol=1e-12)


@pytest.mark.parametrize("edge, q", [("left", 0.5), ("right", -0.5), ("bottom", -0.25),
                                     ("top", 0.25)])
def test_neumann_2d_edge_fluxes(edge, q):
    """The flux data of neumann-2d, taken from its exact gradient, are the constants of docs/cases.md."""
    s = np.linspace(0.0, 1.0, 11)
    x, y = edge_points(edge, s)
    flux_in = get_case("neumann-2d").boundaries[edge].flux_in
    np.testing.assert_allclose(flux_in.fn(x, y, 0.02), q, atol=1e-12)


def test_flux_sign_convention():
    """q_in = k dT/dn_out: T = 1 - x/2 at x = 0 gives heat flowing into the body (+0.5)."""
    sol = SeparableSolution(1.0, -0.5, 0.0, "cos", 0.0, k=3.0)
    assert flux_into_body(sol, "left", k=3.0)(0.0, 0.0, 0.0) == pytest.approx(1.5)
    assert flux_into_body(sol, "right", k=3.0)(1.0, 0.0, 0.0) == pytest.approx(-1.5)


# ---------------------------------------------------------------------------------------------
# Interface cases
# ---------------------------------------------------------------------------------------------

COMPOSITES = {
    "composite-1d": dict(),
    "rc": dict(k1=2.0, rc1=3.0, k2=0.5, rc2=0.25, a=0.3, length=2.0, T0=1.0, TL=-2.0),
}
CONTACTS = {
    "contact-1d": dict(),
    "right-rc": dict(k=2.0, rc=3.0, h_c=0.7, a=1.3, length=2.0, T0=-1.0, TL=2.0),
    "symmetric": dict(a=0.5),
}


def sides(a: float, length: float, n: int = 30):
    rng = np.random.default_rng(RNG_SEED)
    return rng.uniform(0.01 * a, 0.99 * a, n), rng.uniform(a + 0.01 * (length - a),
                                                           length - 0.01 * (length - a), n)


@pytest.mark.parametrize("params", COMPOSITES.values(), ids=COMPOSITES.keys())
def test_composite(params):
    sol = composite_solution(**params)
    a, length = sol.a, sol.length
    left, right = sides(a, length)
    y = np.zeros_like(left)
    for t in (0.002, 0.02, 0.05):
        for x, k, rc in ((left, sol.k1, sol.rc1), (right, sol.k2, sol.rc2)):
            res, scale = pde_residual(sol, x, y, t, k, rc, ht=1e-5)
            assert res <= 1e-5 * scale
            err, gscale = grad_error(sol, x, y, t)
            assert err <= 1e-7 * gscale
        # Dirichlet ends
        assert sol(0.0, 0.0, t) == pytest.approx(sol.T0, abs=1e-12)
        assert sol(length, 0.0, t) == pytest.approx(sol.TL, abs=1e-12)
        # temperature and heat-flux continuity at x = a
        assert sol(a, 0.0, t) == pytest.approx(sol.right(a, 0.0, t), abs=1e-12)
        assert sol(a, 0.0, t) == pytest.approx(sol.interface_value(t), abs=1e-12)
        q_left = sol.k1 * sol.grad(a, 0.0, t)[0]
        q_right = sol.k2 * sol.grad(a, 0.0, t, right_limit=True)[0]
        assert q_left == pytest.approx(q_right, rel=1e-12, abs=1e-12)
    # the steady part is the piecewise-linear profile of equal fluxes
    g1, g2 = sol.k1 / a, sol.k2 / (length - a)
    t_i = (g1 * sol.T0 + g2 * sol.TL) / (g1 + g2)
    assert sol.steady(a) == pytest.approx(t_i, abs=1e-14)
    np.testing.assert_allclose(sol.steady(left), sol.T0 + (t_i - sol.T0) * left / a, atol=1e-14)
    assert sol.mode(0.0) == pytest.approx(0.0, abs=1e-14)
    assert sol.mode(length) == pytest.approx(0.0, abs=1e-14)
    assert np.max(np.abs(sol.mode(np.linspace(0, length, 101)))) > 0.5


def test_composite_defaults_are_the_composite_1d_case():
    sol = BUILTIN_EXACT["composite-1d"]()
    assert (sol.k1, sol.k2, sol.rc1, sol.rc2, sol.a, sol.length, sol.T0, sol.TL) == \
        (1.0, 10.0, 1.0, 1.0, 0.5, 1.0, 0.0, 1.0)
    assert round(sol.beta, 6) == 5.554795


@pytest.mark.parametrize("params", CONTACTS.values(), ids=CONTACTS.keys())
def test_contact(params):
    sol = contact_solution(**params)
    a, length, k = sol.a, sol.length, sol.k
    left, right = sides(a, length)
    y = np.zeros_like(left)
    for t in (0.002, 0.03, 0.1):
        for x in (left, right):
            res, scale = pde_residual(sol, x, y, t, k, sol.rc, ht=1e-5)
            assert res <= 1e-5 * scale
            err, gscale = grad_error(sol, x, y, t)
            assert err <= 1e-7 * gscale
        assert sol(0.0, 0.0, t) == pytest.approx(sol.T0, abs=1e-12)
        assert sol(length, 0.0, t) == pytest.approx(sol.TL, abs=1e-12)
        # -k T'(a-) = h_c (T(a-) - T(a+)) = -k T'(a+)
        flux_left = -k * sol.grad(a, 0.0, t)[0]
        flux_right = -k * sol.grad(a, 0.0, t, right_limit=True)[0]
        jump = sol(a, 0.0, t) - sol.right(a, 0.0, t)
        assert flux_left == pytest.approx(flux_right, abs=1e-12)
        assert flux_left == pytest.approx(sol.h_c * jump, abs=1e-12)
    # the callable is the left limit at a, right() the right limit; they agree elsewhere
    xs = np.linspace(0.0, length, 41)
    np.testing.assert_array_equal(sol(xs[xs != a], 0.0, 0.05), sol.right(xs[xs != a], 0.0, 0.05))
    # steady part: flux q, jump q/h_c; mode: nontrivial, zero at the ends
    q = (sol.T0 - sol.TL) / (length / k + 1 / sol.h_c)
    steady_jump = sol.steady(a) - sol.steady(a, right_limit=True)
    assert steady_jump == pytest.approx(q / sol.h_c, abs=1e-14)
    assert sol.mode(0.0) == pytest.approx(0.0, abs=1e-14)
    assert sol.mode(length) == pytest.approx(0.0, abs=1e-14)
    assert np.max(np.abs(sol.mode(xs))) > 0.5


def test_contact_flux_continuity_amplitude():
    """The flux-continuity A = -cos(beta a)/cos(beta (L-a)) equals the contact-law amplitude used."""
    sol = BUILTIN_EXACT["contact-1d"]()
    assert round(sol.beta, 6) == 3.014468 and round(sol.beta ** 2, 6) == 9.087017
    b = sol.beta
    assert sol.amplitude == pytest.approx(-math.cos(b * 0.4) / math.cos(b * 0.6), rel=1e-12)
    assert sol.mode(0.4) - sol.mode(0.4, right_limit=True) != pytest.approx(0.0, abs=1e-3)


# ---------------------------------------------------------------------------------------------
# Stefan problems
# ---------------------------------------------------------------------------------------------

STEFANS = {
    "stefan-1d": BUILTIN_EXACT["stefan-1d"],
    "stefan-1phase-1d": BUILTIN_EXACT["stefan-1phase-1d"],
    "other": lambda: stefan_two_phase(0.5, 2.0, 3.0, 1.5, 0.7, -2.0, 1.0, 4.0),
}


@pytest.mark.parametrize("name", STEFANS.keys())
def test_stefan(name):
    sol = STEFANS[name]()
    rng = np.random.default_rng(RNG_SEED)
    for t in (0.01, 0.3, 1.01):
        s = sol.front(t)
        assert s == pytest.approx(2 * sol.lam * math.sqrt(sol.alpha_s * t), rel=1e-15)
        ds = (sol.front(t + 1e-6 * t) - sol.front(t - 1e-6 * t)) / (2e-6 * t)
        assert sol.front_speed(t) == pytest.approx(ds, rel=1e-8)
        # wall value and front temperature from both phases
        assert sol(0.0, 0.0, t) == pytest.approx(sol.T_w, abs=1e-14)
        assert sol.solid(s, 0.0, t) == pytest.approx(sol.T_m, abs=1e-13)
        assert sol.liquid(s, 0.0, t) == pytest.approx(sol.T_m, abs=1e-13)
        # Stefan condition latent ds/dt = k_s dT_s/dx - k_l dT_l/dx
        g_s, g_l = sol.front_gradients(t)
        assert sol.latent * sol.front_speed(t) == pytest.approx(
            sol.k_s * g_s - sol.k_l * g_l, rel=1e-10)
        h = 1e-6 * s
        assert g_s == pytest.approx((sol.solid(s + h, 0, t) - sol.solid(s - h, 0, t)) / (2 * h),
                                    rel=1e-7)
        assert g_l == pytest.approx((sol.liquid(s + h, 0, t) - sol.liquid(s - h, 0, t)) / (2 * h),
                                    rel=1e-7, abs=1e-9)
        # PDE and gradient in each phase, away from the front
        solid_x = rng.uniform(0.02 * s, 0.95 * s, 30)
        liquid_x = rng.uniform(1.05 * s, 2.0, 30)
        for x, k, rc in ((solid_x, sol.k_s, sol.rc_s), (liquid_x, sol.k_l, sol.rc_l)):
            y = np.zeros_like(x)
            res, scale = pde_residual(sol, x, y, t, k, rc, ht=1e-4 * t)
            assert res <= 1e-5 * scale + 1e-12
            err, gscale = grad_error(sol, x, y, t, h=1e-7)
            assert err <= 1e-7 * gscale
    # far field: the initial liquid temperature
    assert sol(1e3, 0.0, 0.01) == pytest.approx(sol.T_i, abs=1e-12)


def test_stefan_1d_profiles():
    """The Neumann formulas for T_s, T_l of stefan-1d written out with erf/erfc."""
    sol = stefan_two_phase()
    t = 0.4
    lam, a_s, nu = sol.lam, 2.0, math.sqrt(2.0)
    x = np.linspace(0.0, 2.0, 201)
    eta = x / (2 * math.sqrt(a_s * t))
    written = np.where(eta < lam, -1 + erf(eta) / math.erf(lam),
                       0.5 - 0.5 * erfc(nu * eta) / math.erfc(nu * lam))
    np.testing.assert_allclose(sol(x, 0.0, t), written, rtol=1e-13, atol=1e-14)


def test_one_phase_liquid_is_at_melting_point():
    sol = stefan_one_phase()
    x = np.linspace(sol.front(0.5), 2.0, 50)
    np.testing.assert_array_equal(sol(x, 0.0, 0.5), sol.T_m)
    np.testing.assert_array_equal(sol.grad(x, 0.0, 0.5)[0], 0.0)


# ---------------------------------------------------------------------------------------------
# Registry and broadcasting
# ---------------------------------------------------------------------------------------------

def test_builtin_registry_names():
    """The case names of docs/cases.md stay (more cases may be added)."""
    assert set(BUILTIN_EXACT) >= {
        "dirichlet-1d", "neumann-1d", "robin-1d", "robin-dirichlet-1d", "dirichlet-2d",
        "neumann-2d", "robin-2d", "mixed-2d", "composite-1d", "contact-1d", "stefan-1d",
        "stefan-1phase-1d"}


def test_every_builtin_case_name_is_written_once_in_its_package():
    """A case is declared in one place: its name is one string literal in references/cases/."""
    names = {case.name for case in case_package.CASES}
    literals = Counter(node.value for path in Path(case_package.__file__).parent.glob("*.py")
                       for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
                       if isinstance(node, ast.Constant) and node.value in names)
    assert literals == Counter(names)


@pytest.mark.parametrize("name", sorted(BUILTIN_EXACT))
def test_broadcasting(name):
    sol = BUILTIN_EXACT[name]()
    x = np.linspace(0.0, 1.0, 7)
    assert np.shape(sol(x, 0.0, 0.05)) == (7,)
    assert np.shape(sol(x[:, None], x[None, :5], 0.05)) == (7, 5)
    gx, gy = sol.grad(x[:, None], x[None, :5], 0.05)
    assert np.shape(gx) == np.shape(gy) == (7, 5)
    assert np.isfinite(float(sol(0.3, 0.2, 0.05)))
