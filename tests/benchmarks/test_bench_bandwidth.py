"""The explicit sph-fdm step against the memory-bandwidth bound and the arithmetic bound,
measured in the same run.

Streaming bandwidth: ``np.add(a, b, out=c)`` over 3 x 64 MB arrays (bytes = 3 * 8 * N per call),
median of 15, measured before and after the step timings (geometric mean used). An explicit
step reads and writes T, at least 16 B per update: bound = bandwidth / 16 updates/s.

Arithmetic rate: ``mul_add_rate``, the kernel's own inner sweep (acc += w_k T_k, four entries
per sweep, compiled as the kernel is, ``stepping.contracted_jit``: each multiply-add one FMA,
counted as 2 flops) over rows held in L1, median of 15. A stencil row of K entries costs 2 K + 2
flops (acc = b_i, K multiply-adds, T_i + dt acc), so the arithmetic bound is rate / (2 K + 2)
updates/s. At 3D
kappa = 1.2 (K = 57) the arithmetic bound is several times below the bandwidth bound: the step
is arithmetic-bound there, and ``ratio_to_arithmetic_bound`` is the figure that says how close
the kernel comes.

``extra_info``: bandwidth, mul/add rate, updates/s of the vectorised kernel and of the
row-by-row twin, and their ratios to both bounds. Systems as ``test_bench_sph``:
``build_system(problem, lattice, VARIANTS["sph-fdm"], kappa, True)`` (``particle_helpers``):
1D robin-1d n = 1 000 001 (~1e6 particles), 2D robin-2d n = 317 (~1e5), 3D robin-3d n = 128
(2.1e6 particles, the issue's size; 50 MB of T, b and the new T: more than the 32 MB L3). 3D is
measured at kappa = 1.2 only, the issue's stencil. Its assembly peaks at about 4 GB
(``test_bench_scaling``'s 3D explicit rows).

``test_run_step_3d``, ``test_run_step_2d``: the step of a whole run, not only the kernel: two
``sphfdm run`` of the same case that differ only in their step count (dt factors with 4x the
steps, so that the difference outweighs the noise of the setup on a shared machine), each in its
own subprocess, the median of ``RUN_REPEATS`` runs each;
(wall_2 - wall_1) / (steps_2 - steps_1) is the steady cost of a step with everything a run does
around the kernel. Reported against the kernel's rate on the same system, measured in the same
test, and against both bounds. 3D: robin-3d n = 65 (dt factor 0.5, 0.125); 2D: robin-2d n = 317,
kappa = 1.2 (dt factor 1.0, 0.25: 19 972 and 79 885 steps), the system of the 2D kernel row.
"""
import json
import subprocess
import sys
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
SYSTEMS = {1: ("robin-1d", 1_000_001, (1.2, 1.5, 2.0)), 2: ("robin-2d", 317, (1.2, 1.5, 2.0)),
           3: ("robin-3d", 128, (1.2,))}
"""dim -> (case, n, kappas)."""
RUNS = {3: ("robin-3d", 65, (0.5, 0.125)), 2: ("robin-2d", 317, (1.0, 0.25))}
"""dim -> (case, n, dt factors) of the whole-run differencing (3D: 2458 and 9831 steps)."""
RUN_REPEATS = 3


def bandwidth(n: int = 8_000_000, reps: int = 15) -> float:
    a, b, c = np.ones(n), np.ones(n), np.empty(n)
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        np.add(a, b, out=c)
        times.append(time.perf_counter() - t)
    return 24 * n / float(np.median(times))


@stepping.contracted_jit
def _mul_add_sweeps(acc, s, w, sweeps):
    """``sweeps`` passes of the stencil kernel's inner loop, four entries per pass (fused as in
    the kernel)."""
    m = acc.size
    for _ in range(sweeps):
        s0, s1, s2, s3 = s[0:m], s[1:m + 1], s[2:m + 2], s[3:m + 3]
        for j in range(m):
            acc[j] = (((acc[j] + w[0] * s0[j]) + w[1] * s1[j]) + w[2] * s2[j]) + w[3] * s3[j]
    return acc


def mul_add_rate(rows: int = 1024, sweeps: int = 20_000, reps: int = 15) -> float:
    """Flops per second (one fused multiply-add = 2) of ``_mul_add_sweeps`` on L1-resident rows."""
    acc, s, w = np.zeros(rows), np.full(rows + 3, 1e-3), np.array([0.25, -0.5, 0.125, 0.0625])
    _mul_add_sweeps(acc, s, w, 1)
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        _mul_add_sweeps(acc, s, w, sweeps)
        times.append(time.perf_counter() - t)
    return 8.0 * rows * sweeps / float(np.median(times))


