"""Speed of the particle solver (pytest-benchmark; run with --benchmark-only).

* one explicit sph-fdm step on a 2D lattice of ~1e5 particles (n = 317, kappa = 1.3), reported
  as particle-updates per second (extra_info["updates_per_s"], from the median);
* operator assembly for the same lattice;
* a full ``sphfdm run robin-2d --n 129``.
"""
import numpy as np
import pytest

from sphfdm.solver import stepping
from sphfdm.core.lattice import Lattice
from sphfdm.solver.variants import VARIANTS
from sphfdm.core.registry import get_case
from sphfdm.studies.cli import main

from particle_helpers import build_system

N_BENCH = 317


@pytest.fixture(scope="module")
def robin_system():
    prob = get_case("robin-2d")
    lattice = Lattice.for_problem(prob, N_BENCH)
    return build_system(prob, lattice, VARIANTS["sph-fdm"], 1.3, True)


def test_explicit_step_2d(benchmark, robin_system):
    A = robin_system.A
    T = np.ones(A.shape[0])
    b = robin_system.forcing(0.0)
    dt = 0.5 * stepping.stable_dt(A)
    split = stepping.StencilSplit.of(A)
    stepping.euler_steps(split, T, b, dt, 1)  # compile / load the cache
    steps = 10
    benchmark(stepping.euler_steps, split, T, b, dt, steps)
    benchmark.extra_info["stencil_rows"] = len(split.stencil_rows)
    particles = A.shape[0]
    benchmark.extra_info["particles"] = particles
    benchmark.extra_info["nnz_per_row"] = A.nnz / particles
    benchmark.extra_info["updates_per_s"] = particles * steps / benchmark.stats.stats.median


def test_operator_assembly_2d(benchmark):
    prob = get_case("robin-2d")
    lattice = Lattice.for_problem(prob, N_BENCH)
    benchmark.pedantic(build_system, args=(prob, lattice, VARIANTS["sph-fdm"], 1.3, True), rounds=3)


def test_full_run_robin_2d_n129(benchmark, capsys):
    result = benchmark.pedantic(main, args=(["run", "robin-2d", "--n", "129", "--json"],), rounds=3)
    assert result == 0
