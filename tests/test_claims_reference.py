"""A claim judged against a FEM reference counts only when the reference is 50x more accurate."""
import numpy as np

from sphfdm.studies.claims import CLAIMS
from sphfdm.studies.tables import families

C4 = next(c for c in CLAIMS if c.id == "C4")


def records(estimate):
    """A synthetic second-order family on composite-2d (e = 0.1 dx^2) with a reference estimate."""
    out = []
    for n in (17, 33, 65, 129):
        dx = 1.0 / (n - 1)
        err = 0.1 * dx ** 2
        out.append({"case": "composite-2d", "method": "sph-fdm", "options": {}, "n": n, "dx": dx, "dt": 1e-5,
                    "linf": err, "l2": err, "band_linf": err, "wall_s": 1.0, "status": "ok",
                    "reference_error_estimate": estimate, "key": f"k{n}"})
    return out


def test_accurate_reference_keeps_the_verdict():
    ev = C4.rule.judge(families(records(1e-8))[0])
    assert ev.verdict == "holds" and "FEM P2 reference" in ev.why


def test_coarse_reference_makes_the_verdict_inconclusive():
    finest = 0.1 * (1 / 128) ** 2  # 6.1e-6: a reference estimate of 1e-6 is only 6x below it
    ev = C4.rule.judge(families(records(1e-6))[0])
    assert ev.verdict == "inconclusive" and "reference not accurate enough" in ev.why
    assert np.isclose(finest, 6.1e-6, rtol=0.01)
