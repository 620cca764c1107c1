"""What a run will cost, estimated before it starts, so that runaway work is refused up front.

The estimate needs only the problem, the level and the method's options:

* unknowns: the lattice size prod(L_i / dx + 1) (particles, FEM nodes and FVM cells are all
  within a factor 2-4 of it at the same dx);
* memory: ``BYTES_PER_UNKNOWN`` per unknown for explicit schemes and ``BYTES_PER_UNKNOWN_IMPLICIT``
  for implicit ones, conservative bounds from the scaling benchmark
  (``tests/benchmarks/test_bench_scaling.py``): explicit sph-fdm peaks at 1.97 GB for 1e6 particles
  (about 1.8 KiB per unknown above the interpreter's 0.2 GB), sph-fdm CN at 9.2 GB for 1e6 unknowns
  (the LU factors of its 21-entry rows), fem-p1 CN at 1.06 GB for 2.6e5;
* in 3D, ``BYTES_PER_UNKNOWN_3D`` and ``BYTES_PER_UNKNOWN_IMPLICIT_3D`` from the 3D rows of the same
  benchmark (docs/performance.md). Explicit sph-fdm at kappa = 1.2 (57-entry rows) peaked in its
  assembly at 4.2 KiB per unknown before the assembly held one copy of its rows; a whole explicit
  run at 128^3 now peaks at about 3.3 KiB per unknown (the setup at 1.9 KiB), so 6 KiB;
  implicit runs add their solver's memory: at 65^3 with the Krylov solvers sph-fdm CN peaks at
  4.0 KiB per unknown, fvm at 6.6 and fem-p1 at 11.3 (3.2 GB), so 24 KiB, twice the largest;
* steps: the run's time scheme estimates them from its dt rule for the method's discretisation
  (``TimeScheme.estimate_steps``): stability-limited rules with the limit dx^2 / (2 d alpha_max) of
  the 2d+1 point stencil, the others exactly as the solver will take them.

Limits: half the memory available now, and ``MAX_STEPS`` steps (``MAX_STEPS_REFERENCE`` for a
reference method, ``max_steps_for``); both can be overridden (the CLI's ``--max-memory`` and
``--max-steps``). A steady run takes no time steps: its estimate is 0 steps and the implicit
memory (one sparse solve).

Why references have a lower step limit: their dt rules are made for transient accuracy, and
backward Euler on FEM P1 takes dt ~ dx^2 (``core.schemes``); a transient reference run of more
than 1e5 steps is a runaway (issue 23: fem-p1 with be to t_end = 3 s on a 49 x 81 grid took
384 000 steps and 225 s) and is refused up front with its estimate; a steady problem is the
answer there (``steady = true``), or ``--max-steps`` to insist.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Mapping

from .method import Method
from .problem import Problem, ProblemError
from .schemes import DEFAULT_DISCRETISATION, SCHEMES, TimeScheme, default_scheme

BYTES_PER_UNKNOWN = 4096
BYTES_PER_UNKNOWN_IMPLICIT = 10240
BYTES_PER_UNKNOWN_3D = 6144
BYTES_PER_UNKNOWN_IMPLICIT_3D = 24576
MAX_STEPS = 1e8
MAX_STEPS_REFERENCE = 1e5
"""The default step limit of a reference method (``Method.kind == "reference"``; module doc)."""
GIB = 2.0 ** 30


@dataclass(frozen=True)
class Estimate:
    unknowns: float
    memory_bytes: float
    steps: float

    def describe(self) -> str:
        return (f"about {self.unknowns:.3g} unknowns, {self.memory_bytes / GIB:.3g} GiB and "
                f"{self.steps:.3g} time steps")


def available_memory() -> float:
    """Bytes of memory available now (MemAvailable of /proc/meminfo, else the physical size)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def default_max_memory() -> float:
    return 0.5 * available_memory()


