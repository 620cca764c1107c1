"""The vectorised forward-Euler kernel (``stepping._euler_steps_runs``) against its slow twins.

Tolerances, and why:
  * same StencilSplit: equal to the row-by-row kernel (``particle_helpers``, compiled without
    contraction) within ``fma_tolerance``, 1000 steps in 1D and 2D, 100 in 3D (57-entry stencil:
    seven sweeps of eight entries and one of one); also with several stencils: composite-2d (two
    materials) and the cut lattices of disk-dirichlet-2d and annulus-robin-2d, sph-fdm, sph, cspm.
    The kernel fuses each multiply-add (``stepping.contracted_jit``) and keeps each row's order
    of terms, so a fused term differs from mul + add only by the product's rounding, at most
    half an ulp of |w_k T_k|; with the rounding of the sums both ways, a step differs by at most
    (K + 2) eps (|T_i| + dt (|b_i| + sum_k |w_k| |T_k|)), K the longest row, and ``steps`` steps
    by at most ``steps`` times that (a stable step does not amplify earlier differences; measured
    ~5e-16 max|T| after 1000 steps, the bound ~1e-11). A wrong weight (1e-6 relative) or a
    dropped stencil entry exceeds it by orders of magnitude (checked);
  * the CSR rows (``stepping._rest_rows_step``, not contracted): bitwise equal to the row-by-row
    kernel's CSR pass, every row stepped from the CSR matrix;
  * the split itself: a box lattice has one stencil, and the rows of full support it leaves out
    are those of the first stencil exactly as before several stencils (same reference row and
    classification), so box results are unchanged bit for bit; on the two-material and cut
    lattices the stencils take most rows, each stencil row within ``stencil_rtol`` of its assembled
    weights;
  * time-dependent forcing stepped a block of forcing rows per kernel call (``explicit_steps``):
    equal to one row-by-row step per forcing vector ``forcing(t0 + k dt)`` within
    ``fma_tolerance``, bitwise equal to one kernel call per step and to a block of identical rows
    for constant forcing (the same kernel, the same operations), and each row of
    ``ReducedSystem.forcing_block`` bitwise equal to ``forcing`` at its time (the same entries
    summed in the same order);
  * the implicit step's product x -> x + c A x through the split (``stepping.shifted_product``,
    the Krylov iterations' matvec): equal to the CSR product (I + c A) x of the assembled matrix
    within ``product_tolerance``, row by row: the split's own weights differ from the assembled
    ones by rounding (|c| sum_j |a_ij - a'_ij| |x_j|, a' the split's), and each side rounds each
    of its at most K + 2 terms once or twice (the product c a_ij and 1 + c a_ii formed in the
    assembled matrix, the sums both ways, FMA or not), at most (2K + 6) eps (|x_i| + |c| sum_j
    |a_ij| |x_j|); on 3D boxes (one stencil, 57 entries) and on the 2D lattices with several
    stencils, c = -theta dt (CN) and c = (1 - theta) dt. A wrong weight (1e-6 relative) exceeds
    it by orders (checked);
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

from particle_helpers import build_curved_system, build_system, euler_steps_rowwise


def setup(case, n, kappa):
    prob = get_case(case)
    lattice = Lattice.for_problem(prob, n)
    system = build_system(prob, lattice, VARIANTS["sph-fdm"], kappa, True)
    T0 = initial_values(prob, lattice.nodes)[system.free]
    return system, T0, 0.5 * stepping.stable_dt(system.A)


def csr_only(A) -> stepping.StencilSplit:
    A = sp.csr_matrix(A)
    none = np.zeros(0, dtype=np.int64)
    return stepping.StencilSplit(none, np.zeros((0, 0), dtype=np.int64), np.zeros((0, 0)),
                                 np.arange(A.shape[0], dtype=np.int64), A.indptr.astype(np.int64),
                                 A.indices.astype(np.int64), A.data.astype(float), none)


def fma_tolerance(A, Ts, bs, dt: float, steps: int) -> float:
    """Bound on max|T_kernel - T_rowwise| after ``steps`` steps (module doc), from the largest
    |T| of the fields ``Ts`` (start and end of the run) and |b| of the forcing vectors ``bs``."""
    A = abs(sp.csr_matrix(A))
    K = int(np.diff(A.indptr).max())
    M = max(float(np.max(np.abs(T))) for T in Ts)
    S = np.max(np.abs(np.atleast_2d(bs)), axis=0) + M * np.asarray(A.sum(axis=1)).ravel()
    return steps * (K + 2) * np.finfo(float).eps * (M + dt * float(np.max(S)))


def curved_setup(case, n, method, kappa=1.2):
    prob = get_case(case)
    variant = VARIANTS[method]
    system, positions = build_curved_system(prob, n, variant, kappa, method == "sph-fdm")
    T0 = initial_values(prob, positions)
    return system, T0, 0.5 * stepping.stable_dt(system.A)


def test_runs_of_consecutive_rows():
    starts, ends = stepping.stencil_runs(np.array([2, 3, 4, 7, 9, 10]))
    assert starts.tolist() == [2, 7, 9] and ends.tolist() == [5, 8, 11]
    starts, ends = stepping.stencil_runs(np.zeros(0, dtype=np.int64))
    assert starts.size == ends.size == 0
    starts, ends = stepping.stencil_runs(np.array([2, 3, 4, 5, 9]), np.array([0, 0, 1, 1, 1]))
    assert starts.tolist() == [2, 4, 9] and ends.tolist() == [4, 6, 10]


@pytest.mark.parametrize("case, n", [("robin-1d", 301), ("robin-2d", 41), ("mixed-2d", 33), ("neumann-2d", 65),
                                     ("robin-3d", 13)])
def test_a_box_lattice_has_one_stencil_as_before(case, n):
    system, _, _ = setup(case, n, 1.2)
    split = stepping.StencilSplit.of(system.A)
    assert split.offsets.shape[0] == 1 and np.all(split.row_stencil == 0)
    # the first stencil's rule alone (the split before several stencils): middle full row, all full
    # rows with its offsets and weights to stencil_rtol
    A = sp.csr_matrix(system.A)
    A.sort_indices()
    P = A.copy()
    P.data[np.abs(P.data) <= stepping.STENCIL_RTOL * np.max(np.abs(A.data))] = 0.0
    P.eliminate_zeros()
    lengths = np.diff(P.indptr)
    cand = np.flatnonzero(lengths == np.bincount(lengths).argmax())
    ref = cand[len(cand) // 2]
    cols, vals = P.indices[P.indptr[ref]:P.indptr[ref + 1]], P.data[P.indptr[ref]:P.indptr[ref + 1]]
    assert np.array_equal(split.offsets[0], cols - ref) and np.array_equal(split.weights[0], vals)
    tol = stepping.stencil_rtol(A.shape[0]) * np.max(np.abs(vals))
    before = [i for i in cand if np.array_equal(P.indices[P.indptr[i]:P.indptr[i + 1]] - i, cols - ref)
              and np.all(np.abs(P.data[P.indptr[i]:P.indptr[i + 1]] - vals) <= tol)]
    assert np.array_equal(split.stencil_rows, before)


SEVERAL = [("composite-2d", 41, "sph-fdm"), ("disk-dirichlet-2d", 33, "sph-fdm"), ("disk-dirichlet-2d", 33, "sph"),
           ("annulus-robin-2d", 33, "sph"), ("annulus-robin-2d", 33, "cspm"), ("annulus-robin-2d", 33, "sph-fdm")]


def several_setup(case, n, method):
    return setup(case, n, 1.2) if case == "composite-2d" else curved_setup(case, n, method)


@pytest.mark.parametrize("case, n, method", SEVERAL)
def test_several_stencils_take_most_rows_within_rounding(case, n, method):
    system, _, _ = several_setup(case, n, method)
    split = stepping.StencilSplit.of(system.A)
    assert split.offsets.shape[0] >= 2
    assert split.stencil_rows.size >= 0.6 * system.A.shape[0]
    starts, ends, stencil = split.runs
    assert np.all(ends - starts >= 1) and stencil.size == starts.size
    assert np.all(split.row_stencil[np.searchsorted(split.stencil_rows, starts)] == stencil)
    assert np.union1d(split.stencil_rows, split.rest_rows).size == system.A.shape[0]
    A = sp.csr_matrix(system.A)
    rows = split.stencil_rows
    S = sp.csr_matrix((split.weights[split.row_stencil].ravel(),
                       ((rows[:, None] + 0 * split.offsets[split.row_stencil]).ravel(),
                        (rows[:, None] + split.offsets[split.row_stencil]).ravel())), shape=A.shape)
    scale = np.max(np.abs(A.data))
    # the entries a stencil leaves out are below STENCIL_RTOL max|A|; the weights it keeps are its
    # reference row's, within stencil_rtol of each row's own
    assert abs(A[rows] - S[rows]).max() <= max(stepping.STENCIL_RTOL, stepping.stencil_rtol(A.shape[0])) * scale


@pytest.mark.parametrize("case, n, steps", [("robin-1d", 301, 1000), ("robin-2d", 41, 1000), ("mixed-2d", 33, 1000),
                                            ("composite-2d", 41, 1000), ("robin-3d", 13, 100)])
@pytest.mark.parametrize("kappa", [1.2, 1.5, 2.0])
def test_equal_to_the_rowwise_kernel_within_fma_rounding(case, n, steps, kappa):
    system, T0, dt = setup(case, n, kappa)
    split = stepping.StencilSplit.of(system.A)
    assert split.stencil_rows.size > 0
    b = system.forcing(0.0)
    fast = stepping.euler_steps(split, T0, b, dt, steps)
    slow = euler_steps_rowwise(split, T0, b, dt, steps)
    assert np.max(np.abs(fast - slow)) <= fma_tolerance(system.A, [T0, slow], b, dt, steps)


@pytest.mark.parametrize("case, n, method", SEVERAL)
def test_several_stencils_equal_to_the_rowwise_kernel_within_fma_rounding(case, n, method):
    system, T0, dt = several_setup(case, n, method)
    split = stepping.StencilSplit.of(system.A)
    b = system.forcing(0.0)
    fast = stepping.explicit_steps(system.A, lambda t: b, False, T0, 0.0, dt, 500)
    slow = euler_steps_rowwise(split, T0, b, dt, 500)
    assert np.max(np.abs(fast - slow)) <= fma_tolerance(system.A, [T0, slow], b, dt, 500)


def _wrong_weight(split):
    split.weights[0, 0] *= 1.0 + 1e-6


def _dropped_entry(split):
    split.weights[0, -1] = 0.0


@pytest.mark.parametrize("spoil", [_wrong_weight, _dropped_entry])
def test_a_wrong_stencil_exceeds_the_fma_tolerance_by_orders(spoil):
    system, T0, dt = setup("robin-2d", 41, 1.2)
    split = stepping.StencilSplit.of(system.A)
    b = system.forcing(0.0)
    slow = euler_steps_rowwise(split, T0, b, dt, 1000)
    spoil(split)
    fast = stepping.euler_steps(split, T0, b, dt, 1000)
    assert np.max(np.abs(fast - slow)) >= 1e3 * fma_tolerance(system.A, [T0, slow], b, dt, 1000)


@pytest.mark.parametrize("case, n", [("robin-2d", 41), ("composite-2d", 41), ("robin-3d", 13)])
def test_csr_rows_bitwise_equal_to_the_rowwise_kernel(case, n):
    system, T0, dt = setup(case, n, 1.2)
    split = csr_only(system.A)
    b = system.forcing(0.0)
    assert np.array_equal(stepping.euler_steps(split, T0, b, dt, 200), euler_steps_rowwise(split, T0, b, dt, 200))


@pytest.mark.parametrize("case, n", [("neumann-2d", 33), ("mms-neumann-2d", 33), ("mms-robin-1d", 101)])
def test_forcing_blocks_equal_one_rowwise_step_per_forcing(case, n):
    system, T0, dt = setup(case, n, 1.2)
    assert system.forcing_time_dependent
    steps = stepping.forcing_chunk(len(T0)) + 13  # a whole block and a partial one
    fast = stepping.explicit_steps(system.A, system.forcing, True, T0, 0.0, dt, steps)
    split = stepping.StencilSplit.of(system.A)
    slow, bs = T0, np.array([system.forcing(k * dt) for k in range(steps)])
    for k in range(steps):
        slow = euler_steps_rowwise(split, slow, bs[k], dt, 1)
    assert np.max(np.abs(fast - slow)) <= fma_tolerance(system.A, [T0, slow], bs, dt, steps)
    # the same kernel one step per call: bitwise (the same operations on the same values)
    one = T0
    for k in range(steps):
        one = stepping.euler_steps(split, one, bs[k], dt, 1)
    assert np.array_equal(fast, one)


def test_one_forcing_row_per_step_equals_the_constant_forcing():
    system, T0, dt = setup("robin-2d", 33, 1.2)
    split = stepping.StencilSplit.of(system.A)
    b = system.forcing(0.0)
    assert np.array_equal(stepping.euler_steps(split, T0, np.tile(b, (7, 1)), dt, 7),
                          stepping.euler_steps(split, T0, b, dt, 7))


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


@pytest.mark.parametrize("case, n", [("neumann-2d", 33), ("mms-neumann-2d", 33), ("mms-robin-corners-2d", 17)])
def test_forcing_block_rows_equal_the_forcing_at_each_time(case, n):
    """Fields that take array times (neumann-2d's walls since ``separable._decay``), any that take
    scalar t only (their remainder is then ``FieldAtPoints.block``, once per time), and modes of
    space and time (``core.separable``: mms-neumann-2d, mms-robin-corners-2d)."""
    system, _, dt = setup(case, n, 1.2)
    times = 0.01 + np.arange(9) * dt
    block = system.forcing_block(times)
    assert block.flags.c_contiguous and block.shape == (9, system.A.shape[0])
    for k, t in enumerate(times):
        assert np.array_equal(block[k], system.forcing(t))



def split_matrix(split: stepping.StencilSplit, shape) -> sp.csr_matrix:
    """The matrix the split applies: its stencils' weights on the stencil rows, its CSR rows."""
    K = split.offsets.shape[1]
    rows = np.concatenate([np.repeat(split.stencil_rows, K), np.repeat(split.rest_rows, np.diff(split.indptr))])
    cols = np.concatenate([(split.stencil_rows[:, None] + split.offsets[split.row_stencil]).ravel(), split.indices])
    vals = np.concatenate([split.weights[split.row_stencil].ravel(), split.data])
    return sp.csr_matrix((vals, (rows, cols)), shape=shape)


def product_tolerance(A, split: stepping.StencilSplit, x: np.ndarray, c: float) -> np.ndarray:
    """Bound on |(x + c A x)_split - ((I + c A) x)_CSR| per row (module doc)."""
    A = sp.csr_matrix(A)
    K = int(np.diff(A.indptr).max())
    ax = np.abs(x)
    deviation = abs(c) * (abs(A - split_matrix(split, A.shape)) @ ax)
    return deviation + (2 * K + 6) * np.finfo(float).eps * (ax + abs(c) * (abs(A) @ ax))


PRODUCT_CASES = [("robin-3d", 25, "sph-fdm"), ("mixed-3d", 17, "sph-fdm"), ("composite-2d", 41, "sph-fdm"),
                 ("annulus-robin-2d", 33, "sph-fdm"), ("disk-dirichlet-2d", 33, "sph")]


@pytest.mark.parametrize("case, n, method", PRODUCT_CASES)
def test_the_shifted_product_equals_the_csr_product_within_rounding(case, n, method):
    system, T0, dt = setup(case, n, 1.2) if get_case(case).dim == 3 else several_setup(case, n, method)
    A = sp.csr_matrix(system.A)
    split = stepping.StencilSplit.of(A)
    assert split.stencil_rows.size >= 0.3 * A.shape[0]  # the rest: the band a wall cuts (3D: wide at small n)
    I = sp.identity(A.shape[0], format="csc")
    x = T0 + np.random.default_rng(4).standard_normal(A.shape[0])
    for c in (-0.5 * 20 * dt, 0.5 * 20 * dt):  # -theta dt, (1 - theta) dt of a CN step at 20x Euler's dt
        csr = sp.csr_matrix(I + c * A) @ x
        ours = stepping.shifted_product(split, c)(x)
        assert np.all(np.abs(ours - csr) <= product_tolerance(A, split, x, c))


def test_a_wrong_weight_exceeds_the_product_tolerance_by_orders():
    system, T0, dt = setup("mixed-3d", 17, 1.2)
    A = sp.csr_matrix(system.A)
    split = stepping.StencilSplit.of(A)
    x, c = T0 + 1.0, -10 * dt
    tol = product_tolerance(A, split, x, c)
    csr = sp.csr_matrix(sp.identity(A.shape[0]) + c * A) @ x
    _wrong_weight(split)
    assert np.max(np.abs(stepping.shifted_product(split, c)(x) - csr) / tol) >= 1e3
