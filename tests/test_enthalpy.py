"""The enthalpy-form SPH baseline (solver.enthalpy, method ``sph`` with a phase change).

Measured front error |s - s_exact| at t_end (raw Morris weights, truncated kernel at the walls,
T_m crossing by linear interpolation), n per unit length on [0, 2], t 0.01 -> 1.01:

kappa = 2 (raw weights have second moment M = 1 exactly on the lattice):

    stefan-1d          n = 21     41        81        161      pairwise orders
      eps = 0.2        3.48e-2   1.34e-2   4.05e-3   6.20e-4   1.37 1.73 2.71
      eps = 0.1        4.19e-2   1.73e-2   6.71e-3   1.69e-3   1.28 1.37 1.99
      eps = 0.05 (def) 4.94e-2   2.18e-2   8.89e-3   3.26e-3   1.18 1.29 1.45  (LS 1.31)
      eps = 0.02       5.48e-2   2.75e-2   1.19e-2   4.72e-3   0.99 1.21 1.34
      eps = 0.01       5.68e-2   2.82e-2   1.36e-2   5.75e-3   1.01 1.06 1.24
      eps = 0          7.75e-2   2.75e-2   1.50e-2   8.72e-3   (front snaps to particles)
    stefan-1phase-1d
      eps = 0.2        2.49e-2   4.62e-2   5.91e-2   6.57e-2   grows: liquid reads T_m + ~eps/2
      eps = 0.1        2.04e-2   4.21e-3   5.57e-3   1.06e-2
      eps = 0.05 (def) 3.15e-2   1.61e-2   7.05e-3   2.56e-3   0.97 1.19 1.46  (LS 1.20)
      eps = 0.02       3.18e-2   1.86e-2   9.22e-3   4.31e-3   0.77 1.01 1.09
      eps = 0.01       3.22e-2   1.86e-2   9.20e-3   4.27e-3   0.79 1.02 1.11

kappa = 1.2, the registry default (raw M = 1.02238): no convergence at any eps, e.g. eps = 0.05:
stefan-1d 1.04e-3 (lucky), 8.66e-3, 1.13e-2, 1.24e-2; stefan-1phase-1d 1.26e-2, 1.37e-2,
1.47e-2, 1.54e-2 (the raw operator's O(1) consistency error, docs/method.md).

So at fixed eps the baseline converges at about first order (SPEC) only where the raw operator is
consistent (kappa = 2); in the two-phase case a wider mushy interval lowers the front error at
fixed n (the interval is resolved by more particles) while raising the T error inside it; in the
one-phase case the liquid at T = T_m sits inside the centred interval, so an eps/2 superheat
(T Linf ~ 0.42 eps at eps = 0.05) limits it. Energy: the raw pairwise scheme conserves the
discrete enthalpy to rounding (discrete_defect ~1e-14), but the energy_error with the stated
second-order wall heat flow is 0.095 (kappa 1.2) and 0.57 (kappa 2) at every n: the truncated
kernel leaves a temperature slip of order h T' next to the wall, so the wall gradient is wrong
at O(1) (claim C1).

Tolerances: orders "about first": least-squares slope over n = 21..161 in [0.9, 1.7]; the other
bounds are ~1.5-2x around the measured values above.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from sphfdm import registry
from sphfdm.solver import enthalpy, stefan
from sphfdm.solver.options import EnthalpyParticleOptions
from sphfdm.core.problem import ProblemError
from sphfdm.references.cases.stefan import stefan_1d, stefan_1phase_1d
from sphfdm.studies.norms import error_norms

from registries import phase_change_cases

CASES = phase_change_cases()
LEVELS = (21, 41, 81, 161)


@pytest.fixture(scope="module")
def kappa2():
    out = {}
    for name, build in CASES.items():
        p = build()
        out[name] = (p, {n: enthalpy.solve_enthalpy(p, n, EnthalpyParticleOptions(kappa=2.0)) for n in LEVELS})
    return out


def test_enthalpy_map():
    """T(H) continuous and increasing, f in [0, 1], H(T(H)) = H for eps > 0; with eps = 0 the
    whole latent range H in [0, latent] is at T_m."""
    T_m, L, rc_s, rc_l, k_s, k_l = 0.3, 2.0, 1.5, 0.5, 2.0, 1.0
    for eps in (0.05, 0.4):
        H = np.linspace(-3, 5, 4001)
        out = np.array([enthalpy._state(h, T_m, eps, L, rc_s, rc_l, k_s, k_l) for h in H])
        T, f, k = out.T
        assert np.all(np.diff(T) > 0) and np.max(np.abs(np.diff(T))) < 1e-2
        assert f.min() == 0.0 and f.max() == 1.0 and np.all(np.diff(f) >= 0)
        assert np.all((k >= min(k_s, k_l)) & (k <= max(k_s, k_l)))
        back = np.array([enthalpy._enthalpy_of(t, T_m, eps, L, rc_s, rc_l) for t in T])
        np.testing.assert_allclose(back, H, rtol=0, atol=1e-12)
        for H_edge, T_edge in ((-rc_s * eps / 2, T_m - eps / 2), (L + rc_l * eps / 2, T_m + eps / 2)):
            for side in (-1e-12, 1e-12):
                assert enthalpy._state(H_edge + side, T_m, eps, L, rc_s, rc_l, k_s, k_l)[0] == pytest.approx(T_edge, abs=1e-11)
    for h in np.linspace(0.0, L, 11):
        assert enthalpy._state(h, T_m, 0.0, L, rc_s, rc_l, k_s, k_l)[0] == T_m


def test_crossing_is_linear_interpolation():
    x = np.arange(41) * 0.05
    assert enthalpy._crossing(-1 + x / 0.7321, 0.0, 0.05) == pytest.approx(0.7321, rel=1e-13)
    assert math.isnan(enthalpy._crossing(-1 + 0 * x, 0.0, 0.05))


@pytest.mark.parametrize("name", CASES)
def test_converges_at_about_first_order_where_the_operator_is_consistent(kappa2, name):
    """kappa = 2, eps = 0.05: front error strictly decreasing, least-squares order in [0.9, 1.7]
    (measured 1.31 and 1.20); sph-fdm front tracking is > 100x more accurate at n = 161."""
    p, sols = kappa2[name]
    err = np.array([sols[n].front.error for n in LEVELS])
    assert np.all(np.diff(err) < 0), err
    dx = np.array([sols[n].dx for n in LEVELS])
    slope = np.polyfit(np.log(dx), np.log(err), 1)[0]
    assert 0.9 <= slope <= 1.7, slope
    assert err[-1] < 5e-3
    tracked = stefan.solve_front_tracking(p, 161).front.error
    assert tracked * 100 < err[-1]


@pytest.mark.parametrize("name", CASES)
def test_registry_defaults_do_not_converge(name):
    """Through the registry (``sph``: kappa = 1.2, raw): the front error does not decrease from
    n = 41 to 161 and stays above 5e-3 (measured 8.7e-3 -> 1.24e-2 and 1.37e-2 -> 1.54e-2)."""
    p = CASES[name]()
    coarse, fine = (registry.solve(p, n, "sph") for n in (41, 161))
    assert coarse.method == fine.method == "sph" and fine.options["mushy"] == pytest.approx(0.05)
    e41, e161 = coarse.front.error, fine.front.error
    assert e161 > 5e-3 and e161 > 0.8 * e41, (e41, e161)


def test_mushy_width_dependence():
    """n = 81, kappa = 2. Two-phase: front error falls as eps grows (1.36e-2, 8.89e-3, 4.05e-3 at
    eps = 0.01, 0.05, 0.2) while T Linf rises at eps = 0.2 (9.9e-3 -> 2.15e-2). One-phase: eps = 0.2
    is 8x worse than 0.05 (5.9e-2 vs 7.1e-3) and T Linf ~ 0.42 eps (superheated liquid)."""
    p = stefan_1d()
    runs = {eps: enthalpy.solve_enthalpy(p, 81, EnthalpyParticleOptions(kappa=2.0, mushy=eps))
            for eps in (0.01, 0.05, 0.2)}
    front = [runs[e].front.error for e in (0.01, 0.05, 0.2)]
    assert front[0] > front[1] > front[2], front
    linf = {e: error_norms(r, p.exact)["linf"] for e, r in runs.items()}
    assert linf[0.2] > 1.5 * linf[0.05]
    q = stefan_1phase_1d()
    wide, default = (enthalpy.solve_enthalpy(q, 81, EnthalpyParticleOptions(kappa=2.0, mushy=e)) for e in (0.2, 0.05))
    assert wide.front.error > 5 * default.front.error
    assert 0.3 * 0.05 < error_norms(default, q.exact)["linf"] < 0.5 * 0.05
    assert default.diagnostics["mushy"] == 0.05 and wide.options["mushy"] == 0.2


@pytest.mark.parametrize("kappa", [1.2, 2.0])
def test_energy(kappa2, kappa):
    """Raw weights: the interior enthalpy changes by exactly the heat exchanged with the wall
    particles (relative 1e-12); the energy_error with the second-order wall flow is large and does
    not shrink (0.095 at kappa 1.2, 0.57 at kappa 2: the truncated-kernel wall slip, C1).
    Normalised weights are not pairwise symmetric near the walls: discrete defect ~7e-2."""
    p = stefan_1d()
    sols = kappa2["stefan-1d"][1] if kappa == 2.0 else {n: enthalpy.solve_enthalpy(p, n) for n in (41, 81)}
    ref = 0.57 if kappa == 2.0 else 0.095
    for n in (41, 81):
        e = sols[n].energy
        assert sols[n].diagnostics["discrete_defect"] < 1e-12
        assert sols[n].energy.error == pytest.approx(ref, rel=0.1)
    norm = enthalpy.solve_enthalpy(p, 41, EnthalpyParticleOptions(kappa=kappa, normalize=True))
    assert norm.diagnostics["discrete_defect"] > 1e-3


def test_solution_record_and_errors(kappa2):
    p, sols = kappa2["stefan-1d"]
    sol = sols[81]
    t, s = sol.front.times, sol.front.positions
    assert t[0] == p.t_start and t[-1] == p.t_end and s[-1] == sol.front.position
    assert abs(s[0] - p.phase_change.front) < sol.dx and len(t) <= 2002
    assert sol.front.error == pytest.approx(abs(sol.front.position - p.exact_front(p.t_end)))
    assert sol.energy is not None and sol.front is not None and sol.front.error is not None
    assert sol.band[0] and sol.band[-1] and sol.band[np.argmin(np.abs(sol.x - sol.front.position))]
    assert sol.volumes.sum() == pytest.approx(2.0) and sol.steps * sol.dt == pytest.approx(1.0)
    assert np.all(sol.diagnostics["liquid_fraction"][sol.x < sol.front.position - 0.1] == 0.0)
    assert sol.method_options == EnthalpyParticleOptions(kappa=2.0, dt_factor=0.5, mushy=sol.diagnostics["mushy"])
    for scheme in ("be", "cn"):
        with pytest.raises(ProblemError, match="operator change every step; choose one of \\['explicit'\\]"):
            enthalpy.solve_enthalpy(p, 21, EnthalpyParticleOptions(scheme=scheme))
    with pytest.raises(ProblemError, match="mushy"):
        enthalpy.solve_enthalpy(p, 21, EnthalpyParticleOptions(mushy=-0.1))
    with pytest.raises(ProblemError, match="dt factor 2.0 exceeds the explicit stability limit"):
        enthalpy.solve_enthalpy(p, 21, EnthalpyParticleOptions(dt_factor=2.0))
