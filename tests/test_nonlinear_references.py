"""The reference methods on nonlinear problems (radiating walls, k(T), rho_c(T)): exact answers,
Newton's quadratic convergence, orders against closed-form and manufactured solutions, steady
against transient-to-steady, and the failures that must be one line (docs/solvers.md,
"Nonlinear problems"). The problems are built here in Python."""
from __future__ import annotations

import dataclasses
from unittest import mock

import numpy as np
import pytest
from scipy.optimize import brentq

from sphfdm.core import registry
from sphfdm.core.domain import Disk
from sphfdm.core.problem import (SIGMA, Dirichlet, Field, Material, Problem, ProblemError, Radiation, Robin,
                                 TemperatureLaw)
from sphfdm.studies.norms import problem_norms

T_WALL, T_INF, EMISSIVITY, K = 600.0, 300.0, 0.8, 10.0
B = 2e-3
"""The k(T) = K (1 + B (T - 300)) of the k(T) problems (W/(m K); 10 to 18 between 300 and 700 K)."""


def _conductivity(k0: float = K, b: float = B) -> TemperatureLaw:
    return TemperatureLaw.parse(f"{k0}*(1 + {b}*(T - 300))", "k")


def _kirchhoff_potential(T, b: float):
    """Phi(T) = K ((T - 300) + b (T - 300)^2 / 2), dPhi/dT = k(T): -div(k grad T) = -lap Phi."""
    return K * ((T - 300.0) + b * (T - 300.0) ** 2 / 2)


def _kirchhoff_temperature(Phi, b: float):
    """The inverse of ``_kirchhoff_potential`` (the root above 300 - 1/b)."""
    return 300.0 + (np.sqrt(1 + 2 * b * Phi / K) - 1) / b if b else 300.0 + Phi / K


def _rod(h: float, b: float = 0.0, rho_c: float = 1e3) -> Problem:
    """Steady rod: T = 600 K at x = 0, at x = 1 a radiating wall (h = 0) or Robin h with
    emissivity 0.8 to 300 K; k = K (1 + b (T - 300)). Without a source the flux is constant and
    Phi(T) linear in x; its end value T_L solves Phi(T0) - Phi(T_L) = h (T_L - T_inf) +
    e sigma (T_L^4 - T_inf^4) (b = 0: T linear, k (T0 - T_L) = ...)."""
    P0 = _kirchhoff_potential(T_WALL, b)
    T_L = brentq(lambda T: P0 - _kirchhoff_potential(T, b) - h * (T - T_INF)
                 - EMISSIVITY * SIGMA * (T ** 4 - T_INF ** 4), T_INF, T_WALL)
    PL = _kirchhoff_potential(T_L, b)
    right = Radiation.of(EMISSIVITY, T_INF) if h == 0 else Robin(Field.constant(h), Field.constant(T_INF), EMISSIVITY)
    return Problem("radiating-rod", (1.0,), Material(_conductivity(b=b) if b else K, rho_c),
                   {"left": Dirichlet(Field.constant(T_WALL)), "right": right}, steady=True,
                   exact=lambda x, y, t, z=None: _kirchhoff_temperature(P0 + (PL - P0) * np.asarray(x), b))


EXACT_TOLERANCE = {"fem-p1": 1e-10, "fem-p2": 1e-10, "fvm": 1e-10}
"""K. FEM: Newton stops at |dT| <= 1e-10 max|T| and is quadratic, so the answer is exact to
rounding (measured <= 2.5e-11 K at n = 3-65). fvm: the sweeps stop at a relative residual of
1e-9 and take one more LU solve, Newton's method on the wall (measured <= 1.5e-12 K, n = 3-129)."""


@pytest.mark.parametrize("h", [0.0, 15.0], ids=["radiation", "robin-emissivity"])
@pytest.mark.parametrize("method", sorted(EXACT_TOLERANCE))
@pytest.mark.parametrize("n", [3, 5, 9, 17, 33])
def test_radiation_exact_on_linear_profiles(method, n, h):
    problem = _rod(h)
    solution = registry.get_method(method).solve(problem, n)
    assert np.max(np.abs(solution.values - problem.exact(solution.x, 0.0, 0.0))) <= EXACT_TOLERANCE[method]
    assert solution.steps >= 2 and solution.dt is None  # a steady run's steps are its iteration count


