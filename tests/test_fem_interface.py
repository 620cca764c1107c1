"""fem-p1 / fem-p2 with an interface x = a: element-wise materials, imperfect contact by
duplicated interface dofs and the coupling ∫_Γ h_c (u⁻ - u⁺)(v⁻ - v⁺) ds.

Measured (CN, dt_factor 0.01, L2 by quadrature, levels n = 11, 21, 41; least-squares slopes):

    composite-1d  P1 L2 7.18e-3 1.83e-3 4.58e-4   order 1.98   |  P2 1.01e-4 1.24e-5 1.55e-6  order 3.02
    contact-1d    P1 L2 5.71e-3 1.43e-3 3.59e-4   order 2.00   |  P2 5.90e-5 7.35e-6 9.18e-7  order 3.00

(n = 81 continues: 1.15e-4 / 1.93e-7 and 8.97e-5 / 1.15e-7.) The L2 error of each side of the
contact alone has the same orders (checked below). Tolerances from the issue: 2 +- 0.15, 3 +- 0.2.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from skfem import Basis, Functional

from sphfdm.references.fem import l2_error_quadrature, solve_fem
from sphfdm.references.options import ReferenceOptions
from sphfdm.references.fem_assembly import InterfaceDofs, assemble, build_basis, split_xy
from sphfdm.references.reference import ReferenceSettings, reference_solution
from sphfdm.core.problem import Field, Problem, ProblemError
from sphfdm.core.registry import solve
from sphfdm.references.cases.interface import (composite_1d, composite_2d, composite_solution, contact_1d,
                                               contact_solution)
from sphfdm.references.cases.stefan import stefan_1d
from sphfdm.studies.norms import problem_norms
from sphfdm.studies.orders import fit_order
from interface_fields import PiecewiseLinear

LEVELS = (11, 21, 41)
EXPECTED = {1: 2.0, 2: 3.0}
TOL = {1: 0.15, 2: 0.2}
DT_FACTOR = 0.01  # CN temporal error well below the spatial one (as tests/test_fem.py)


# ------------------------------------------------------------------------------------------
# piecewise-linear steady states
# ------------------------------------------------------------------------------------------

def _steady(problem: Problem, n: int, order: int) -> np.ndarray:
    """The discrete steady state K_ff T_f = F_f - K_fd g (all dofs)."""
    basis = build_basis(problem, n, order)
    disc = assemble(problem, basis)
    free, fixed = disc.free_dofs, disc.dirichlet_dofs
    T = np.zeros(basis.N)
    T[fixed] = disc.dirichlet_values(0.0)
    K = disc.stiffness.tocsr()
    T[free] = spla.spsolve(K[free][:, free].tocsc(), disc.load(0.0)[free] - K[free][:, fixed] @ T[fixed])
    return basis, T


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("dim, C", [(1, 0.0), (2, 0.35)])
@pytest.mark.parametrize("h_c", [None, 2.5])
def test_piecewise_linear_steady_states_are_exact(h_c, dim, C, order):
    """Both contact types, 1D and 2D (2D: a y-slope C, Neumann data k C on the y edges): the
    discrete steady state is the exact field at every dof (both copies on x = a), and a run
    started from it stays there; 1e-12 is ~1e4 eps on values of order 1."""
    pl = PiecewiseLinear(h_c=h_c, C=C)
    problem = pl.problem(dim)
    n = 11 if dim == 1 else 6
    basis, T = _steady(problem, n, order)
    xy = split_xy(basis.doflocs)
    expected = pl(*xy)
    twins = InterfaceDofs.of(basis)
    assert (twins is None) == (h_c is None)
    if twins is not None:
        expected[twins.right] = pl.right(*split_xy(basis.doflocs[:, twins.right]))
        assert np.all(T[twins.right] - T[twins.left] == pytest.approx(pl.jump, abs=1e-12))
    np.testing.assert_allclose(T, expected, rtol=0, atol=1e-12)
    for scheme in ("cn", "be"):
        sol = solve(problem, n, f"fem-p{order}", scheme=scheme, dt_factor=1.0)
        norms = problem_norms(problem, sol)
        assert norms["linf"] < 1e-12 and norms["interface_linf"] < 1e-12, norms


def test_interface_not_on_a_node_is_a_clear_error():
    with pytest.raises(ProblemError, match=r"interface x = 0\.4 is not on a mesh node.*n = 12"):
        solve(contact_1d(), 12, "fem-p1")
    with pytest.raises(ProblemError, match=r"interface x = 0\.5 is not on a mesh node"):
        solve(composite_2d(), 10, "fem-p2")


# ------------------------------------------------------------------------------------------
# convergence on composite-1d and contact-1d
# ------------------------------------------------------------------------------------------

def _side_l2(solution, reference, side: str, a: float) -> float:
    """||T_h - T_ref||_L2 over x < a (``left``) or x > a (``right``), Gauss order 2p + 4."""
    field = solution.interpolant
    quad = Basis(field.basis.mesh, field.basis.elem, intorder=2 * field.basis.elem.maxdeg + 4)

    @Functional
    def squared(w):
        x, y = split_xy(w.x)
        mask = (x < a) if side == "left" else (x > a)
        return mask * (w.u - reference(x, y, solution.t)) ** 2

    return float(np.sqrt(squared.assemble(quad, u=quad.interpolate(field.values))))


@pytest.fixture(scope="module")
def runs():
    out = {}
    for build in (composite_1d, contact_1d):
        problem = build()
        for order in (1, 2):
            out[problem.name, order] = (problem, [solve(problem, n, f"fem-p{order}", dt_factor=DT_FACTOR)
                                                  for n in LEVELS])
    return out


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("case", ["composite-1d", "contact-1d"])
def test_interface_cases_converge_at_the_fem_order(runs, case, order):
    problem, sols = runs[case, order]
    dx = [s.dx for s in sols]
    l2 = [l2_error_quadrature(s, problem.exact) for s in sols]
    slope = fit_order(dx, l2).order
    assert abs(slope - EXPECTED[order]) <= TOL[order], (l2, slope)
    a = problem.interface.x
    for side in ("left", "right"):  # for contact both sides converge on their own
        e = [_side_l2(s, problem.exact, side, a) for s in sols]
        assert abs(fit_order(dx, e).order - EXPECTED[order]) <= TOL[order], (side, e)
    # nodal norms through studies.norms (both sides of a jump): each halving gains >= 2^(p-1)
    norms = [problem_norms(problem, s) for s in sols]
    for key in ("linf", "interface_linf", "band_linf"):
        e = [nm[key] for nm in norms]
        assert all(c / f >= 2 ** (EXPECTED[order] - 1) for c, f in zip(e, e[1:])), (key, e)


def test_contact_solution_fields():
    problem = contact_1d()
    sol = solve(problem, 21, "fem-p2")
    a = problem.interface.x
    on = np.flatnonzero(np.abs(sol.x - a) < 1e-12)
    assert len(on) == 1 and len(np.unique(np.round(sol.x / sol.dx * 2))) == len(sol.x)  # each node once
    assert sol.dofs == len(sol.nodes) + 1 == 42  # 41 P2 locations + the right copy at x = a
    assert sol.volumes.sum() == pytest.approx(1.0, rel=1e-12) and np.all(sol.volumes > 0)
    T_right = np.asarray(sol.interface.T_right)
    differs = np.flatnonzero(T_right != sol.values)
    np.testing.assert_array_equal(differs, on)
    jump = T_right[on[0]] - sol.values[on[0]]
    ref = contact_solution()
    assert jump == pytest.approx(ref.right(a, 0, sol.t) - ref(a, 0, sol.t), rel=1e-3)
    near = np.abs(sol.x - a) < 2.4 * sol.dx - 1e-12
    np.testing.assert_array_equal(sol.interface.band, near)
    assert np.all(sol.band[near])
    field = sol.interpolant
    d = 1e-9
    values = field(np.array([[a], [a - d], [a + d]]))
    assert values[0] == pytest.approx(sol.values[on[0]], abs=1e-14)  # left value on x = a
    assert values[1] == pytest.approx(sol.values[on[0]], abs=1e-7)
    assert values[2] == pytest.approx(T_right[on[0]], abs=1e-7)
    assert set(problem_norms(problem, sol)) >= {"linf", "l2", "band_linf", "interface_linf"}


def test_composite_2d_reference(tmp_path, monkeypatch):
    """composite-2d (no exact solution): the fem-p2 reference for a finest SPH error of 1e-3
    (target 2e-5) stops at n = 33 (levels 17, 33; 4225 dofs, 1811 CN steps) with a Richardson
    estimate of 5.5e-6 (measured; 1.7-2.6 s on the 2-core machine with an empty cache). Its field
    stays within the data bounds [0, 1]."""
    monkeypatch.setenv("SPHFDM_CACHE", str(tmp_path / "cache"))
    result = reference_solution(composite_2d(), finest_sph_error=1e-3)
    assert (result.coarse_n, result.n) == (17, 33)
    assert 0 < result.error_estimate <= 1e-3 / ReferenceSettings().safety
    values = result.solution.values
    assert values.min() >= -1e-9 and values.max() <= 1 + 1e-9


def test_composite_1d_extruded_to_2d():
    """The composite-1d solution on the unit square (insulated y edges), Q1: L2 order 2 over
    n = 9, 17, 33 (the 2D interface on a vertical mesh line)."""
    ref = composite_solution()
    problem = dataclasses.replace(composite_2d(), exact=ref,
                                  initial=Field.function(lambda x, y, t: ref(x, y, 0.0), "c1d", False))
    levels = (9, 17, 33)
    l2 = [l2_error_quadrature(solve_fem(problem, n, 1, ReferenceOptions("cn", DT_FACTOR)), ref) for n in levels]
    assert abs(fit_order([1 / (n - 1) for n in levels], l2).order - 2.0) <= TOL[1], l2


def test_phase_change_and_option_errors():
    with pytest.raises(ProblemError, match="fem-p2. does not support case .stefan-[a-z0-9-]*.: no moving-front"):
        solve(stefan_1d(), 21, "fem-p2")
    with pytest.raises(ProblemError, match="solve_fem solves fixed domains"):
        solve_fem(stefan_1d(), 21, 2)
    with pytest.raises(ProblemError, match="Crank-Nicolson oscillates on the enthalpy jump"):
        solve(stefan_1d(), 21, "fem-p1", scheme="cn")
    with pytest.raises(ProblemError, match="phase-change cases only"):
        solve(composite_1d(), 21, "fem-p1", mushy=0.1)
