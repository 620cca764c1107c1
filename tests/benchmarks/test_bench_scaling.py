"""Scaling of wall time and peak memory against n (2D), each run in a fresh subprocess.

sph-fdm explicit and CN (robin-2d) up to n = 1001 (~1e6 particles), fem-p1 and fvm (mixed-2d)
to n = 513 / 257 (the references are slower). Peak memory = ``resource.getrusage`` ru_maxrss
of the child (includes the interpreter and imports, ~150-200 MB). Explicit sph-fdm: a fixed
number of steps (the full run at n = 1001 takes ~1e6 steps), CN / fem-p1 / fvm: 20 steps (dt
factor chosen for exactly 20 steps), so wall time = assembly + factorisation + 20 solves.
extra_info: per n, wall_s (inside the child) and peak_MB.
"""
import json
import subprocess
import sys

import pytest

CHILD = r"""
import json, resource, sys, time
import numpy as np
method, n, scheme = sys.argv[1], int(sys.argv[2]), sys.argv[3]
from sphfdm import registry
from sphfdm.core.registry import get_case
registry.methods()
case = "mixed-2d" if method in ("fvm",) else "robin-2d"
prob = get_case(case)
t0 = time.perf_counter()
if method == "sph-fdm" and scheme == "explicit":
    from sphfdm.core.schemes import get_scheme
    from sphfdm.solver import stepping
    from sphfdm.core.lattice import Lattice
    from sphfdm.solver.sph import assemble
    from sphfdm.solver.variants import VARIANTS
    system = assemble(prob, Lattice.for_problem(prob, n), VARIANTS["sph-fdm"], 1.3, True).system
    dt = 0.5 * stepping.stable_dt(system.A)
    stepping.integrate(system.A, system.forcing, False, np.ones(system.A.shape[0]), 0.0, dt, 100,
                       get_scheme("explicit"))
    dofs = system.A.shape[0]
else:
    dx = 1.0 / (n - 1)
    span = prob.t_end - prob.t_start
    C = span / (20 * dx)  # cn: dt = C dx L / alpha (L = alpha = 1); fem-p1 cn: the same
    sol = registry.solve(prob, n, method, scheme="cn", dt_factor=C)
    dofs = sol.dofs
wall = time.perf_counter() - t0
print(json.dumps({"wall_s": wall, "peak_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "dofs": dofs}))
"""

LEVELS = {("sph-fdm", "explicit"): (129, 257, 513, 1001), ("sph-fdm", "cn"): (129, 257, 513, 1001),
          ("fem-p1", "cn"): (129, 257, 513), ("fvm", "cn"): (65, 129, 257)}


def run_child(method: str, n: int, scheme: str) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, method, str(n), scheme], capture_output=True,
                         text=True, check=True, timeout=1800)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("method, scheme", list(LEVELS))
def test_scaling_2d(benchmark, method, scheme):
    results = {}

    def sweep():
        for n in LEVELS[method, scheme]:
            results[n] = run_child(method, n, scheme)

    benchmark.pedantic(sweep, rounds=1, iterations=1)
    benchmark.extra_info.update({f"n={n}": r for n, r in results.items()})
