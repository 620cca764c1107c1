"""The time-scheme registry (``core.schemes``), every test parametrised over ``SCHEMES`` and the
discretisations their rules name, so that a new scheme is tested the moment it registers."""
import math
import re

import pytest

from sphfdm.core import defects
from sphfdm.core.problem import ProblemError
from sphfdm.core.schemes import (MAX_STEP_COUNT, SCHEMES, DtRule, TimeScheme, add_scheme, default_scheme,
                                 get_scheme, scheme_for, scheme_names, steps_for)

ALL = list(SCHEMES.values())
DISCRETISATIONS = sorted({d for s in ALL for d in s.rules} | {d for s in ALL for d in s.refusals})
ids = lambda s: s.name  # noqa: E731


@pytest.mark.parametrize("scheme", ALL, ids=ids)
def test_each_scheme_is_registered_by_its_name_and_says_what_it_is(scheme):
    assert get_scheme(scheme.name) is scheme and isinstance(scheme, TimeScheme) and scheme.summary
    assert scheme.implicit == (scheme.theta is not None)
    if scheme.implicit:
        assert 0.0 < scheme.theta <= 1.0 and scheme.step_theta() == scheme.theta
    else:
        with pytest.raises(ValueError):
            scheme.step_theta()


@pytest.mark.parametrize("discretisation", DISCRETISATIONS)
def test_every_discretisation_has_one_default_and_a_reason_from_every_other_scheme(discretisation):
    serving = [s for s in ALL if discretisation in s.rules]
    assert [s for s in serving if s.rules[discretisation].default] == [default_scheme(discretisation)]
    assert scheme_names(discretisation) == tuple(s.name for s in serving)
    assert scheme_for(None, discretisation) is default_scheme(discretisation)
    for scheme in ALL:
        if scheme in serving:
            assert scheme.supports(discretisation) is None and scheme_for(scheme.name, discretisation) is scheme
            continue
        reason = scheme.supports(discretisation)
        assert reason == scheme.refusals[discretisation] and "\n" not in reason
        allowed = str(list(scheme_names(discretisation)))
        with pytest.raises(ProblemError, match=f"{scheme.name!r} is not available here .*{re.escape(reason)}") as err:
            scheme_for(scheme.name, discretisation)
        assert str(err.value).endswith(f"choose one of {allowed}")


def test_an_unknown_scheme_lists_the_registered_ones():
    with pytest.raises(ProblemError, match=r"unknown time scheme 'rk4'; choose one of \['explicit', 'be', 'cn'\]"):
        get_scheme("rk4")


def test_the_cn_as_be_defect_changes_crank_nicolson_only(monkeypatch):
    monkeypatch.setenv(defects.ENV, "cn-as-be")
    for scheme in ALL:
        if scheme.implicit:
            assert scheme.step_theta() == (1.0 if scheme.name == "cn" else scheme.theta)


@pytest.mark.parametrize("span, target, steps", [(1.0, 0.1, 10), (1.0, 0.3, 4), (1.0, 2.0, 1), (0.3, 0.1, 3),
                                                 (1.0, 1.0 / 3.0, 3)])
def test_steps_for_takes_the_fewest_steps_and_lands_on_the_span(span, target, steps):
    dt, count = steps_for(span, target)
    assert count == steps and dt == span / steps and dt <= target * (1 + 1e-12)


@pytest.mark.parametrize("target", [1e-16, math.nan])
def test_steps_for_refuses_more_steps_than_a_run_can_take(target):
    assert 1.0 / 1e-16 > MAX_STEP_COUNT
    with pytest.raises(ProblemError, match="more than a run can take"):
        steps_for(1.0, target)


RULE_CASES = [(r, d, s) for s in ALL for d, r in s.rules.items()]


@pytest.mark.parametrize("rule, discretisation, scheme", RULE_CASES,
                         ids=[f"{s.name}-{d}" for _, d, s in RULE_CASES])
