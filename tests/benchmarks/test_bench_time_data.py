"""Time-dependent data, evaluated every step of a run: a manufactured source at the particles of
``hole-neumann-2d`` at n = 129 (12 848 points), through ``Field.at`` (the whole expression at
each time) and through ``FieldAtPoints`` (its parts without t once per point set), for a block
of 64 step times, as the explicit integrator asks for them; and the nonlinear heat balance of
``mms-kt-2d`` at n = 65 (its rate, one per explicit step). ``extra_info`` has the ratio of the
two source evaluations, measured in the same run (the machine is shared: compare ratios, not
seconds across runs).

Skipped by default (``--benchmark-skip``); run with
``pytest tests/benchmarks/test_bench_time_data.py --benchmark-only``.
"""
from __future__ import annotations

import numpy as np

from sphfdm.core import registry
from sphfdm.core.lattice import Lattice
from sphfdm.core.problem import FieldAtPoints, initial_values
from sphfdm.solver import nonlinear
from sphfdm.solver.options import ParticleOptions
from sphfdm.solver.variants import VARIANTS

from test_bench_bandwidth import median_time

TIMES = 0.01 + np.arange(64) * 1.4e-5


def test_bench_source_at_fixed_points(benchmark):
    problem = registry.get_case("hole-neumann-2d")
    points = np.random.default_rng(0).uniform(0.0, 1.0, (12848, 2))
    at = FieldAtPoints(problem.source, points)
    block = benchmark(at.block, TIMES)
    whole = median_time(lambda: [problem.source.at(points, t) for t in TIMES], reps=7)
    bound = benchmark.stats.stats.median
    benchmark.extra_info.update(field_at_s=whole, field_at_points_s=bound, ratio=whole / bound)
    assert np.array_equal(block[:, 5], problem.source.at(points, TIMES[5]))


def test_bench_nonlinear_rate(benchmark):
    problem = registry.get_case("mms-kt-2d")
    lattice = Lattice.for_problem(problem, 65)
    start = initial_values(problem, lattice.nodes)
    system = nonlinear.build_system(problem, lattice, VARIANTS["sph-fdm"], ParticleOptions(), start)
    T = start[system.free]
    benchmark(system.rate, T, 5.0)
    benchmark.extra_info["particles"] = int(lattice.size)
