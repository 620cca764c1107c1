"""fem-p1 with a phase change: the enthalpy method of ``references.fem_stefan`` (P1, lumped mass,
backward Euler, enthalpy-consistent Picard) on stefan-1d and stefan-1phase-1d (t 0.01 -> 1.01).

Measured with the defaults (eps = 8 dx |T_m - T_w| / L = 4 dx, dt = 0.05 dx L / alpha_max),
n = 21, 41, 81, 161, 321 on [0, 2]; pairwise orders, least-squares slope (LS) over all five:

    stefan-1d         front_error  3.46e-3 1.87e-3 7.67e-4 4.14e-4 1.86e-4  0.89 1.29 0.89 1.16  LS 1.06
                      T Linf       1.84e-2 9.03e-3 4.44e-3 2.02e-3 1.13e-3  1.02 1.02 1.14 0.84  LS 1.02
                      max_t |s - s_exact| 1.36e-2 3.45e-3 4.75e-3 2.40e-3 1.12e-3 (early transient)
    stefan-1phase-1d  front_error  7.36e-2 1.51e-2 1.58e-3 2.33e-5 6.05e-5  2.28 3.25 6.09 -1.38
                      max_t |s - s_exact| 7.36e-2 1.51e-2 5.13e-3 2.48e-3 9.40e-4  2.28 1.56 1.05 1.40
                      T Linf       2.67e-2 2.86e-2 2.09e-2 1.20e-2 6.17e-3  -0.10 0.45 0.80 0.96

So about first order, as expected of an enthalpy baseline. The one-phase front error at
t_end falls fast at coarse levels (the mushy width eps = 4 dx dominates there) and then sits at
the node-passing "staircase" noise (2e-5 .. 6e-5); the history maximum shows the first order.
The one-phase T Linf is the superheat of the liquid: T_i = T_m is the middle of the centred
mushy interval, so the liquid (initialised from the sharp enthalpy latent) reads up to T_m +
eps/2, and the far-field wall held at T_m draws latent heat (right-wall inflow -0.21, -0.16,
-0.12, -0.087 at n = 21..161 against 0 exact, ~sqrt(eps)); the left-wall inflow converges at
first order (relative error 2.2e-2, 2.2e-2, 1.2e-2, 6.1e-3).

Dependence on eps (front_error at t_end, same levels; stefan-1d | stefan-1phase-1d):

    eps fixed 0.1      6.8e-4 1.9e-3 2.2e-3 2.5e-3 2.7e-3  saturates | 1.7e-2 1.5e-2 1.5e-2 1.5e-2 1.6e-2
    eps fixed 0.05     2.5e-3 1.6e-4 7.7e-4 1.2e-3 1.4e-3  saturates | 2.0e-3 1.3e-3 1.6e-3 1.8e-3 1.9e-3
    eps fixed 0.01     1.4e-2 3.1e-3 8.4e-4 2.4e-4 1.2e-4  LS 1.73    | 3.0e-3 1.5e-3 4.9e-4 8.1e-5 6.2e-5
    eps = 1 dx         2.5e-3 1.5e-3 6.1e-4 2.8e-4 4.1e-4  LS 0.76    | 2.0e-3 2.4e-4 4.2e-4 6.4e-5 8.6e-5
    eps = 2 dx         6.8e-4 1.6e-4 2.8e-4 1.6e-4 3.1e-5  LS 0.89    | 1.7e-2 1.3e-3 4.6e-5 8.2e-5 1.2e-5
    eps = 4 dx (def.)  3.5e-3 1.9e-3 7.7e-4 4.1e-4 1.9e-4  LS 1.06    | 7.4e-2 1.5e-2 1.6e-3 2.3e-5 6.1e-5
    eps = 8 dx         7.1e-3 4.3e-3 2.2e-3 1.2e-3 6.1e-4  LS 0.89    | 2.6e-1 7.1e-2 1.5e-2 1.8e-3 6.1e-5

and T Linf: a fixed eps stalls (stefan-1d 9e-3 at eps = 0.1, 4.2e-3 at 0.05, 9e-4 at 0.01;
stefan-1phase-1d ~eps/2: 2.9e-2, 2.1e-2, 5.0e-3), eps ∝ dx gives first order (stefan-1d LS
0.75, 0.96, 1.02, 1.04 for 1, 2, 4, 8 dx; stefan-1phase-1d 0.94, 0.81, 0.55, 0.47, lower for
wider eps because of the eps/2 superheat). A fixed eps converges to the mushy-zone model, not
to the sharp Stefan solution; eps <= 2 dx resolves the interval by fewer than ~2 nodes and
the front error at t_end becomes irregular (staircase). 4 dx is the smallest width at which
both stefan-1d errors decrease at every level, hence the default.

Time step: with C = 0.05 the temporal part of the stefan-1d front error is ~10 % (a C/4 rerun:
3.87e-3 2.09e-3 8.70e-4 4.62e-4 2.09e-4), the same at every level; T Linf is unchanged to 3
digits. Picard: 7-8 iterations per step at most on stefan-1d (tolerance 1e-10 of the enthalpy
scale), 2 on stefan-1phase-1d (equal k and rho_c: the linearisation is exact inside the
interval); energy_error 1e-15 .. 5e-13 (the FE reaction makes the balance exact up to the
Picard residual). Run times (2-core machine) stefan-1d 0.4 / 0.9 / 2.1 / 4.6 s at n = 41 /
81 / 161 / 321, stefan-1phase-1d 0.06 / 0.15 / 0.3 / 0.7 s.
"""
from __future__ import annotations

