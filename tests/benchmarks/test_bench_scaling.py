"""Scaling of wall time and peak memory against the unknowns N, in 2D and 3D, each run in a fresh
subprocess.

2D: sph-fdm explicit and CN (robin-2d) up to n = 1001 (~1e6 particles), fem-p1 and fvm
(mixed-2d) to n = 513 / 257. 3D: the same methods on robin-3d (fvm: mixed-3d), sph-fdm
explicit to n = 128 (2.1e6 particles), the implicit rows to n = 65 (2.7e5 unknowns).

Peak memory = ``resource.getrusage`` ru_maxrss of the child (includes the interpreter and
imports, ~130-200 MB; ``base_MB`` is the child's before the run). Every child runs under an
address-space limit of ``LIMIT_GB`` (the issue's 8 GB per process): a level over it is
reported as ``over_limit`` instead of being run to the end.

Explicit sph-fdm: the setup (lattice, neighbour search, assembly: ``setup_s``,
``setup_peak_MB``) and then a fixed number of steps, 100 (the full run at n = 1001 takes ~1e6
steps); the setup rows decide the issue's "O(N) setup, 128^3 under 60 s and 8 GB". CN / fem-p1
/ fvm: 20 steps (dt factor chosen for exactly 20 steps), so wall time = assembly + solver setup
(factorisation or preconditioner) + 20 solves.

extra_info: per n, the child's numbers; and the growth exponents p of wall ~ N^p and of
(peak - base) ~ N^p, least squares on logs over the levels that ran (``time_exponent``,
``memory_exponent``; explicit also ``setup_time_exponent``, ``setup_memory_exponent``).
"""
import json
import resource
import subprocess
import sys

import numpy as np
import pytest

CHILD = r"""
import json, resource, sys, time
import numpy as np
dim, method, n, scheme = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4]
from sphfdm import registry
from sphfdm.core.registry import get_case
registry.methods()
prob = get_case(f"mixed-{dim}d" if method == "fvm" else f"robin-{dim}d")
peak = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
out = {"base_MB": peak()}
t0 = time.perf_counter()
if method == "sph-fdm" and scheme == "explicit":
    from sphfdm.core.schemes import get_scheme
    from sphfdm.solver import stepping
    from sphfdm.core.lattice import Lattice
    from sphfdm.solver.sph import assemble
    from sphfdm.solver.variants import VARIANTS
    system = assemble(prob, Lattice.for_problem(prob, n), VARIANTS["sph-fdm"], {2: 1.3, 3: 1.2}[dim], True).system
    out.update(setup_s=time.perf_counter() - t0, setup_peak_MB=peak(), dofs=system.A.shape[0])
    print(json.dumps(out), flush=True)
    dt = 0.5 * stepping.stable_dt(system.A)
    stepping.integrate(system.A, system.forcing, False, np.ones(system.A.shape[0]), 0.0, dt, 100,
                       get_scheme("explicit"))
else:
    dx = 1.0 / (n - 1)
    span = prob.t_end - prob.t_start
    C = span / (20 * dx)  # cn: dt = C dx L / alpha (L = alpha = 1); fem-p1 cn: the same
    out["dofs"] = registry.solve(prob, n, method, scheme="cn", dt_factor=C).dofs
out.update(wall_s=time.perf_counter() - t0, peak_MB=peak())
print(json.dumps(out))
"""

LEVELS = {(2, "sph-fdm", "explicit"): (129, 257, 513, 1001), (2, "sph-fdm", "cn"): (129, 257, 513, 1001),
          (2, "fem-p1", "cn"): (129, 257, 513), (2, "fvm", "cn"): (65, 129, 257),
          (3, "sph-fdm", "explicit"): (33, 65, 97, 113, 128), (3, "sph-fdm", "cn"): (17, 33, 49, 65),
          (3, "fem-p1", "cn"): (17, 33, 49, 65), (3, "fvm", "cn"): (17, 33, 49, 65)}
LIMIT_GB = 8.0


def _limit_memory() -> None:
    limit = int(LIMIT_GB * 2 ** 30)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def run_child(dim: int, method: str, n: int, scheme: str) -> dict:
    """The child's numbers; with ``over_limit`` (and what it printed before) when it ran out of
    its address space."""
    out = subprocess.run([sys.executable, "-c", CHILD, str(dim), method, str(n), scheme], capture_output=True,
                         text=True, timeout=3600, preexec_fn=_limit_memory)
    lines = out.stdout.strip().splitlines()
    if out.returncode == 0:
        return json.loads(lines[-1])
    if "MemoryError" in out.stderr or "bad_alloc" in out.stderr or out.returncode < 0:
        return {**(json.loads(lines[-1]) if lines else {}),
                "over_limit": f"over the {LIMIT_GB:g} GB address-space limit (exit {out.returncode})"}
    raise RuntimeError(out.stderr[-2000:])


def exponent(results: dict, value: str, base: str | None = None) -> float:
    """p of ``value`` (minus ``base``) ~ dofs^p, least squares on logs over the levels that ran."""
    ran = [r for r in results.values() if value in r]
    if len(ran) < 2:
        return float("nan")
    y = [r[value] - (r[base] if base else 0.0) for r in ran]
    return float(np.polyfit(np.log([r["dofs"] for r in ran]), np.log(y), 1)[0])


@pytest.mark.parametrize("dim, method, scheme", list(LEVELS))
def test_scaling(benchmark, dim, method, scheme):
    results = {}

    def sweep():
        for n in LEVELS[dim, method, scheme]:
            results[n] = run_child(dim, method, n, scheme)

    benchmark.pedantic(sweep, rounds=1, iterations=1)
    benchmark.extra_info.update({f"n={n}": r for n, r in results.items()})
    benchmark.extra_info.update(time_exponent=exponent(results, "wall_s"),
                                memory_exponent=exponent(results, "peak_MB", "base_MB"))
    if scheme == "explicit":
        benchmark.extra_info.update(setup_time_exponent=exponent(results, "setup_s"),
                                    setup_memory_exponent=exponent(results, "setup_peak_MB", "base_MB"))
