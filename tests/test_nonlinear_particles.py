"""The particle methods on nonlinear problems (solver.nonlinear; docs/method.md, "Nonlinear
problems"): radiating walls, k(T) and rho_c(T), steady and transient, on the box lattice.

The problems are built here in Python (the builtin nonlinear cases live elsewhere). Tolerances:

* the radiation closure on a linear profile: 1e-9 K on T ~ 300-1000 K. The discrete solution is
  the exact line (Eq. 7-8, the FDM band and the SPH interior are exact on linear fields), Newton
  stops at |dT| <= 1e-10 max|T| = 1e-7 K or when the residual is rounding noise, with quadratic
  convergence (the error left is the square of the last update, times the ~2e-3 /K quotient
  measured below), and the LU's rounding is eps * cond * |T| <= 2e-16 * 7e3 * 1e3 = 1.5e-9 K at
  n = 129 in the worst case; measured at most 3.4e-12 K (sph-fdm), 3.8e-12 K (cspm) and
  8.7e-11 K (sph-ghost, whose Newton stops on the rounding rule one update earlier) at n = 9-129;
* orders: the issue's 1.8 for sph-fdm, fitted over n = 17-129 (1D) or 17-65 (2D);
* quadratic convergence: the quotient e_{k+1}/e_k^2 of the Newton updates does not grow (a
  linearly converging iteration's quotient grows like 1/e_k: by 1e2-1e5 per iteration here);
* steady against transient-to-steady: 1e-3 of the steady run's discretisation error.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp
from scipy.optimize import brentq

from sphfdm.core.domain import Disk
from sphfdm.core.lattice import Lattice
from sphfdm.core.problem import (SIGMA, Dirichlet, Field, Interface, Material, Neumann, Problem, ProblemError,
                                 Radiation, Robin, TemperatureLaw, initial_values)
from sphfdm.core.registry import get_method
from sphfdm.solver import stepping
from sphfdm.solver.nonlinear import build_system
from sphfdm.solver.variants import VARIANTS

SPH_FDM = get_method("sph-fdm")


def _fitted_order(levels, errors) -> float:
    """The least-squares slope of log(error) against log(dx), dx = 1/(n - 1)."""
    return float(-np.polyfit(np.log(np.array(levels) - 1.0), np.log(errors), 1)[0])


def _law(text: str) -> TemperatureLaw:
    return TemperatureLaw.parse(text, "material")


def _field(expression, name: str, time_dependent: bool = False) -> Field:
    """A Field from a sympy expression in x, y (and t): lambdified, broadcast to the points."""
    f = sp.lambdify((X, Y, TIME), expression, "numpy")

    def fn(x, y, t, z=None):
        return np.broadcast_to(np.asarray(f(x, y, t), dtype=float), np.broadcast_shapes(np.shape(x), np.shape(y),
                                                                                       np.shape(t))).copy()
    return Field.function(fn, name, time_dependent)


X, Y, TIME = sp.symbols("x y t")


# --- the radiation closure on a linear profile --------------------------------------------------

K_ROD, T_LEFT, EMISSIVITY, T_AMBIENT = 2.0, 1000.0, 0.8, 300.0


def _rod(h: float) -> tuple[Problem, float]:
    """A steady rod on [0, 1], T = 1000 K at the left, radiation (h = 0) or radiation and
    convection at the right, k constant, no source: the exact T is the line to T_L, the root
    of k (T0 - T_L) / L = h (T_L - T_inf) + e sigma (T_L^4 - T_inf^4)."""
    right = (Radiation.of(EMISSIVITY, T_AMBIENT) if h == 0 else
             Robin(Field.constant(h), Field.constant(T_AMBIENT), EMISSIVITY))
    problem = Problem("radiating-rod", (1.0,), Material(K_ROD, 1e3),
                      {"left": Dirichlet(Field.constant(T_LEFT)), "right": right},
                      steady=True, initial=Field.constant(600.0))
    T_L = brentq(lambda T: K_ROD * (T_LEFT - T) - h * (T - T_AMBIENT) - EMISSIVITY * SIGMA * (T ** 4 - T_AMBIENT ** 4),
                 T_AMBIENT, T_LEFT, xtol=1e-13)
    return problem, T_L


@pytest.mark.parametrize("name", ["sph-fdm", "sph-ghost"])
@pytest.mark.parametrize("h", [0.0, 5.0], ids=["radiation", "robin-with-emissivity"])
@pytest.mark.parametrize("n", [9, 17, 33, 65, 129])
def test_radiation_closure_is_exact_on_a_linear_profile(name, h, n):
    """sph-fdm's Eq. 7-8 closure and sph-ghost's mirror relation (the ghost-mirror central
    difference: exact on a line) reproduce the linear rod."""
    problem, T_L = _rod(h)
    solution = get_method(name).solve(problem, n)
    exact = T_LEFT + (T_L - T_LEFT) * solution.x
    assert np.max(np.abs(solution.values - exact)) <= 1e-9
    assert solution.steps == solution.diagnostics["newton_iterations"] >= 2 and solution.dt is None


def _quotients(updates: list[float], floor: float) -> np.ndarray:
    """e_{k+1} / e_k^2 over the Newton updates e_k whose successor is above the rounding ``floor``."""
    e = np.array(updates)
    keep = e[1:] > floor
    return (e[1:] / e[:-1] ** 2)[keep]


def _kirchhoff() -> tuple[Problem, object]:
    """k = k0 (1 + b (T - Tr)), T = 300 K and 800 K at the ends, no source: the Kirchhoff transform
    Phi(T) = k0 ((T - Tr) + b (T - Tr)^2 / 2) is linear in x, so T = Tr + (sqrt(1 + 2 b Phi / k0) - 1) / b."""
    k0, b, Tr, Ta, Tb = 10.0, 2e-3, 300.0, 300.0, 800.0
    problem = Problem("kirchhoff-rod", (1.0,), Material(_law(f"{k0}*(1 + {b}*(T - {Tr}))"), 1e6),
                      {"left": Dirichlet(Field.constant(Ta)), "right": Dirichlet(Field.constant(Tb))},
                      steady=True, initial=Field.constant(500.0))

    def phi(T):
        return k0 * ((T - Tr) + b * (T - Tr) ** 2 / 2)

    def exact(x):
        return Tr + (np.sqrt(1 + 2 * b * (phi(Ta) + (phi(Tb) - phi(Ta)) * x) / k0) - 1) / b
    return problem, exact


@pytest.mark.parametrize("name", ["sph-fdm", "sph-ghost"])
def test_newton_converges_quadratically(name):
    """The updates e_k of the radiating rod (n = 17) and the Kirchhoff rod (n = 65): over the last
    three iterations whose update is above the rounding floor 1e-12 max|T|, the quotient
    e_{k+1}/e_k^2 varies by less than a factor 2 (measured, sph-fdm: 1.78e-3, 1.80e-3, 1.80e-3 /K
    with updates 366, 23, 0.92, 1.5e-3, 4.1e-9 K; 4.6e-4, 5.05e-4, 5.07e-4 /K with updates 391, 93,
    4.0, 7.9e-3, 3.2e-8 K; sph-ghost: 3.1e-3, 3.2e-3, 3.0e-3 /K with updates 370, 49, 8.6, 0.23,
    1.7e-4, 8.6e-11 K on the radiating rod), while e_{k+1}/e_k falls by 1e2-1e5 per iteration."""
    for problem, n in ((_rod(0.0)[0], 17), (_kirchhoff()[0], 65)):
        solution = get_method(name).solve(problem, n)
        q = _quotients(solution.diagnostics["newton_updates"], 1e-12 * np.max(np.abs(solution.values)))[-3:]
        assert len(q) == 3
        assert q.max() <= 2.0 * q.min()
        residuals = solution.diagnostics["newton_residuals"]
        assert residuals[-1] < 1e-6 * residuals[0]


@pytest.mark.parametrize("name", list(VARIANTS))
def test_the_jacobian_is_the_derivative_of_the_residual(name):
    """The analytic Jacobian (pair terms with dk/dT, walls by implicit differentiation or, for
    sph-ghost, the mirror relations' derivatives, corners folded) against central differences
    with dT = 1e-4 K on the 2D case at n = 9 from a wavy field: within 1e-7 of max|J| (measured
    3e-10 for each variant; the differences' own truncation and rounding are about 1e-10)."""
    problem = _steady_2d()
    lattice = Lattice.for_problem(problem, 9)
    T = initial_values(problem, lattice.nodes) + 50 * np.sin(7 * lattice.nodes[:, 0] + 3 * lattice.nodes[:, 1])
    system = build_system(problem, lattice, VARIANTS[name], get_method(name).make_options(), T)
    X = T[system.free]
    _, J, _ = system.residual(X, 0.0, jacobian=True)
    columns = []
    for m in range(system.size):
        dX = np.zeros(system.size)
        dX[m] = 1e-4
        columns.append((system.residual(X + dX, 0.0)[0] - system.residual(X - dX, 0.0)[0]) / 2e-4)
    differences = np.stack(columns, axis=1)
    assert np.max(np.abs(J.toarray() - differences)) <= 1e-7 * np.max(np.abs(differences))


def test_kirchhoff_rod_is_second_order():
    """k(T) steady, Dirichlet ends: sph-fdm's fitted L-inf order over n = 17-129 >= 1.8
    (measured 1.96; last pairs 1.91, 1.97, 1.99)."""
    problem, exact = _kirchhoff()
    levels = (17, 33, 65, 129)
    errors = [np.max(np.abs((s := SPH_FDM.solve(problem, n)).values - exact(s.x))) for n in levels]
    assert _fitted_order(levels, errors) >= 1.8


# --- a transient k(T), rho_c(T) manufactured check in 1D --------------------------------------

def _transient_1d() -> Problem:
    """T = 1000 + 200 cos(pi x / 2) e^-t on [0, 1] to t = 0.5 s, k = 10 (1 + 1e-3 (T - 300)),
    rho_c = 1700 (1 + 5e-4 (T - 1000)); the left wall Dirichlet (exact), the right one radiating
    (e = 0.8) to T_inf(t) with T_inf^4 = T^4 + k(T) dT/dx / (e sigma) there (n = +x), and
    q = rho_c(T) dT/dt - d/dx(k(T) dT/dx)."""
    e = 0.8
    T = 1000 + 200 * sp.cos(sp.pi * X / 2) * sp.exp(-TIME)
    k = 10 * (1 + 1e-3 * (T - 300))
    rho_c = 1700 * (1 + 5e-4 * (T - 1000))
    q = rho_c * sp.diff(T, TIME) - sp.diff(k * sp.diff(T, X), X)
    T_inf = ((T ** 4 + k * sp.diff(T, X) / (e * SIGMA)) ** sp.Rational(1, 4)).subs(X, 1)
    exact = _field(T, "T", True)
    return Problem("transient-k-of-T", (1.0,), Material(_law("10*(1 + 1e-3*(T - 300))"),
                                                        _law("1700*(1 + 5e-4*(T - 1000))")),
                   {"left": Dirichlet(exact), "right": Radiation(Field.constant(0.0), _field(T_inf, "T_inf", True), e)},
                   initial=_field(T.subs(TIME, 0), "T0"), t_end=0.5, source=_field(q, "q", True), exact=exact.fn)


def test_transient_k_of_T_is_second_order():
    """Forward Euler (dt ~ dx^2, so its O(dt) error is O(dx^2)): fitted L-inf order over
    n = 17-129 >= 1.8 (measured 1.95; last pairs 1.82, 2.00, 1.99)."""
    problem = _transient_1d()
    levels = (17, 33, 65, 129)
    errors = []
    for n in levels:
        solution = SPH_FDM.solve(problem, n)
        errors.append(np.max(np.abs(solution.values - problem.exact(solution.x, 0.0, problem.t_end))))
    assert _fitted_order(levels, errors) >= 1.8


# --- 2D steady: k(T), radiation, Neumann and combined Robin walls ----------------------------

def _steady_2d() -> Problem:
    """T = 600 + 150 sin(pi x / 2 + 0.3) (1 + y - y^2) on the unit square, k = 10 (1 + 1e-3 (T - 300)),
    q = -div(k grad T); left Dirichlet, right radiating (e = 0.8, T_inf^4 = T^4 + k dT/dn / (e sigma)),
    bottom Neumann (q_in = k dT/dn), top convection and radiation (e = 0.2, T_inf = 600 K,
    h = (-k dT/dn - e sigma (T^4 - T_inf^4)) / (T - T_inf), 0.38-2.5 W/(m^2 K))."""
    T = 600 + 150 * sp.sin(sp.pi * X / 2 + sp.Rational(3, 10)) * (1 + Y - Y ** 2)
    k = 10 * (1 + 1e-3 * (T - 300))
    q = -(sp.diff(k * sp.diff(T, X), X) + sp.diff(k * sp.diff(T, Y), Y))
    T_inf_right = (T ** 4 + k * sp.diff(T, X) / (sp.Rational(4, 5) * SIGMA)) ** sp.Rational(1, 4)
    h_top = (-k * sp.diff(T, Y) - sp.Rational(1, 5) * SIGMA * (T ** 4 - 600 ** 4)) / (T - 600)
    exact = _field(T, "T")
    return Problem("steady-2d-k-of-T", (1.0, 1.0), Material(_law("10*(1 + 1e-3*(T - 300))"), 1e6),
                   {"left": Dirichlet(exact),
                    "right": Radiation(Field.constant(0.0), _field(T_inf_right, "T_inf"), 0.8),
                    "bottom": Neumann(_field(-k * sp.diff(T, Y), "q_in")),
                    "top": Robin(_field(h_top, "h"), Field.constant(600.0), 0.2)},
                   steady=True, initial=Field.constant(600.0), source=_field(q, "q"), exact=exact.fn)


def test_steady_2d_nonlinear_walls_and_k_of_T_is_second_order():
    """sph-fdm's fitted L-inf order over n = 17, 33, 65 >= 1.8 (measured 1.85, pairs 1.80 and 1.91,
    1.95 from 65 to 129; 5 Newton iterations from T = 600 K)."""
    problem = _steady_2d()
    levels = (17, 33, 65)
    errors = [np.max(np.abs((s := SPH_FDM.solve(problem, n)).values - problem.exact(s.x, s.y, 0.0)))
              for n in levels]
    assert _fitted_order(levels, errors) >= 1.8


# --- steady against transient-to-steady -----------------------------------------------------

def test_steady_equals_transient_to_steady():
    """The 2D problem above, run transient from T = 600 K with backward Euler (dt = 0.5 dx L /
    alpha_max = 2.1e3 s, Newton per step) to t = 2e5 s, about 20 of its slowest time constants
    (~1e4 s: alpha_max = 1.5e-5 m^2/s): it reaches the steady answer to 1e-3 of the steady run's
    discretisation error at n = 17 (measured: 1.6e-7 K against 0.15 K; 97 steps, 163 iterations)."""
    problem = _steady_2d()
    steady = SPH_FDM.solve(problem, 17)
    transient = dataclasses.replace(problem, steady=False, t_end=2e5)
    late = SPH_FDM.solve(transient, 17, {"scheme": "be", "dt_factor": 0.5})
    error = np.max(np.abs(steady.values - problem.exact(steady.x, steady.y, 0.0)))
    assert np.max(np.abs(late.values - steady.values)) <= 1e-3 * error
    assert late.diagnostics["newton_iterations"] >= late.steps


def test_implicit_schemes_run_newton_per_step():
    """cn solves each step by Newton (at least one iteration per step): on the transient 1D
    problem it lands within 2 K (1 % of the 200 K amplitude) of the exact T at n = 33 (measured
    0.096 K in 4 steps, 12 iterations; be, first order in time at dt ~ dx, 4.5 K)."""
    problem = _transient_1d()
    cn = SPH_FDM.solve(problem, 33, {"scheme": "cn"})
    assert np.max(np.abs(cn.values - problem.exact(cn.x, 0.0, problem.t_end))) <= 2.0
    assert cn.diagnostics["newton_iterations"] >= cn.steps


# --- bad input mid-run ----------------------------------------------------------------------

def test_k_of_T_turning_negative_is_a_problem_error_naming_the_temperature():
    """k = 10 (1 - 2e-3 (T - 300)) vanishes at 800 K; a steady rod held at 300 K and 900 K has no
    positive k where it is hottest: Newton's field reaches it (a ProblemError naming T); the same
    rod run transient is refused before it steps (k over the span of its data)."""
    law = _law("10*(1 - 2e-3*(T - 300))")
    problem = Problem("k-turns-negative", (1.0,), Material(law, 1e6),
                      {"left": Dirichlet(Field.constant(300.0)), "right": Dirichlet(Field.constant(900.0))},
                      steady=True, initial=Field.constant(300.0))
    with pytest.raises(ProblemError, match=r"material k\(T\) = .* at T = .* K"):
        SPH_FDM.solve(problem, 17)
    transient = dataclasses.replace(problem, steady=False, t_end=1.0)
    with pytest.raises(ProblemError, match=r"material k\(T\) = .* at T = .* K"):
        SPH_FDM.solve(transient, 17)


def test_T_leaving_the_span_is_a_problem_error():
    """A k(T) rod heated by a source far beyond its data's temperatures: the explicit step chosen
    for the span is refused once T leaves it."""
    problem = Problem("runaway", (1.0,), Material(_law("1 + 1e-3*(T - 300)"), 1.0),
                      {"left": Dirichlet(Field.constant(300.0)), "right": Dirichlet(Field.constant(310.0))},
                      initial=Field.constant(300.0), t_end=1.0, source=Field.constant(1e4))
    with pytest.raises(ProblemError, match="T left the span .* the time step was chosen for"):
        SPH_FDM.solve(problem, 17)


def test_negative_wall_temperature_at_a_radiating_wall_is_a_problem_error():
    """A rod at 10 K cooled by a 1e3 W/m^2 flux out of its left wall, radiating at the right to
    10 K surroundings: the radiating wall's temperature falls through 0 K within the run."""
    problem = Problem("cold-radiator", (1.0,), Material(1.0, 1.0),
                      {"left": Neumann(Field.constant(-1e3)), "right": Radiation.of(1.0, 10.0)},
                      initial=Field.constant(10.0), t_end=1.0)
    with pytest.raises(ProblemError, match="boundary right radiates|boundary right: the wall temperature"):
        SPH_FDM.solve(problem, 17)


# --- what is refused, and the baselines -------------------------------------------------------

def test_refusals_are_one_line():
    radiating = {"left": Dirichlet(Field.constant(500.0)), "right": Radiation.of(0.8, 300.0)}
    interface = Problem("radiating-interface", (1.0,), Material(1.0, 1.0), radiating, steady=True,
                        interface=Interface(0.5, Material(2.0, 1.0)))
    disk = Problem("radiating-disk", (2.0, 2.0), Material(1.0, 1.0), {"outer": Radiation.of(0.8, 300.0)},
                   steady=True, domain=Disk((1.0, 1.0), 1.0))
    for problem, phrase in ((interface, "one medium"), (disk, "box lattice")):
        for name in ("sph-fdm", "sph", "cspm"):
            reason = get_method(name).supports(problem)
            assert reason is not None and phrase in reason and "\n" not in reason
    ghost = get_method("sph-ghost")
    assert "interface counterpart" in ghost.supports(interface) and "straight walls" in ghost.supports(disk)
    assert ghost.supports(_rod(0.0)[0]) is None


@pytest.mark.parametrize("name", [name for name in VARIANTS if name != "sph-fdm"])
def test_baselines_solve_nonlinear_problems(name):
    """The baselines take the same machinery (their own rows and closures with k_ij and k(T0), or
    sph-ghost's mirror relations): cspm's Eq. 7-8 closures and sph-ghost's mirrors are exact on
    the radiating rod (1e-9 K, as sph-fdm); sph's two-point closure is first order (measured
    6-8 K at n = 9-129) and only finite is asked of it."""
    problem, T_L = _rod(0.0)
    solution = get_method(name).solve(problem, 33)
    error = np.max(np.abs(solution.values - (T_LEFT + (T_L - T_LEFT) * solution.x)))
    assert error <= 1e-9 if name != "sph" else np.isfinite(error)


def test_sph_ghost_normalised_converges_and_raw_stalls():
    """sph-ghost on the 2D case (k(T), radiating, Neumann, convecting + radiating walls) over
    n = 17, 33, 65. Normalised, its fitted L-inf order is >= 1.5 (measured 1.68, errors 0.450,
    0.143, 0.0438 K, pairs 1.65, 1.71, and 1.75 to n = 129): below sph-fdm's 1.8 because a corner
    ghost's radiating wall value is the nearest wall particle's, not the foot's (solver.ghosts),
    asked at 1.5 so that a loss of a quarter order fails. Raw (its default), it stalls as on
    linear 2D problems (measured 0.08, errors 1.03, 0.947, 0.926 K), asked below 1 so that the
    finding is held."""
    problem = _steady_2d()
    levels = (17, 33, 65)
    ghost = get_method("sph-ghost")
    for normalize, holds in ((True, lambda order: order >= 1.5), (False, lambda order: order < 1.0)):
        errors = [np.max(np.abs((s := ghost.solve(problem, n, {"normalize": normalize})).values
                                - problem.exact(s.x, s.y, 0.0))) for n in levels]
        assert holds(_fitted_order(levels, errors))


def test_sph_ghost_explicit_step_is_bounded_where_its_radiating_mirrors_are_stiffest():
    """A rod at 300 K whose walls radiate from 3000 K surroundings (e = 1, k = rho_c = 1): a
    radiating mirror's weight on its wall particle, -2 d (h + 4 e sigma T_w^3)/k, grows with T_w,
    so the explicit step is the frozen operator's limit at the span's top (measured
    0.0024 dx^2/alpha at n = 17, against 0.46 at the initial field); at C = 1 the run stays in
    the span, bounded by T_inf (measured 386-2998 K)."""
    problem = Problem("heated-by-radiation", (1.0,), Material(1.0, 1.0),
                      {"left": Radiation.of(1.0, 3000.0), "right": Radiation.of(1.0, 3000.0)},
                      initial=Field.constant(300.0), t_end=0.02)
    lattice = Lattice.for_problem(problem, 17)
    ghost = get_method("sph-ghost")
    system = build_system(problem, lattice, VARIANTS["sph-ghost"], ghost.make_options(),
                          initial_values(problem, lattice.nodes))
    alpha = problem.alpha_max()
    hot = stepping.stable_dt(system.frozen_operator(alpha, np.full(system.size, problem.temperature_span()[1]), 0.0))
    cold = stepping.stable_dt(system.frozen_operator(alpha, np.full(system.size, 300.0), 0.0))
    solution = ghost.solve(problem, 17, {"dt_factor": 1.0})
    assert hot < 0.1 * cold and solution.dt <= hot
    assert 300.0 < solution.values.min() and solution.values.max() < 3000.0


def test_three_dimensional_box_solves():
    """3D falls out of the same code (faces, edges, corners by level; BiCGSTAB solves): a steady
    cube held at 1000 K on the left and radiating elsewhere lies between T_inf and 1000 K (a smoke
    test: no exact solution; the 3D orders are not measured)."""
    edges = ("left", "right", "bottom", "top", "front", "back")
    walls = {e: Radiation.of(0.8, 300.0) for e in edges}
    walls["left"] = Dirichlet(Field.constant(1000.0))
    problem = Problem("radiating-cube", (1.0, 1.0, 1.0), Material(_law("10*(1 + 1e-3*(T - 300))"), 1e4), walls,
                      steady=True, initial=Field.constant(700.0))
    solution = SPH_FDM.solve(problem, 9)
    assert 300.0 < solution.values.min() and solution.values.max() <= 1000.0 + 1e-9