import numpy as np
import pytest
from skfem import ElementLineP1

from sphfdm.references import fem_stefan
from sphfdm.core.front import PicardError
from sphfdm.references.fem_assembly import _at_quadrature, _diffusion, build_basis
from sphfdm.core.front import EnthalpyLaw
from sphfdm.references.fem_stefan import crossing, solve_fem_stefan, tridiagonal_stiffness
from sphfdm.references.options import EnthalpyReferenceOptions
from sphfdm.core.problem import ProblemError
from sphfdm.core.registry import solve
from sphfdm.core.schemes import get_scheme
from sphfdm.references.cases.stefan import stefan_1d, stefan_1phase_1d
from sphfdm.studies.norms import problem_norms

from registries import phase_change_cases

CASES = phase_change_cases()
LEVELS = (41, 81, 161)


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name, build in CASES.items():
        problem = build()
        out[name] = (problem, [solve(problem, n, "fem-p1") for n in LEVELS])
    return out


def _orders(dx, e):
    return np.log(np.array(e[:-1]) / np.array(e[1:])) / np.log(np.array(dx[:-1]) / np.array(dx[1:]))


def _ls(dx, e):
    return float(np.polyfit(np.log(dx), np.log(e), 1)[0])


# ------------------------------------------------------------------------------------------
# pieces
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("rc_s, rc_l", [(1.0, 1.0), (1.5, 0.5), (0.5, 2.0)])
def test_enthalpy_law(rc_s, rc_l):
    """H continuous and increasing, T(H(T)) = T, H' = dH/dT, the sharp branches outside the
    interval, f in [0, 1] and k between k_s and k_l."""
    law = EnthalpyLaw(T_m=0.3, eps=0.1, latent=2.0, rc_s=rc_s, rc_l=rc_l, k_s=2.0, k_l=1.0)
    T = np.linspace(-1.0, 1.5, 25001)
    H = law.enthalpy(T)
    assert np.all(np.diff(H) > 0) and np.max(np.abs(np.diff(H))) < 1e-2
    np.testing.assert_allclose(law.temperature(H), T, rtol=0, atol=1e-12)
    d = 1e-7
    inner = np.abs(np.abs(T - 0.3) - 0.05) > 2 * d  # away from the kinks
    fd = (law.enthalpy(T + d) - law.enthalpy(T - d)) / (2 * d)
    np.testing.assert_allclose(law.capacity(T)[inner], fd[inner], rtol=1e-6)
    solid, liquid = T < 0.25, T > 0.35
    np.testing.assert_allclose(H[solid], rc_s * (T[solid] - 0.3), atol=1e-14)
    np.testing.assert_allclose(H[liquid], 2.0 + rc_l * (T[liquid] - 0.3), atol=1e-13)
    f, k = law.fraction(T), law.conductivity(T)
    assert f.min() == 0 and f.max() == 1 and np.all(np.diff(f) >= 0)
    assert np.all((k >= 1.0) & (k <= 2.0))


