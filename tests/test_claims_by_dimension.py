"""A claim's verdict per dimension, from synthetic stored records of the builtin 1D and 3D
Dirichlet cases (C2): the claim combines every dimension, and where the 3D families alone give
another verdict the claims JSON, the text table and the report say so.

The errors are exact powers 0.5 dx^p (± 1 %) over four levels, so each family's fit has a CI
half-width < 0.05: order 2 holds against the threshold 1.8 and order 1.5 fails, by p alone."""
import pytest
from helpers import synthetic_family
from sphfdm.studies.claims import CLAIMS, evaluate_claims
from sphfdm.studies.claims_json import claim_objects
from sphfdm.studies.report.verdicts import _dimension_findings
from sphfdm.studies.tables import families

C2 = next(c for c in CLAIMS if c.id == "C2")


def c2(order_3d: float):
    recs = (synthetic_family("dirichlet-1d", "sph-fdm", 2.0, (21, 41, 81, 161), dim=1)
            + synthetic_family("dirichlet-3d", "sph-fdm", order_3d, (9, 17, 33, 65), dim=3))
    (result,) = evaluate_claims(families(recs), (C2,))
    return result


def test_same_verdict_in_every_dimension_is_no_finding():
    result = c2(2.0)
    assert result.verdict == "holds"
    assert [(v.dim, v.verdict, v.families) for v in result.by_dimension] == [(1, "holds", 1), (3, "holds", 1)]
    assert result.dimension_finding is None and _dimension_findings([result]) == ""


def test_a_3d_verdict_that_differs_is_stated():
    result = c2(1.5)
    assert result.verdict == "fails"
    assert [(v.dim, v.verdict) for v in result.by_dimension] == [(1, "holds"), (3, "fails")]
    assert result.dimension_finding == "C2 holds in 1D, fails in 3D: the dimension changes the verdict"
    html = _dimension_findings([result])
    assert "the dimension changes a verdict" in html and "dirichlet-3d" in html and 'href="#claim-C2"' in html
    (obj,) = claim_objects([result])
    assert obj["by_dimension"] == [{"dim": v.dim, "verdict": v.verdict, "reason": v.reason, "families": 1}
                                   for v in result.by_dimension]


@pytest.mark.parametrize("claim", [c for c in CLAIMS if c.id == "C6"], ids=lambda c: c.id)
def test_a_comparison_claim_has_no_per_dimension_verdict(claim):
    """C6 compares families at equal jitter; a per-family verdict per dimension would not be its rule."""
    (result,) = evaluate_claims([], (claim,))
    assert result.by_dimension == ()
