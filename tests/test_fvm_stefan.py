"""Tests of references.fvm_stefan (fvm with a phase change: enthalpy method, backward Euler,
enthalpy-consistent Picard; FiPy's diffusion operator assembled once, scipy banded solves).

Measured with the defaults (eps = 2 dx |T_m - T_wall|/L = dx x 1 K/m, dt = 0.05 dx L/alpha_max,
TOL 1e-10), t 0.01 -> 1.01; "front" is |s - s_exact| at t_end, "front(t) max" the max over all
steps, linf the cell-centre T error at t_end; orders are least-squares slopes over n = 21-161:

    stefan-1d         n = 21       41       81       161     (321)    order
      front           5.28e-3  2.38e-3  1.52e-3  1.08e-3            0.75
      front(t) max    1.22e-2  6.74e-3  3.98e-3  2.11e-3            0.84
      T linf          4.58e-3  3.73e-3  1.97e-3  1.36e-3  (3.6e-4)  0.62
      Picard max/mean 10/5.2   9/5.1    9/5.0    10/4.8
      run             0.3 s    0.5 s    1.2 s    3.3 s    (5-7 s)
    stefan-1phase-1d
      front           5.54e-3  1.13e-3  1.11e-4  1.08e-4            2.04
      front(t) max    1.07e-2  6.95e-3  2.43e-3  1.19e-3            1.08
      T linf          2.07e-2  1.20e-2  6.17e-3  3.11e-3            0.92
      Picard max/mean 2/1.11 at every level; run 0.09, 0.12, 0.27, 0.55 s

So about first order, as expected of an enthalpy method: the front at one instant depends on
where the T_m crossing sits in its cell (the staircase of the enthalpy method), hence the
irregular pairwise orders; the max over time is smoother. In the one-phase case T linf is
eps/2 at the far-field wall side: the liquid at exactly T_m has H = latent, which the smoothed
curve reads as T_m + ~eps/2 (first order because eps ~ dx). The same effect makes the right
wall (held at T_m) draw heat out of that liquid: its inflow is -0.12, -0.088, -0.063, -0.044
at n = 21...161 (exact 0; order 0.5), while the left-wall inflow is within 2.2 %, 0.4 %, 0.2 %,
0.07 % of the exact one (two-phase: both walls within 0.5 %).

eps dependence at n = 81 (eps in K; default 0.0125; "apparent": plain apparent heat capacity,
T^{k+1} = T~, same matrix and residual):

    eps        stefan-1d front / T linf / Picard max    apparent     stefan-1phase-1d front / T linf
    0.1        2.37e-3 / 8.74e-3 / 8                    same         1.58e-2 / 2.86e-2
    0.05       7.66e-4 / 4.55e-3 / 9                    same (14 it) 2.16e-3 / 2.09e-2
    0.02       2.65e-4 / 1.89e-3 / 9                    fails step 0 4.17e-4 / 9.74e-3
    0.0125     1.51e-3 / 1.96e-3 / 9                    fails step 0 1.84e-4 / 6.17e-3
    0.005      1.10e-3 / 1.77e-3 / 9                    fails step 0 1.68e-3 / 2.49e-3
    0.002      2.64e-3 / 2.69e-3 / 9                    fails step 0 1.59e-3 / 1.16e-3
    0.001      3.19e-3 / 2.84e-3 / 9                    fails step 0 1.46e-3 / 1.36e-3

Large eps smears the front (bias ~ eps: 2.4e-3 at 0.1), small eps makes the crossing a
staircase (front(t) max 2.4e-3 at eps 0.1 -> 7.3e-3 at 0.001); the Picard count of the
enthalpy-consistent update does not depend on eps, while the apparent-capacity update fails
to converge (50 iterations) once eps < ~2 dx K/m on the two-phase case (liquid cells cooling
into the interval oscillate between the phases). In the one-phase case (liquid starting inside
the interval) both updates converge in <= 2 iterations.

Energy: the defect |Delta E - Q|/|Q| with Q from the scheme's wall face gradients is 1e-14 ...
6e-13 (the Picard residual left; the scheme is conservative). Tolerances below: orders
strictly decreasing errors (the issue); fitted orders within [0.5, 2.2] (first order expected,
measured 0.62-2.04); Picard max <= 12 (measured 10) / <= 3 (measured 2); energy defect < 1e-10.
"""
from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest
from fipy import CellVariable, DiffusionTerm, FaceVariable, TransientTerm
from fipy.solvers.scipy import LinearLUSolver
from scipy.linalg import solve_banded

