"""Take a run's error apart: spatial against temporal, and by region (``sphfdm decompose``).

For one (case, method, options) at level n:

* the run as given, with field T and error e = T - T_exact;
* the same level with Crank–Nicolson at a tiny step (dt = ``TINY_DT_FACTOR`` dx L / alpha: the CN
  time error, O(dt^2), is then ~600 times below the default CN step's), whose error is taken as
  the **spatial** error e_s; the **temporal** error is e_t = T - T_tiny, so that e = e_s + e_t at
  every node;
* the L∞ of e, e_s and e_t over the whole domain and (2D) over the corner, edge and interior
  regions of ``studies.norms.region_masks`` (2h = 2 κ dx), and the signed e, e_s, e_t at the node of
  the largest |e|: opposite signs there mean the time error cancels part of the spatial one.

Needs a method with fixed nodes that takes ``scheme`` (the particle methods, fem-p1/p2, fvm);
the answer of docs/cases.md on neumann-2d came from this. A case without an exact solution
(composite-2d) is measured against the FEM P2 reference its study runs are measured against
(``studies.sweep.norm_reference``, its estimated error printed beside): e_s is then the tiny-step
run's error against that reference, and e_t, which needs no reference, is exact as before.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..core.method import Method
from ..core.problem import Problem, ProblemError
from ..core.solution import Solution
from .norms import masked_max, reference_values, region_masks

TINY_DT_FACTOR = 0.002
REGIONS = ("all", "corner", "edge", "interior")


@dataclass(frozen=True)
class Decomposition:
    """L∞ (K) of the total, spatial and temporal errors per region at one level."""

    n: int
    dt: float
    dt_tiny: float
    total: dict[str, float | None]
    spatial: dict[str, float | None]
    temporal: dict[str, float | None]
    worst_node: tuple[float, ...]
    worst_signed: tuple[float, float, float]  # e, e_s, e_t at worst_node (K)

    def as_json(self) -> dict:
        return {"n": self.n, "dt": self.dt, "dt_tiny": self.dt_tiny, "total": self.total, "spatial": self.spatial,
                "temporal": self.temporal, "worst_node": list(self.worst_node),
                "worst_signed": dict(zip(("total", "spatial", "temporal"), self.worst_signed))}


def check_decomposable(method: Method, problem: Problem) -> None:
    """A ProblemError when the decomposition cannot be made (module doc)."""
    if problem.phase_change is not None:
        raise ProblemError(f"case {problem.name!r} has a moving front: the tiny-step CN run needs fixed nodes")
    if "scheme" not in method.defaults:
        raise ProblemError(f"method {method.name!r} has no time-scheme option to run the tiny-step CN reference")
    reason = method.supports(problem)
    if reason is not None:
        raise ProblemError(f"method {method.name!r} does not support case {problem.name!r}: {reason}")


def tiny_step_options(options: dict) -> dict:
    """``options`` of the spatial-error reference run: Crank–Nicolson at ``TINY_DT_FACTOR``."""
    return {**options, "scheme": "cn", "dt_factor": TINY_DT_FACTOR}


def _masks(problem: Problem, solution: Solution) -> dict[str, np.ndarray]:
    return {"all": np.ones(len(solution.values), dtype=bool), **region_masks(problem, solution)}


def decompose(method: Method, problem: Problem, n: int, options: dict,
              truth: Callable | None = None) -> Decomposition:
    """The decomposition at level n of ``method`` with ``options`` on ``problem`` (module doc);
    ``truth``: T(x, y, t) to measure against, default the exact solution (a ProblemError without one)."""
    check_decomposable(method, problem)
    truth = problem.exact if truth is None else truth
    if truth is None:
        raise ProblemError(f"case {problem.name!r} has no exact solution: pass its reference to take the error apart")
    run = method.solve(problem, n, options)
    tiny = method.solve(problem, n, tiny_step_options(options))
    exact = reference_values(run, truth)
    total, spatial = run.values - exact, tiny.values - exact
    temporal = run.values - tiny.values
    masks = _masks(problem, run)
    worst = int(np.argmax(np.abs(total)))
    return Decomposition(n, run.dt, tiny.dt, masked_max(total, masks), masked_max(spatial, masks),
                         masked_max(temporal, masks),
                         tuple(float(v) for v in run.nodes[worst]),
                         (float(total[worst]), float(spatial[worst]), float(temporal[worst])))


def _fmt(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3e}"


def format_table(rows: list[Decomposition]) -> str:
    """One line per level: L∞ of total / spatial / temporal per region, and the signs at the worst node."""
    regions_shown = [r for r in REGIONS if any(d.total.get(r) is not None for d in rows)]
    head = f"{'n':>5}  {'part':<8}" + "".join(f"{r:>11}" for r in regions_shown) + "   at the node of the largest error"
    lines = [head]
    for d in rows:
        at = ", ".join(f"{v:.4g}" for v in d.worst_node)
        for k, (part, values) in enumerate((("total", d.total), ("spatial", d.spatial), ("temporal", d.temporal))):
            signed = f"   ({at}): {d.worst_signed[k]:+.3e}"
            lines.append(f"{d.n if k == 0 else '':>5}  {part:<8}" + "".join(f"{_fmt(values[r]):>11}" for r in regions_shown)
                         + signed)
    return "\n".join(lines)
