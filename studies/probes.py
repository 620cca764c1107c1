"""Point values of a solution: T at any point of the domain from each method's own interpolant.

* FEM: the finite-element field (basis functions evaluated at the point);
* FVM: the second-order reconstruction of ``references.fvm`` (cell values extended to the walls);
* particle methods and ``exact`` (no interpolant of their own): piecewise-linear interpolation of
  the node values (``np.interp`` in 1D; in 2D bilinear on the lattice, or linear on a Delaunay
  triangulation of the nodes when they are not a tensor lattice). Linear interpolation is
  second-order accurate, the order of the methods it serves. At an interface with a temperature
  jump (contact conductance) each side is interpolated from its own values, so a probe right of
  x = a reads the right limit T^+, a probe on x = a the left value (as ``Problem.exact``).

A probe outside the domain is a ProblemError.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import LinearNDInterpolator, RegularGridInterpolator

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
    interp = LinearNDInterpolator(nodes, values)
    return lambda pts: interp(pts)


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
