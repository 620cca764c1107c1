"""sph-fdm front tracking (solver.stefan) on the docs/cases.md Stefan cases.

Measured (kappa = 1.2, normalised, theta = 0.5, dt = 0.25 dx^2/alpha_max; n per unit length,
domain [0, 2], t 0.01 -> 1.01):

    case              n    front err  T Linf     p_front p_T   energy_error
    stefan-1d         21   4.74e-4    3.71e-4                  8.1e-5
                      41   9.80e-5    7.81e-5    2.27   2.25   1.9e-4
                      81   2.28e-5    1.82e-5    2.10   2.10   5.8e-5
                     161   5.40e-6    4.31e-6    2.08   2.08   1.7e-5
    stefan-1phase-1d  21   9.23e-4    5.62e-4                  7.8e-4
                      41   1.90e-4    1.16e-4    2.28   2.27   4.4e-4
                      81   4.21e-5    2.59e-5    2.17   2.17   1.4e-4
                     161   9.87e-6    6.09e-6    2.09   2.09   3.8e-5

Tolerances: orders as asked (front >= 1.8, T Linf >= 1.6 on the finest pair; measured >= 2.08);
energy_error must decrease over n = 41, 81, 161 and stay below 3e-4 at n = 81 and 1e-4 at 161
(about 2.5x the measured values; SPEC: "of order 1e-4 at n = 81"). Kernel-vs-twin comparisons
are to 1e-12 (the twin sums in another order and fits quadratics by a linear solve).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sphfdm.references.cases.stefan import stefan_lambda, stefan_one_phase_lambda
from sphfdm import registry
from sphfdm.solver import stefan
from sphfdm.core.front import WallValues
from sphfdm.solver.operators import second_moment
from sphfdm.solver.options import ParticleOptions
from sphfdm.core.problem import Field, ProblemError
from sphfdm.references.cases.stefan import stefan_1d, stefan_1phase_1d
from sphfdm.studies.norms import error_norms

from registries import phase_change_cases

CASES = phase_change_cases()
LEVELS = (21, 41, 81, 161)


def order(e_coarse, e_fine):
    return math.log(e_coarse / e_fine) / math.log(2.0)


@pytest.fixture(scope="module")
def runs():
    """Every (case, n) of LEVELS with the default options, computed once."""
    out = {}
    for name, build in CASES.items():
        p = build()
        out[name] = (p, {n: stefan.solve_front_tracking(p, n) for n in LEVELS})
    return out


# ---------------------------------------------------------------------------------------------
# The exact Neumann solution (tests/test_exact.py tests it; this is the contract used here)
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", CASES)
def test_exact_solution_is_a_stefan_solution(name):
    """lambda matches docs/cases.md (6 digits) and its equation; T = T_m from both phases at the front;
    latent ds/dt = k_s T_s' - k_l T_l' to 1e-12 relative."""
    p = CASES[name]()
    sol, pc = p.exact, p.phase_change
    if name == "stefan-1d":
        assert sol.lam == pytest.approx(0.396642, abs=1e-6)
        assert sol.lam == stefan_lambda(2.0, 1.0, 1.0, 1.0, 2.0, -1.0, 0.0, 0.5)
    else:
        assert sol.lam == pytest.approx(0.620063, abs=1e-6)
        assert math.sqrt(math.pi) * sol.lam * math.exp(sol.lam ** 2) * math.erf(sol.lam) == pytest.approx(1.0, rel=1e-12)
        assert sol.lam == stefan_one_phase_lambda(1.0)
    for t in (p.t_start, 0.3, p.t_end):
        s = sol.front(t)
        assert abs(float(sol.solid(s, 0.0, t)) - pc.T_m) < 1e-14
        assert abs(float(sol.liquid(s, 0.0, t)) - pc.T_m) < 1e-14
        g_s, g_l = sol.front_gradients(t)
        lhs, rhs = pc.latent * sol.front_speed(t), pc.solid.k * g_s - pc.liquid.k * g_l
        assert lhs == pytest.approx(rhs, rel=1e-12)
    assert pc.front == sol.front(p.t_start) == p.exact_front(p.t_start)


# ---------------------------------------------------------------------------------------------
# The jitted step against a slow numpy twin, and exactness on piecewise quadratics
# ---------------------------------------------------------------------------------------------

def twin_step(st, T, s, dt, g_left, g_right):
    """One step of the rule in the solver.stefan doc, written plainly (polyfit quadratics)."""
    pc, dx, theta = st.problem.phase_change, st.dx, st.theta
    N = len(T)
    x = np.arange(N) * dx
    h2 = 2.0 * st.kappa * dx
    W = np.zeros((N, N))
    for i in range(N):
        for q in range(st.indptr[i], st.indptr[i + 1]):
            W[i, st.indices[q]] = st.weights[q]

    def classify(s):
        slaved = {i for i in range(1, N - 1) if abs(x[i] - s) < theta * dx}
        free_s = [i for i in range(N) if x[i] < s and i not in slaved]
        free_l = [i for i in range(N) if x[i] >= s and i not in slaved]
        return slaved, free_s, free_l

    def through_front(s, pts):  # quadratic through (s, T_m) and the particles pts
        return np.polyfit(np.r_[s, x[pts]], np.r_[pc.T_m, T_at[pts]], 2)

    slaved, free_s, free_l = classify(s)
    fs, fl = max(free_s), min(free_l)
    T_at = T
    c_s, c_l = through_front(s, [fs, fs - 1]), through_front(s, [fl, fl + 1])
    v = (pc.solid.k * np.polyval(np.polyder(c_s), s) - pc.liquid.k * np.polyval(np.polyder(c_l), s)) / pc.latent
    new = T.copy()
    for i in range(1, N - 1):
        if i in slaved:
            continue
        if i == fs:
            lap = 2 * np.polyfit([x[i - 1], x[i], s], [T[i - 1], T[i], pc.T_m], 2)[0]
        elif i == fl:
            lap = 2 * np.polyfit([s, x[i], x[i + 1]], [pc.T_m, T[i], T[i + 1]], 2)[0]
        elif min(x[i], x[-1] - x[i]) < h2 - 1e-9 * dx or abs(x[i] - s) < h2:
            lap = (T[i - 1] - 2 * T[i] + T[i + 1]) / dx ** 2
        else:
            lap = W[i] @ (T - T[i])
        new[i] = T[i] + dt * (pc.solid.alpha if x[i] < s else pc.liquid.alpha) * lap
    new[0], new[-1] = g_left, g_right
    s_new = s + dt * v
    slaved_new, free_s, free_l = classify(s_new)
    T_at = new
    for p in sorted(slaved | slaved_new):
        side = [i for i in (free_s if x[p] < s_new else free_l) if i != p]
        pts = sorted(side, key=lambda i: abs(x[i] - s_new))[:2]
        new[p] = np.polyval(through_front(s_new, pts), x[p])
    left = [0, 1, 2] if 2 * dx < s_new else None
    right = [N - 1, N - 2, N - 3] if x[N - 3] >= s_new else None
    c = np.polyfit(x[left], new[left], 2) if left else np.polyfit([0, dx, s_new], [new[0], new[1], pc.T_m], 2)
    d = (np.polyfit(x[right], new[right], 2) if right else
         np.polyfit([x[-1], x[-2], s_new], [new[-1], new[-2], pc.T_m], 2))
    flows = (-pc.solid.k * np.polyval(np.polyder(c), 0.0), pc.liquid.k * np.polyval(np.polyder(d), x[-1]))
    return new, s_new, flows


def kernel_step(st, T, s, dt, g_left, g_right):
    pc = st.problem.phase_change
    hist, acc = np.empty(1), np.zeros(4)
    T1, s1, status, _ = stefan._steps(np.array(T), s, dt, np.array([g_left]), np.array([g_right]), st.dx,
                                      2.0 * st.kappa * st.dx, st.theta, pc.T_m, pc.latent, pc.solid.k,
                                      pc.liquid.k, pc.solid.alpha, pc.liquid.alpha, st.indptr, st.indices,
                                      st.weights, hist, acc)
    assert status == 0
    return T1, s1, acc


@pytest.mark.parametrize("offset", [-0.49, -0.2, 0.0, 0.2, 0.49, 0.5, 0.51, 0.8])
@pytest.mark.parametrize("normalize", [True, False])
def test_kernel_step_matches_numpy_twin(offset, normalize):
    """The front at x_12 + offset dx (slaved on either side, at the threshold, none slaved; and
    near the left wall at x_2 + offset dx, where the wall heat flow uses the front); a perturbed
    exact field; one step of the kernel equals the twin to 1e-12 (wall flows 1e-10 relative)."""
    p = stefan_1d()
    st = stefan.setup(p, 21, normalize=normalize)
    x = st.x
    s = x[2 if offset == 0.8 else 12] + offset * st.dx
    rng = np.random.default_rng(7)
    T = p.exact(x, 0 * x, 0.3) + 1e-3 * rng.standard_normal(len(x))
    T[0] = -1.0
    dt = 0.7 * st.dt_max
    T_k, s_k, acc = kernel_step(st, T, s, dt, -1.0, 0.4)
    T_t, s_t, flows = twin_step(st, T, s, dt, -1.0, 0.4)
    assert s_k == pytest.approx(s_t, abs=1e-13)
    np.testing.assert_allclose(T_k, T_t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(acc[2:], flows, rtol=1e-10)


@pytest.mark.parametrize("normalize", [True, False])
def test_step_is_exact_on_piecewise_quadratics(normalize):
    """T = T_m + b r + c r^2 on each side (r = |x - s|): every integrated row moves by
    dt alpha T'' exactly (Shortley-Weller, FDM, normalised SPH), raw SPH rows by dt alpha T'' M
    (M = 1.02238 at kappa = 1.2, so the SPH rows are really used); the front moves by
    dt (k_s T_s'(s) - k_l T_l'(s))/latent. Tolerance 1e-10 relative to the increments."""
    p = stefan_1d()
    pc = p.phase_change
    st = stefan.setup(p, 41, normalize=normalize)
    x = st.x
    s = x[30] + 0.3 * st.dx  # x_30 slaved (0.3 dx < theta dx)
    b_s, c_s, b_l, c_l = -0.9, 0.4, 0.35, -0.2
    r = np.abs(x - s)
    T = np.where(x < s, pc.T_m + b_s * r + c_s * r ** 2, pc.T_m + b_l * r + c_l * r ** 2)
    dt = st.dt_max
    T1, s1, _ = kernel_step(st, T, s, dt, T[0], T[-1])
    speed = (pc.solid.k * (-b_s) - pc.liquid.k * b_l) / pc.latent
    assert (s1 - s) / dt == pytest.approx(speed, rel=1e-12)
    M = second_moment(st.lattice.nodes, np.repeat(np.arange(len(x)), np.diff(st.indptr)),
                             st.indices, st.weights, len(x))
    h2 = 2 * st.kappa * st.dx
    sph = (np.minimum(x, 2 - x) >= h2) & (np.abs(x - s) >= h2)
    assert sph.sum() > 40
    integrated = (np.abs(x - s) >= st.theta * st.dx) & (x > 0) & (x < 2)
    for i in np.flatnonzero(integrated):
        alpha, c = (pc.solid.alpha, c_s) if x[i] < s else (pc.liquid.alpha, c_l)
        expected = dt * alpha * 2 * c * (M[i] if sph[i] and not normalize else 1.0)
        assert T1[i] - T[i] == pytest.approx(expected, rel=1e-10), i
    assert not normalize or np.allclose(M[sph], 1.0)
    assert normalize or np.allclose(M[sph], 1.02238, atol=1e-5)


def test_slaved_particle_lies_on_the_front_quadratic():
    """After a step the slaved particle equals the quadratic through (s, T_m) and the next two
    integrated particles of its phase (exact for a quadratic field)."""
    p = stefan_1d()
    pc = p.phase_change
    st = stefan.setup(p, 41)
    x = st.x
    s = x[20] - 0.1 * st.dx  # liquid particle 20 slaved
    js, fs, fl = stefan._locate(s, st.dx, len(x), st.theta)
    assert (js, fs, fl) == (19, 19, 21)
    T = np.where(x < s, pc.T_m - 0.8 * (s - x), pc.T_m + 0.3 * (x - s) - 0.1 * (x - s) ** 2)
    T[20] = 123.0  # whatever it held, it is overwritten
    T1, s1, _ = kernel_step(st, T, s, 1e-12, T[0], T[-1])
    assert T1[20] == pytest.approx(pc.T_m + 0.3 * (x[20] - s1) - 0.1 * (x[20] - s1) ** 2, abs=1e-12)


def test_sensible_heat_is_exact_for_piecewise_linear_fields():
    x = np.arange(81) * 0.025
    s = 0.7123
    T = np.where(x < s, 0.0 - 1.3 * (s - x), 0.0 + 0.4 * (x - s))
    exact = 2.0 * (-1.3 * s ** 2 / 2) + 3.0 * (0.4 * (2 - s) ** 2 / 2)
    assert stefan.sensible_heat(T, s, 0.025, 0.0, 2.0, 3.0) == pytest.approx(exact, rel=1e-13)


def test_wall_values_are_exact_at_every_step():
    """The exact far field is evaluated for all step times in one vectorised call; it matches
    scalar calls at 200 step times to 1e-12."""
    p = stefan_1d()
    times = p.t_start + (p.t_end - p.t_start) * np.arange(60001) / 60000
    wall = WallValues(p, "right")
    values = wall.at_steps(times)
    assert wall.mode == "vectorised"
    pick = np.random.default_rng(1).integers(0, len(times), 200)
    exact = [float(p.boundaries["right"].value(np.array([2.0]), np.zeros(1), t)[0]) for t in times[pick]]
    np.testing.assert_allclose(values[pick], exact, rtol=0, atol=1e-12)
    assert values[0] == 0.5 and abs(values[-1] - 0.31365203) < 1e-8
    scalar_only = Field.function(lambda x, y, t: np.full(np.shape(x), 0.5 - 0.1 * float(t)), "scalar-t only")
    sc = WallValues(dataclasses.replace(p, boundaries={"left": p.boundaries["left"],
                                                       "right": type(p.boundaries["right"])(scalar_only)}), "right")
    np.testing.assert_allclose(sc.at_steps(times[:1000]), 0.5 - 0.1 * times[:1000], rtol=0, atol=1e-15)
    assert sc.mode == "scalar"
    vec = dataclasses.replace(p, boundaries={"left": p.boundaries["left"],
                                             "right": type(p.boundaries["right"])(Field.expression("0.5 - 0.1*t"))})
    wv = WallValues(vec, "right")
    np.testing.assert_allclose(wv.at_steps(times), 0.5 - 0.1 * times, rtol=0, atol=1e-15)
    assert wv.mode == "vectorised"


# ---------------------------------------------------------------------------------------------
# Convergence and energy balance
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", CASES)
def test_front_and_temperature_converge_at_second_order(runs, name):
    p, sols = runs[name]
    front = [sols[n].front.error for n in LEVELS]
    linf = [error_norms(sols[n], p.exact)["linf"] for n in LEVELS]
    assert all(a > b for a, b in zip(front, front[1:])), front
    assert order(front[-2], front[-1]) >= 1.8, front
    assert order(linf[-2], linf[-1]) >= 1.6, linf
    assert front[-1] < 2e-5 and linf[-1] < 2e-5


@pytest.mark.parametrize("name", CASES)
def test_energy_balance_defect_decreases(runs, name):
    """Relative defect |dE_sens + dE_lat - Q|/|Q| (definitions in solver.stefan): decreasing over
    n = 41, 81, 161, below 3e-4 at 81 and 1e-4 at 161; the parts add up to the stated defect."""
    p, sols = runs[name]
    err = [sols[n].energy.error for n in LEVELS[1:]]
    assert err[0] > err[1] > err[2], err
    assert err[1] < 3e-4 and err[2] < 1e-4, err
    e = sols[161].energy
    s0, s1 = p.exact_front(p.t_start), p.exact_front(p.t_end)
    assert e.latent_change == pytest.approx(-p.phase_change.latent * (s1 - s0), rel=1e-4)


@pytest.mark.parametrize("name", CASES)
def test_solution_record(runs, name):
    p, sols = runs[name]
    sol = sols[81]
    t, s = sol.front.times, sol.front.positions
    assert t[0] == p.t_start and t[-1] == p.t_end and s[-1] == sol.front.position
    assert s[0] == p.phase_change.front and np.all(np.diff(s) > 0) and np.all(np.diff(t) > 0)
    assert len(t) <= 2002
    assert sol.volumes.sum() == pytest.approx(2.0)
    near_front = np.abs(sol.x - sol.front.position) < 2 * 1.2 * sol.dx
    assert np.all(sol.band[near_front]) and sol.band[0] and sol.band[-1] and not sol.band.all()
    assert sol.dt <= 0.25 * sol.dx ** 2 / max(p.phase_change.solid.alpha, p.phase_change.liquid.alpha) * (1 + 1e-12)
    assert sol.steps * sol.dt == pytest.approx(p.t_end - p.t_start, rel=1e-12)
    assert sol.front.error == pytest.approx(abs(sol.front.position - p.exact_front(p.t_end)))
    assert sol.wall_s < 5.0
    T_w, T_i = -1.0, (0.5 if name == "stefan-1d" else 0.0)
    assert T_w - 1e-12 <= sol.values.min() and sol.values.max() <= T_i + 1e-12


# ---------------------------------------------------------------------------------------------
# The near-front rule
# ---------------------------------------------------------------------------------------------

def crossing_problem(offset):
    """stefan-1d started when the exact front is at x_12 + offset dx (n = 41: dx = 0.025, x_12 = 0.3),
    run until it has passed x_16 (t_end = 0.13)."""
    p = stefan_1d()
    sol = p.exact
    s0 = 0.3 + offset * 0.025
    t0 = (s0 / (2 * sol.lam)) ** 2 / sol.alpha_s
    initial = Field.function(lambda x, y, t: sol(x, y, t0), f"exact@{t0!r}", False)
    return dataclasses.replace(p, t_start=t0, t_end=0.13, initial=initial,
                               phase_change=dataclasses.replace(p.phase_change, front=sol.front(t0)))


@pytest.mark.parametrize("offset", [-0.5 - 1e-9, -0.5 + 1e-9, -1e-9, -1e-13, 0.0, 1e-13, 1e-9,
                                    0.5 - 1e-9, 0.5 + 1e-9])
def test_front_crossing_and_very_close_particles(offset):
    """The run starts with a particle (x_12) at |offset| dx from the front, on either side and
    on either side of the slaving threshold, then the front crosses x_12..x_16: the solution
    stays within [T_w, T_i] (maximum principle), the front history is strictly increasing, and
    the front error and energy defect are those of a generic start (offset 0.37 dx) within 2x."""
    ref = stefan.solve_front_tracking(crossing_problem(0.37), 41)
    sol = stefan.solve_front_tracking(crossing_problem(offset), 41)
    t, s = sol.front.times, sol.front.positions
    assert np.all(np.diff(s) > 0)
    assert -1.0 - 1e-12 <= sol.values.min() and sol.values.max() <= 0.5 + 1e-12
    assert sol.front.position > 0.4
    assert sol.front.error < 2 * ref.front.error + 1e-6, (sol.front.error, ref.front.error)
    assert sol.energy.error < 2 * ref.energy.error + 1e-4
    assert ref.front.error < 2e-4


def test_the_rule_is_what_keeps_it_stable():
    """Can-fail checks of the rule. (a) theta = 0.05 (almost no slaving) at the theta = 0.5 step:
    the front runs back and forth and ends far off (measured error 0.95 at n = 41). (b) theta =
    0.5 at twice dt_max (alpha_max dt/dx^2 = 0.5): bounded at n = 41 but broken at n = 161
    (front not monotone, error 0.087): alpha_max dt/dx^2 = 0.5 is not stable."""
    p = stefan_1d()
    span = p.t_end - p.t_start
    st5 = stefan.setup(p, 41)
    steps = math.ceil(span / st5.dt_max)
    bad = stefan.integrate(stefan.setup(p, 41, theta=0.05), span / steps, steps)
    good = stefan.integrate(st5, span / steps, steps)
    assert np.all(np.diff(good.s_hist) >= 0) and abs(good.s - p.exact_front(p.t_end)) < 2e-4
    assert not np.all(np.diff(bad.s_hist) >= 0) and abs(bad.s - p.exact_front(p.t_end)) > 0.1
    st = stefan.setup(p, 161)
    steps = math.ceil(span / (2 * st.dt_max))
    fast = stefan.integrate(st, span / steps, steps)
    assert not np.all(np.diff(fast.s_hist) >= 0) or abs(fast.s - p.exact_front(p.t_end)) > 1e-3


# ---------------------------------------------------------------------------------------------
# Options and dispatch
# ---------------------------------------------------------------------------------------------

def test_kappa_and_normalize_options():
    """kappa = 1.5 (normalised) converges like kappa = 1.2 (measured front 9.5e-5, 2.1e-5, 4.8e-6);
    the raw interior at kappa = 1.2 stalls near 3e-3 (M = 1.022); the raw interior at kappa = 2
    equals the normalised one (M = 1 exactly there) to 1e-12."""
    p = stefan_1d()
    k15 = [stefan.solve_front_tracking(p, n, ParticleOptions(kappa=1.5)).front.error for n in (41, 81, 161)]
    assert order(k15[1], k15[2]) >= 1.8 and k15[2] < 1e-5
    raw = [stefan.solve_front_tracking(p, n, ParticleOptions(normalize=False)).front.error for n in (41, 161)]
    assert raw[1] > 2e-3 and order(raw[0], raw[1]) / 2 < 0.3
    a = stefan.solve_front_tracking(p, 41, ParticleOptions(kappa=2.0, normalize=False))
    b = stefan.solve_front_tracking(p, 41, ParticleOptions(kappa=2.0, normalize=True))
    np.testing.assert_allclose(a.values, b.values, rtol=0, atol=1e-12)
    assert a.options["kappa"] == 2.0 and a.options["normalize"] is False


def test_dispatch_through_the_registry_and_errors():
    p = stefan_1phase_1d()
    sol = registry.solve(p, 41, "sph-fdm", kappa=1.5, dt_factor=0.5)
    assert sol.method == "sph-fdm" and sol.method_options == ParticleOptions(kappa=1.5, dt_factor=0.5)
    assert sol.options == {"kappa": 1.5, "normalize": True, "scheme": "explicit", "dt_factor": 0.5,
                           "jitter": 0.0, "seed": 0, "laplacian": "eq5"}
    assert registry.solve(p, 41, "sph-fdm").options["dt_factor"] == 1.0  # the front-tracking rule's default
    assert sol.front.error < 3e-4
    for scheme in ("be", "cn"):
        with pytest.raises(ProblemError, match="operator change every step; choose one of \\['explicit'\\]"):
            registry.solve(p, 41, "sph-fdm", scheme=scheme)
    with pytest.raises(ProblemError, match="dt factor 1.5 exceeds the explicit stability limit"):
        stefan.solve_front_tracking(p, 41, ParticleOptions(dt_factor=1.5))
    with pytest.raises(ProblemError, match="left wall"):
        stefan.solve_front_tracking(p, 11)  # s(0.01) = 0.124 < (1 + theta) dx = 0.15