def test_each_rule_gives_its_target_and_checks_its_factor(rule, discretisation, scheme):
    """dt = C dt_stable (exponent None) or C (L^2/alpha) (dx/L)^r; the factor must be positive,
    and at most 1 for a fraction of the stable step."""
    dx, L, alpha, stable = 0.01, 2.0, 3.0, 1e-4
    step = scheme.step(discretisation, None, span=1.0, dx=dx, length=L, alpha_max=alpha, stable=lambda: stable)
    C = rule.factor
    expected = C * stable if rule.exponent is None else C * L ** 2 / alpha * (dx / L) ** rule.exponent
    assert step.factor == C and step.dt <= expected * (1 + 1e-12) < step.dt * step.steps / (step.steps - 1)
    assert step.dt * step.steps == pytest.approx(1.0, rel=1e-14)
    for bad in (0.0, -1.0, math.inf):
        with pytest.raises(ProblemError, match="dt factor"):
            scheme.step(discretisation, bad, span=1.0, dx=dx, length=L, alpha_max=alpha, stable=lambda: stable)
    if rule.exponent is None:
        with pytest.raises(ProblemError, match="stability limit"):
            scheme.step(discretisation, 1.5, span=1.0, dx=dx, length=L, alpha_max=alpha, stable=lambda: stable)
        with pytest.raises(ValueError, match="stable step"):
            scheme.step(discretisation, None, span=1.0, dx=dx, length=L, alpha_max=alpha)


def test_the_particle_and_front_rules_are_the_methods_documented_steps():
    """docs/method.md: explicit dt = 0.5 dt_stable, be/cn dt = 0.05 dx L / alpha_max on the
    lattice; front tracking dt = dt_max; enthalpy SPH 0.5 dt_max; enthalpy references backward
    Euler at 0.05 dx L / alpha_max."""
    dx, L, alpha, stable = 0.02, 1.5, 2.0, 3e-5
    target = {("explicit", "particle"): 0.5 * stable, ("be", "particle"): 0.05 * dx * L / alpha,
              ("cn", "particle"): 0.05 * dx * L / alpha, ("explicit", "front-tracking"): stable,
              ("explicit", "particle-enthalpy"): 0.5 * stable, ("be", "reference-enthalpy"): 0.05 * dx * L / alpha}
    for (name, discretisation), dt_max in target.items():
        step = get_scheme(name).step(discretisation, None, span=0.1, dx=dx, length=L, alpha_max=alpha,
                                     stable=lambda: stable)
        assert (step.dt, step.steps) == steps_for(0.1, dt_max)


@pytest.mark.parametrize("scheme", ALL, ids=ids)
def test_the_step_estimate_counts_what_the_run_takes(scheme):
    """The estimate before assembly: the 2d+1 point limit dx^2/(2 d alpha) for a stability-limited
    rule, 3 steps of dt per step for an extrapolated one, inf where the scheme has no rule."""
    dx, L, alpha, span, dim = 0.01, 1.0, 1.0, 0.1, 2
    for discretisation, rule in scheme.rules.items():
        estimate = scheme.estimate_steps(discretisation, None, span=span, dx=dx, length=L, alpha_max=alpha, dim=dim)
        dt = rule.target(rule.factor, dx, L, alpha, lambda: dx * dx / (2 * dim * alpha))
        assert estimate == pytest.approx((3.0 if rule.extrapolated else 1.0) * span / dt, rel=1e-14)


def test_a_new_scheme_registers_with_one_class():
    @add_scheme
    class Theta(TimeScheme):
        name = "theta-test"
        summary = "theta = 0.6"
        theta = 0.6
        rules = {"particle": DtRule(0.05, 1.0)}

    try:
        assert get_scheme("theta-test").step_theta() == 0.6 and "theta-test" in scheme_names("particle")
        assert "theta-test" not in scheme_names("fvm")
    finally:
        del SCHEMES["theta-test"]
