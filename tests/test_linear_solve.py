"""``core.linear_solve``: the direct and Krylov solvers of the implicit steps, and the 3D rule
that the Krylov result is the LU result to within 1 % of the discretisation error.

The 1 % bound (issue 22): at a size where both run, |T_krylov - T_lu|_inf <= 0.01 |T_lu -
T_exact|_inf at the nodes, for every method whose time steps solve a linear system (the
registry's methods with the particle, FEM or FVM discretisation) on the registry's 3D cases
with an exact solution, with CN (fem-p2: its Richardson-extrapolated CN). Measured: at most
1.2e-5 of the discretisation error (fem-p2 at its tolerance 1e-13: 2e-6; docs/solvers.md); the
test fails if a solver stops early (``test_the_bound_detects_a_loose_tolerance``).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from sphfdm.core import linear_solve
from sphfdm.core.linear_solve import Direct, Krylov, SizeRule, SolveError
from sphfdm.core.registry import cases, get_case, methods
from sphfdm.references import fem, fvm
from sphfdm.solver import stepping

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
        monkeypatch.setattr(stepping, "KRYLOV", (solver or stepping.KRYLOV) if krylov else Direct())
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


@pytest.mark.parametrize("method, symmetric, preconditioner",
                         [("cg", True, "jacobi"), ("cg", True, "amg")] +
                         [(m, False, p) for m in ("bicgstab", "gmres") for p in ("jacobi", "ilu", "amg")])
def test_krylov_meets_its_true_residual(method, symmetric, preconditioner):
    M = poisson_3d(12, 0.5, drift=0.0 if symmetric else 0.4)
    rhs = np.random.default_rng(1).standard_normal(M.shape[0])
    x = Krylov(method, preconditioner).factor(M)(rhs, np.zeros_like(rhs))
    assert np.linalg.norm(rhs - M @ x) <= linear_solve.RTOL * np.linalg.norm(rhs)


def test_cg_refuses_the_nonsymmetric_ilu():
    with pytest.raises(ValueError, match="symmetric preconditioner"):
        Krylov("cg", "ilu")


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