from sphfdm.references import fvm, fvm_stefan
from sphfdm.core.front import EnthalpyLaw
from sphfdm.references.fvm_stefan import FiPyOperator, crossing, solve_fvm_stefan
from sphfdm.references.options import EnthalpyReferenceOptions
from sphfdm.core.front import PicardError
from sphfdm import registry
from sphfdm.core.problem import Field, Interface, Material, Neumann, ProblemError
from sphfdm.core.schemes import get_scheme
from sphfdm.studies.norms import problem_norms
from sphfdm.studies.orders import fit_order

from registries import phase_change_cases

LEVELS = (21, 41, 81, 161)
BUILDERS = phase_change_cases()


@lru_cache(maxsize=None)
def problem(name: str):
    return BUILDERS[name]()


@lru_cache(maxsize=None)
def solve(name: str, n: int, **options):
    return registry.solve(problem(name), n, "fvm", **options)


# ------------------------------------------------------------------------------------------
# pieces
# ------------------------------------------------------------------------------------------

def test_enthalpy_law_inverse_and_slope():
    law = EnthalpyLaw(T_m=0.2, eps=0.05, latent=2.0, rc_s=1.5, rc_l=0.8, k_s=2.0, k_l=1.0)
    T = np.linspace(-1.0, 1.0, 4001)
    H = law.enthalpy(T)
    assert np.all(np.diff(H) > 0)
    np.testing.assert_allclose(law.temperature(H), T, rtol=0, atol=1e-12)
    mid = 0.5 * (T[1:] + T[:-1])
    np.testing.assert_allclose(np.diff(H) / np.diff(T), law.capacity(mid), rtol=1e-6)
    assert law.enthalpy(np.array([0.2 + 0.025]))[0] == pytest.approx(2.0 + 0.8 * 0.025, rel=1e-14)
    assert law.conductivity(np.array([-1.0, 0.2, 1.0])) == pytest.approx([2.0, 1.5, 1.0])


def test_fipy_operator_is_fipys_diffusion_matrix():
    """The banded operator rebuilt from the face weights read off FiPy's unit matrix equals
    FiPy's own assembly of DiffusionTerm(k.harmonicFaceValue) for a non-uniform k, and one
    Picard linear step equals FiPy's solve of TransientTerm(H') == DiffusionTerm + source."""
    mesh, dx = fvm.make_mesh(problem("stefan-1d"), 11)
    op = FiPyOperator(mesh)
    rng = np.random.default_rng(3)
    k_cells = rng.uniform(0.5, 3.0, op.N)
    gl, gr = -1.0, 0.7
    T = CellVariable(mesh=mesh, value=0.0, hasOld=True)
    g = FaceVariable(mesh=mesh, value=0.0)
    g.setValue(gl, where=mesh.facesLeft.value)
    g.setValue(gr, where=mesh.facesRight.value)
    T.constrain(g, where=mesh.facesLeft | mesh.facesRight)
    k = CellVariable(mesh=mesh, value=k_cells)
    np.testing.assert_allclose(np.asarray(k.harmonicFaceValue.value)[1:-1], op.face_k(k_cells), rtol=1e-14)
    eq = DiffusionTerm(coeff=k.harmonicFaceValue)
    eq.cacheMatrix()
    eq.cacheRHSvector()
    eq.sweep(var=T, solver=LinearLUSolver(tolerance=1e-12, iterations=10))
    M = eq.matrix.matrix.toarray()
    ab = op.banded(k_cells, np.zeros(op.N))
    dense = np.diag(ab[1]) + np.diag(ab[0, 1:], 1) + np.diag(ab[2, :-1], -1)
    np.testing.assert_allclose(dense, -M, rtol=1e-13, atol=0)
    rhs = np.zeros(op.N)
    rhs[0], rhs[-1] = k_cells[0] * op.w_left * gl, k_cells[-1] * op.w_right * gr
    np.testing.assert_allclose(-np.asarray(eq.RHSvector), rhs, rtol=1e-13)
    u = rng.normal(size=op.N)
    np.testing.assert_allclose(op.flux_sum(u, k_cells, gl, gr), M @ u - np.asarray(eq.RHSvector),
                               rtol=1e-12, atol=1e-12)
    # one linearised step: V H' (T - T^k)/dt + V (H^k - H^n)/dt = div(k grad T)
    dt, Hp, Tk, src = 0.01, rng.uniform(1.0, 20.0, op.N), rng.normal(size=op.N), rng.normal(size=op.N)
    T.setValue(Tk)
    T.updateOld()
    step = TransientTerm(coeff=CellVariable(mesh=mesh, value=Hp)) == \
        DiffusionTerm(coeff=k.harmonicFaceValue) + CellVariable(mesh=mesh, value=src)
    step.solve(var=T, dt=dt, solver=LinearLUSolver(tolerance=1e-12, iterations=10))
    a = dx * Hp / dt
    mine = solve_banded((1, 1), op.banded(k_cells, a), a * Tk + dx * src + rhs)
    np.testing.assert_allclose(mine, np.asarray(T.value), rtol=1e-10, atol=1e-12)


