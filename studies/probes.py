"""Point values of a solution: T at any point of the domain from each method's own interpolant.

* FEM: the finite-element field (basis functions evaluated at the point);
* FVM: the second-order reconstruction of ``references.fvm`` (cell values extended to the walls);
* particle methods and ``exact`` (no interpolant of their own): piecewise-linear interpolation of
  the node values (``np.interp`` in 1D; in 2D bilinear on the lattice, or linear on a Delaunay
  triangulation of the nodes when they are not a tensor lattice, ``_scattered_interpolant``). Linear interpolation is
  second-order accurate, the order of the methods it serves. At an interface with a temperature
  jump (contact conductance) each side is interpolated from its own values, so a probe right of
  x = a reads the right limit T^+, a probe on x = a the left value (as ``Problem.exact``).

A probe outside the domain is a ProblemError.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import LinearNDInterpolator, RegularGridInterpolator
from scipy.spatial import Delaunay, QhullError, cKDTree

from ..core.problem import Problem, ProblemError
from ..core.solution import Solution


@dataclass(frozen=True)
class Probe:
    x: float
    y: float | None
    T: float
    T_exact: float | None
    z: float | None = None

    def as_json(self) -> dict:
        out = {"x": self.x, "T": self.T, "T_exact": self.T_exact}
        if self.y is not None:
            out["y"] = self.y
        if self.z is not None:
            out["z"] = self.z
        return out


FORMS = {1: "X", 2: "X,Y", 3: "X,Y,Z"}
"""The text of a probe point by dimension (m)."""


def parse_probe(text: str, dim: int) -> tuple[float, ...]:
    """'X' (1D), 'X,Y' (2D) or 'X,Y,Z' (3D) in m."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ProblemError(f"--probe {text!r}: expected X (1D), X,Y (2D) or X,Y,Z (3D) in m") from None
    if len(values) != dim or not all(np.isfinite(values)):
        raise ProblemError(f"--probe {text!r}: a {dim}D case takes {FORMS[dim]} (finite numbers, m)")
    return values


def check_inside(problem: Problem, point: tuple[float, ...]) -> None:
    """The point must lie in the closed domain (``Domain.signed_distance``, rounding allowed)."""
    if problem.domain.signed_distance(np.array([point], dtype=float))[0] > 1e-12 * max(problem.extent):
        where = ", ".join(f"{axis} = {value:g}" for axis, value in zip("xyz", point))
        raise ProblemError(f"probe {where} is outside the domain ({problem.domain.describe()})")


def _node_interpolant(solution: Solution, values: np.ndarray):
    nodes = solution.nodes
    if solution.dim == 1:
        order = np.argsort(nodes[:, 0])
        return lambda pts: np.interp(pts[:, 0], nodes[order, 0], values[order])
    axes = [np.unique(nodes[:, a]) for a in range(solution.dim)]
    if np.prod([len(a) for a in axes]) == len(nodes):
        grid = np.full(tuple(len(a) for a in axes), np.nan)
        grid[tuple(np.searchsorted(a, nodes[:, i]) for i, a in enumerate(axes))] = values
        interp = RegularGridInterpolator(tuple(axes), grid)
        return lambda pts: interp(pts)
    return _scattered_interpolant(nodes, values)


LOCAL_NODES = 32
"""The nodes nearest a probe whose Delaunay triangulation stands in for the whole set's
(``_scattered_interpolant``)."""


def _scattered_interpolant(nodes: np.ndarray, values: np.ndarray):
    """``LinearNDInterpolator(nodes, values)`` without triangulating every node for a few probes
    (a run probes one monitor point; the whole triangulation took 1.7 s at 51 245 nodes and
    6.3 s at 205 453, a fifth of the solve). Per point:

    * on a node: the node's value (the whole triangulation gives it up to a few ulp, and bit for
      bit at the monitor points of the curved cases, which are nodes, in every set measured);
    * else the simplex containing it in the Delaunay triangulation of its ``LOCAL_NODES`` nearest
      nodes, when no other node lies in or on that simplex's circumsphere: the simplex is then one
      of the whole set's Delaunay triangulation whatever the tie-breaking, and the value is the
      same barycentric sum (equal up to the rounding of the vertex order: within 2 ulp, 22 of the
      72 jittered monitor values measured differ);
    * else (a tie on the sphere, a point beyond the local hull) the whole set's interpolant."""
    tree = cKDTree(nodes)
    whole: list[LinearNDInterpolator] = []

    def evaluate(pts: np.ndarray) -> np.ndarray:
        out = np.empty(len(pts))
        for k, point in enumerate(pts):
            value = _local_value(tree, nodes, values, point)
            if value is None:
                if not whole:
                    whole.append(LinearNDInterpolator(nodes, values))
                value = float(whole[0](point[None])[0])
            out[k] = value
        return out
    return evaluate


