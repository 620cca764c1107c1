"""Refinement studies of one case and method: errors per level and pairwise orders."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solver import registry

from .cases import get_case
from .norms import problem_norms
from .orders import pairwise_orders


@dataclass(frozen=True)
class Convergence:
    """Errors of ``method`` on ``case`` at each level n and the pairwise orders between them."""

    case: str
    method: str
    options: dict
    levels: tuple[int, ...]
    dx: np.ndarray
    linf: np.ndarray
    l2: np.ndarray
    band_linf: np.ndarray

    def orders(self, norm: str = "linf") -> np.ndarray:
        return pairwise_orders(self.dx, getattr(self, norm))


def convergence(case: str, method: str, levels, **options) -> Convergence:
    problem = get_case(case)
    rows = []
    for n in levels:
        sol = registry.solve(problem, n, method, **options)
        rows.append((sol.dx, problem_norms(problem, sol)))
    return Convergence(case, method, dict(options), tuple(levels),
                       np.array([r[0] for r in rows]),
                       *(np.array([r[1][k] for r in rows], dtype=float) for k in ("linf", "l2", "band_linf")))


def format_table(study: Convergence) -> str:
    lines = [f"{study.case}  {study.method}  {study.options or ''}",
             f"{'n':>6} {'dx':>10} {'linf':>11} {'order':>6} {'band_linf':>11} {'order':>6}"]
    p, pb = study.orders("linf"), study.orders("band_linf")
    for k, n in enumerate(study.levels):
        o = f"{p[k - 1]:6.2f}" if k else " " * 6
        ob = f"{pb[k - 1]:6.2f}" if k else " " * 6
        lines.append(f"{n:>6} {study.dx[k]:10.3e} {study.linf[k]:11.3e} {o} {study.band_linf[k]:11.3e} {ob}")
    return "\n".join(lines)


def print_demo(levels) -> None:
    """Until the studies layer lands: sph-fdm (normalised and raw) and sph on the 1D cases."""
    for case in ("dirichlet-1d", "neumann-1d", "robin-1d", "robin-dirichlet-1d"):
        for method, opts in (("sph-fdm", {}), ("sph-fdm", {"normalize": False}), ("sph", {})):
            print(format_table(convergence(case, method, levels, **opts)))
            print()
