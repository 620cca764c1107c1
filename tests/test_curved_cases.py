"""The curved builtin cases (references/cases/curved.py) are true solutions of their problems.

For each case: the heat equation rho_c T_t = k lap T + q holds at interior points (central
differences of the exact field), the exact gradient is the gradient of the exact field, every
wall's condition holds at the wall's samples with the outward normal of ``Domain.normal``, and the
initial field is the exact one at t_start. Nothing here runs a solver.
"""
import math

import numpy as np
import pytest
from scipy.special import j0, jn_zeros

from sphfdm.core.registry import cases
from sphfdm.references.cases import CASES, curved

CURVED = ("disk-dirichlet-2d", "annulus-robin-2d", "hole-neumann-2d", "lshape-2d")
DX = 2e-4  # m, central-difference step: truncation ~ DX^2/12 |d4T| <= 1e-6 (at CLEARANCE from the walls)
DT = 1e-5  # s: truncation ~ DT^2/6 |d3T/dt3| <= 1e-7 (|T_ttt| <= mu^6 ~ 3e3 on the annulus)
RESIDUAL_TOL = 1e-5  # K/s: ten times the difference errors above (rounding ~ 1e-16/DX^2 ~ 1e-8)
WALL_TOL = 1e-10  # conditions from exact formulae: rounding only


@pytest.fixture(scope="module")
def problems():
    found = cases()
    return {name: found[name].problem() for name in CURVED}


CLEARANCE = {"lshape-2d": 0.2}  # m from the walls: the singular corner's derivatives grow like r^(2/3 - k)
"""Elsewhere 0.05 m (the smooth fields' differences are accurate up to the walls)."""


def interior_points(domain, clearance, count=60, seed=3):
    """Random points of the domain at least ``clearance`` m from every wall (and corner)."""
    rng = np.random.default_rng(seed)
    xmin, ymin, xmax, ymax = domain.bounds
    points = rng.uniform((xmin, ymin), (xmax, ymax), size=(20 * count, 2))
    points = points[domain.signed_distance(points) < -clearance][:count]
    assert len(points) == count
    return points[:, 0], points[:, 1]


def test_the_family_follows_the_others_in_report_order():
    names = [c.name for c in CASES]
    assert names[-len(CURVED):] == list(CURVED)
    by_name = {c.name: c for c in CASES}
    assert by_name["lshape-2d"].claims == ("C7",)
    assert all(by_name[n].claims == ("C1", "C7") for n in CURVED[:3])
    assert by_name["lshape-2d"].expected_order == pytest.approx(2.0 / 3.0)
    assert all(by_name[n].expected_order is None for n in CURVED[:3])


@pytest.mark.parametrize("name", CURVED)
def test_heat_equation_holds_inside(problems, name):
    """rho_c T_t - k lap T - q = 0 at interior points and at three times (tolerance above)."""
    p = problems[name]
    T, k, rho_c = p.exact, p.material.k, p.material.rho_c
    x, y = interior_points(p.domain, CLEARANCE.get(name, 0.05))
    for t in (p.t_start, 0.5 * (p.t_start + p.t_end), p.t_end):
        T_t = (T(x, y, t + DT) - T(x, y, t - DT)) / (2 * DT)
        lap = (T(x + DX, y, t) + T(x - DX, y, t) + T(x, y + DX, t) + T(x, y - DX, t) - 4 * T(x, y, t)) / DX ** 2
        q = p.source(x, y, t) if p.source is not None else 0.0
        residual = rho_c * T_t - k * lap - q
        assert np.max(np.abs(residual)) < RESIDUAL_TOL, (name, t, np.max(np.abs(residual)))


@pytest.mark.parametrize("name", CURVED)
def test_exact_gradient_is_the_gradient(problems, name):
    """The analytic grad (used for fluxes and by the norms) against central differences: agreement
    to 1e-6 (truncation DX^2/6 |d3T| <= 1e-7 at CLEARANCE from the walls)."""
    p = problems[name]
    x, y = interior_points(p.domain, CLEARANCE.get(name, 0.05))
    t = p.t_end
    gx, gy = p.exact.grad(x, y, t)
    fx = (p.exact(x + DX, y, t) - p.exact(x - DX, y, t)) / (2 * DX)
    fy = (p.exact(x, y + DX, t) - p.exact(x, y - DX, t)) / (2 * DX)
    assert np.max(np.abs(gx - fx)) < 1e-6 and np.max(np.abs(gy - fy)) < 1e-6


