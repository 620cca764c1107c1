"""Claim C7 (the SPH-FDM boundary keeps second order on curved walls) and C1 on curved cases, from
synthetic stored records: the verdict follows the stored numbers, and a case that declares a lower
expected order (a corner singularity) is judged against it, not against 2.

The cases are registered for the test only (a disk with C1 and C7, an L-shaped polygon with C7 and
expected order 4/3), so that the claims find them by ``Case.claims`` as they find the builtins.
The errors are exact powers C dx^p times (1 ± 1 %), so every fit is asymptotic with a narrow CI
(half-width < 0.05 over four levels): each verdict below is decided by p alone, never by noise."""
import json

import numpy as np
import pytest
from helpers import synthetic_family
from sphfdm.core import registry
from sphfdm.core.case import Case
from sphfdm.core.domain import Disk, Polygon
from sphfdm.core.problem import Dirichlet, Field, Material, Problem
from sphfdm.studies.claims import CLAIMS, SECOND_ORDER, SecondOrder, evaluate_claims
from sphfdm.studies.claims_json import claim_objects
from sphfdm.studies.tables import families

LEVELS = (17, 33, 65, 129)
L_VERTICES = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]
C1 = next(c for c in CLAIMS if c.id == "C1")
C7 = next(c for c in CLAIMS if c.id == "C7")


def problem(name, domain, extent):
    zero = Field.constant(0.0)
    return Problem(name, extent, Material(1.0, 1.0), {e: Dirichlet(zero) for e in domain.names}, zero, 0.1,
                   exact=lambda x, y, t: 0.0 * x, domain=domain)


CURVED = {"test-disk": Case("test-disk", lambda: problem("test-disk", Disk((0.0, 0.0), 1.0), (2.0, 2.0)),
                            ("C1", "C7"), "a disk: Dirichlet on the rim"),
          "test-lshape": Case("test-lshape", lambda: problem("test-lshape", Polygon(L_VERTICES), (2.0, 2.0)),
                              ("C7",), "the re-entrant corner", expected_order=4 / 3)}


@pytest.fixture
def curved_cases(monkeypatch):
    """The registry with the two test cases added (its cache untouched)."""
    found = {**registry.cases(), **CURVED}
    monkeypatch.setattr(registry, "cases", lambda: found)
    return found


def records(case, method, order, band_order=None, shape="disk"):
    """One synthetic 2D family on LEVELS (``helpers.synthetic_family``)."""
    return synthetic_family(case, method, order, LEVELS, band_order, dim=2, shape=shape)


def verdict(spec, recs):
    (result,) = evaluate_claims(families(recs), (spec,))
    return result


def test_c7_iterates_the_cases_that_name_it(curved_cases):
    assert C7.cases == tuple(n for n, c in curved_cases.items() if "C7" in c.claims)
    assert {"test-disk", "test-lshape"} <= set(C7.cases) and isinstance(C7.rule, SecondOrder)
    assert "test-disk" in C1.cases  # a curved case joins C1 by naming it


def test_second_order_on_the_disk_holds_and_first_order_in_the_band_fails(curved_cases):
    good = verdict(C7, records("test-disk", "sph-fdm", 2.0) + records("test-lshape", "sph-fdm", 4 / 3, shape="polygon"))
    assert good.verdict == "holds", good.reason
    (disk,) = [e for e in good.evidence if e.case == "test-disk"]
    assert disk.threshold == SECOND_ORDER and disk.expected_order is None
    band_first = verdict(C7, records("test-disk", "sph-fdm", 2.0, band_order=1.0))
    assert band_first.verdict == "fails" and "band L∞" in band_first.reason  # band L∞ is judged too


def test_the_l_shape_is_judged_against_its_declared_order(curved_cases):
    """Expected 4/3: measured 4/3 holds (threshold 4/3 - 0.2 = 1.13), where against 2 it would fail;
    measured 0.9 fails; the reason names the expected order, the threshold and the measured orders."""
    reached = verdict(C7, records("test-lshape", "sph-fdm", 4 / 3, shape="polygon"))
    assert reached.verdict == "holds", reached.reason
    (e,) = reached.evidence
    assert e.expected_order == pytest.approx(4 / 3) and e.threshold == pytest.approx(4 / 3 - 0.2)
    assert e.why.startswith("expected 1.33 (declared by the case: corner singularity), threshold 1.13; measured L∞ 1.3")
    assert e.why.endswith("L∞ CI lower bound 1.304 ≥ 1.13; band L∞ CI lower bound 1.304 ≥ 1.13")
    below = verdict(C7, records("test-lshape", "sph-fdm", 0.9, shape="polygon"))
    assert below.verdict == "fails" and "CI upper bound" in below.reason
    assert SecondOrder().decide(e.primary, e.secondary)[0] == "fails"  # the same numbers against 1.8
    assert "test-lshape (expected 1.33, threshold 1.13)" in C7.rule.text(C7)
    assert "test-lshape: 1.13" in C7.rule.short(C7)


def test_a_box_claim_keeps_its_rule_text(curved_cases):
    """No case of C2 declares an order: its rule text and summary line are the second-order ones."""
    c2 = next(c for c in CLAIMS if c.id == "C2")
    assert "declares" not in c2.rule.text(c2)
    assert c2.rule.short(c2) == "every sph-fdm family: CI lower ≥ 1.8 for the L∞ and the band L∞ orders"


def test_c1_on_a_curved_case_judges_sph_only(curved_cases):
    """The truncated kernel at first order on the disk: C1 holds there; sph-fdm on the same case at
    second order does not enter C1; sph at second order would make C1 fail."""
    lost = verdict(C1, records("test-disk", "sph", 1.0) + records("test-disk", "sph-fdm", 2.0))
    assert lost.verdict == "holds" and lost.cases_run == ("test-disk",)
    assert {e.family.method for e in lost.evidence} == {"sph"}
    assert verdict(C1, records("test-disk", "sph", 2.0)).verdict == "fails"


def test_claims_json_carries_the_threshold_and_expected_order(curved_cases):
    recs = records("test-disk", "sph-fdm", 2.0) + records("test-lshape", "sph-fdm", 4 / 3, shape="polygon")
    (obj,) = claim_objects(evaluate_claims(families(recs), (C7,)))
    by_case = {e["case"]: e for e in obj["evidence"]}
    assert by_case["test-disk"]["threshold"] == SECOND_ORDER and by_case["test-disk"]["expected_order"] is None
    assert by_case["test-lshape"]["threshold"] == pytest.approx(4 / 3 - 0.2)
    assert by_case["test-lshape"]["expected_order"] == pytest.approx(4 / 3)
    json.dumps(obj, allow_nan=False)  # plain JSON


def test_the_fits_are_as_narrow_as_the_docstring_says(curved_cases):
    (fam,) = families(records("test-lshape", "sph-fdm", 4 / 3, shape="polygon"))
    assert fam.fit.status == "asymptotic" and fam.fit.fit.half_width < 0.05
    assert np.isclose(fam.fit.fit.order, 4 / 3, atol=0.02)