def _local_value(tree: cKDTree, nodes: np.ndarray, values: np.ndarray, point: np.ndarray) -> float | None:
    """The interpolant at ``point`` from its nearest nodes, or None where they cannot decide it
    (``_scattered_interpolant``)."""
    distances, near = tree.query(point, k=min(LOCAL_NODES, len(nodes)))
    if distances[0] == 0.0:
        return float(values[near[0]])
    try:
        local = Delaunay(nodes[near])
    except QhullError:
        return None
    simplex = int(local.find_simplex(point))
    if simplex < 0:
        return None
    corners = near[local.simplices[simplex]]
    centre = _circumcentre(nodes[corners])
    radius = float(np.linalg.norm(nodes[corners[0]] - centre))
    if len(tree.query_ball_point(centre, radius * (1.0 + 1e-9))) > len(corners):
        return None
    transform = local.transform[simplex]
    weights = transform[:-1] @ (point - transform[-1])
    return float(np.dot(np.append(weights, 1.0 - weights.sum()), values[corners]))


def _circumcentre(corners: np.ndarray) -> np.ndarray:
    """The centre of the sphere through a simplex's d + 1 corners (d = 2, 3)."""
    edges = corners[1:] - corners[0]
    return corners[0] + np.linalg.solve(2.0 * edges, np.sum(edges * edges, axis=1))


def probe(problem: Problem, solution: Solution, points: list[tuple[float, ...]]) -> list[Probe]:
    """T (and the exact T where the case has one) at each point, at t_end."""
    for p in points:
        check_inside(problem, p)
    pts = np.array(points, dtype=float).reshape(len(points), problem.dim)
    left = solution.interpolant or _node_interpolant(solution, solution.values)
    T = np.asarray(left(pts), dtype=float).reshape(-1)
    jump = solution.interface is not None and not np.array_equal(solution.interface.T_right, solution.values)
    if jump and solution.interpolant is None:  # FEM/FVM interpolants already read each side's values
        right = _node_interpolant(solution, np.asarray(solution.interface.T_right))
        beyond = pts[:, 0] > problem.interface.x
        if np.any(beyond):
            T[beyond] = np.asarray(right(pts[beyond]), dtype=float).reshape(-1)
    exact = None
    if problem.exact is not None:
        y = pts[:, 1] if problem.dim >= 2 else np.zeros(len(pts))
        z = {"z": pts[:, 2]} if problem.dim == 3 else {}
        exact = np.asarray(problem.exact(pts[:, 0], y, solution.t, **z), dtype=float).reshape(-1)
    return [Probe(float(p[0]), float(p[1]) if problem.dim >= 2 else None, float(T[i]),
                  None if exact is None else float(exact[i]), float(p[2]) if problem.dim == 3 else None)
            for i, p in enumerate(pts)]


def target_records(problem: Problem, solution: Solution) -> list[dict]:
    """The case's published targets against the solution's probe values at t_end: per target
    x, (y,) t, T_target, tol or rel_tol, source, the measured T, its error and whether it is within."""
    out = []
    for target in problem.targets:
        point = (target.x,) if target.y is None else (target.x, target.y)
        measured = probe(problem, solution, [point])[0].T
        error = measured - target.T
        out.append({"x": target.x, **({"y": target.y} if target.y is not None else {}), "t": target.t,
                    "T_target": target.T, "tol": target.tol, "rel_tol": target.rel_tol, "source": target.source,
                    "T": measured, "error": error, "within": bool(abs(error) <= target.allowed)})
    return out
