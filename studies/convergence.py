"""Refinement studies of one case and method: errors per level and pairwise orders."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import registry

from ..core.registry import get_case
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
