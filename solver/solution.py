"""What every method returns: nodes, values at t_end, resolution and cost."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np


@dataclass(frozen=True, eq=False)
class Solution:
    """Result of ``solve(problem, n, **options)``.

    ``nodes`` (N, d) in m, ``values`` (N,) at time ``t``; ``volumes`` (N,) are the quadrature
    weights of the nodes (m^d, summing to the domain size) used by the L2 norm; ``band`` marks
    the nodes within 2h of a boundary (the boundary band of SPEC §5). ``dofs`` is the number of
    unknowns the method solved for; ``steps`` the number of time steps of size ``dt`` (s).
    """

    method: str
    case: str
    n: int
    nodes: np.ndarray
    values: np.ndarray
    t: float
    dx: float
    dt: float
    steps: int
    dofs: int
    wall_s: float
    options: Mapping[str, Any]
    band: np.ndarray
    volumes: np.ndarray
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def dim(self) -> int:
        return self.nodes.shape[1]

    @property
    def x(self) -> np.ndarray:
        return self.nodes[:, 0]

    @property
    def y(self) -> np.ndarray:
        return self.nodes[:, 1] if self.dim == 2 else np.zeros(len(self.nodes))
