"""The explicit sph-fdm step against the memory-bandwidth bound, measured in the same run.

Streaming bandwidth: ``np.add(a, b, out=c)`` over 3 x 64 MB arrays (bytes = 3 * 8 * N per call),
median of 15, measured before and after the step timings (geometric mean used). An explicit
step reads and writes T, at least 16 B per update: bound = bandwidth / 16 updates/s.
``extra_info``: bandwidth, updates/s of the vectorised kernel and of the row-by-row twin,
and their ratios to the bound. Systems as ``test_bench_sph``: ``build_system(problem, lattice,
VARIANTS["sph-fdm"], kappa, True)`` (``particle_helpers``), 2D robin-2d n = 317 (~1e5 particles), 1D robin-1d
n = 1 000 001 (~1e6 particles).
"""
import time

import numpy as np
import pytest

from sphfdm.core.registry import get_case
from sphfdm.solver import stepping
from sphfdm.core.lattice import Lattice
from sphfdm.core.problem import initial_values
from sphfdm.solver.variants import VARIANTS

from particle_helpers import build_system, euler_steps_rowwise

STEPS = 10


def bandwidth(n: int = 8_000_000, reps: int = 15) -> float:
    a, b, c = np.ones(n), np.ones(n), np.empty(n)
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        np.add(a, b, out=c)
        times.append(time.perf_counter() - t)
    return 24 * n / float(np.median(times))


def median_time(f, reps: int = 5) -> float:
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


@pytest.mark.parametrize("kappa", [1.2, 1.5, 2.0])
@pytest.mark.parametrize("dim", [1, 2])
def test_explicit_step_vs_bandwidth(benchmark, dim, kappa):
    prob = get_case("robin-2d" if dim == 2 else "robin-1d")
    lattice = Lattice.for_problem(prob, 317 if dim == 2 else 1_000_001)
    system = build_system(prob, lattice, VARIANTS["sph-fdm"], kappa, True)
    A = system.A
    T = initial_values(prob, lattice.nodes)[system.free]
    b = system.forcing(0.0)
    dt = 0.5 * stepping.stable_dt(A)
    split = stepping.StencilSplit.of(A)
    stepping.euler_steps(split, T, b, dt, 1)  # compile / load the cache
    euler_steps_rowwise(split, T, b, dt, 1)
    bw_before = bandwidth()
    benchmark.pedantic(stepping.euler_steps, args=(split, T, b, dt, STEPS), rounds=7, iterations=1)
    rowwise = median_time(lambda: euler_steps_rowwise(split, T, b, dt, STEPS))
    bw = float(np.sqrt(bw_before * bandwidth()))
    particles = A.shape[0]
    fast = particles * STEPS / benchmark.stats.stats.median
    slow = particles * STEPS / rowwise
    bound = bw / 16
    benchmark.extra_info.update(particles=particles, stencil_rows=int(split.stencil_rows.size),
                                stencil_size=int(split.offsets.size), bandwidth_GBs=bw / 1e9,
                                updates_per_s=fast, rowwise_updates_per_s=slow,
                                ratio_to_bound=fast / bound, rowwise_ratio_to_bound=slow / bound)
