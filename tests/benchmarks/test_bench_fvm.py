"""Benchmark of the ``fvm`` reference: FiPy on 316 x 316 cells, build + STEPS Crank-Nicolson steps.

Skipped by default (the project's ``--benchmark-skip``); run it with
``pytest tests/benchmarks/test_bench_fvm.py --benchmark-only``. Before ``references.fvm.CachedLU``
FiPy re-assembled the matrix and the LU solver re-factorised it every step, 1-1.8 s per step at
this size on the 2-core test machine; now both happen once (plus the probing of b's affine
map). The benchmark times 20 steps (3 rounds), the per-step cost (total / steps, so set-up
included) is in ``extra_info``. Case mixed-2d has Dirichlet, Neumann and Robin edges.
"""
from __future__ import annotations

from sphfdm import registry
from sphfdm.core.registry import get_case

N = 317  # dx = 1/316: 316^2 = 99 856 cells
STEPS = 20


def test_bench_fvm_cn_316(benchmark):
    problem = get_case("mixed-2d")
    registry.methods()  # import FiPy outside the timed region
    dx = 1.0 / (N - 1)
    span = problem.t_end - problem.t_start
    # cn: dt = C dx L / alpha, so C = span alpha / (STEPS dx L) gives exactly STEPS steps
    dt_factor = span * problem.material.alpha / (STEPS * dx * max(problem.extent))
    sol = benchmark.pedantic(registry.solve, args=(problem, N, "fvm"),
                             kwargs={"scheme": "cn", "dt_factor": dt_factor}, rounds=3, iterations=1)
    assert sol.steps == STEPS and sol.dofs == (N - 1) ** 2
    benchmark.extra_info.update(cells=sol.dofs, steps=sol.steps, s_per_step=sol.wall_s / sol.steps)
