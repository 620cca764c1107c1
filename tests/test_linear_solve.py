"""``core.linear_solve``: the direct and Krylov solvers of the implicit steps, and the rule that
the Krylov result is the LU result to within 1 % of the discretisation error, in 3D and where the
2D particle rule (``solver.linear_rule``) switches.

The 1 % bound (issue 22): at a size where both run, |T_krylov - T_lu|_inf <= 0.01 |T_lu -
T_exact|_inf at the nodes, for every method whose time steps solve a linear system (the
registry's methods with the particle, FEM or FVM discretisation) on the registry's 3D cases
with an exact solution, with CN (fem-p2: its Richardson-extrapolated CN). Measured: at most
1.2e-5 of the discretisation error (fem-p2 at its tolerance 1e-13: 2e-6; docs/solvers.md); the
test fails if a solver stops early (``test_the_bound_detects_a_loose_tolerance``).

The 2D particle rule switches at ``KRYLOV_FROM_2D`` / ``STEADY_KRYLOV_FROM_2D`` unknowns (n = 101 on
the box); the tests force its large-size solvers at n = 33 (thresholds 0) and hold the same 1 % bound
against the LU of before on the time-stepping and steady 2D cases of the paper's long runs.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from sphfdm.core import linear_solve
from sphfdm.core.linear_solve import (EXTRAPOLATION, DimensionRule, Direct, From, Krylov, SizeRule, SolveError,
                                      extrapolated)
from sphfdm.core.registry import cases, get_case, methods
from sphfdm.references import fem, fvm
from sphfdm.solver import linear_rule

STEP_DISCRETISATIONS = {"particle", "fem-p1", "fem-p2", "fvm"}
"""The discretisations whose implicit steps go through ``core.linear_solve``."""
CASES_3D = sorted(name for name, case in cases().items()
                  if (p := get_case(name)).dim == 3 and p.exact is not None and p.source is None)
"""The registry's 3D cases with an exact solution and no source (dirichlet-3d, mixed-3d, robin-3d)."""
METHODS_3D = sorted({m.discretisation: name for name, m in reversed(list(methods().items()))
                     if m.discretisation in STEP_DISCRETISATIONS}.values())
"""The first registered method of each such discretisation (the particle variants share one
integrator: sph-fdm stands for them)."""
LEVEL = {"fem-p2": 9}
"""n of the comparison: 17 (4913 nodes), 9 for fem-p2 (4913 dofs; n = 17 takes ~30 s per run)."""


def force(monkeypatch, method: str, krylov: bool, solver: Krylov | None = None) -> None:
    """Make ``method``'s 3D steps use its direct solver, or with ``krylov`` its Krylov solver
    (or ``solver``) at every size."""
    discretisation = methods()[method].discretisation
    if discretisation == "particle":
        rule = DimensionRule(Direct(), (From(3, 0, solver or linear_rule.KRYLOV_3D),) if krylov else ())
        monkeypatch.setattr(linear_rule, "STEP", rule)
        monkeypatch.setattr(linear_rule, "STEADY", rule)
        return
    def forced(rule: SizeRule) -> SizeRule:
        return dataclasses.replace(rule, krylov=solver or rule.krylov, krylov_from=0 if krylov else 10 ** 12)

    if discretisation == "fvm":
        monkeypatch.setattr(fvm, "STEP_SOLVER", forced(fvm.STEP_SOLVER))
    else:
        monkeypatch.setattr(fem, "STEP_SOLVER", {order: forced(rule) for order, rule in fem.STEP_SOLVER.items()})


def nodal_error(solution, problem) -> float:
    x = solution.nodes
    return float(np.max(np.abs(solution.values - problem.exact(x[:, 0], x[:, 1], solution.t, z=x[:, 2]))))


def krylov_and_lu(monkeypatch, method: str, case: str, solver: Krylov | None = None):
    problem = get_case(case)
    n = LEVEL.get(method, 17)
    runs = {}
    for key in ("lu", "krylov"):
        with monkeypatch.context() as patch:
            force(patch, method, key == "krylov", solver)
            runs[key] = methods()[method].solve(problem, n, {"scheme": "cn"})
    return problem, runs


