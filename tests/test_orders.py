"""Orders: pairwise, least-squares fit with CI, asymptotic-range detection (studies/orders.py).

Tolerances: exact power laws give the order to 1e-6 (rounding only); noise tests compare CIs.
"""
import math

import numpy as np
import pytest

from sphfdm.studies.orders import asymptotic_fit, fit_order, pairwise_orders

N = np.array([21, 41, 81, 161, 321])
DX = 1.0 / (N - 1)


def test_pairwise_orders_exact_power_law():
    np.testing.assert_allclose(pairwise_orders(DX, 3 * DX ** 2), 2.0, atol=1e-12)
    assert pairwise_orders([0.1, 0.05], [1e-2, 2.5e-3]).tolist() == pytest.approx([2.0])


def test_fit_order_recovers_slope_and_constant_with_tiny_noise():
    rng = np.random.default_rng(0)
    err = 3.0 * DX ** 2 * (1 + 1e-9 * rng.standard_normal(DX.size))
    fit = fit_order(DX, err)
    assert fit.order == pytest.approx(2.0, abs=1e-6)
    assert fit.ci_low <= 2.0 <= fit.ci_high
    assert fit.half_width < 1e-6
    assert fit.constant == pytest.approx(3.0, rel=1e-6)
    assert fit.levels_used == (0, 1, 2, 3, 4) and fit.n_points == 5


def test_fit_order_accepts_lists_and_level_subset():
    err = [1.0, 0.3] + list(3 * DX[2:] ** 2)
    fit = fit_order(list(DX), err, levels=[2, 3, 4])
    assert fit.order == pytest.approx(2.0, abs=1e-9) and fit.levels_used == (2, 3, 4)


def test_noisy_data_widens_the_interval():
    rng = np.random.default_rng(1)
    noise = rng.standard_normal(DX.size)
    quiet = fit_order(DX, DX ** 2 * np.exp(0.01 * noise))
    noisy = fit_order(DX, DX ** 2 * np.exp(0.2 * noise))
    assert noisy.half_width > 10 * quiet.half_width
    assert noisy.ci_low < noisy.order < noisy.ci_high
    # t-quantile with n-2 = 3 dof, not the normal 1.96: half width / SE = 3.182
    x, y = np.log(DX), np.log(DX ** 2 * np.exp(0.2 * noise))
    slope, intercept = np.polyfit(x, y, 1)
    se = math.sqrt(np.sum((y - intercept - slope * x) ** 2) / 3 / np.sum((x - x.mean()) ** 2))
    assert noisy.order == pytest.approx(slope, rel=1e-12)
    assert noisy.half_width == pytest.approx(3.182446305284263 * se, rel=1e-9)


def test_two_points_have_no_confidence_interval():
    fit = fit_order(DX[:2], 3 * DX[:2] ** 2)
    assert fit.order == pytest.approx(2.0, abs=1e-12)
    assert math.isnan(fit.half_width) and math.isnan(fit.ci_low) and math.isnan(fit.ci_high)
    assert "2 points" in fit.note


def test_fit_order_needs_two_valid_points():
    with pytest.raises(ValueError):
        fit_order([0.1, 0.05], [1e-2, float("nan")])


def test_asymptotic_data_uses_every_level():
    res = asymptotic_fit(DX, 3 * DX ** 2, expected=2, labels=N)
    assert res.status == "asymptotic" and res.dropped == () and not res.floor
    assert res.levels_used == (0, 1, 2, 3, 4)
    assert res.order == pytest.approx(2.0, abs=1e-6)


def test_pre_asymptotic_leading_level_is_dropped_with_reason():
    err = 3 * DX ** 2
    err[0] *= 2 ** (1.42 - 2)  # coarsest pair has order 1.42 instead of 2
    res = asymptotic_fit(DX, err, labels=N)
    assert res.status == "asymptotic"
    assert res.dropped == (0,) and res.levels_used == (1, 2, 3, 4)
    assert "dropped n=21 (pairwise order 1.42 vs 2.00 on finer pairs)" in res.reason
    assert res.order == pytest.approx(2.0, abs=1e-6)


def test_at_least_three_levels_are_kept():
    err = 3 * DX[:3] ** 2
    err[0] *= 2.0  # first pair order 3: cannot drop below three levels
    res = asymptotic_fit(DX[:3], err, labels=N[:3])
    assert res.dropped == () and res.status == "pre-asymptotic"
    assert "not within" in res.reason


def test_floor_everywhere_like_raw_morris():
    res = asymptotic_fit(DX, 1e-3 * DX ** 2 + 8e-3, labels=N)
    assert res.status == "floor" and res.floor
    assert res.floor_value == pytest.approx(8e-3, rel=1e-3)
    assert "error floor at 8.00e-03: pairwise orders 0.00, 0.00, 0.00, 0.00" in res.reason
    assert abs(res.order) < 0.01


def test_floor_after_falling_error_fits_the_falling_range():
    err = np.array([6.4e-2, 1.6e-2, 8.3e-3, 8.12e-3, 8.1e-3])  # orders 2.0, 0.95, 0.03, 0.00
    res = asymptotic_fit(DX, err, labels=N)
    assert res.status == "floor" and res.floor_value == pytest.approx(8.1e-3)
    assert res.levels_used == (0, 1, 2)  # up to the first floor level
    assert "error floor at 8.10e-03" in res.reason


def test_growing_error_is_diverging():
    res = asymptotic_fit(DX, 1e-4 * DX ** -0.5, labels=N)
    assert res.status == "diverging" and not res.floor
    assert "error grows under refinement" in res.reason
    partial = asymptotic_fit(DX, [1e-2, 2.5e-3, 6.25e-4, 1e-3, 2e-3], labels=N)
    assert partial.status == "diverging" and "smallest error 6.25e-04 at n=81" in partial.reason


def test_two_points_are_insufficient_but_fitted():
    res = asymptotic_fit(DX[:2], 3 * DX[:2] ** 2)
    assert res.status == "insufficient"
    assert res.order == pytest.approx(2.0) and math.isnan(res.fit.half_width)
    assert asymptotic_fit(DX[:1], [1.0]).fit is None


def test_nan_none_and_nonpositive_errors_are_excluded_with_reason():
    err = list(3 * DX ** 2)
    err[1], err[3] = float("nan"), None
    res = asymptotic_fit(DX, err, labels=N)
    assert res.excluded == (1, 3) and res.levels_used == (0, 2, 4)
    assert "excluded n=41 (error missing or nan), n=161 (error missing or nan)" in res.reason
    assert res.status == "asymptotic" and res.order == pytest.approx(2.0, abs=1e-9)
    zero = asymptotic_fit(DX, [1, 0.0, 0.1, float("inf"), 0.01], labels=N)
    assert zero.excluded == (1, 3) and "not positive" in zero.reason and "not finite" in zero.reason
    assert asymptotic_fit(DX, [np.nan] * 5).status == "insufficient"


def test_unsorted_input_gives_the_same_result():
    err = 3 * DX ** 2
    err[0] *= 1.5
    perm = np.array([3, 0, 4, 2, 1])
    a, b = asymptotic_fit(DX, err), asymptotic_fit(DX[perm], err[perm])
    assert a.status == b.status and a.order == b.order
    assert sorted(perm[list(b.levels_used)]) == sorted(a.levels_used)
