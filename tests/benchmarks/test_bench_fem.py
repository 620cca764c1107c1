"""fem-p1 cost on ~1e5 dofs in 2D: assembly + splu factorisation + 100 CN steps (one solve_fem).

Skipped by default (``--benchmark-skip`` in the project's addopts); run with
``pytest tests/benchmarks/test_bench_fem.py --benchmark-only``.
"""
from __future__ import annotations

from sphfdm.references.fem import solve_fem
from sphfdm.registry import get_case

N = 317  # (N - 1)^2 = 99856 elements, N^2 = 100489 Q1 dofs
STEPS = 100


def test_bench_fem_p1_2d_cn(benchmark):
    problem = get_case("dirichlet-2d")
    # CN + P1: dt = C dx L^2/alpha / L = C dx (L = alpha = 1), so C = span / (STEPS dx) gives
    # exactly STEPS steps
    dt_factor = (problem.t_end - problem.t_start) / (STEPS / (N - 1))
    solution = benchmark.pedantic(solve_fem, args=(problem, N, 1, "cn", dt_factor), rounds=3,
                                  iterations=1)
    assert solution.steps == STEPS and solution.dofs == N * N