def test_newton_converges_quadratically():
    """k(T) and a radiating wall together (the consistent Jacobian has the dk/dT and 4 e sigma T^3
    terms): once the correction is below 50 K each is at most 0.01/K times the square of the one
    before (measured 2.2e-3 to 2.3e-3/K: 14.3, 0.46, 4.6e-4, 4.7e-10 K at n = 17), above the
    rounding floor (1e-11 K); a Picard iteration
    (no dk/dT term) gives a ratio that grows like 1/|dT| and fails this."""
    problem = dataclasses.replace(_rod(0.0, B), initial=Field.constant(T_INF))  # the guess: 300 K
    for method in ("fem-p1", "fem-p2"):
        solution = registry.get_method(method).solve(problem, 17)
        steps = solution.diagnostics["newton_corrections"]
        pairs = [(a, b) for a, b in zip(steps, steps[1:]) if a < 50.0 and b > 1e-11]
        assert len(pairs) >= 3 and solution.steps <= 8, steps
        assert all(b <= 0.01 * a * a for a, b in pairs), steps


def _kirchhoff(dim: int) -> Problem:
    """Steady k(T) = K (1 + B (T - 300)), Dirichlet walls, no source: Phi(T) is harmonic, here
    linear in x (1D) or in (x + y)/2 (2D) from Phi(300 K) = 0 to Phi(700 K)."""
    top = _kirchhoff_potential(700.0, B)

    def exact(x, y, t, z=None):
        s = np.asarray(x) if dim == 1 else (np.asarray(x) + np.asarray(y)) / 2
        return _kirchhoff_temperature(top * s, B)

    wall = Dirichlet(Field.function(exact, "kirchhoff", time_dependent=False))
    edges = ("left", "right") if dim == 1 else ("left", "right", "bottom", "top")
    return Problem(f"kirchhoff-{dim}d", (1.0,) * dim, Material(_conductivity(), 1e3), {e: wall for e in edges},
                   steady=True, exact=exact, initial=Field.constant(500.0))


def _order(problem: Problem, method: str, levels) -> float:
    errors = [problem_norms(problem, registry.get_method(method).solve(problem, n))["linf"] for n in levels]
    return float(np.log(errors[-2] / errors[-1]) / np.log((levels[-1] - 1) / (levels[-2] - 1)))


KIRCHHOFF = [("fem-p1", 2, (9, 17, 33), 1.9), ("fem-p2", 1, (5, 9, 17), 2.7), ("fem-p2", 2, (5, 9, 17), 2.7),
             ("fvm", 1, (17, 33, 65), 1.8), ("fvm", 2, (9, 17, 33), 1.8)]
"""The issue's steady thresholds on the L-inf error of the last pair. Measured: Q1 2.01 (2D,
9-33), P2 3.69 (1D, 5-17), Q2 3.90 (2D), fvm 1.96 (1D 33-65), 1.93 (2D 17-33). 1D P1 is left out:
its nodes are exact (next test)."""


@pytest.mark.parametrize("method, dim, levels, least", KIRCHHOFF, ids=[f"{m}-{d}d" for m, d, _, _ in KIRCHHOFF])
def test_kirchhoff_orders(method, dim, levels, least):
    assert _order(_kirchhoff(dim), method, levels) >= least


def test_p1_nodes_exact_for_kirchhoff_1d():
    """1D P1 with k linear in T: the element integral of k(T_h) is exact (2-point Gauss, k(T_h)
    linear), so the discrete flux is the Kirchhoff difference (Phi_{i+1} - Phi_i)/dx and the
    nodes are exact to rounding (measured 1.1e-13 K), as for linear 1D P1."""
    problem = _kirchhoff(1)
    solution = registry.get_method("fem-p1").solve(problem, 9)
    assert problem_norms(problem, solution)["linf"] <= 1e-10


def _manufactured() -> Problem:
    """T = 300 + 50 sin(pi x) e^{-t} with k = 1 + 0.01 (T - 300), rho_c = 1 + 0.005 (T - 300),
    T = 300 K at both ends, q = rho_c(T) dT/dt - d/dx(k(T) dT/dx) derived by hand."""
    k, rho_c = (TemperatureLaw.parse("1 + 0.01*(T - 300)", "k"), TemperatureLaw.parse("1 + 0.005*(T - 300)", "rho_c"))

    def exact(x, y, t, z=None):
        return 300.0 + 50.0 * np.sin(np.pi * x) * np.exp(-t)

    def source(x, y, t, z=None):
        U = 50.0 * np.sin(np.pi * x) * np.exp(-t)
        T_x = 50.0 * np.pi * np.cos(np.pi * x) * np.exp(-t)
        return -rho_c(300.0 + U) * U - 0.01 * T_x ** 2 + k(300.0 + U) * np.pi ** 2 * U

    wall = Dirichlet(Field.constant(300.0))
    return Problem("manufactured-kt", (1.0,), Material(k, rho_c), {"left": wall, "right": wall},
                   initial=Field.function(exact, "T0", time_dependent=False), t_end=0.1,
                   source=Field.function(source, "q"), exact=exact)


