"""Boundary closures: the value of a boundary particle as an affine function of its neighbours.

Along the inward normal s of an edge, with T0 the boundary particle and T1, T2 the particles at
s = dx, 2dx, q the heat flux into the body (W/m^2), k the conductivity, (h, T_inf) the film
coefficient and ambient temperature:

Quadratic closures (paper Eq. 7-8: T = a + b s + c s^2 through T0, T1, T2, so that
dT/ds(0) = (-3T0 + 4T1 - T2)/(2dx), second order):
  * Dirichlet: T0 = g(t)
  * Neumann:   T0 = (4T1 - T2 + 2 dx q/k) / 3
  * Robin:     T0 = (k(4T1 - T2) + 2 dx h T_inf) / (3k + 2 dx h)
Two-point closures of the ``sph`` baseline (dT/ds(0) = (T1 - T0)/dx, first order):
  * Neumann:   T0 = T1 + dx q/k
  * Robin:     T0 = (k T1 + dx h T_inf) / (k + dx h)

k is the conductivity of the boundary particle's own material (``solver.interface.node_materials``:
the right material beyond an interface x = a). Where an interface column meets an edge the rule of
``solver.interface`` replaces the edge closure.

Corner rule (2D): Dirichlet wins if either edge at the corner is Dirichlet (the mean of the
Dirichlet values when both are); otherwise the corner is the mean of the two edge closures, each
applied along its own edge normal to the already-closed particles of the other edge.
"""
from __future__ import annotations

from typing import Literal

import numpy as np

from ..core import defects
from ..core.lattice import INWARD, Lattice
from ..core.problem import Condition, Dirichlet, Neumann, Problem, Robin
from .affine import Affine
from .interface import node_materials

ClosureOrder = Literal["quadratic", "two-point"]


def closure(cond: Condition, k: float, dx: float, x: float, y: float, T1: Affine, T2: Affine,
            order: ClosureOrder = "quadratic", t_start: float = 0.0) -> Affine:
    """Boundary value T0 at (x, y) from the inward values T1 (s = dx) and T2 (s = 2dx)."""
    if isinstance(cond, Dirichlet):
        return Affine.datum(cond.value, x, y)
    if isinstance(cond, Neumann):
        if order == "quadratic" and not defects.active("neumann-first-order"):
            return (4.0 / 3.0) * T1 - (1.0 / 3.0) * T2 + Affine.datum(cond.flux_in, x, y, 2.0 * dx / (3.0 * k))
        return T1 + Affine.datum(cond.flux_in, x, y, dx / k)
    if isinstance(cond, Robin):
        h = float(cond.h(x, y, t_start)) * (-1.0 if defects.active("robin-sign") else 1.0)
        if order == "quadratic":
            den = 3.0 * k + 2.0 * dx * h
            return (4.0 * k / den) * T1 - (k / den) * T2 + Affine.datum(cond.T_inf, x, y, 2.0 * dx * h / den)
        den = k + dx * h
        return (k / den) * T1 + Affine.datum(cond.T_inf, x, y, dx * h / den)
    raise TypeError(f"unknown condition {cond!r}")


def _inward(lattice: Lattice, node: int, edge: str, steps: int) -> int:
    axis, sign = INWARD[edge]
    i, j = lattice.ij(node)
    if axis == 0:
        return lattice.index(i + sign * steps, j)
    return lattice.index(i, j + sign * steps)


def _edge_closure(problem: Problem, lattice: Lattice, node: int, edge: str, order: ClosureOrder) -> Affine:
    x, y = lattice.nodes[node, 0], (lattice.nodes[node, 1] if lattice.dim == 2 else 0.0)
    k = float(node_materials(problem, np.array([x]), lattice.dx)[0][0])
    return closure(problem.boundaries[edge], k, lattice.dx, x, y,
                   Affine.node(_inward(lattice, node, edge, 1)), Affine.node(_inward(lattice, node, edge, 2)),
                   order, problem.t_start)


def boundary_relations(problem: Problem, lattice: Lattice, order: ClosureOrder = "quadratic",
                       dirichlet_only: bool = False) -> dict[int, Affine]:
    """Affine relations of the boundary particles (corners by the rule in the module doc).

    With ``dirichlet_only`` only Dirichlet particles (and corners touching a Dirichlet edge) are
    algebraic; the others stay free (the ghost-particle baseline integrates them).
    """
    relations: dict[int, Affine] = {}
    if lattice.dim == 1:
        edge_interiors = {e: lattice.edge_nodes(e) for e in problem.edges}
        corners = []
    else:
        edge_interiors = {e: lattice.edge_nodes(e)[1:-1] for e in problem.edges}
        corners = [(lattice.edge_nodes(ex)[j], ex, ey)
                   for ex in ("left", "right") for ey, j in (("bottom", 0), ("top", -1))]
    for edge, nodes in edge_interiors.items():
        cond = problem.boundaries[edge]
        if dirichlet_only and not isinstance(cond, Dirichlet):
            continue
        for node in nodes:
            relations[int(node)] = _edge_closure(problem, lattice, int(node), edge, order)
    for node, ex, ey in corners:
        node = int(node)
        dirichlet = [e for e in (ex, ey) if isinstance(problem.boundaries[e], Dirichlet)]
        if dirichlet:
            parts = [_edge_closure(problem, lattice, node, e, order) for e in dirichlet]
        elif dirichlet_only:
            continue
        else:
            parts = [_edge_closure(problem, lattice, node, e, order) for e in (ex, ey)]
            if defects.active("corner-copy"):
                parts = [Affine.node(_inward(lattice, _inward(lattice, node, ex, 1), ey, 1))]
        relations[node] = parts[0] if len(parts) == 1 else 0.5 * parts[0] + 0.5 * parts[1]
    return relations
