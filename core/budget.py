"""What a run will cost, estimated before it starts, so that runaway work is refused up front.

The estimate needs only the problem, the level and the method's options:

* unknowns: the lattice size prod(L_i / dx + 1) (particles, FEM nodes and FVM cells are all
  within a factor 2-4 of it at the same dx);
* memory: ``BYTES_PER_UNKNOWN`` per unknown for explicit schemes and ``BYTES_PER_UNKNOWN_IMPLICIT``
  for implicit ones, conservative bounds from the scaling benchmark
  (``tests/benchmarks/test_bench_scaling.py``): explicit sph-fdm peaks at 1.97 GB for 1e6 particles
  (about 1.8 KiB per unknown above the interpreter's 0.2 GB), sph-fdm CN at 9.2 GB for 1e6 unknowns
  (the LU factors of its 21-entry rows), fem-p1 CN at 1.06 GB for 2.6e5;
* steps: explicit schemes take dt = C dx^2 / (2 d alpha_max) (the stability limit of the 2d+1
  point stencil, C the dt factor, 0.5 by default); implicit schemes dt = C dx L / alpha_max (C 0.05
  by default); the FEM P2 rule dt ~ dx^1.5 takes more steps, so its estimate is a lower bound.

Limits: half the memory available now, and ``MAX_STEPS`` steps; both can be overridden (the CLI's
``--max-memory`` and ``--max-steps``).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Mapping

from .method import Method
from .problem import Problem, ProblemError

BYTES_PER_UNKNOWN = 4096
BYTES_PER_UNKNOWN_IMPLICIT = 10240
MAX_STEPS = 1e8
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


def estimate(problem: Problem, n: int, scheme: str | None, dt_factor: float | None, implicit_default: bool) -> Estimate:
    """The cost of solving ``problem`` at level n (module doc); ``scheme`` None means the
    method's default, explicit unless ``implicit_default``."""
    if not isinstance(n, int) or n < 2:
        raise ProblemError(f"n must be an integer >= 2, got {n!r}")
    dx = 1.0 / (n - 1)
    unknowns = math.prod(L / dx + 1.0 for L in problem.extent)
    alpha = max([problem.material.alpha]
                + ([problem.interface.right.alpha] if problem.interface is not None else [])
                + ([problem.phase_change.solid.alpha, problem.phase_change.liquid.alpha]
                   if problem.phase_change is not None else []))
    span = problem.t_end - problem.t_start
    implicit = scheme in ("be", "cn") or (scheme is None and implicit_default)
    if implicit:
        C = 0.05 if dt_factor is None else dt_factor
        dt = C * dx * max(problem.extent) / alpha
    else:
        C = 0.5 if dt_factor is None else dt_factor
        dt = C * dx * dx / (2 * problem.dim * alpha)
    steps = span / dt if dt > 0 else math.inf
    return Estimate(unknowns, unknowns * (BYTES_PER_UNKNOWN_IMPLICIT if implicit else BYTES_PER_UNKNOWN), steps)


def check_budget(est: Estimate, max_memory: float, max_steps: float, what: str) -> None:
    """A ProblemError naming the estimate and the flag that overrides the limit, when over it."""
    if est.memory_bytes > max_memory:
        raise ProblemError(f"{what} would need {est.describe()}: over the memory limit of "
                           f"{max_memory / GIB:.3g} GiB (by default half the available memory); --max-memory GIB overrides it")
    if est.steps > max_steps:
        raise ProblemError(f"{what} would need {est.describe()}: over the limit of {max_steps:.3g} steps; "
                           f"--max-steps N overrides it")


def estimate_run(method: Method, problem: Problem, n: int, options: Mapping[str, Any]) -> Estimate:
    """The estimate for ``method`` with ``options`` (given by name; missing = the defaults)."""
    resolved = {**method.defaults, **{k: v for k, v in options.items() if v is not None}}
    est = estimate(problem, n, resolved.get("scheme"), resolved.get("dt_factor"), method.kind == "reference")
    return Estimate(est.unknowns, est.memory_bytes, 0.0) if method.kind == "exact" else est
