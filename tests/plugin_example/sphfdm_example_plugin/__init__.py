"""An example sphfdm plugin: a plain explicit finite-difference method and one case.

``fdm-explicit`` solves the heat equation on the particle lattice with the second-order 3-point
(1D) / 5-point (2D) Laplacian and forward Euler at ``cfl`` times the stability limit
dx^2 / (2 d alpha); it supports one material with Dirichlet edges only and says so through
``Method.check``. ``plugin-slab-1d`` is the unit slab with T = 0 walls and T0 = sin(2 pi x)
(exact e^{-4 pi^2 t} sin(2 pi x)), evidence for claim C2.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from sphfdm import Case, Dirichlet, Field, Material, Method, Problem, ProblemError, Solution, option
from sphfdm.core.band import band_mask
from sphfdm.core.lattice import Lattice


@dataclass(frozen=True)
class FdmOptions:
    cfl: float = option(0.9, "fdm-explicit: fraction of the explicit stability limit dx^2/(2 d alpha)")


def _supports(problem: Problem) -> str | None:
    if problem.interface is not None:
        return "one material only"
    if any(problem.boundaries[e].kind != "dirichlet" for e in problem.edges):
        return "Dirichlet edges only"
    return None


def _solve(problem: Problem, n: int, o: FdmOptions) -> Solution:
    if not 0.0 < o.cfl <= 1.0:
        raise ProblemError(f"fdm-explicit: cfl must be in (0, 1], got {o.cfl}")
    start = time.perf_counter()
    lattice = Lattice.for_problem(problem, n)
    dx, d = lattice.dx, lattice.dim
    x = lattice.nodes[:, 0]
    y = lattice.nodes[:, 1] if d == 2 else np.zeros(lattice.size)
    T = problem.initial(x, y, problem.t_start).reshape(lattice.shape[::-1])
    alpha = problem.material.alpha
    span = problem.t_end - problem.t_start
    steps = max(1, math.ceil(span / (o.cfl * dx * dx / (2 * d * alpha))))
    dt = span / steps
    edges = {e: lattice.edge_nodes(e) for e in problem.edges}
    for k in range(1, steps + 1):
        lap = np.zeros_like(T)
        for axis in range(T.ndim):
            lap[(slice(None),) * axis + (slice(1, -1),)] += np.diff(T, 2, axis=axis) / dx ** 2
        T = T + dt * alpha * lap
        flat = T.reshape(-1)
        for edge, nodes in edges.items():
            flat[nodes] = problem.boundaries[edge].value(x[nodes], y[nodes], problem.t_start + k * dt)
        T = flat.reshape(T.shape)
    return Solution(method="fdm-explicit", case=problem.name, n=n, nodes=lattice.nodes, values=T.reshape(-1),
                    t=problem.t_end, dx=dx, dt=dt, steps=steps, dofs=lattice.size,
                    wall_s=time.perf_counter() - start, options={"cfl": o.cfl},
                    band=band_mask(lattice.nodes, lattice.extent, dx), volumes=lattice.volumes)


FDM_EXPLICIT = Method("fdm-explicit", "example plugin: plain explicit 3/5-point FDM (Dirichlet edges only)",
                      FdmOptions, fixed=_solve, check=_supports, kind="particle",
                      style={"color": "#882255", "marker": "<", "linestyle": "-"})


def _slab() -> Problem:
    def exact(x, y, t):
        return np.exp(-4 * math.pi ** 2 * t) * np.sin(2 * math.pi * np.asarray(x))

    zero = Dirichlet(Field.constant(0.0))
    return Problem(name="plugin-slab-1d", extent=(1.0,), material=Material(1.0, 1.0),
                   boundaries={"left": zero, "right": zero},
                   initial=Field.function(lambda x, y, t: exact(x, y, 0.0), "sin(2 pi x)", time_dependent=False),
                   t_end=0.02, exact=exact, description="unit slab, T = 0 walls, T0 = sin(2 pi x)")


SLAB = Case("plugin-slab-1d", _slab, claims=("C2",), purpose="an example plugin case with an exact solution")