def median_time(f, reps: int = 5) -> float:
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def explicit_setup(case: str, n: int, kappa: float):
    prob = get_case(case)
    lattice = Lattice.for_problem(prob, n)
    system = build_system(prob, lattice, VARIANTS["sph-fdm"], kappa, True)
    T = initial_values(prob, lattice.nodes)[system.free]
    split = stepping.StencilSplit.of(system.A)
    return split, T, system.forcing(0.0), 0.5 * stepping.stable_dt(system.A), system.A.shape[0]


def rates() -> tuple[float, float]:
    """(bytes/s, flops/s): ``bandwidth`` and ``mul_add_rate`` measured now."""
    return bandwidth(), mul_add_rate()


def bounds(split, before: tuple[float, float], after: tuple[float, float]) -> dict:
    """Both bounds (updates/s) of a step with ``split``'s stencil, from the rates measured before
    and after the timings (geometric means)."""
    bw, flops = (float(np.sqrt(x * y)) for x, y in zip(before, after))
    per_update = 2 * int(split.offsets.shape[1]) + 2
    return {"bandwidth_GBs": bw / 1e9, "mul_add_GFlops": flops / 1e9, "flops_per_update": per_update,
            "bandwidth_bound": bw / 16, "arithmetic_bound": flops / per_update}


@pytest.mark.parametrize("dim, kappa", [(d, k) for d, (_, _, ks) in SYSTEMS.items() for k in ks])
def test_explicit_step_vs_bandwidth(benchmark, dim, kappa):
    case, n, _ = SYSTEMS[dim]
    split, T, b, dt, particles = explicit_setup(case, n, kappa)
    stepping.euler_steps(split, T, b, dt, 1)  # compile / load the cache
    euler_steps_rowwise(split, T, b, dt, 1)
    before = rates()
    benchmark.pedantic(stepping.euler_steps, args=(split, T, b, dt, STEPS), rounds=7, iterations=1)
    rowwise = median_time(lambda: euler_steps_rowwise(split, T, b, dt, STEPS))
    found = bounds(split, before, rates())
    fast = particles * STEPS / benchmark.stats.stats.median
    slow = particles * STEPS / rowwise
    benchmark.extra_info.update(found, particles=particles, stencil_rows=int(split.stencil_rows.size),
                                stencil_size=int(split.offsets.shape[1]), updates_per_s=fast, rowwise_updates_per_s=slow,
                                ratio_to_bound=fast / found["bandwidth_bound"],
                                rowwise_ratio_to_bound=slow / found["bandwidth_bound"],
                                ratio_to_arithmetic_bound=fast / found["arithmetic_bound"])


def timed_run(case: str, n: int, dt_factor: float) -> tuple[float, int]:
    """(wall s of the whole subprocess, steps) of ``sphfdm run CASE --n n --kappa 1.2 --dt-factor f``."""
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "sphfdm", "run", case, "--n", str(n), "--kappa", "1.2",
                          "--scheme", "explicit", "--dt-factor", str(dt_factor), "--json"],
                         capture_output=True, text=True, check=True, timeout=1800)
    return time.perf_counter() - t, int(json.loads(out.stdout)["steps"])


def run_step(benchmark, dim: int) -> None:
    """The whole-run differencing of ``RUNS[dim]`` (module doc), into ``benchmark.extra_info``."""
    case, n, factors = RUNS[dim]
    runs = {}

    def both():
        for factor in factors:
            walls, steps = zip(*(timed_run(case, n, factor) for _ in range(RUN_REPEATS)))
            runs[factor] = float(np.median(walls)), steps[0]

    before = rates()
    benchmark.pedantic(both, rounds=1, iterations=1)
    (w1, s1), (w2, s2) = (runs[f] for f in factors)
    split, T, b, dt, particles = explicit_setup(case, n, 1.2)
    stepping.euler_steps(split, T, b, dt, 1)
    kernel = particles * STEPS / median_time(lambda: stepping.euler_steps(split, T, b, dt, STEPS), reps=7)
    run = particles * (s2 - s1) / (w2 - w1)
    found = bounds(split, before, rates())
    benchmark.extra_info.update(found, case=case, n=n, particles=particles, steps=[s1, s2], walls_s=[w1, w2],
                                run_updates_per_s=run, kernel_updates_per_s=kernel, run_to_kernel=run / kernel,
                                run_ratio_to_bound=run / found["bandwidth_bound"],
                                kernel_ratio_to_bound=kernel / found["bandwidth_bound"],
                                run_ratio_to_arithmetic_bound=run / found["arithmetic_bound"],
                                kernel_ratio_to_arithmetic_bound=kernel / found["arithmetic_bound"])


def test_run_step_3d(benchmark):
    run_step(benchmark, 3)


def test_run_step_2d(benchmark):
    run_step(benchmark, 2)