def test_the_registry_gives_methods_and_cases():
    assert {"sph-fdm", "fem-p1", "fem-p2", "fvm"} <= set(METHODS_3D)
    assert {"dirichlet-3d", "mixed-3d"} <= set(CASES_3D)


@pytest.mark.parametrize("case", CASES_3D)
@pytest.mark.parametrize("method", METHODS_3D)
def test_krylov_is_the_lu_result_within_one_percent_of_the_discretisation_error(monkeypatch, method, case):
    problem, runs = krylov_and_lu(monkeypatch, method, case)
    discretisation = nodal_error(runs["lu"], problem)
    assert np.max(np.abs(runs["krylov"].values - runs["lu"].values)) <= 0.01 * discretisation


LOOSE = 1e-4


def test_the_bound_detects_a_loose_tolerance(monkeypatch):
    """A Krylov step stopped at a relative residual of 1e-4 misses the 1 % bound: the test above
    can fail (measured on fem-p1, mixed-3d, n = 17: 0.41 of the discretisation error; 1e-3: 3.4;
    1e-6: 0.0037). On dirichlet-3d it would not: the sine mode is an eigenvector of the step, and
    CG from the previous step solves it in one iteration."""
    problem, runs = krylov_and_lu(monkeypatch, "fem-p1", "mixed-3d", Krylov("cg", "jacobi", rtol=LOOSE))
    discretisation = nodal_error(runs["lu"], problem)
    assert np.max(np.abs(runs["krylov"].values - runs["lu"].values)) > 0.01 * discretisation


def test_fipy_3d_matrix_is_symmetric_positive_definite(monkeypatch):
    """CG needs a symmetric positive definite matrix: FiPy's two-point matrix on cubic cells with
    Dirichlet, Neumann and Robin faces is symmetric to the last bit (measured: 0), and its
    eigenvalues are positive."""
    seen = []
    original = fvm.CachedLU.__init__

    def spy(self, *args, **kwargs):
        original(self, *args, **kwargs)
        seen.append(self.L)

    monkeypatch.setattr(fvm.CachedLU, "__init__", spy)
    fvm.solve_fvm(get_case("mixed-3d"), 9)
    L = seen[0]
    assert abs(L - L.T).max() == 0.0
    assert np.linalg.eigvalsh(L.toarray()).min() > 0.0


def poisson_3d(m: int, shift: float, drift: float = 0.0) -> sp.csr_matrix:
    """shift I + the 7-point Laplacian on an m^3 grid (+ a first-order x-difference: non-symmetric)."""
    one = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(m, m)) + drift * sp.diags([-1.0, 1.0], [-1, 1], shape=(m, m))
    eye = sp.identity(m)
    lap = sp.kron(sp.kron(eye, eye), one) + sp.kron(sp.kron(eye, one), eye) + sp.kron(sp.kron(one, eye), eye)
    return sp.csr_matrix(lap + shift * sp.identity(m ** 3))


SYMMETRIC = {"jacobi", "amg", "classical-amg"}
"""The preconditioners CG takes (symmetric for a symmetric M: the AMG V-cycles smooth by symmetric
Gauss-Seidel or Jacobi); ILU is not."""


@pytest.mark.parametrize("method, symmetric, preconditioner",
                         [("cg", True, p) for p in linear_solve.PRECONDITIONERS if p in SYMMETRIC] +
                         [(m, False, p) for m in ("bicgstab", "gmres") for p in linear_solve.PRECONDITIONERS])
def test_krylov_meets_its_true_residual(method, symmetric, preconditioner):
    M = poisson_3d(12, 0.5, drift=0.0 if symmetric else 0.4)
    rhs = np.random.default_rng(1).standard_normal(M.shape[0])
    x = Krylov(method, preconditioner).factor(M)(rhs, np.zeros_like(rhs))
    assert np.linalg.norm(rhs - M @ x) <= linear_solve.RTOL * np.linalg.norm(rhs)


