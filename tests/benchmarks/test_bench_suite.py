"""Suite-level benchmarks (pytest-benchmark; ``pytest tests/benchmarks --benchmark-only``).

* one Crank-Nicolson step of sph-fdm on ~1e5 particles (robin-2d, n = 317, kappa = 1.3),
  factorisation excluded;
* the full quick suite into a fresh store (warm numba cache);
* work-precision: for sph-fdm, fem-p1 and fvm, the wall time of the coarsest level (n = 2^k + 1)
  that reaches L-inf <= 1e-4 on robin-2d (extra_info records n and the error).
pytest-benchmark records the machine in its JSON (``--benchmark-autosave``), so a later run can
be compared with ``--benchmark-compare``.
"""
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from sphfdm import registry
from sphfdm.core.lattice import Lattice
from sphfdm.solver.variants import VARIANTS
from sphfdm.core.registry import get_case
from sphfdm.studies.norms import problem_norms
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import quick_suite
from sphfdm.studies.sweep import run_study

from particle_helpers import build_system

TARGET = 1e-4


def test_cn_step_2d(benchmark):
    prob = get_case("robin-2d")
    system = build_system(prob, Lattice.for_problem(prob, 317), VARIANTS["sph-fdm"], 1.3, True)
    A = system.A
    dt = 0.05 / 316
    I = sp.identity(A.shape[0], format="csc")
    lu = spla.splu(sp.csc_matrix(I - 0.5 * dt * A))
    B = sp.csr_matrix(I + 0.5 * dt * A)
    T = np.ones(A.shape[0])
    b = system.forcing(0.0)
    benchmark(lambda: lu.solve(B @ T + dt * b))
    benchmark.extra_info["particles"] = A.shape[0]


def test_quick_suite(benchmark, tmp_path):
    class Quiet:
        def update(self, label, status):
            pass

    counter = iter(range(100))
    benchmark.pedantic(lambda: run_study(quick_suite(), ResultStore(tmp_path / f"s{next(counter)}"), progress=Quiet()),
                       rounds=1, iterations=1)


def coarsest_level_reaching(method: str) -> int:
    prob = get_case("robin-2d")
    for n in (9, 17, 33, 65, 129, 257):
        if problem_norms(prob, registry.solve(prob, n, method))["linf"] <= TARGET:
            return n
    pytest.fail(f"{method} does not reach L-inf <= {TARGET} by n = 257")


@pytest.mark.parametrize("method", ["sph-fdm", "fem-p1", "fvm"])
def test_work_precision_robin_2d(benchmark, method):
    prob = get_case("robin-2d")
    n = coarsest_level_reaching(method)
    solution = benchmark.pedantic(registry.solve, args=(prob, n, method), rounds=3, iterations=1)
    benchmark.extra_info["n"] = n
    benchmark.extra_info["linf"] = problem_norms(prob, solution)["linf"]