TRANSIENT = [("fem-p1", (9, 17, 33), None, 1.8), ("fem-p2", (5, 9, 17), None, 2.7), ("fvm", (9, 17, 33), 0.2, 1.8)]
"""L-inf order of the last pair, default schemes (CN; CN + Richardson for P2), fvm at dt factor
0.2 (4x the default: its errors change by < 1 %, 4x faster). Measured at t_end = 0.1: P1 1.99
(17-33), P2 3.75 (9-17), fvm 1.89 (17-33; 1.89 at the default factor too); 2-3 Newton
iterations, 3-5 sweeps per step."""


@pytest.mark.parametrize("method, levels, factor, least", TRANSIENT, ids=[m for m, *_ in TRANSIENT])
def test_transient_k_and_rho_c_of_T(method, levels, factor, least):
    problem = _manufactured()
    errors = [problem_norms(problem, registry.get_method(method).solve(problem, n, {"dt_factor": factor}))["linf"]
              for n in levels]
    assert np.log(errors[-2] / errors[-1]) / np.log((levels[-1] - 1) / (levels[-2] - 1)) >= least


RADIATING_ORDERS = [("fem-p2", (5, 9, 17), 2.7), ("fvm", (17, 33, 65), 1.8)]
"""k(T) and a radiating end (exact by the Kirchhoff transform, ``_rod``). Measured: P2 3.94
(9-17), fvm 1.99 (33-65); the 1D P1 nodes are exact here too (1.1e-13 K)."""


@pytest.mark.parametrize("method, levels, least", RADIATING_ORDERS, ids=[m for m, _, _ in RADIATING_ORDERS])
def test_radiating_rod_with_k_of_T(method, levels, least):
    assert _order(_rod(0.0, B), method, levels) >= least


def test_radiating_disk_with_k_of_T():
    """Curved domain (fem-p2, curved P2 elements): a disk of radius R = 0.5 with q = 1e5 W/m^3,
    k(T) and a radiating wall. Radially q R / 2 = e sigma (T_R^4 - T_inf^4) fixes T_R, and
    Phi(T) = Phi(T_R) + q (R^2 - r^2) / 4. L-inf order >= 2.7 over n = 17-33 (measured 2.89; P1
    1.83, pre-asymptotic; Newton: 13 iterations from 300 K)."""
    q, R = 1e5, 0.5
    T_R = brentq(lambda T: q * R / 2 - EMISSIVITY * SIGMA * (T ** 4 - T_INF ** 4), T_INF, 2000.0)

    def exact(x, y, t, z=None):
        r2 = (np.asarray(x) - 0.5) ** 2 + (np.asarray(y) - 0.5) ** 2
        return _kirchhoff_temperature(_kirchhoff_potential(T_R, B) + q * (R * R - r2) / 4, B)

    problem = Problem("radiating-disk", (1.0, 1.0), Material(_conductivity(), 1e3),
                      {"outer": Radiation.of(EMISSIVITY, T_INF)}, steady=True, source=Field.constant(q),
                      exact=exact, domain=Disk((0.5, 0.5), R))
    assert _order(problem, "fem-p2", (9, 17, 33)) >= 2.7


@pytest.mark.parametrize("method", ["fem-p2", "fvm"])
def test_steady_equals_transient_to_steady(method):
    """k(T) and a radiating end, rho_c = 10 (alpha = 1-1.6 m^2/s): backward Euler from 450 K to
    t = 20 s (the slowest mode decays at least like exp(-alpha (pi/2)^2 t), by e^-49) reaches the
    steady answer to 1e-3 of the steady run's discretisation error (measured at n = 9: P2 1.1e-13
    K against 4.4e-7 K, 107 steps, 149 Newton iterations; fvm 1.4e-8 K against 5.5e-2 K, 172
    sweeps). fem-p1 is
    left out: its 1D nodes are exact here, there is no discretisation error to compare with."""
    steady = _rod(0.0, B, rho_c=10.0)
    m = registry.get_method(method)
    n = 9
    solution = m.solve(steady, n)
    error = problem_norms(steady, solution)["linf"]
    transient = dataclasses.replace(steady, steady=False, t_end=20.0, initial=Field.constant(450.0))
    late = m.solve(transient, n, {"scheme": "be", "dt_factor": 20.0})
    assert np.max(np.abs(late.values - solution.values)) <= 1e-3 * error


