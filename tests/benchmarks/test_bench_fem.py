"""fem-p1 cost on ~1e5 dofs in 2D: assembly + splu factorisation + 100 CN steps (one solve_fem);
fem-p2 at its default time step (Richardson-extrapolated CN, ``references.fem``) on dirichlet-2d
at n = 65 and 129, with the step count in extra_info. Before the change (single CN run,
dt = 0.05 dx^1.5) fem-p2 took 512 steps at n = 65 and 1449 at n = 129.

Skipped by default (``--benchmark-skip`` in the project's addopts); run with
``pytest tests/benchmarks/test_bench_fem.py --benchmark-only``.
"""
from __future__ import annotations

import pytest

from sphfdm.references.fem import solve_fem
from sphfdm.references.options import ReferenceOptions
from sphfdm.core.registry import get_case

N = 317  # (N - 1)^2 = 99856 elements, N^2 = 100489 Q1 dofs
STEPS = 100


def test_bench_fem_p1_2d_cn(benchmark):
    problem = get_case("dirichlet-2d")
    # CN + P1: dt = C dx L^2/alpha / L = C dx (L = alpha = 1), so C = span / (STEPS dx) gives
    # exactly STEPS steps
    dt_factor = (problem.t_end - problem.t_start) / (STEPS / (N - 1))
    solution = benchmark.pedantic(solve_fem, args=(problem, N, 1, ReferenceOptions("cn", dt_factor)), rounds=3,
                                  iterations=1)
    assert solution.steps == STEPS and solution.dofs == N * N


@pytest.mark.parametrize("n", [65, 129])
def test_bench_fem_p2_2d_default(benchmark, n):
    problem = get_case("dirichlet-2d")
    solution = benchmark.pedantic(solve_fem, args=(problem, n, 2), rounds=3, iterations=1)
    benchmark.extra_info.update(steps=solution.steps, dofs=solution.dofs, cn_solves=3 * solution.steps)