def test_crossing_is_linear_between_centres_and_walls():
    x = np.array([0.0, 0.05, 0.15, 0.25, 0.3])
    assert crossing(x, np.array([-1.0, -0.5, 0.5, 1.0, 2.0]), 0.0) == pytest.approx(0.1)
    assert crossing(x, np.array([-1.0, 1.0, 2.0, 3.0, 4.0]), 0.0) == pytest.approx(0.025)
    assert np.isnan(crossing(x, -np.ones(5), 0.0))


# ------------------------------------------------------------------------------------------
# convergence on the Stefan cases
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(BUILDERS))
def test_front_and_temperature_errors_decrease_with_n(name):
    p = problem(name)
    sols = [solve(name, n) for n in LEVELS]
    dxs = [s.dx for s in sols]
    series = {"front": [problem_norms(p, s)["front_error"] for s in sols],
              "front(t) max": [s.front.history_error for s in sols],
              "linf": [problem_norms(p, s)["linf"] for s in sols]}
    for label, errors in series.items():
        assert np.all(np.diff(errors) < 0), f"{name} {label}: {errors}"
        order = fit_order(dxs, errors).order
        assert 0.5 <= order <= 2.2, f"{name} {label}: fitted order {order} ({errors})"
    assert series["front"][-1] < 2e-3 and series["linf"][-1] < 4e-3


@pytest.mark.parametrize("name, max_iter", [("stefan-1d", 12), ("stefan-1phase-1d", 3)])
def test_picard_iterations_are_bounded_and_energy_is_conserved(name, max_iter):
    for n in LEVELS:
        sol = solve(name, n)
        picard = sol.diagnostics["picard"]
        assert picard["max"] <= max_iter and picard["mean"] <= 6, (n, picard)
        assert sol.energy.error < 1e-10, (n, sol.energy)


@pytest.mark.parametrize("name", list(BUILDERS))
def test_wall_inflow_against_the_exact_solution(name):
    """The left (cold) wall inflow converges to the exact one; in the one-phase case the right
    wall held at T_m draws latent heat out of the smoothed liquid (module doc of the tests)."""
    rel_left, right = [], []
    for n in LEVELS:
        e = solve(name, n).energy
        rel_left.append(abs(e.wall_inflow_left / e.wall_inflow_exact_left - 1.0))
        right.append(abs(e.wall_inflow_right - e.wall_inflow_exact_right))
    assert rel_left[-1] < 2e-3 and rel_left[-1] < rel_left[0], rel_left
    assert np.all(np.diff(right) < 0), right
    assert right[-1] < (0.05 if name == "stefan-1phase-1d" else 1e-3), right


