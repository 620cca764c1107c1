"""The two-term fit e = C dx^p (1 + D dx) and the claim rules that use it (docs/claims.md):
the fallback when one power straddles the threshold, and time-accurate (CN) evidence."""
import numpy as np
import pytest

from sphfdm.studies.claims import CLAIMS, SECOND_ORDER
from sphfdm.studies.orders import asymptotic_fit, fit_two_term, two_term_range
from sphfdm.studies.tables import families

LEVELS = np.array([17, 33, 65, 129, 257, 513])
DX = 1.0 / (LEVELS - 1)
WOBBLE = 1.0 + 2e-3 * np.array([1, -1, 1, -1, 1, -1])
"""A deterministic +-0.2 % perturbation, so that the fits have residuals to estimate a CI from."""
C3 = next(c for c in CLAIMS if c.id == "C3")


def slow(p=2.0, D=-16.0, C=0.3):
    """Errors with a large next-order term of the opposite sign, as neumann-2d's (D = -16 there)."""
    return C * DX ** p * (1.0 + D * DX) * WOBBLE


def test_two_term_fit_recovers_order_and_correction():
    """Over n = 33..513 (where 1 + D dx > 0): p within 0.02 of 2 and D within 5 % of -16;
    the CI contains 2 and the extra term is warranted (F test)."""
    fit = fit_two_term(DX[1:], slow()[1:])
    assert fit.order == pytest.approx(2.0, abs=0.02) and fit.correction == pytest.approx(-16.0, rel=0.05)
    assert fit.ci_low < 2.0 < fit.ci_high and fit.warranted
    one = asymptotic_fit(DX[1:], slow()[1:])
    assert one.fit.ci_low < SECOND_ORDER  # one power cannot decide the same errors


def test_two_term_is_not_warranted_on_a_single_power():
    fit = fit_two_term(DX, 0.3 * DX ** 2 * WOBBLE)
    assert fit is not None and not fit.warranted


def test_two_term_needs_four_levels():
    assert fit_two_term(DX[:3], slow()[:3]) is None


def test_range_drops_a_coarse_level_beyond_a_sign_change():
    """At n = 17, 1 + D dx = 1 - 16/16 = 0: the model's leading term vanishes there, so a level
    with a real error of that size is not described by it and is dropped."""
    errors = slow()
    errors[0] = 5e-4  # what is left there is another error component
    fit = two_term_range(DX, errors)
    assert fit.dropped == (0,) and fit.levels_used == (1, 2, 3, 4, 5)
    assert fit.order == pytest.approx(2.0, abs=0.02)


def test_range_keeps_levels_the_model_describes():
    fit = two_term_range(DX[1:], slow()[1:])
    assert fit.dropped == () and fit.n_points == 5


def records(case, options, errors, scheme="explicit"):
    return [{"case": case, "method": "sph-fdm", "options": options, "n": int(n), "dx": float(dx), "dt": 1e-5,
             "resolved_options": {"kappa": 1.2, "normalize": True, "scheme": scheme},
             "linf": float(e), "l2": float(e), "band_linf": float(e), "wall_s": 1.0, "steps": 10,
             "status": "ok", "key": f"{case}{options}{n}", "case_tags": {"dim": 2}}
            for n, dx, e in zip(LEVELS[1:], DX[1:], errors[1:])]


def test_fallback_decides_a_straddling_family_both_ways():
    """Second order with a visible next term holds; order 1.65 with a next term of the same sign
    (one power: 1.84 [1.73, 1.94], undecided) fails by the two-term CI upper bound: the fallback
    is not one-sided."""
    (second,) = families(records("neumann-2d", {"scheme": "cn"}, slow(), "cn"))
    ev = C3.rule.judge(second)
    assert ev.verdict == "holds" and "two-term fit CI lower bound" in ev.why
    (low,) = families(records("neumann-2d", {"scheme": "cn"}, slow(p=1.65, D=25.0), "cn"))
    ev = C3.rule.judge(low)
    assert ev.primary.fit.fit.ci_low < SECOND_ORDER < ev.primary.fit.fit.ci_high
    assert ev.verdict == "fails" and "two-term fit CI upper bound" in ev.why


def erratic():
    """neumann-2d's explicit sph-fdm L∞ errors (measured, n = 17..513): pairwise orders 3.70,
    2.07, 1.25, 1.65, 1.83; neither fit decides them."""
    return np.array([1.693e-03, 1.301e-04, 3.108e-05, 1.310e-05, 4.187e-06, 1.178e-06])


def test_a_crank_nicolson_family_decides_instead_of_an_inconclusive_explicit_one():
    fams = families(records("neumann-2d", {}, erratic()) + records("neumann-2d", {"scheme": "cn"}, slow(), "cn"))
    assert C3.rule.judge(next(f for f in fams if not f.options)).verdict == "inconclusive"
    result = C3.evaluate(fams)
    assert result.verdict == "holds"
    deciding, beside = result.variants[0], result.variants[1]
    assert [e.family.options for e in deciding.evidence] == [{"scheme": "cn"}]
    assert not beside.deciding and [e.verdict for e in beside.evidence] == ["inconclusive"]


def test_a_failing_explicit_family_still_fails_the_claim():
    first_order = 0.3 * DX * WOBBLE
    fams = families(records("neumann-2d", {}, first_order) + records("neumann-2d", {"scheme": "cn"}, slow(), "cn"))
    assert C3.evaluate(fams).verdict == "fails"


def test_without_a_crank_nicolson_family_the_explicit_one_decides():
    assert C3.evaluate(families(records("neumann-2d", {}, erratic()))).verdict == "inconclusive"
