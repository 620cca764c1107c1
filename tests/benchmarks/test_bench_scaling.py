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
steps); the setup rows decide the issue's "O(N) setup, 128^3 under 60 s and 8 GB". fem-p1 / fvm
and 3D sph-fdm CN: 20 steps (dt factor chosen for exactly 20 steps), so wall time = assembly +
solver setup (factorisation or preconditioner) + 20 solves.

2D sph-fdm CN (issue 26: time per step and memory at most ~N^1.2 from 1.6e4 to 1e6 unknowns, peak
<= 3 GB at 1e6): at the scheme's own dt (dt = 0.05 dx L / alpha, as every ``sphfdm run``; a fixed
dt would make the step matrix's condition grow like N), with the solver ``solver.linear_rule.STEP``
picks (``cn``) and, as the reference of before, SuperLU's defaults at every size (``cn-lu``, to
n = 513: at 1001 it needs over 8 GB). The child runs ``stepping.integrate`` for 2 + ``CN_STEPS``
steps with the solver wrapped in a timer: ``step_s`` is the median solve of the last ``CN_STEPS``
(the extrapolated start's first steps excluded) plus the mean of the rest of a step (product,
forcing), ``setup_s`` the assembly plus the factorisation or preconditioner.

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
CN_STEPS = int(sys.argv[5])
from sphfdm import registry
from sphfdm.core.registry import get_case
registry.methods()
prob = get_case(f"mixed-{dim}d" if method == "fvm" else f"robin-{dim}d")
peak = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
out = {"base_MB": peak()}
t0 = time.perf_counter()
if method == "sph-fdm" and dim == 2 and scheme.startswith("cn"):
    from sphfdm.core.linear_solve import Direct
    from sphfdm.core.lattice import Lattice
    from sphfdm.core.problem import initial_values
    from sphfdm.core.schemes import scheme_for
    from sphfdm.solver import linear_rule, stepping
    from sphfdm.solver.options import DISCRETISATION, ParticleOptions
    from sphfdm.solver.sph import assemble
    from sphfdm.solver.variants import VARIANTS
    options = ParticleOptions()
    lattice = Lattice.for_problem(prob, n)
    system = assemble(prob, lattice, VARIANTS["sph-fdm"], options.kappa, options.normalize, options.laplacian).system
    T0 = initial_values(prob, lattice.nodes)[system.free]
    cn = scheme_for("cn", DISCRETISATION)
    step = cn.step(DISCRETISATION, None, span=prob.t_end - prob.t_start, dx=lattice.dx, length=max(prob.extent),
                   alpha_max=prob.material.alpha, stable=lambda: stepping.stable_dt(system.A))
    dofs = system.A.shape[0]
    solver = Direct() if scheme == "cn-lu" else linear_rule.STEP.pick(2, dofs)
    assembly_s = time.perf_counter() - t0

    class Timed:  # the solver, its setup and each solve timed
        start_order = getattr(solver, "start_order", 0)
        setup_s, solves = 0.0, []

        def factor(self, M):
            t = time.perf_counter()
            solve = solver.factor(M)
            Timed.setup_s = time.perf_counter() - t

            def timed(rhs, x0):
                t = time.perf_counter()
                x = solve(rhs, x0)
                Timed.solves.append(time.perf_counter() - t)
                return x
            return timed

    t1 = time.perf_counter()
    stepping.integrate(system.A, system.forcing, system.forcing_time_dependent, T0, prob.t_start, step.dt,
                       2 + CN_STEPS, cn, solver=Timed())
    steps_s = time.perf_counter() - t1 - Timed.setup_s
    out.update(dofs=dofs, solver=repr(solver), dt=step.dt, run_steps=step.steps, assembly_s=assembly_s,
               setup_s=assembly_s + Timed.setup_s,
               step_s=float(np.median(Timed.solves[2:])) + (steps_s - sum(Timed.solves)) / (2 + CN_STEPS))
elif method == "sph-fdm" and scheme == "explicit":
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
          (2, "sph-fdm", "cn-lu"): (129, 257, 513),
          (2, "fem-p1", "cn"): (129, 257, 513), (2, "fvm", "cn"): (65, 129, 257),
          (3, "sph-fdm", "explicit"): (33, 65, 97, 113, 128), (3, "sph-fdm", "cn"): (17, 33, 49, 65),
          (3, "fem-p1", "cn"): (17, 33, 49, 65), (3, "fvm", "cn"): (17, 33, 49, 65)}
LIMIT_GB = 8.0
CN_STEPS = 20
"""Steps of the 2D sph-fdm CN rows' timed difference (module doc)."""


def _limit_memory() -> None:
    limit = int(LIMIT_GB * 2 ** 30)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def run_child(dim: int, method: str, n: int, scheme: str) -> dict:
    """The child's numbers; with ``over_limit`` (and what it printed before) when it ran out of
    its address space."""
    out = subprocess.run([sys.executable, "-c", CHILD, str(dim), method, str(n), scheme, str(CN_STEPS)],
                         capture_output=True, text=True, timeout=3600, preexec_fn=_limit_memory)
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
    if "step_s" in next(iter(results.values())):
        benchmark.extra_info.update(step_time_exponent=exponent(results, "step_s"),
                                    setup_time_exponent=exponent(results, "setup_s"))
    if scheme == "explicit":
        benchmark.extra_info.update(setup_time_exponent=exponent(results, "setup_s"),
                                    setup_memory_exponent=exponent(results, "setup_peak_MB", "base_MB"))
