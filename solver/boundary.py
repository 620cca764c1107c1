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


def closure(cond: Condition, k: float, dx: float, x: float, y: float, T1: Affine, T2: Affine,
            order: ClosureOrder = "quadratic", t_start: float = 0.0, z: float | None = None) -> Affine:
    """Boundary value T0 at (x, y) (or (x, y, z) in 3D) from the inward values T1 (s = dx) and
    T2 (s = 2dx)."""
    if isinstance(cond, Dirichlet):
        return Affine.datum(cond.value, x, y, z=z)
    if isinstance(cond, Neumann):
        if order == "quadratic" and not defects.active("neumann-first-order"):
            return (4.0 / 3.0) * T1 - (1.0 / 3.0) * T2 + Affine.datum(cond.flux_in, x, y, 2.0 * dx / (3.0 * k), z)
        return T1 + Affine.datum(cond.flux_in, x, y, dx / k, z)
    if isinstance(cond, Robin):
        h = float(cond.h(x, y, t_start, z)) * (-1.0 if defects.active("robin-sign") else 1.0)
        if order == "quadratic":
            den = 3.0 * k + 2.0 * dx * h
            return (4.0 * k / den) * T1 - (k / den) * T2 + Affine.datum(cond.T_inf, x, y, 2.0 * dx * h / den, z)
        den = k + dx * h
        return (k / den) * T1 + Affine.datum(cond.T_inf, x, y, dx * h / den, z)
    raise TypeError(f"unknown condition {cond!r}")


def _inward(lattice: Lattice, node: int, face: str, steps: int) -> int:
    """The node ``steps`` spacings from ``node`` along the inward normal of ``face``."""
    axis, sign = INWARD[face]
    return node + sign * steps * int(np.prod(lattice.shape[:axis]))


def _face_closure(problem: Problem, lattice: Lattice, node: int, face: str, order: ClosureOrder) -> Affine:
    point = lattice.nodes[node]
    x, y = point[0], (point[1] if lattice.dim >= 2 else 0.0)
    z = point[2] if lattice.dim == 3 else None
    k = float(node_materials(problem, np.array([x]), lattice.dx)[0][0])
    return closure(problem.boundaries[face], k, lattice.dx, x, y,
                   Affine.node(_inward(lattice, node, face, 1)), Affine.node(_inward(lattice, node, face, 2)),
                   order, problem.t_start, z)


def _faces_of(problem: Problem, lattice: Lattice) -> dict[int, list[str]]:
    """Every boundary node -> the faces (edges in 2D) it lies on, in axis order."""
    faces: dict[int, list[str]] = {}
    for face in problem.edges:
        for node in lattice.edge_nodes(face):
            faces.setdefault(int(node), []).append(face)
    return faces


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
    relations: dict[int, Affine] = {}
    for node, faces in _faces_of(problem, lattice).items():
        dirichlet = [f for f in faces if isinstance(problem.boundaries[f], Dirichlet)]
        if dirichlet:
            parts = [_face_closure(problem, lattice, node, f, order) for f in dirichlet]
        elif dirichlet_only:
            continue
        else:
            parts = [_face_closure(problem, lattice, node, f, order) for f in faces]
            if len(faces) > 1 and defects.active("corner-copy"):
                inner = node
                for f in faces:
                    inner = _inward(lattice, inner, f, 1)
                parts = [Affine.node(inner)]
        relations[node] = _mean(parts)
    return relations