def test_tridiagonal_stiffness_is_the_scikit_fem_assembly():
    basis = build_basis(stefan_1d(), 11, 1)
    assert isinstance(basis.elem, ElementLineP1)
    k_e = np.random.default_rng(1).uniform(0.5, 2.0, basis.nelems)
    K = _diffusion.assemble(basis, k=_at_quadrature(basis, k_e)).toarray()
    diag, off = tridiagonal_stiffness(k_e, np.diff(basis.doflocs[0]))
    np.testing.assert_allclose(K, np.diag(diag) + np.diag(off, 1) + np.diag(off, -1), rtol=0, atol=1e-12)


def test_crossing_is_linear_interpolation():
    x = np.linspace(0, 2, 41)
    assert crossing(x, -1 + x / 0.7321, 0.0) == pytest.approx(0.7321, rel=1e-13)
    assert np.isnan(crossing(x, -1 + 0 * x, 0.0))


# ------------------------------------------------------------------------------------------
# convergence, energy, Picard
# ------------------------------------------------------------------------------------------

def test_stefan_1d_converges_at_about_first_order(runs):
    """Front error and T Linf strictly decrease; LS orders (measured 1.09 and 1.08 over n = 41,
    81, 161) in [0.7, 1.6] and [0.8, 1.4]."""
    problem, sols = runs["stefan-1d"]
    dx = [s.dx for s in sols]
    front = [s.front.error for s in sols]
    linf = [problem_norms(problem, s)["linf"] for s in sols]
    assert np.all(np.diff(front) < 0) and np.all(np.diff(linf) < 0), (front, linf)
    assert 0.7 <= _ls(dx, front) <= 1.6, front
    assert 0.8 <= _ls(dx, linf) <= 1.4, linf
    assert front[-1] < 6e-4 and linf[-1] < 3e-3


def test_stefan_1phase_1d_converges(runs):
    """Front error at t_end strictly decreasing (1.5e-2, 1.6e-3, 2.3e-5: the coarse-level mushy
    width, then staircase noise); the history maximum max_t |s - s_exact| at first order on the
    finest pair (measured 1.05, bound [0.8, 1.6]); T Linf decreasing (orders 0.45, 0.80) and
    below the eps/2 superheat bound."""
    problem, sols = runs["stefan-1phase-1d"]
    dx = [s.dx for s in sols]
    front = [s.front.error for s in sols]
    history = [s.front.history_error for s in sols]
    linf = [problem_norms(problem, s)["linf"] for s in sols]
    assert np.all(np.diff(front) < 0) and np.all(np.diff(history) < 0) and np.all(np.diff(linf) < 0)
    assert 0.8 <= _orders(dx, history)[-1] <= 1.6, history
    assert _orders(dx, linf)[-1] >= 0.6, linf
    assert all(e <= 0.5 * s.diagnostics["mushy"] * 1.01 for e, s in zip(linf, sols)), linf


def test_fixed_mushy_width_saturates(runs):
    """stefan-1d, eps = 0.05 fixed: T Linf stalls from n = 81 to 161 (4.44e-3 -> 4.38e-3) while
    the default eps = 4 dx halves it (4.44e-3 -> 2.02e-3)."""
    problem, sols = runs["stefan-1d"]
    fixed = [problem_norms(problem, solve(problem, n, "fem-p1", mushy=0.05))["linf"] for n in (81, 161)]
    default = [problem_norms(problem, s)["linf"] for s in sols[1:]]
    assert fixed[1] > 0.9 * fixed[0], fixed
    assert default[1] < 0.6 * default[0], default


@pytest.mark.parametrize("name", CASES)
def test_energy_balance(runs, name):
    """energy_error = |dE - Q| / |Q| with the FE reactions as wall flows: measured 2e-14 ..
    2e-13 (the Picard residual left per step), bound 1e-11; the energy terms add up, and the
    left-wall inflow is within 3 % of the exact one (2.2e-2 .. 1.6e-3 measured)."""
    problem, sols = runs[name]
    for s in sols:
        e = s.energy
        assert s.energy.error < 1e-11
        assert e.latent_change < 0 and e.wall_inflow_left < 0  # solidification, heat out at the wall
        assert abs(e.wall_inflow_left / e.wall_inflow_exact_left - 1) < 0.03
        assert problem_norms(problem, s)["energy_error"] == s.energy.error


