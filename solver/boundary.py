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

Corner rule (2D), edge and corner rule (3D), one rule for a boundary particle on m >= 1 faces
(m = 2 at a 2D corner or a 3D edge, m = 3 at a 3D corner): Dirichlet wins if any of its faces is
Dirichlet (the mean of the Dirichlet values when several are); otherwise the particle is the mean
of its m face closures, each applied along its own face normal to the particles one and two
spacings inward, which lie on the other m - 1 faces only and are closed first (faces from free
particles, edges from faces, corners from edges: the relations form a DAG of depth m). Each
quadratic closure is exact on a field quadratic along its normal line, so with the quadratic
closures the rule reproduces any quadratic T = a + b.x + x^T C x (cross terms included) at every
face, edge and corner particle (docs/method.md, "Three dimensions").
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


def closure_terms(cond: Condition, k: float, dx: float, h: float | None = None,
                  order: ClosureOrder = "quadratic") -> tuple[tuple[float, ...], object, float]:
    """(coefficients, field, weight) of the closure T0 = sum_m c_m T_m + weight * field(x, t):
    the coefficients of T1 and T2 (none for Dirichlet, T1 only for the two-point closures), the
    boundary data field and its weight. ``h`` is the film coefficient at the particle (Robin;
    its sign flipped by the ``robin-sign`` gate self-test hook). The arithmetic is that of the
    formulas of the module doc, so every caller gets the same values bit for bit."""
    if isinstance(cond, Dirichlet):
        return (), cond.value, 1.0
    if isinstance(cond, Neumann):
        if order == "quadratic" and not defects.active("neumann-first-order"):
            return (4.0 / 3.0, -(1.0 / 3.0)), cond.flux_in, 2.0 * dx / (3.0 * k)
        return (1.0,), cond.flux_in, dx / k
    if isinstance(cond, Robin):
        h = h * (-1.0 if defects.active("robin-sign") else 1.0)
        if order == "quadratic":
            den = 3.0 * k + 2.0 * dx * h
            return (4.0 * k / den, -(k / den)), cond.T_inf, 2.0 * dx * h / den
        den = k + dx * h
        return (k / den,), cond.T_inf, dx * h / den
    raise TypeError(f"unknown condition {cond!r}")


def closure(cond: Condition, k: float, dx: float, x: float, y: float, T1: Affine, T2: Affine,
            order: ClosureOrder = "quadratic", t_start: float = 0.0, z: float | None = None) -> Affine:
    """Boundary value T0 at (x, y) (or (x, y, z) in 3D) from the inward values T1 (s = dx) and
    T2 (s = 2dx)."""
    h = float(cond.h(x, y, t_start, z)) if isinstance(cond, Robin) else None
    coeffs, field, weight = closure_terms(cond, k, dx, h, order)
    value = Affine.datum(field, x, y, weight, z)
    for c, T in reversed(list(zip(coeffs, (T1, T2)))):
        value = c * T + value
    return value


def _face_closures(problem: Problem, lattice: Lattice, face: str, nodes: np.ndarray,
                   order: ClosureOrder) -> list[Affine]:
    """The closure of ``face`` at each of its ``nodes`` (flat indices), as ``closure`` gives it,
    with the conductivities and film coefficients evaluated once for the whole face (the 3D
    faces have n^2 particles: one Python call of ``closure`` each took 8 s at 97^3)."""
    cond = problem.boundaries[face]
    axis, sign = INWARD[face]
    step = sign * int(np.prod(lattice.shape[:axis]))
    points = lattice.nodes[nodes]
    x = points[:, 0]
    y = points[:, 1] if lattice.dim >= 2 else np.zeros(len(nodes))
    z = points[:, 2] if lattice.dim == 3 else None
    k = node_materials(problem, x, lattice.dx)[0]
    h = cond.h(x, y, problem.t_start, z) if isinstance(cond, Robin) else np.zeros(len(nodes))
    out = []
    terms: dict[tuple[float, float], tuple] = {}  # k and h are mostly constant along a face
    for m, node in enumerate(nodes.tolist()):
        key = (float(k[m]), float(h[m]))
        if key not in terms:
            terms[key] = closure_terms(cond, key[0], lattice.dx, key[1], order)
        coeffs, field, weight = terms[key]
        point = tuple(points[m]) if lattice.dim == 3 else (x[m], y[m])
        out.append(Affine({node + (a + 1) * step: c for a, c in enumerate(coeffs)}, [(weight, field, point)]))
    return out


def _inward(lattice: Lattice, node: int, face: str, steps: int) -> int:
    """The node ``steps`` spacings from ``node`` along the inward normal of ``face``."""
    axis, sign = INWARD[face]
    return node + sign * steps * int(np.prod(lattice.shape[:axis]))


def _mean(parts: list[Affine]) -> Affine:
    if len(parts) == 1:
        return parts[0]
    w = 1.0 / len(parts)
    total = w * parts[0]
    for part in parts[1:]:
        total = total + w * part
    return total


def boundary_relations(problem: Problem, lattice: Lattice, order: ClosureOrder = "quadratic",
                       dirichlet_only: bool = False) -> dict[int, Affine]:
    """Affine relations of the boundary particles (edges and corners by the rule in the module doc).

    With ``dirichlet_only`` only the particles on a Dirichlet face (edges and corners included)
    are algebraic; the others stay free (the ghost-particle baseline integrates them).
    """
    parts: dict[int, dict[str, Affine]] = {}  # boundary node -> its faces' closures, in face order
    for face in problem.edges:
        nodes = lattice.edge_nodes(face)
        for node, part in zip(nodes.tolist(), _face_closures(problem, lattice, face, nodes, order)):
            parts.setdefault(node, {})[face] = part
    relations: dict[int, Affine] = {}
    for node, closed in parts.items():
        dirichlet = [f for f in closed if isinstance(problem.boundaries[f], Dirichlet)]
        if dirichlet:
            chosen = [closed[f] for f in dirichlet]
        elif dirichlet_only:
            continue
        else:
            chosen = list(closed.values())
            if len(closed) > 1 and defects.active("corner-copy"):
                inner = node
                for f in closed:
                    inner = _inward(lattice, inner, f, 1)
                chosen = [Affine.node(inner)]
        relations[node] = _mean(chosen)
    return relations
