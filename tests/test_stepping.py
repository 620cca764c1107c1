"""Time stepping of the particle methods: the stability bound from the assembled operator, and
every registered scheme with a ``particle`` rule (``core.schemes``) integrated at its order."""
import numpy as np
import pytest

from sphfdm import registry
from sphfdm.core import defects
from sphfdm.core.problem import ProblemError
from sphfdm.core.registry import get_case
from sphfdm.core.schemes import SCHEMES, get_scheme
from sphfdm.solver import stepping
from sphfdm.solver.options import ParticleOptions
from sphfdm.core.lattice import Lattice
from sphfdm.solver.sph import solve_particles
from sphfdm.solver.variants import VARIANTS

from particle_helpers import build_system

PARTICLE = "particle"
PARTICLE_SCHEMES = [s for s in SCHEMES.values() if PARTICLE in s.rules]


def system(case="robin-1d", n=21, method="sph-fdm", kappa=1.2, normalize=True):
    prob = get_case(case)
    return build_system(prob, Lattice.for_problem(prob, n), VARIANTS[method], kappa, normalize)


@pytest.mark.parametrize("method", list(VARIANTS))
def test_stable_dt_is_within_the_true_limit(method):
    """dt_stable never exceeds the limit min 2 Re(-z)/|z|^2 of the exact spectrum; for the
    M-matrix operators the Gershgorin bound is not far below it (measured 0.85 x for sph-fdm
    on robin-1d, n = 21: the closure rows are less stiff than the discs suggest)."""
    A = system(method=method).A
    z = np.linalg.eigvals(A.toarray())
    assert np.all(z.real < 1e-9)
    true_limit = np.min(2 * (-z.real) / np.abs(z) ** 2)
    dt = stepping.stable_dt(A)
    assert dt <= true_limit * (1 + 1e-9)
    if method in ("sph-fdm", "sph"):  # non-negative off-diagonals: Gershgorin is nearly sharp
        assert dt >= 0.8 * true_limit


def test_explicit_at_the_limit_is_bounded_and_beyond_it_grows():
    A = system(case="dirichlet-1d").A
    T0 = np.random.default_rng(0).standard_normal(A.shape[0])
    b = np.zeros(A.shape[0])
    dt = stepping.stable_dt(A)
    z = np.linalg.eigvals(A.toarray())
    euler = get_scheme("explicit")
    bounded = stepping.integrate(A, lambda t: b, False, T0, 0.0, dt, 2000, euler)
    assert np.max(np.abs(bounded)) <= np.max(np.abs(T0)) * 1.01
    too_big = 1.2 * np.min(2 * (-z.real) / np.abs(z) ** 2)
    grown = stepping.integrate(A, lambda t: b, False, T0, 0.0, too_big, 2000, euler)
    assert np.max(np.abs(grown)) > 1e3


@pytest.mark.parametrize("scheme", PARTICLE_SCHEMES, ids=lambda s: s.name)
def test_a_stability_limited_factor_above_one_is_refused(scheme):
    A = system().A
    stable = lambda: stepping.stable_dt(A)  # noqa: E731
    args = dict(span=1.0, dx=0.05, length=1.0, alpha_max=1.0, stable=stable)
    if scheme.rules[PARTICLE].exponent is None:
        with pytest.raises(ProblemError, match="stability"):
            scheme.step(PARTICLE, 1.01, **args)
    else:
        assert scheme.step(PARTICLE, 1.01, **args).factor == 1.01


@pytest.mark.parametrize("scheme", PARTICLE_SCHEMES, ids=lambda s: s.name)
def test_temporal_order_on_a_fixed_lattice(scheme):
    """Error vs a dt -> 0 reference of the same semi-discrete system: order within 0.1 of 2 for
    theta = 1/2 and of 1 otherwise (forward Euler, theta != 1/2)."""
    expected = 2.0 if scheme.theta == 0.5 else 1.0
    sys_ = system(case="robin-1d", n=41)
    T0 = np.cos(0.86 * np.linspace(0, 1, 41))[sys_.free]
    ref = stepping.integrate(sys_.A, sys_.forcing, False, T0, 0.0, 0.1 / 20000, 20000, get_scheme("cn"))
    base = 0.1 / 40 if scheme.implicit else stepping.stable_dt(sys_.A) * 0.9
    steps0 = int(np.ceil(0.1 / base))
    errs = []
    for m in (1, 2, 4):
        steps = steps0 * m
        T = stepping.integrate(sys_.A, sys_.forcing, False, T0, 0.0, 0.1 / steps, steps, scheme)
        errs.append(np.max(np.abs(T - ref)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert abs(orders[-1] - expected) < 0.1, (errs, orders)


@pytest.mark.parametrize("scheme", PARTICLE_SCHEMES, ids=lambda s: s.name)
def test_a_run_takes_the_fewest_steps_its_rule_allows(scheme):
    """dt * steps = span, dt <= the rule's target and one step fewer would exceed it; the
    Solution carries the factor used (the rule's default when none is given)."""
    problem = get_case("robin-1d")
    sol = registry.solve(problem, 21, "sph-fdm", scheme=scheme.name)
    rule = scheme.rules[PARTICLE]
    span = problem.t_end - problem.t_start
    if rule.exponent is None:
        target = rule.factor * stepping.stable_dt(system(n=21).A)
    else:
        target = rule.factor * sol.dx * max(problem.extent) / problem.material.alpha
    assert sol.steps * sol.dt == pytest.approx(span, rel=1e-14)
    assert sol.dt <= target * (1 + 1e-12) and span / (sol.steps - 1) > target
    assert sol.options["scheme"] == scheme.name and sol.options["dt_factor"] == rule.factor
    assert sol.method_options.dt_factor == rule.factor


def test_cn_as_be_defect_takes_crank_nicolson_with_theta_one(monkeypatch):
    sys_ = system()
    T0 = np.ones(sys_.A.shape[0])
    run = lambda name: stepping.integrate(sys_.A, sys_.forcing, False, T0, 0.0, 1e-3, 20,  # noqa: E731
                                          get_scheme(name))
    cn, be = run("cn"), run("be")
    assert not np.array_equal(cn, be)
    monkeypatch.setenv(defects.ENV, "cn-as-be")
    assert np.array_equal(run("cn"), be)


def test_an_unknown_scheme_is_refused_by_the_registry_and_by_the_solver():
    problem = get_case("robin-1d")
    with pytest.raises(ProblemError, match="scheme"):
        registry.solve(problem, 21, "sph-fdm", scheme="rk4")
    with pytest.raises(ProblemError, match="unknown time scheme 'rk4'"):
        solve_particles(problem, 21, VARIANTS["sph-fdm"], ParticleOptions(scheme="rk4"))