@pytest.mark.parametrize("name", CURVED)
def test_every_wall_condition_holds(problems, name):
    """Dirichlet T = value, Neumann k dT/dn = flux_in, Robin -k dT/dn = h (T - T_inf), at the
    wall samples (spacing 0.01 m) with the outward normal, at t_start and t_end. The L-shape's
    re-entrant vertex, where grad T is infinite, is only a Dirichlet point."""
    p = problems[name]
    k = p.material.k
    for t in (p.t_start, p.t_end):
        for index, edge in enumerate(p.edges):
            points = p.domain.sample(edge, 0.01)
            x, y = points[:, 0], points[:, 1]
            cond = p.boundaries[edge]
            T = p.exact(x, y, t)
            if cond.kind == "dirichlet":
                np.testing.assert_allclose(T, cond.value(x, y, t), atol=WALL_TOL, rtol=0)
                continue
            n = p.domain.normal(points, np.full(len(points), index))
            gx, gy = p.exact.grad(x, y, t)
            dTdn = n[:, 0] * gx + n[:, 1] * gy
            if cond.kind == "neumann":
                np.testing.assert_allclose(k * dTdn, cond.flux_in(x, y, t), atol=WALL_TOL, rtol=0)
            else:
                np.testing.assert_allclose(-k * dTdn, cond.h(x, y, t) * (T - cond.T_inf(x, y, t)),
                                           atol=WALL_TOL, rtol=0)


@pytest.mark.parametrize("name", CURVED)
def test_initial_field_is_the_exact_one_and_stays_well_above_rounding(problems, name):
    p = problems[name]
    x, y = interior_points(p.domain, 0.02)
    np.testing.assert_allclose(p.initial(x, y, p.t_start), p.exact(x, y, p.t_start), atol=1e-14, rtol=0)
    assert np.max(np.abs(p.exact(x, y, p.t_end))) > 0.3


def test_disk_mode_uses_the_first_zero_of_j0():
    assert curved.bessel_j0_zero() == pytest.approx(jn_zeros(0, 1)[0], rel=1e-14)
    assert abs(j0(curved.bessel_j0_zero())) < 1e-15
    mode = curved.DiskMode(radius=1.0)
    assert mode(0.0, 0.0, 0.1) == pytest.approx(math.exp(-jn_zeros(0, 1)[0] ** 2 * 0.1), rel=1e-14)


def test_annulus_eigenvalue_is_the_first_one():
    """The root meets k U'(b) + h U(b) = 0, and its mode has no zero inside (a, b) (Sturm: the
    first eigenfunction alone has none), so the scan found the first eigenvalue."""
    mode = curved.AnnulusMode(inner=0.5, outer=1.0, h=2.0, T_a=1.0, T_inf=0.0)
    U, dU = curved._annulus_mode(mode.mu, 0.5, np.asarray(1.0))
    assert abs(dU + 2.0 * U) < 1e-12 * abs(dU)
    r = np.linspace(0.5, 1.0, 2001)[1:]
    U_r = curved._annulus_mode(mode.mu, 0.5, r)[0]
    assert np.all(np.sign(U_r) == np.sign(U_r[0]))
    assert 3.0 < mode.mu < math.pi / 0.5  # below the Dirichlet-Dirichlet value ~ pi/(b - a)


def test_lshape_singular_part_has_no_cut_inside():
    """S = r^(2/3) sin(2 phi/3) vanishes on the two re-entrant edges and is continuous on a circle
    about the corner through the whole 3 pi/2 of the domain (the atan2 cut lies in the missing
    quadrant): neighbouring samples 1e-4 rad apart differ by at most 1e-4 (|dS/dtheta| <= 2/3 r^(2/3))."""
    sol = curved.LShapeSolution()
    s = np.linspace(1e-6, 1.0, 50)
    for edge_x, edge_y in ((1.0 + s, 1.0 + 0 * s), (1.0 + 0 * s, 1.0 + s)):
        assert np.max(np.abs(sol._singular(edge_x, edge_y)[0])) < 1e-12
    theta = np.linspace(0.5 * np.pi, 2.0 * np.pi, 47125)
    S = sol._singular(1.0 + 0.5 * np.cos(theta), 1.0 + 0.5 * np.sin(theta))[0]
    assert np.max(np.abs(np.diff(S))) < 1e-4
    assert S[len(S) // 3] > 0.5  # phi = pi/2: S = 0.5^(2/3) sin(pi/3) = 0.546
