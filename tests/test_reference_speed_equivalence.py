"""The fast reference paths against their slow twins.

* fvm: ``CachedLU`` (FiPy's matrix assembled and factorised once, b = R T^m + sum D_v v + c
  probed from FiPy (``fvm_rhs``), or FiPy's b each step where probing the time-dependent data
  would cost more assemblies than the steps) against FiPy's own per-step assemble +
  ``LinearLUSolver`` solve (rebuilt here from ``build_equation`` and ``checked_solve`` below):
  max relative difference <= 1e-10 (the issue's bound; measured <= 2.4e-14 on every builtin
  fixed-domain case, cn and be; 2.2e-13 on mms-robin-1d at n = 321, 640 steps, against the
  per-step assembly).
* fem-p2: Richardson-extrapolated CN keeps the temporal / spatial L2 ratio <= 0.3 at the
  default step (measured 0.012 on dirichlet-2d, module doc of ``references.fem``).
"""
import math

import numpy as np
import pytest

from sphfdm.references import fem, fvm
from sphfdm.references.fem_assembly import assemble, build_basis
from sphfdm.references.options import ReferenceOptions
from sphfdm.core.registry import get_case
from sphfdm.core.problem import initial_values
from sphfdm.core.schemes import default_scheme, get_scheme
from fipy import CellVariable
from fipy.solvers.scipy import LinearLUSolver

from test_fvm import manufactured_1d, manufactured_2d


def checked_solve(eq, T: CellVariable, dt: float, solver: LinearLUSolver, step: int) -> None:
    """One FiPy LU solve. FiPy's refinement loop (at most 10 sweeps) stops as soon as the residual
    meets the tolerance and does not report failure, so a loop that used all its sweeps counts
    as unconverged."""
    eq.solve(var=T, dt=dt, solver=solver)
    conv = solver.convergence
    if conv.iterations >= fvm.LU_ITERATIONS or not math.isfinite(conv.residual):
        raise fvm.FVMSolveError(f"fvm step {step}: LU refinement did not reach the tolerance "
                                f"{fvm.LU_TOLERANCE:g} (residual {conv.residual:.3e} after "
                                f"{conv.iterations} sweeps)")


def fvm_per_step(problem, n, scheme):
    """The per-step solve_fvm time loop: FiPy re-assembles and re-factorises every step."""
    theta = get_scheme(scheme).theta
    mesh, dx = fvm.make_mesh(problem, n)
    iface = fvm.InterfaceCells.for_problem(problem, n) if problem.interface is not None else None
    nodes = np.asarray(mesh.cellCenters.value).T.copy()
    x, _ = fvm._xy(nodes.T, problem.dim)
    T = CellVariable(mesh=mesh, value=initial_values(problem, nodes), hasOld=True)
    k_cells, rc_cells = fvm.cell_materials(problem, x)
    k = CellVariable(mesh=mesh, value=k_cells)
    eq, update = fvm.build_equation(problem, mesh, T, k, CellVariable(mesh=mesh, value=rc_cells), theta,
                                    fvm.face_conductivity(mesh, k, iface))
    time_step = get_scheme(scheme).step("fvm", None, span=problem.t_end - problem.t_start, dx=dx,
                                        length=max(problem.extent), alpha_max=float(np.max(k_cells / rc_cells)))
    dt, steps = time_step.dt, time_step.steps
    solver = LinearLUSolver(tolerance=fvm.LU_TOLERANCE, criterion="RHS", iterations=fvm.LU_ITERATIONS)
    for step in range(steps):
        t = problem.t_start + step * dt
        update(t, t + dt)
        T.updateOld()
        checked_solve(eq, T, dt, solver, step)
    return np.array(T.value, dtype=float), steps


CASES = [("robin-1d", 41, "cn"), ("neumann-1d", 41, "be"), ("robin-dirichlet-1d", 41, "cn"),
         ("mixed-2d", 17, "cn"), ("robin-2d", 17, "be"), ("neumann-2d", 17, "cn"),
         ("composite-1d", 21, "cn"), ("contact-1d", 41, "cn"), ("composite-2d", 17, "cn"),
         ("manufactured-1d", 21, "cn"), ("manufactured-2d", 9, "cn"), ("manufactured-2d", 9, "be"),
         ("dirichlet-3d", 5, "cn"), ("mixed-3d", 5, "cn"), ("mms-3d", 5, "be"),
         ("mms-robin-1d", 41, "cn"), ("mms-interface-2d", 33, "cn"), ("mms-robin-corners-2d", 17, "be"),
         ("mms-neumann-2d", 33, "cn")]
MANUFACTURED = {"manufactured-1d": manufactured_1d, "manufactured-2d": manufactured_2d}


@pytest.mark.parametrize("case, n, scheme", CASES)
def test_fvm_cached_factorisation_equals_fipy_per_step(case, n, scheme):
    problem = MANUFACTURED[case]() if case in MANUFACTURED else get_case(case)
    old, steps = fvm_per_step(problem, n, scheme)
    new = fvm.solve_fvm(problem, n, ReferenceOptions(scheme))
    assert new.steps == steps
    assert np.max(np.abs(new.values - old)) <= 1e-10 * np.max(np.abs(old))


def test_fvm_probes_b_where_it_pays(monkeypatch):
    """Static data: b = R T^m + c always; time-dependent data: probed too where that costs fewer
    FiPy assemblies than the steps (mms-robin-1d: 12 probes, 80 steps at n = 41, 4 at n = 3)."""
    seen = []
    original = fvm.CachedLU.__init__

    def spy(self, *args, **kwargs):
        original(self, *args, **kwargs)
        seen.append(None if self.affine is None else len(self.affine.terms))

    monkeypatch.setattr(fvm.CachedLU, "__init__", spy)
    fvm.solve_fvm(get_case("mixed-2d"), 9)
    fvm.solve_fvm(get_case("dirichlet-3d"), 5)
    fvm.solve_fvm(get_case("mms-robin-1d"), 41)
    fvm.solve_fvm(get_case("mms-robin-1d"), 3)
    assert seen == [0, 0, 7, None]


def test_fvm_probed_data_equal_fipy_assembly_in_3d(monkeypatch):
    """mms-3d at n = 17 (be, 26 steps, its data probed in 19 assemblies) against FiPy's b
    assembled every step, both through the 3D grid's CG (so the bound is the probe's rounding,
    not the solvers' 1e-10 stopping rules): 1e-12 relative."""
    problem, options = get_case("mms-3d"), ReferenceOptions("be")
    probed = fvm.solve_fvm(problem, 17, options)
    monkeypatch.setattr(fvm, "_affine_in", lambda data, box, dim, steps: None)
    assembled = fvm.solve_fvm(problem, 17, options)
    assert probed.steps == assembled.steps == 26
    assert np.max(np.abs(probed.values - assembled.values)) <= 1e-12 * np.max(np.abs(assembled.values))


def test_fem_p2_richardson_keeps_the_temporal_error_below_the_spatial():
    problem = get_case("dirichlet-2d")
    coarse = fem.solve_fem(problem, 17, 2)
    fine = fem.solve_fem(problem, 17, 2, ReferenceOptions(dt_factor=default_scheme("fem-p2").rule("fem-p2").factor / 8))
    M = assemble(problem, build_basis(problem, 17, 2)).mass
    d = coarse.interpolant.values - fine.interpolant.values
    assert np.sqrt(d @ (M @ d)) <= 0.3 * fem.l2_error_quadrature(fine, problem.exact)
    assert coarse.steps == 8
