"""Time schemes: the stability bound from the assembled operator, and the temporal orders."""
import numpy as np
import pytest
import scipy.sparse as sp

from sphfdm.solver import stepping
from sphfdm.solver.particles import Lattice
from sphfdm.core.problem import ProblemError
from sphfdm.solver.sph import VARIANTS, build_system
from sphfdm.core.registry import get_case


def system(case="robin-1d", n=21, method="sph-fdm", kappa=1.2, normalize=True):
    prob = get_case(case)
    return build_system(prob, Lattice.for_problem(prob, n), VARIANTS[method], kappa, normalize)


@pytest.mark.parametrize("method", ["sph-fdm", "sph", "sph-ghost", "cspm"])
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
    bounded = stepping.integrate(A, lambda t: b, False, T0, 0.0, dt, 2000, "explicit")
    assert np.max(np.abs(bounded)) <= np.max(np.abs(T0)) * 1.01
    too_big = 1.2 * np.min(2 * (-z.real) / np.abs(z) ** 2)
    grown = stepping.integrate(A, lambda t: b, False, T0, 0.0, too_big, 2000, "explicit")
    assert np.max(np.abs(grown)) > 1e3


def test_dt_factor_above_one_is_refused():
    with pytest.raises(ProblemError, match="stability"):
        stepping.choose_dt("explicit", 1.01, sp.identity(3, format="csr") * -1.0, 0.1, 1.0, 1.0, 1.0)


@pytest.mark.parametrize("scheme, expected", [("be", 1.0), ("cn", 2.0), ("explicit", 1.0)])
def test_temporal_order_on_a_fixed_lattice(scheme, expected):
    """Error vs a dt -> 0 reference of the same semi-discrete system: order within 0.1."""
    sys_ = system(case="robin-1d", n=41)
    T0 = np.cos(0.86 * np.linspace(0, 1, 41))[sys_.free]
    ref = stepping.integrate(sys_.A, sys_.forcing, False, T0, 0.0, 0.1 / 20000, 20000, "cn")
    base = 0.1 / 40 if scheme != "explicit" else stepping.stable_dt(sys_.A) * 0.9
    steps0 = int(np.ceil(0.1 / base))
    errs = []
    for m in (1, 2, 4):
        steps = steps0 * m
        T = stepping.integrate(sys_.A, sys_.forcing, False, T0, 0.0, 0.1 / steps, steps, scheme)
        errs.append(np.max(np.abs(T - ref)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert abs(orders[-1] - expected) < 0.1, (errs, orders)
