"""The uniform particle lattice: x_i = i dx (1D) or the tensor lattice (2D, 3D), x index fastest."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .band import inside, wall_distance
from .problem import Problem, ProblemError, lattice_spacing


@dataclass(frozen=True, eq=False)
class Lattice:
    """Nodes of spacing dx on [0, Lx] (x [0, Ly] (x [0, Lz])); boundary particles sit on the boundary.

    Flat index of node (i, j, k) is i + nx * j + nx * ny * k. ``volumes`` are trapezoid weights (dx^d, halved on
    edges, quartered at corners) so that they sum to the domain size.

    A disordered set (``solver.disorder``) keeps the lattice positions in ``grid`` and the moved
    particles in ``nodes``; the band and boundary tests (``wall_distance``, ``near_boundary``,
    ``near_interface``, ``on_boundary``) and the trapezoid ``volumes`` read the lattice, so a
    particle belongs to the band it was placed in. ``grid`` is None on the lattice itself.
    """

    dx: float
    shape: tuple[int, ...]
    extent: tuple[float, ...]
    nodes: np.ndarray
    grid: np.ndarray | None = None

    @classmethod
    def for_problem(cls, problem: Problem, n: int) -> "Lattice":
        dx = lattice_spacing(problem, n)
        shape = tuple(int(round(L / dx)) + 1 for L in problem.extent)
        axes = [np.arange(m) * dx for m in shape]
        if len(shape) == 1:
            nodes = axes[0][:, None]
        elif len(shape) == 2:
            gx, gy = np.meshgrid(axes[0], axes[1], indexing="xy")
            nodes = np.column_stack([gx.ravel(), gy.ravel()])
        else:
            gz, gy, gx = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
            nodes = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
        return cls(dx, shape, tuple(problem.extent), nodes)

    @property
    def lattice_nodes(self) -> np.ndarray:
        """The lattice positions (``nodes`` unless the particles were moved)."""
        return self.nodes if self.grid is None else self.grid

    def moved(self, nodes: np.ndarray) -> "Lattice":
        """The same lattice with its particles at ``nodes`` (same shape and order)."""
        nodes = np.asarray(nodes, dtype=float)
        if nodes.shape != self.lattice_nodes.shape:
            raise ValueError(f"moved nodes must have shape {self.lattice_nodes.shape}, got {nodes.shape}")
        return Lattice(self.dx, self.shape, self.extent, nodes, self.lattice_nodes)

    @property
    def dim(self) -> int:
        return len(self.shape)

    @property
    def size(self) -> int:
        return len(self.nodes)

    @property
    def volume(self) -> float:
        """Particle volume V = dx^d."""
        return self.dx ** self.dim

    def index(self, i, j=0, k=0):
        """The flat index of node (i, j, k) (ints or integer arrays)."""
        ny = self.shape[1] if self.dim >= 2 else 1
        return i + self.shape[0] * (j + ny * k)

    def ij(self, flat: int) -> tuple[int, int]:
        return flat % self.shape[0], flat // self.shape[0]

    def ijk(self, flat):
        """(i, j, k) of the flat index (ints or integer arrays; 3D)."""
        nx, ny = self.shape[0], self.shape[1]
        return flat % nx, (flat // nx) % ny, flat // (nx * ny)

    def wall_distance(self, points: np.ndarray | None = None) -> np.ndarray:
        """Distance (m) from each point to the nearest edge of the box."""
        return wall_distance(self.lattice_nodes if points is None else points, self.extent)

    def on_boundary(self) -> np.ndarray:
        return self.wall_distance() < 1e-9 * self.dx

    def near_boundary(self, radius: float) -> np.ndarray:
        """Nodes whose distance to the boundary is < radius (support of radius crosses it)."""
        return inside(self.wall_distance(), radius, self.dx)

    def near_interface(self, a: float, radius: float) -> np.ndarray:
        """Nodes whose distance |x - a| to the interface line x = a is < radius."""
        return inside(np.abs(self.lattice_nodes[:, 0] - a), radius, self.dx)

    @property
    def volumes(self) -> np.ndarray:
        weights = np.ones(self.size) * self.volume
        for axis, m in enumerate(self.shape):
            idx = np.rint(self.lattice_nodes[:, axis] / self.dx).astype(int)
            weights[(idx == 0) | (idx == m - 1)] *= 0.5
        return weights

    def edge_nodes(self, edge: str) -> np.ndarray:
        """Flat indices of the nodes on ``edge`` (corners included), ordered along the edge; in
        3D the nodes of the face, edges and corners included, in flat order."""
        nx = self.shape[0]
        if self.dim == 1:
            return np.array([0 if edge == "left" else nx - 1])
        if self.dim == 3:
            axis, sign = INWARD[edge]
            ijk = np.array(self.ijk(np.arange(self.size)))
            return np.flatnonzero(ijk[axis] == (0 if sign > 0 else self.shape[axis] - 1))
        ny = self.shape[1]
        i = np.arange(nx)
        j = np.arange(ny)
        return {"left": self.index(0, j), "right": self.index(nx - 1, j),
                "bottom": self.index(i, 0), "top": self.index(i, ny - 1)}[edge]


def check_resolution(lattice: Lattice, kappa: float) -> None:
    """Every axis must hold a full kernel support (4h) and the three closure particles."""
    if not (np.isfinite(kappa) and kappa > 0):
        raise ProblemError(f"kappa = h/dx must be positive, got {kappa!r}")
    for m in lattice.shape:
        if m - 1 < max(4.0 * kappa, 2):
            raise ProblemError(f"n too small for the kernel support: an axis has {m} particles but "
                               f"needs at least {int(np.ceil(4 * kappa)) + 1} at kappa = {kappa}")


INWARD = {"left": (0, +1), "right": (0, -1), "bottom": (1, +1), "top": (1, -1), "front": (2, +1), "back": (2, -1)}
"""Edge or face -> (axis, sign of the inward direction along that axis)."""


def interface_column(problem: Problem, lattice: Lattice, min_cells: int) -> int:
    """Column index m of the interface x = a = m dx; a clear ProblemError when a is not on a
    lattice node or fewer than ``min_cells`` cells from a wall (each method states its need)."""
    a, dx = problem.interface.x, lattice.dx
    m = a / dx
    n = int(round(1.0 / dx)) + 1
    if abs(m - round(m)) > 1e-9 * max(1.0, m):
        raise ProblemError(f"interface x = {a!r} is not on a lattice node: a/dx = {m:.12g} with "
                           f"dx = {dx:.6g} (n = {n}); choose n with (n - 1) a a whole number")
    m = int(round(m))
    cells_right = lattice.shape[0] - 1 - m
    if min(m, cells_right) < min_cells:
        raise ProblemError(f"interface x = {a!r} is {min(m, cells_right)} cell(s) of dx = {dx:.6g} (n = {n}) "
                           f"from a wall; the interface closure needs at least {min_cells}")
    return m
