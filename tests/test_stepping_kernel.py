"""The vectorised forward-Euler kernel (``stepping._euler_steps_runs``) against its slow twins.

Tolerances, and why:
  * same StencilSplit: bitwise equal to the row-by-row kernel (``particle_helpers``; same operations
    in the same order, no fastmath), 1000 steps;
  * against stepping every row from the assembled CSR matrix (what the kernel did for the rows
    whose weights differ by more than 1e-12 before ``stencil_rtol``): max relative difference
    <= 1e-13 after 1000 steps on a 1D lattice of 1e5 particles (weights spread 1.2e-11, measured
    ~1e-14; 1.0e-13 at 1e6 particles against the previous kernel).
"""
import numpy as np
import pytest
import scipy.sparse as sp

from sphfdm.solver import stepping
from sphfdm.core.lattice import Lattice
from sphfdm.core.problem import initial_values
from sphfdm.solver.variants import VARIANTS
from sphfdm.core.registry import get_case
from sphfdm.core.schemes import get_scheme

from particle_helpers import build_system, euler_steps_rowwise


def setup(case, n, kappa):
    prob = get_case(case)
    lattice = Lattice.for_problem(prob, n)
    system = build_system(prob, lattice, VARIANTS["sph-fdm"], kappa, True)
    T0 = initial_values(prob, lattice.nodes)[system.free]
    return system, T0, 0.5 * stepping.stable_dt(system.A)


def csr_only(A) -> stepping.StencilSplit:
    A = sp.csr_matrix(A)
    none = np.zeros(0, dtype=np.int64)
    return stepping.StencilSplit(none, none, np.zeros(0), np.arange(A.shape[0], dtype=np.int64),
                                 A.indptr.astype(np.int64), A.indices.astype(np.int64), A.data.astype(float))


def test_runs_of_consecutive_rows():
    starts, ends = stepping.stencil_runs(np.array([2, 3, 4, 7, 9, 10]))
    assert starts.tolist() == [2, 7, 9] and ends.tolist() == [5, 8, 11]
    starts, ends = stepping.stencil_runs(np.zeros(0, dtype=np.int64))
    assert starts.size == ends.size == 0


@pytest.mark.parametrize("case, n", [("robin-1d", 301), ("robin-2d", 41), ("mixed-2d", 33), ("composite-2d", 41)])
@pytest.mark.parametrize("kappa", [1.2, 1.5, 2.0])
def test_bitwise_equal_to_the_rowwise_kernel(case, n, kappa):
    system, T0, dt = setup(case, n, kappa)
    split = stepping.StencilSplit.of(system.A)
    assert split.stencil_rows.size > 0
    b = system.forcing(0.0)
    fast = stepping.euler_steps(split, T0, b, dt, 1000)
    slow = euler_steps_rowwise(split, T0, b, dt, 1000)
    assert np.array_equal(fast, slow)


@pytest.mark.parametrize("kappa", [1.2, 1.5, 2.0])
def test_large_lattice_uses_the_stencil_and_matches_csr_to_rounding(kappa):
    system, T0, dt = setup("robin-1d", 100_001, kappa)
    split = stepping.StencilSplit.of(system.A)
    assert split.stencil_rows.size >= system.A.shape[0] - 20
    b = system.forcing(0.0)
    fast = stepping.euler_steps(split, T0, b, dt, 1000)
    slow = euler_steps_rowwise(csr_only(system.A), T0, b, dt, 1000)
    assert np.max(np.abs(fast - slow)) <= 1e-13 * np.max(np.abs(slow))


def test_forcing_varies_path_matches_constant_forcing():
    system, T0, dt = setup("robin-2d", 33, 1.3)
    A = system.A
    b = system.forcing(0.0)
    T1 = stepping.integrate(A, lambda t: b, True, T0, 0.0, dt, 50, get_scheme("explicit"))
    T2 = stepping.integrate(A, lambda t: b, False, T0, 0.0, dt, 50, get_scheme("explicit"))
    assert np.array_equal(T1, T2)