def test_the_callers_product_drives_the_iterations_and_the_true_residual():
    """``factor(M, apply)``: the iterations and the residual check use ``apply``, the
    preconditioner M. Given the product of another matrix M2 (shift 0.6 against 0.5), the solve
    meets the true-residual rule of M2, not of M (|rhs - M x| is then ~0.1 |x|, far above it)."""
    M, M2 = poisson_3d(10, 0.5, drift=0.3), poisson_3d(10, 0.6, drift=0.3)
    rhs = np.random.default_rng(3).standard_normal(M.shape[0])
    calls = []

    def apply(x):
        calls.append(1)
        return M2 @ x

    x = Krylov("bicgstab", "jacobi").factor(M, apply=apply)(rhs, None)
    assert calls
    assert np.linalg.norm(rhs - M2 @ x) <= linear_solve.RTOL * np.linalg.norm(rhs)
    assert np.linalg.norm(rhs - M @ x) > 1e3 * linear_solve.RTOL * np.linalg.norm(rhs)
    assert np.array_equal(Direct().factor(M, apply=apply)(rhs, None), Direct().factor(M)(rhs, None))


@pytest.mark.parametrize("preconditioner", sorted(set(linear_solve.PRECONDITIONERS) - SYMMETRIC))
def test_cg_refuses_a_nonsymmetric_preconditioner(preconditioner):
    with pytest.raises(ValueError, match="symmetric preconditioner"):
        Krylov("cg", preconditioner)


def test_an_unknown_preconditioner_is_refused():
    with pytest.raises(ValueError, match="unknown preconditioner 'multigrid'"):
        Krylov("gmres", "multigrid")


def test_direct_is_superlu_with_the_same_options():
    M = poisson_3d(8, 0.3, drift=0.2)
    rhs = np.random.default_rng(2).standard_normal(M.shape[0])
    ours = Direct(permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, symmetric_mode=True).factor(M)(rhs, None)
    theirs = spla.splu(sp.csc_matrix(M), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True}).solve(rhs)
    np.testing.assert_array_equal(ours, theirs)


def test_a_failed_solve_raises_with_one_line(monkeypatch):
    monkeypatch.setattr(linear_solve, "MAX_ITERATIONS", 2)
    M = poisson_3d(10, 0.01)
    with pytest.raises(SolveError, match="missed the relative residual 1e-10") as failure:
        Krylov("cg").factor(M)(np.ones(M.shape[0]), None)
    assert "\n" not in str(failure.value) and isinstance(failure.value, RuntimeError)


def test_the_size_rule_keeps_1d_and_2d_direct():
    rule = SizeRule(direct=Direct(), krylov=Krylov("cg"), krylov_from=1000)
    assert rule.pick(1, 10 ** 6) is rule.direct and rule.pick(2, 10 ** 6) is rule.direct
    assert rule.pick(3, 999) is rule.direct and rule.pick(3, 1000) is rule.krylov


def test_the_particle_rules_switch_in_2d_and_3d():
    """1D and small 2D systems keep SuperLU's defaults (the quick suite bit for bit); large 2D steps
    go to BiCGSTAB from the extrapolated start, large 2D steady solves to GMRES with classical AMG."""
    step, steady = linear_rule.STEP, linear_rule.STEADY
    assert step.pick(1, 10 ** 6) == Direct() and steady.pick(1, 10 ** 6) == Direct()
    assert step.pick(2, linear_rule.KRYLOV_FROM_2D - 1) == Direct() == steady.pick(2, linear_rule.STEADY_KRYLOV_FROM_2D - 1)
    assert step.pick(2, linear_rule.KRYLOV_FROM_2D) is linear_rule.KRYLOV_2D
    assert linear_rule.KRYLOV_2D.start_order == 2 and linear_rule.KRYLOV_2D.rtol == linear_solve.RTOL
    assert linear_rule.KRYLOV_2D.method == "bicgstab" and linear_rule.KRYLOV_2D.preconditioner == "jacobi"
    assert steady.pick(2, linear_rule.STEADY_KRYLOV_FROM_2D) is linear_rule.KRYLOV_STEADY_2D
    assert (linear_rule.KRYLOV_STEADY_2D.method, linear_rule.KRYLOV_STEADY_2D.preconditioner) == ("gmres", "classical-amg")
    assert linear_rule.KRYLOV_STEADY_2D.rtol == 1e-12
    assert step.pick(3, 1) is linear_rule.KRYLOV_3D is steady.pick(3, 1) and linear_rule.KRYLOV_3D.start_order == 2
    assert 65 ** 2 < linear_rule.KRYLOV_FROM_2D < 129 ** 2 and 65 ** 2 < linear_rule.STEADY_KRYLOV_FROM_2D < 129 ** 2