@pytest.mark.parametrize("name", CASES)
def test_picard_iterations_are_bounded(runs, name):
    """At most 10 Picard iterations per step at every level (measured 7-8 on stefan-1d, 2 on
    stefan-1phase-1d)."""
    for s in runs[name][1]:
        stats = s.diagnostics["picard"]
        assert 1 <= stats["max"] <= 10 and stats["mean"] <= stats["max"], stats


def test_picard_does_not_stall_as_the_mushy_interval_shrinks():
    """stefan-1d at n = 41: the enthalpy-consistent update needs <= 10 iterations per step from
    eps = 0.1 down to eps = 1e-4 (measured 7-8); the plain apparent-heat-capacity step (same
    matrix and residual, T^{k+1} = T^k + δ) already fails to converge in MAX_ITER = 50
    iterations at eps = 1e-3 (at n = 81 it fails even with 200 iterations at eps = 0.02, 0.005,
    1e-3, 1e-4, and matches the enthalpy update at eps = 0.1)."""
    problem = stefan_1d()
    for eps in (0.1, 1e-4):
        stats = solve_fem_stefan(problem, 41, EnthalpyReferenceOptions(mushy=eps)).diagnostics["picard"]
        assert stats["max"] <= 10, (eps, stats)
    with pytest.raises(ProblemError, match="Picard did not converge"):
        solve_fem_stefan(problem, 41, EnthalpyReferenceOptions(mushy=1e-3), update="temperature")


def test_non_convergence_fails_loudly(monkeypatch):
    monkeypatch.setattr(fem_stefan, "MAX_ITER", 2)
    with pytest.raises(PicardError, match=r"fem-p1 enthalpy: Picard did not converge in 2 iterations at step 1 \(t = "):
        solve_fem_stefan(stefan_1d(), 21)


# ------------------------------------------------------------------------------------------
# the Solution record and errors
# ------------------------------------------------------------------------------------------

def test_solution_record(runs):
    problem, sols = runs["stefan-1d"]
    s = sols[0]
    assert s.method == "fem-p1" and s.dofs == len(s.values) == 81
    assert s.options == {"scheme": "be", "dt_factor": get_scheme("be").rule("reference-enthalpy").factor,
                         "mushy": pytest.approx(4 * s.dx)}
    assert s.volumes.sum() == pytest.approx(2.0, rel=1e-12)
    assert s.steps * s.dt == pytest.approx(1.0, rel=1e-12) and s.dt == pytest.approx(0.05 * s.dx)
    t, front = s.front.times, s.front.positions
    assert t[0] == problem.t_start and t[-1] == problem.t_end and len(t) == len(front) == s.steps + 1
    assert front[0] == pytest.approx(problem.phase_change.front, abs=s.dx)
    assert front[-1] == s.front.position
    assert s.front.error == pytest.approx(abs(s.front.position - problem.exact_front(problem.t_end)))
    assert np.all(np.diff(front) > -s.dx / 4)  # solidification: the front advances
    near = np.abs(s.x - s.front.position) < 2.4 * s.dx
    assert np.all(s.band[near]) and s.band[0] and s.band[-1]
    norms = problem_norms(problem, s)
    assert {"linf", "l2", "front_error", "energy_error"} <= set(norms)
    # the smoothed interval spans eps/|T'| ~ 4 dx / 0.68 ~ 6 dx around the front; f = 1/2 at T_m
    f, s_end = s.diagnostics["liquid_fraction"], s.front.position
    assert np.all(f[s.x < s_end - 8 * s.dx] == 0) and np.all(f[s.x > s_end + 8 * s.dx] == 1)
    i = np.searchsorted(s.x, s_end)
    assert f[i - 1] < 0.5 <= f[i]


def test_errors():
    with pytest.raises(ProblemError, match="Crank-Nicolson oscillates on the enthalpy jump"):
        solve(stefan_1d(), 21, "fem-p1", scheme="cn")
    with pytest.raises(ProblemError, match="mushy width must be > 0"):
        solve(stefan_1d(), 21, "fem-p1", mushy=0.0)
    with pytest.raises(ProblemError, match="fem-p2. does not support case .stefan-[a-z0-9-]*.: no moving-front"):
        solve(stefan_1phase_1d(), 21, "fem-p2")