def test_mushy_width_and_the_apparent_capacity_update():
    p, n = problem("stefan-1d"), 81
    fronts = {}
    for eps in (0.05, 0.002):
        sol = solve("stefan-1d", n, mushy=eps)
        assert sol.diagnostics["mushy"] == eps and sol.options["mushy"] == eps
        assert sol.diagnostics["picard"]["max"] <= 12
        fronts[eps] = problem_norms(p, sol)["front_error"]
    assert fronts[0.05] < 1.5e-3 and fronts[0.002] < 4e-3, fronts
    # the plain apparent-capacity update: same fixed point where it converges (wide interval),
    # loud failure at the default width (eps = 0.0125 at n = 81)
    wide = solve_fvm_stefan(p, 41, EnthalpyReferenceOptions(mushy=0.1), update="temperature")
    ref = solve_fvm_stefan(p, 41, EnthalpyReferenceOptions(mushy=0.1))
    np.testing.assert_allclose(wide.values, ref.values, rtol=0, atol=1e-8)
    with pytest.raises(PicardError, match="fvm enthalpy: Picard did not converge in 50 iterations"):
        solve_fvm_stefan(p, n, update="temperature")


def test_unconverged_picard_fails_loudly(monkeypatch):
    monkeypatch.setattr(fvm_stefan, "MAX_ITER", 2)
    with pytest.raises(PicardError, match=r"Picard did not converge in 2 iterations at step 1 \(t = "):
        solve_fvm_stefan(problem("stefan-1d"), 21)


# ------------------------------------------------------------------------------------------
# layout, options, errors
# ------------------------------------------------------------------------------------------

def test_solution_layout_and_front_history():
    p, n = problem("stefan-1d"), 41
    sol = solve("stefan-1d", n)
    dx = 1.0 / (n - 1)
    assert sol.method == "fvm" and sol.dofs == 80 == len(sol.values)
    np.testing.assert_allclose(sol.x, (np.arange(80) + 0.5) * dx)
    assert sol.volumes.sum() == pytest.approx(2.0)
    assert sol.options == {"scheme": "be", "dt_factor": get_scheme("be").rule("reference-enthalpy").factor,
                           "mushy": 2.0 * dx * 1.0 / 2.0}
    assert sol.steps == int(np.ceil(1.0 / (0.05 * dx * 2.0 / 2.0) - 1e-9))
    assert sol.dt * sol.steps == pytest.approx(1.0)
    t, s = sol.front.times, sol.front.positions
    assert t[0] == p.t_start and t[-1] == p.t_end and len(t) == len(s) == sol.steps + 1
    assert s[-1] == sol.front.position
    assert s[0] == pytest.approx(p.phase_change.front, abs=dx)
    assert sol.front.error == abs(sol.front.position - p.exact_front(p.t_end))
    assert np.all(sol.band[np.abs(sol.x - sol.front.position) < 2 * dx]) and sol.band[0] and sol.band[-1]
    assert not sol.band[np.argmin(np.abs(sol.x - 0.6))]
    interp = sol.interpolant(np.array([0.0, sol.x[10], 2.0]))
    assert interp == pytest.approx([-1.0, float(sol.values[10]), float(p.exact(2.0, 0.0, p.t_end))])
    norms = problem_norms(p, sol)
    assert norms["front_error"] == sol.front.error and norms["energy_error"] == sol.energy.error


@pytest.mark.parametrize("options, match", [({"scheme": "cn"}, "Crank-Nicolson oscillates on the enthalpy jump"),
                                            ({"mushy": 0.0}, "mushy width must be > 0"),
                                            ({"dt_factor": -1.0}, "option .dt_factor.: -1.0 is outside")])
def test_bad_phase_change_options_are_clear_errors(options, match):
    with pytest.raises(ProblemError, match=match):
        registry.solve(problem("stefan-1d"), 21, "fvm", **options)


def test_unsupported_phase_change_problems_are_clear_errors():
    p = problem("stefan-1phase-1d")
    with pytest.raises(ProblemError, match="right wall must be Dirichlet"):
        registry.solve(replace(p, boundaries={**p.boundaries, "right": Neumann(Field.constant(0.0))}), 21, "fvm")
    with pytest.raises(ProblemError, match="fixed interface together with a phase change"):
        registry.solve(replace(p, interface=Interface(1.5, Material(1.0, 1.0))), 21, "fvm")
