"""How the symbolic conversion of a long sum grows with its length: ``to_sympy`` of
sin(1*x)*t + ... + sin(m*x)*t for m = 1 000, 2 000 and 4 000 terms, median of 3 each. One n-ary
Add makes the conversion linear in m (``extra_info``: seconds per level and the exponent from
the two longest); adding the terms one at a time re-sorted the sum at every addition (20-28 s at
2 000 terms).

Skipped by default (``--benchmark-skip``); run with
``pytest tests/benchmarks/test_bench_manufactured.py --benchmark-only -p no:xdist``.
"""
from __future__ import annotations

import math
import statistics
import time

from sphfdm.core.expressions import parse_expression
from sphfdm.core.manufactured import to_sympy

TERMS = (1000, 2000, 4000)


def _seconds(m: int, repeats: int = 3) -> float:
    expression = parse_expression(" + ".join(f"sin({i}*x)*t" for i in range(1, m + 1)))
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        to_sympy(expression)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def test_long_sum_conversion_grows_linearly(benchmark):
    seconds = benchmark.pedantic(lambda: {m: _seconds(m) for m in TERMS}, rounds=1, iterations=1)
    benchmark.extra_info["seconds"] = seconds
    benchmark.extra_info["exponent"] = math.log(seconds[4000] / seconds[2000]) / math.log(2)