def test_a_dimension_rule_takes_the_largest_matching_threshold():
    small, middle, large = Direct(), Direct(permc_spec="MMD_AT_PLUS_A"), Krylov("bicgstab")
    rule = DimensionRule(small, (From(2, 1000, large), From(2, 10, middle)))
    assert [rule.pick(2, u) for u in (9, 10, 999, 1000)] == [small, middle, middle, large]
    assert rule.pick(3, 10 ** 6) is small


def test_the_extrapolated_start_is_exact_on_polynomials_of_its_order():
    """3T^n - 3T^{n-1} + T^{n-2} reproduces a quadratic in the step index; fewer fields known, the
    order drops (the first steps), and a direct solve (no start_order) gets the newest field."""
    fields = [np.full(3, 1.0 + 2.0 * k + 0.5 * k * k) for k in (4, 3, 2)]  # newest first
    np.testing.assert_allclose(extrapolated(Krylov("bicgstab", start_order=2), fields), 1.0 + 10.0 + 12.5, rtol=1e-14)
    np.testing.assert_allclose(extrapolated(Krylov("bicgstab", start_order=2), fields[:2]), 2 * fields[0] - fields[1])
    assert extrapolated(Direct(), fields) is fields[0]
    assert all(abs(sum(w) - 1.0) < 1e-15 for w in EXTRAPOLATION.values())


RUNS_2D = [("neumann-2d", "cn"), ("disk-dirichlet-2d", "cn"), ("robin-2d", "cn"), ("steady-dirichlet-2d", None),
           ("steady-mixed-2d", None)]
"""The 2D runs the rule changes in the paper suite (CN to n = 513, the curved CN family, the steady
boxes to n = 513), compared at n = 33 with the large-size solvers forced."""


def run_2d(monkeypatch, case: str, scheme: str | None, forced: bool, solver=None):
    """sph-fdm on ``case`` at n = 33: with ``forced`` the 2D rule's large-size solvers (or
    ``solver`` for the steps and the steady solve) at every size, else the LU of before (SuperLU's
    defaults)."""
    with monkeypatch.context() as patch:
        if forced:
            patch.setattr(linear_rule, "STEP", DimensionRule(Direct(), (From(2, 0, solver or linear_rule.KRYLOV_2D),)))
            patch.setattr(linear_rule, "STEADY", DimensionRule(Direct(), (From(2, 0, solver or linear_rule.KRYLOV_STEADY_2D),)))
        else:
            patch.setattr(linear_rule, "STEP", DimensionRule(Direct()))
            patch.setattr(linear_rule, "STEADY", DimensionRule(Direct()))
        return methods()["sph-fdm"].solve(get_case(case), 33, {"scheme": scheme} if scheme else {})


def nodal_error_2d(solution, problem) -> float:
    x = solution.nodes
    return float(np.max(np.abs(solution.values - problem.exact(x[:, 0], x[:, 1], solution.t))))


@pytest.mark.parametrize("case, scheme", RUNS_2D)
def test_the_2d_rule_is_the_lu_result_within_one_percent_of_the_discretisation_error(monkeypatch, case, scheme):
    """|T_rule - T_LU|_inf <= 0.01 |T_LU - T_exact|_inf (docs/solvers.md: measured up to n = 513)."""
    lu, ours = (run_2d(monkeypatch, case, scheme, forced) for forced in (False, True))
    assert np.max(np.abs(ours.values - lu.values)) <= 0.01 * nodal_error_2d(lu, get_case(case))


@pytest.mark.parametrize("solver, case, scheme", [("KRYLOV_2D", "neumann-2d", "cn"),
                                                   ("KRYLOV_STEADY_2D", "steady-dirichlet-2d", None)])
def test_the_2d_bound_detects_a_loose_tolerance(monkeypatch, solver, case, scheme):
    """The 2D bound can fail: the step's BiCGSTAB, or the steady GMRES, stopped at a relative
    residual of LOOSE misses it."""
    loose = dataclasses.replace(getattr(linear_rule, solver), rtol=LOOSE)
    lu, ours = (run_2d(monkeypatch, case, scheme, forced, loose) for forced in (False, True))
    assert np.max(np.abs(ours.values - lu.values)) > 0.01 * nodal_error_2d(lu, get_case(case))