@pytest.mark.parametrize("method", ["fem-p1", "fem-p2", "fvm"])
def test_nonpositive_conductivity_is_a_problem_error(method):
    """k = 10 (1 - 0.002 (T - 300)) vanishes at 800 K; between walls at 300 and 900 K the run must
    fail with the temperature named."""
    k = TemperatureLaw.parse("10*(1 - 0.002*(T - 300))", "k")
    problem = Problem("bad-k", (1.0,), Material(k, 1e3),
                      {"left": Dirichlet(Field.constant(300.0)), "right": Dirichlet(Field.constant(900.0))},
                      steady=True, initial=Field.constant(600.0))
    with pytest.raises(ProblemError, match=r"material k\(T\) = .* at T = .* K"):
        registry.get_method(method).solve(problem, 9)


@pytest.mark.parametrize("case", ["mixed-2d", "robin-1d", "steady-mixed-2d"])
@pytest.mark.parametrize("method", ["fem-p1", "fem-p2", "fvm"])
def test_nonlinear_path_on_a_linear_problem(case, method):
    """The nonlinear code (Newton / sweeps, FiPy's explicit diffusion as div(k grad T^m)) on a
    linear problem forced through it gives the linear code's answer to 1e-12 relative (measured
    4e-16 to 1.3e-14): the same scheme, time levels and boundary terms."""
    problem = registry.load_case(case)
    m = registry.get_method(method)
    linear = m.solve(problem, 9)
    with mock.patch.object(Problem, "nonlinear", property(lambda self: ("forced",))):
        forced = m.solve(problem, 9)
    assert np.max(np.abs(forced.values - linear.values)) <= 1e-12 * np.max(np.abs(linear.values))


@pytest.mark.parametrize("case", [c for c in registry.cases() if "fvm" in registry.methods()
                                  and registry.get_case(c).nonlinear and not registry.get_case(c).steady
                                  and registry.get_case(c).exact is not None and registry.get_case(c).dim <= 2])
def test_fvm_sweeps_from_the_extrapolated_start(case, monkeypatch):
    """A time step's sweeps start from 3T^m - 3T^{m-1} + T^{m-2} (``fvm_nonlinear.SWEEP_START_ORDER``):
    against sweeps from T^m, at n = 17, the answer moves by at most 1e-5 of its discretisation error
    (both meet the same sweep rule; measured <= 5.6e-8, mms-kt-1d) and there are fewer sweeps
    (measured: 51 -> 40 mms-kt-1d, 56 -> 43 mms-kt-2d, 39 -> 27 on both radiating cases)."""
    from sphfdm.references import fvm
    problem = registry.get_case(case)
    method = registry.get_method("fvm")
    extrapolated = method.solve(problem, 17)
    monkeypatch.setattr(fvm, "SWEEP_START_ORDER", 0)
    plain = method.solve(problem, 17)
    error = problem_norms(problem, plain)["linf"]
    assert np.max(np.abs(extrapolated.values - plain.values)) <= 1e-5 * error
    assert extrapolated.diagnostics["sweeps"] < plain.diagnostics["sweeps"]


@pytest.mark.parametrize("method", ["fem-p1", "fem-p2"])
@pytest.mark.parametrize("case", [c for c in registry.cases() if registry.get_case(c).nonlinear
                                  and not registry.get_case(c).steady and registry.get_case(c).exact is not None
                                  and registry.get_case(c).dim <= 2])
def test_fem_newton_from_the_extrapolated_start(case, method, monkeypatch):
    """A time step's Newton starts from 3T^m - 3T^{m-1} + T^{m-2} (``fem_nonlinear.NEWTON_START_ORDER``):
    against Newton from T^m, at n = 17, the answers agree to 1e-9 of the discretisation error (Newton's
    quadratic convergence leaves ~|delta|^2 of each start: measured <= 4.5e-6 at n = 81, fem-p2,
    1.1e-12 K) and there are fewer iterations (measured: 192 -> 130, mms-kt-1d fem-p1 n = 81)."""
    from sphfdm.references import fem_nonlinear
    problem, solver = registry.get_case(case), registry.get_method(method)
    extrapolated = solver.solve(problem, 17)
    monkeypatch.setattr(fem_nonlinear, "NEWTON_START_ORDER", 0)
    plain = solver.solve(problem, 17)
    error = problem_norms(problem, plain)["linf"]
    assert np.max(np.abs(extrapolated.values - plain.values)) <= 1e-9 * error + 1e-12 * np.max(np.abs(plain.values))
    assert extrapolated.diagnostics["newton_iterations"] < plain.diagnostics["newton_iterations"]
