"""Interface closures at x = a (docs/method.md): the interface column as an internal first-type boundary.

The interface x = a must sit on a lattice column i = m (a = m dx; a vertical line in 2D) with at
least three cells to each wall. Along x, with T_{-1}, T_{-2} the left particles at a - dx, a - 2dx
(conductivity k1) and T_{+1}, T_{+2} the right ones (k2), the one-sided quadratics through the
interface value and the two particles of each side give the second-order derivatives

    T'(a-) = (3 T^- - A) / (2 dx),   A = 4 T_{-1} - T_{-2}
    T'(a+) = (B - 3 T^+) / (2 dx),   B = 4 T_{+1} - T_{+2}

* Perfect contact (T^- = T^+ = T_I, k1 T'(a-) = k2 T'(a+)):

      T_I = (k1 A + k2 B) / (3 (k1 + k2))

* Imperfect contact, conductance h_c (W/(m^2 K)): -k1 T'(a-) = h_c (T^- - T^+) = -k2 T'(a+).
  With g = 2 dx h_c this is the 2x2 system (3k1 + g) T^- - g T^+ = k1 A, -g T^- + (3k2 + g) T^+
  = k2 B, solved once (it is linear in the neighbours), det = 9 k1 k2 + 3 g (k1 + k2):

      T^- = (k1 (3k2 + g) A + g k2 B) / det,    T^+ = (g k1 A + k2 (3k1 + g) B) / det

  (g -> infinity recovers T_I). T^- is stored at the lattice node, T^+ at an extra node index
  appended after the lattice nodes (as the ghosts of ``sph-ghost`` are).

2D edge rule (the points where the interface column meets the bottom and top edges):
  * a Dirichlet edge with perfect contact: the datum wins, T_I = g(a, y_edge) (as at corners);
  * otherwise (a Neumann or Robin edge; or a Dirichlet edge with contact, whose single-valued
    datum at x = a cannot carry the jump) the interface rule above is applied along x to the
    edge particles at a -+ dx, a -+ 2dx, which are themselves closed by their own edge closure
    (Dirichlet datum, or along y with their own material's k, from free particles). The edge
    datum at x = a itself is then not used: its k (k1 or k2), and with contact its side, would
    be ambiguous there. This mirrors the corner rule of ``solver.boundary`` (each closure along
    its own direction, from already-closed particles).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import defects
from ..core.lattice import Lattice, interface_column
from ..core.problem import Dirichlet, Problem
from .affine import Affine

MIN_CELLS = 3
"""Cells between the interface and each wall: the closure reaches 2 dx, and a wall closure of
the particle at 2 dx from the interface must not reach back to it (no cyclic relations)."""


def node_materials(problem: Problem, x: np.ndarray, dx: float) -> tuple[np.ndarray, np.ndarray]:
    """(k, rho_c) of particles at x: the left material for x <= a (the interface column
    included, as ``Problem.materials_at``), compared with a tolerance of 1e-9 dx so that a
    node at m dx that rounds a hair above a stays on the left."""
    x = np.asarray(x, dtype=float)
    k = np.full(x.shape, problem.material.k)
    rc = np.full(x.shape, problem.material.rho_c)
    if problem.interface is not None:
        right = x > problem.interface.x + 1e-9 * dx
        k[right] = problem.interface.right.k
        rc[right] = problem.interface.right.rho_c
    return k, rc


def interface_closure(k1: float, k2: float, dx: float, h_c: float | None,
                      left1: Affine, left2: Affine, right1: Affine, right2: Affine) -> tuple[Affine, Affine]:
    """(T^-, T^+) at the interface from the particles at a - dx, a - 2dx and a + dx, a + 2dx.

    Perfect contact (h_c None) returns the same relation twice (module doc for the formulas).
    """
    A = 4.0 * left1 - left2
    B = 4.0 * right1 - right2
    if defects.active("interface-mean-k"):
        k1 = k2 = 0.5 * (k1 + k2)
    if h_c is None:
        s = 3.0 * (k1 + k2)
        T_I = (k1 / s) * A + (k2 / s) * B
        return T_I, T_I
    g = 2.0 * dx * h_c * (-1.0 if defects.active("contact-sign") else 1.0)
    det = 9.0 * k1 * k2 + 3.0 * g * (k1 + k2)
    minus = (k1 * (3.0 * k2 + g) / det) * A + (g * k2 / det) * B
    plus = (g * k1 / det) * A + (k2 * (3.0 * k1 + g) / det) * B
    return minus, plus


@dataclass(frozen=True, eq=False)
class InterfaceLayout:
    """Where the interface values live.

    ``nodes`` are the flat indices of the interface column (j = 0..ny-1; they hold T^-), and
    ``right`` the indices holding T^+ (the same nodes for perfect contact, extra indices
    ``lattice.size + j`` with contact). ``size`` is the number of node indices in all.
    """

    a: float
    column: int
    nodes: np.ndarray
    right: np.ndarray
    size: int

    @classmethod
    def for_problem(cls, problem: Problem, lattice: Lattice) -> "InterfaceLayout":
        m = interface_column(problem, lattice, MIN_CELLS)
        ny = lattice.shape[1] if lattice.dim == 2 else 1
        nodes = np.array([lattice.index(m, j) for j in range(ny)], dtype=np.int64)
        if problem.interface.h_c is None:
            return cls(problem.interface.x, m, nodes, nodes.copy(), lattice.size)
        right = lattice.size + np.arange(ny, dtype=np.int64)
        return cls(problem.interface.x, m, nodes, right, lattice.size + ny)

    @property
    def contact(self) -> bool:
        return not np.array_equal(self.nodes, self.right)

    def side_map(self) -> np.ndarray:
        """index -> index a right-side particle reads (T^+ in place of the interface node)."""
        out = np.arange(self.size, dtype=np.int64)
        out[self.nodes] = self.right
        return out

    def right_values(self, lattice: Lattice, full: np.ndarray) -> np.ndarray:
        """Right-side values at the lattice nodes from values at every index (``size`` of them)."""
        out = np.array(full[: lattice.size], dtype=float)
        out[self.nodes] = full[self.right]
        return out


def interface_relations(problem: Problem, lattice: Lattice, layout: InterfaceLayout) -> dict[int, Affine]:
    """Affine relations of T^- (at ``layout.nodes``) and T^+ (at ``layout.right`` with contact),
    with the 2D edge rule of the module doc. The edge particles they reference must be closed by
    ``solver.boundary.boundary_relations``."""
    iface = problem.interface
    k1, k2 = problem.material.k, iface.right.k
    m, dx = layout.column, lattice.dx
    relations: dict[int, Affine] = {}
    ny = len(layout.nodes)
    for j in range(ny):
        edge = None
        if lattice.dim == 2 and j in (0, ny - 1):
            edge = "bottom" if j == 0 else "top"
        cond = problem.boundaries[edge] if edge else None
        if isinstance(cond, Dirichlet) and iface.h_c is None:
            y = lattice.nodes[layout.nodes[j], 1]
            minus = plus = Affine.datum(cond.value, iface.x, y)
        else:
            node = lambda i: Affine.node(lattice.index(i, j))  # noqa: E731
            minus, plus = interface_closure(k1, k2, dx, iface.h_c, node(m - 1), node(m - 2),
                                            node(m + 1), node(m + 2))
        relations[int(layout.nodes[j])] = minus
        if layout.right[j] != layout.nodes[j]:
            relations[int(layout.right[j])] = plus
    return relations
