"""A steady 2D run at n = 129 against the transient run it replaces, for every method with a
steady strategy: steady-mixed-2d solved at rest (one sparse solve), and the same problem run
transient from T = 0 with the method's default scheme and dt rule to t = 2.5 s, where it has
reached the steady state to within the steady run's discretisation error or 1e-6 K, whichever is
larger (alpha = 2 m^2/s, the slowest mode decays like exp(-(pi/2)^2 alpha t), by e^-12 at 2.5 s;
asserted). fem-p2's node values are superconvergent (4.5e-11 K at n = 129): its transient run
would have to go on to about 5 s to reach them, so its measured ratio is a lower bound. The steady run is
the median of 3 rounds, the transient one is timed once; the speed-up must be at least 10
(issue 23).

Skipped by default (``--benchmark-skip``); run with
``pytest tests/benchmarks/test_bench_steady.py --benchmark-only``.
"""
from __future__ import annotations

import dataclasses
import time

import pytest

from registries import methods_of
from sphfdm.core import registry
from sphfdm.core.problem import Field
from sphfdm.studies.norms import problem_norms

N = 129
T_END = 2.5
CASE = "steady-mixed-2d"
STEADY_METHODS = [m for m in methods_of("particle", "reference") if registry.get_method(m).steady is not None]


@pytest.mark.parametrize("method", STEADY_METHODS)
def test_bench_steady_against_transient(benchmark, method):
    problem = registry.load_case(CASE)
    m = registry.get_method(method)
    transient = dataclasses.replace(problem, steady=False, t_end=T_END, initial=Field.constant(0.0))
    start = time.perf_counter()
    late = m.solve(transient, N)
    transient_s = time.perf_counter() - start
    benchmark.pedantic(m.solve, args=(problem, N), rounds=3, iterations=1)
    steady_s = benchmark.stats.stats.median
    steady = m.solve(problem, N)
    benchmark.extra_info.update(transient_s=transient_s, transient_steps=late.steps, steady_s=steady_s,
                                speedup=transient_s / steady_s)
    assert abs(late.values - steady.values).max() <= max(problem_norms(problem, steady)["linf"], 1e-6)
    assert transient_s >= 10 * steady_s
