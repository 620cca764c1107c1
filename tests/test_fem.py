"""The FEM references fem-p1 / fem-p2: convergence orders, boundary data, sampling and the CLI."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from skfem import FacetBasis, LinearForm

from sphfdm.references.fem import l2_error_quadrature, solve_fem
from sphfdm.references.options import ReferenceOptions
from sphfdm.references.fem_assembly import LoadTerm, build_basis
from sphfdm.core.lattice import Lattice
from sphfdm.core.problem import Dirichlet, Field, Material, Neumann, Problem, ProblemError, Robin
from sphfdm.core.registry import get_method, solve
from sphfdm.core.schemes import get_scheme
from sphfdm.studies import cli
from sphfdm.core.registry import get_case
from sphfdm.studies.norms import error_norms
from sphfdm.studies.orders import fit_order

LEVELS = {1: (11, 21, 41), 2: (9, 17, 33)}
EXPECTED = {"fem-p1": 2.0, "fem-p2": 3.0}
# Order tolerances from the issue: measured least-squares slopes are 1.989-2.000 (P1) and
# 2.998-3.006 (P2) on these levels, so +-0.1 / +-0.15 fail on any lost order but not on noise.
ORDER_TOL = {"fem-p1": 0.1, "fem-p2": 0.15}
# dt_factor 0.01 (the default is 0.05): with the default rule the temporal/spatial error ratio
# is level-independent (<= 0.32, measured); 5x smaller C makes it <= 0.013 (CN ~ C^2), so the
# slope below is the spatial order alone.
SPATIAL_DT_FACTOR = 0.01


def _dx(levels):
    return [1.0 / (n - 1) for n in levels]


@pytest.mark.parametrize("method", ["fem-p1", "fem-p2"])
@pytest.mark.parametrize("case", ["dirichlet-1d", "neumann-1d", "robin-1d",
                                  "mixed-2d", "neumann-2d", "robin-2d"])
def test_spatial_order(case, method):
    problem = get_case(case)
    levels = LEVELS[problem.dim]
    runs = [solve(problem, n, method, dt_factor=SPATIAL_DT_FACTOR) for n in levels]
    l2 = [l2_error_quadrature(s, problem.exact) for s in runs]
    order = fit_order(_dx(levels), l2).order
    assert abs(order - EXPECTED[method]) <= ORDER_TOL[method], (l2, order)
    # Nodal L-inf: each halving must gain at least a factor 2^(p-1) (order >= p - 1), which a
    # stalled or first-order boundary treatment would not.
    linf = [error_norms(s, problem.exact)["linf"] for s in runs]
    assert all(c / f >= 2 ** (EXPECTED[method] - 1) for c, f in zip(linf, linf[1:])), linf


@pytest.mark.parametrize("scheme, expected", [("be", 1.0), ("cn", 2.0)])
@pytest.mark.parametrize("case, n, order", [("robin-1d", 21, 2), ("mixed-2d", 17, 1)])
def test_temporal_order(case, n, order, scheme, expected):
    if (order, scheme) == (2, "cn"):
        pytest.skip("fem-p2 'cn' is Richardson-extrapolated CN: see test_p2_time_error_is_below_its_space_error")
    """dt halved through dt_factor on a fixed mesh, against a CN run with dt_factor 2e-4
    (dt = 1e-5 at n = 21) on the same mesh: no spatial error in the difference, and that run's
    own temporal error (~dt^2) is < 1e-4 of every error compared. Tolerance +-0.1 from the
    issue: measured slopes 1.00 / 1.00 (BE), 1.995 / 2.000 (CN)."""
    problem = get_case(case)
    fine = solve_fem(problem, n, order, ReferenceOptions("cn", 2e-4))
    factors = [0.2, 0.1, 0.05, 0.025]
    runs = [solve_fem(problem, n, order, ReferenceOptions(scheme, C)) for C in factors]
    errors = [np.sqrt(np.sum(s.volumes * (s.values - fine.values) ** 2)) for s in runs]
    assert fit_order([s.dt for s in runs], errors).order == pytest.approx(expected, abs=0.1), errors


@pytest.mark.parametrize("case, n", [("robin-1d", 21), ("robin-1d", 81), ("mixed-2d", 17)])
def test_p2_time_error_is_below_its_space_error(case, n):
    """fem-p2's default time integration (Richardson extrapolation of CN runs at dt and dt/2, dt ~
    dx^0.75): its temporal error, against a plain CN run at dt_factor 2e-4 on the same mesh, is at
    most 0.3 of the spatial L2 error (the rule for a reference; measured 1.2e-3 at robin-1d n = 21:
    2.3e-10 against 1.96e-7), with far fewer steps than CN at dt ~ dx^1.5."""
    problem = get_case(case)
    fine = solve_fem(problem, n, 2, ReferenceOptions("cn", 2e-4))
    run = solve_fem(problem, n, 2, ReferenceOptions("cn"))
    temporal = np.sqrt(np.sum(run.volumes * (run.values - fine.values) ** 2))
    spatial = l2_error_quadrature(fine, problem.exact)
    assert temporal <= 0.3 * spatial, (temporal, spatial, run.steps)
    assert run.steps < fine.steps / 10


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("case", ["robin-1d", "robin-2d"])
def test_load_operator_matches_linear_form(case, order):
    """The precomputed load operator against scikit-fem's LinearForm on cells and facets
    (same quadrature, so equal to rounding: 1e-14 on entries of size ~dx^d)."""
    basis = build_basis(get_case(case), 9, order)
    data = lambda x, y, t: np.sin(3 * x + y + t) + x * y  # noqa: E731
    for b in (basis, FacetBasis(basis.mesh, basis.elem, facets=basis.mesh.boundaries["right"])):
        twin = LinearForm(lambda v, w: data(w.x[0], w.x[-1] * (len(w.x) - 1), 0.3) * v).assemble(b)
        np.testing.assert_allclose(LoadTerm(b, data, True).assemble(0.3), twin, rtol=0, atol=1e-14)


@pytest.mark.parametrize("scheme, order", [("cn", 1), ("cn", 2), ("be", 1)])
@pytest.mark.parametrize("case, levels", [("dirichlet-1d", (11, 41)), ("dirichlet-2d", (9, 33))])
def test_default_dt_keeps_temporal_below_spatial(case, levels, scheme, order):
    """The default dt rule on the case where the measured temporal/spatial ratio is largest
    (dirichlet-2d: 0.03 / 0.32 / 0.20 for CN P1 / CN P2 / BE P1, level-independent). Temporal
    error = difference to a dt/8 run; bound 0.5 (fails if the rule lets time errors dominate)."""
    problem = get_case(case)
    default_factor = get_scheme(scheme).rule(f"fem-p{order}").factor
    for n in levels:
        run = solve_fem(problem, n, order, ReferenceOptions(scheme))
        finer = solve_fem(problem, n, order, ReferenceOptions(scheme, default_factor / 8))
        temporal = np.sqrt(np.sum(run.volumes * (run.values - finer.values) ** 2))
        assert temporal < 0.5 * l2_error_quadrature(finer, problem.exact), (n, temporal)


def _manufactured_1d() -> Problem:
    """T = (1 + t) x^2, k = 2, rho_c = 0.5: q = rho_c x^2 - 2 k (1 + t); T(1, t) = 1 + t."""
    k, rc = 2.0, 0.5
    return Problem(
        name="mms-1d", extent=(1.0,), material=Material(k=k, rho_c=rc),
        boundaries={"left": Dirichlet(Field.constant(0.0)), "right": Dirichlet(Field.expression("1 + t"))},
        initial=Field.expression("x**2"), t_end=0.3, source=Field.expression(f"{rc}*x**2 - {2 * k}*(1 + t)"),
        exact=lambda x, y, t: (1 + t) * np.asarray(x) ** 2)


def test_time_dependent_dirichlet_and_source_1d():
    problem = _manufactured_1d()
    # P2 holds x^2 and CN integrates a solution linear in t exactly: only rounding is left
    # (1e-12 is ~1e4 eps on values of order 1).
    p2 = solve_fem(problem, 11, 2)
    assert np.max(np.abs(p2.values - problem.exact(p2.x, p2.y, p2.t))) < 1e-12
    levels = LEVELS[1]
    l2 = [l2_error_quadrature(solve_fem(problem, n, 1), problem.exact) for n in levels]
    assert fit_order(_dx(levels), l2).order == pytest.approx(2.0, abs=0.1), l2


class _Manufactured2D:
    """T = (1 + t) sin(1.3 x + 0.7 y) + t x y on the unit square, k = 2, rho_c = 0.5.

    Dirichlet T(0, y, t) and T(x, 1, t) (time-dependent), Neumann flux q_in = -k dT/dy at
    y = 0, Robin at x = 1 with h = 3 and T_inf = T + (k/h) dT/dx (so -k dT/dx = h (T - T_inf)),
    source q = rho_c dT/dt - k lap T.
    """

    k, rho_c, h = 2.0, 0.5, 3.0

    def T(self, x, y, t):
        return (1 + t) * np.sin(1.3 * x + 0.7 * y) + t * x * y

    def grad(self, x, y, t):
        c = (1 + t) * np.cos(1.3 * x + 0.7 * y)
        return 1.3 * c + t * y, 0.7 * c + t * x

    def source(self, x, y, t):
        s = np.sin(1.3 * x + 0.7 * y)
        return self.rho_c * (s + x * y) + self.k * 2.18 * (1 + t) * s

    def problem(self) -> Problem:
        f = Field.function
        bc = {"left": Dirichlet(f(self.T, "mms2:T")), "top": Dirichlet(f(self.T, "mms2:T")),
              "bottom": Neumann(f(lambda x, y, t: -self.k * self.grad(x, y, t)[1], "mms2:q")),
              "right": Robin(Field.constant(self.h),
                             f(lambda x, y, t: self.T(x, y, t) + self.k / self.h * self.grad(x, y, t)[0],
                               "mms2:Tinf"))}
        return Problem(name="mms-2d", extent=(1.0, 1.0), material=Material(self.k, self.rho_c),
                       boundaries=bc, initial=f(self.T, "mms2:T0"), t_end=0.1,
                       source=f(self.source, "mms2:q"), exact=self.T)


@pytest.mark.parametrize("order", [1, 2])
def test_time_dependent_mixed_data_and_source_2d(order):
    problem = _Manufactured2D().problem()
    levels = LEVELS[2]
    l2 = [l2_error_quadrature(solve_fem(problem, n, order), problem.exact) for n in levels]
    expected = order + 1.0
    tol = ORDER_TOL[f"fem-p{order}"]
    assert fit_order(_dx(levels), l2).order == pytest.approx(expected, abs=tol), l2


@pytest.mark.parametrize("method", ["fem-p1", "fem-p2"])
@pytest.mark.parametrize("case, n", [("robin-1d", 21), ("mixed-2d", 9)])
def test_interpolate_matches_nodes_on_the_lattice(case, n, method):
    problem = get_case(case)
    sol = solve(problem, n, method)
    lattice = Lattice.for_problem(problem, n)
    sampled = sol.interpolant(lattice.nodes)
    # the FEM node at each lattice point (a vertex), matched by position in units of dx/2
    key = {tuple(np.rint(2 * p / sol.dx).astype(int)): i for i, p in enumerate(sol.nodes)}
    at = np.array([key[tuple(np.rint(2 * p / sol.dx).astype(int))] for p in lattice.nodes])
    np.testing.assert_allclose(sol.nodes[at], lattice.nodes, atol=1e-14)
    # 1e-12 from the issue: basis functions are 1/0 at nodes up to the rounding of the inverse
    # element mapping (~1e-15).
    np.testing.assert_allclose(sampled, sol.values[at], rtol=0, atol=1e-12)


@pytest.mark.parametrize("method, dofs", [("fem-p1", {1: 21, 2: 81}), ("fem-p2", {1: 41, 2: 289})])
@pytest.mark.parametrize("case", ["robin-1d", "robin-2d"])
def test_solution_fields(case, method, dofs):
    problem = get_case(case)
    sol = solve(problem, 21 if problem.dim == 1 else 9, method)
    assert sol.dofs == len(sol.nodes) == len(sol.values) == dofs[problem.dim]
    assert np.all(sol.volumes > 0)
    assert sol.volumes.sum() == pytest.approx(1.0, rel=1e-12)
    wall = Lattice.for_problem(problem, sol.n).wall_distance(sol.nodes)
    np.testing.assert_array_equal(sol.band, wall < 2.4 * sol.dx - 1e-12)
    assert sol.method_options == get_method(method).options(scheme="cn", dt_factor=get_scheme("cn").rule(method).factor)
    assert sol.steps * sol.dt == pytest.approx(problem.t_end - problem.t_start, rel=1e-12)


def test_rejects_unknown_scheme_and_sph_options():
    with pytest.raises(ProblemError, match="option .scheme.: .explicit. is not one of"):
        solve(get_case("robin-1d"), 11, "fem-p1", scheme="explicit")
    with pytest.raises(ProblemError, match="kappa"):
        solve(get_case("robin-1d"), 11, "fem-p1", kappa=1.2)


def _run_json(capsys, *args) -> dict:
    assert cli.main(["run", "robin-1d", "--n", "21", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_cli_json_keys_and_save(capsys, tmp_path):
    fem = _run_json(capsys, "--method", "fem-p2", "--save", str(tmp_path / "p2.csv"))
    sph = _run_json(capsys, "--method", "sph-fdm")
    assert set(fem) == set(sph)
    assert fem["method"] == "fem-p2" and fem["dofs"] == 41 and fem["status"] == "ok"
    with open(tmp_path / "p2.csv") as fh:
        rows = list(csv.DictReader(fh))
    x = np.sort([float(r["x"]) for r in rows])
    np.testing.assert_allclose(x, np.linspace(0, 1, 41), atol=1e-14)  # vertices + midpoints
    assert cli.main(["run", "robin-1d", "--n", "21", "--method", "fem-p1", "--kappa", "1.2"]) == 2
