"""GCI per Celik et al. 2008 (studies/gci.py)."""
import math

import numpy as np
import pytest

from sphfdm.studies.gci import GCIError, apparent_order, gci


def test_celik_golden_example():
    # docs/method.md / Celik et al. 2008 Table 1, column φ = 6.063 / 5.972 / 5.863
    res = gci([18000, 8000, 4500], [6.063, 5.972, 5.863], dim=2, area_or_volume=76.0)
    assert res.r21 == pytest.approx(1.5) and res.r32 == pytest.approx(4 / 3)
    assert round(res.p, 3) == 1.534
    assert round(res.phi_ext, 4) == 6.1685
    assert round(100 * res.gci_fine, 2) == 2.17
    assert round(100 * res.e21_a, 1) == 1.5 and round(100 * res.e21_ext, 1) == 1.7
    assert not res.oscillatory
    assert res.h[0] == pytest.approx(math.sqrt(76 / 18000))


def test_input_order_does_not_matter():
    a = gci([18000, 8000, 4500], [6.063, 5.972, 5.863], 2, 76.0)
    b = gci([4500, 18000, 8000], [5.863, 6.063, 5.972], 2, 76.0)
    assert a == b


@pytest.mark.parametrize("cells", [(1000, 400, 150), (512, 256, 128)])
def test_synthetic_second_order_is_exact(cells):
    V, d, phi0, C = 2.0, 2, 1.25, -3.0
    h = [(V / n) ** (1 / d) for n in cells]
    res = gci(cells, [phi0 + C * x ** 2 for x in h], d, V)
    assert res.p == pytest.approx(2.0, abs=1e-6)
    assert res.phi_ext == pytest.approx(phi0, abs=1e-9)
    assert res.phi32_ext == pytest.approx(phi0, abs=1e-9)
    # exact power law: ratio GCI32/(r21^p GCI21) = φ1/φ2
    assert res.asymptotic_ratio == pytest.approx(res.phi[0] / res.phi[1], rel=1e-9)
    assert not res.oscillatory


def test_oscillatory_convergence_is_flagged():
    cells, V = (4000, 1000, 250), 1.0
    h = [(V / n) ** 0.5 for n in cells]  # r = 2
    phi = [1.0 + 0.1 * (-1) ** k * x ** 2 for k, x in enumerate(h)]
    res = gci(cells, phi, 2, V)
    assert res.oscillatory
    # |ε32/ε21| = 4 with r = 2 gives p = 2 for constant ratio (q = 0)
    assert res.p == pytest.approx(2.0, abs=1e-9)


def test_no_fixed_point_is_a_clear_error():
    # r32 >> r21: the fixed-point map is not contractive
    with pytest.raises(GCIError, match="no fixed point|diverged"):
        apparent_order(1.0, 0.5, 1.1, 2.0)
    with pytest.raises(GCIError, match="no fixed point within 1 iterations"):
        gci([18000, 8000, 4500], [6.063, 5.972, 5.863], 2, 76.0, max_iter=1)


def test_identical_solutions_are_rejected():
    with pytest.raises(GCIError, match="non-zero"):
        gci([400, 200, 100], [1.0, 1.0, 0.9], 1, 1.0)


def test_bad_input():
    with pytest.raises(ValueError):
        gci([400, 200], [1.0, 0.9], 1, 1.0)
    with pytest.raises(ValueError):
        gci([400, 400, 100], [1.0, 0.9, 0.8], 1, 1.0)
    assert np.isfinite(gci([400, 200, 100], [1.0, 0.99, 0.95], 1, 1.0).p)