def bytes_per_unknown(dim: int, implicit: bool) -> int:
    """The memory per unknown of a run in ``dim`` dimensions with an explicit or implicit scheme
    (module doc): the 1D/2D constants below 3D, the measured 3D ones in 3D."""
    if dim == 3:
        return BYTES_PER_UNKNOWN_IMPLICIT_3D if implicit else BYTES_PER_UNKNOWN_3D
    return BYTES_PER_UNKNOWN_IMPLICIT if implicit else BYTES_PER_UNKNOWN


def lattice_unknowns(problem: Problem, n: int) -> float:
    """prod(L_i / dx + 1) at dx = 1/(n - 1) (module doc)."""
    if not isinstance(n, int) or n < 2:
        raise ProblemError(f"n must be an integer >= 2, got {n!r}")
    dx = 1.0 / (n - 1)
    return math.prod(L / dx + 1.0 for L in problem.extent)


def estimate(problem: Problem, n: int, scheme: TimeScheme, dt_factor: float | None,
             discretisation: str = DEFAULT_DISCRETISATION) -> Estimate:
    """The cost of solving ``problem`` at level n with ``scheme`` (module doc)."""
    dx = 1.0 / (n - 1)
    unknowns = lattice_unknowns(problem, n)
    alphas = ([problem.alpha_max()]
              + ([problem.phase_change.solid.alpha, problem.phase_change.liquid.alpha]
                 if problem.phase_change is not None else []))
    bad = [a for a in alphas if not (math.isfinite(a) and a > 0)]  # k / rho_c under- or overflowed
    if bad:
        raise ProblemError(f"case {problem.name!r}: the diffusivity k / rho_c is {bad[0]:g} m^2/s, not a positive "
                           "finite number (k and rho_c are too far apart)")
    alpha = max(alphas)
    steps = scheme.estimate_steps(discretisation, dt_factor, span=problem.t_end - problem.t_start, dx=dx,
                                  length=max(problem.extent), alpha_max=alpha, dim=problem.dim)
    per_unknown = bytes_per_unknown(problem.dim, scheme.implicit)
    return Estimate(unknowns, unknowns * per_unknown, steps)


def check_budget(est: Estimate, max_memory: float, max_steps: float, what: str) -> None:
    """A ProblemError naming the estimate and the flag that overrides the limit, when over it; a
    limit that is not a positive finite number (NaN would switch it off) is a ProblemError too."""
    for flag, limit in (("--max-memory", max_memory), ("--max-steps", max_steps)):
        if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not (math.isfinite(limit) and limit > 0):
            raise ProblemError(f"{flag} must be a positive finite number, got {limit!r}")
    if est.memory_bytes > max_memory:
        raise ProblemError(f"{what} would need {est.describe()}: over the memory limit of "
                           f"{max_memory / GIB:.3g} GiB (by default half the available memory); --max-memory GIB overrides it")
    if est.steps > max_steps:
        raise ProblemError(f"{what} would need {est.describe()}: over the limit of {max_steps:.3g} steps; "
                           f"--max-steps N overrides it")


def estimate_run(method: Method, problem: Problem, n: int, options: Mapping[str, Any]) -> Estimate:
    """The estimate for ``method`` with ``options`` (given by name; missing = the defaults)."""
    if problem.steady:
        unknowns = lattice_unknowns(problem, n)
        return Estimate(unknowns, unknowns * bytes_per_unknown(problem.dim, implicit=True), 0.0)
    resolved = method.resolved(options)
    discretisation = method.discretisation_for(problem) or DEFAULT_DISCRETISATION
    scheme = SCHEMES.get(resolved.get("scheme")) or default_scheme(discretisation)  # a plugin's own scheme: the default's
    est = estimate(problem, n, scheme, resolved.get("dt_factor"), discretisation)
    return Estimate(est.unknowns, est.memory_bytes, 0.0) if method.kind == "exact" else est


def max_steps_for(method: Method, given: float | None) -> float:
    """The step limit of a run of ``method``: ``given`` (``--max-steps``) if set, else
    ``MAX_STEPS_REFERENCE`` for a reference method and ``MAX_STEPS`` for the others."""
    if given is not None:
        return given
    return MAX_STEPS_REFERENCE if method.kind == "reference" else MAX_STEPS
