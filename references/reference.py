"""Fine FEM P2 reference solutions for cases without an exact solution, with their error estimate.

``reference_solution(problem, finest_sph_error)`` solves the problem with ``fem-p2`` (its default
scheme and dt rule: Richardson-extrapolated CN at dt ∝ dx^{3/4}, so space and time errors both
scale like dx^3, ``references.fem``) on levels
n_0, 2 n_0 - 1, 4 n_0 - 3, ... (dx halving) until the Richardson estimate of the finer level's
error,

    E = max_i |T_fine(x_i) - T_coarse(x_i)| / (2^p - 1),   p = 3,

over the common point set x_i = the 4 Gauss points per axis of every fine element, is at most
``finest_sph_error / safety`` (safety 50). E estimates the L∞ error (K) of the fine field at
generic points. The nodes are not used: P2/Q2 values are superconvergent at vertices and
midpoints, and the coarse field's quarter-point error there inflates E by 10-400x (measured);
at the Gauss points E / (true error) = 1.24-1.28 on every builtin case with an exact solution.
The error at the nodes (where an SPH lattice usually samples it) is smaller still. Levels start at
n_0 = 21 (1D) / 17 (2D) and stop at the cap n = 1281 (1D, 2561 dofs) / 129 (2D, 66049 dofs):
reaching the cap without the target raises ``ReferenceAccuracyError``, or with ``best_effort``
returns the finest level reached with its estimate (whoever uses it must check the estimate).

Every level solution is cached on disk as ``<key>.npz`` (dof values) + ``<key>.json`` (metadata,
written last, so its presence marks a complete entry), key = SHA-256 of ``problem.describe()``
and the settings that determine the solution (method, scheme, dt factor, n, cache version).
Directory: ``$SPHFDM_CACHE``, default ``~/.cache/sphfdm/references``. Files are written to a
temporary name in the same directory and moved into place with ``os.replace``.
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from skfem import Basis

from ..core.files import atomic_write
from ..core.problem import Problem, ProblemError
from ..core.schemes import default_scheme
from ..core.solution import Solution
from . import fem
from .fem_assembly import build_basis
from .options import FEM_DISCRETISATION, ReferenceOptions

ORDER = 3
"""Convergence order p of the fem-p2 error at its default dt rule, used in the Richardson estimate."""
CACHE_VERSION = 1
_DISCRETISATION = FEM_DISCRETISATION[2]
_SCHEME = default_scheme(_DISCRETISATION)


class ReferenceAccuracyError(ProblemError):
    """The requested reference accuracy was not reached below the refinement cap."""


@dataclass(frozen=True)
class ReferenceSettings:
    """How the reference is computed; ``n_start`` / ``n_max`` None = per-dimension defaults."""

    scheme: str = _SCHEME.name
    dt_factor: float = _SCHEME.rule(_DISCRETISATION).factor
    safety: float = 50.0
    n_start: int | None = None
    n_max: int | None = None

    def start(self, dim: int) -> int:
        return self.n_start if self.n_start is not None else {1: 21, 2: 17}[dim]

    def cap(self, dim: int) -> int:
        return self.n_max if self.n_max is not None else {1: 1281, 2: 129}[dim]

    @property
    def options(self) -> ReferenceOptions:
        """The fem-p2 options these settings solve with."""
        return ReferenceOptions(scheme=self.scheme, dt_factor=self.dt_factor)


def cache_dir() -> Path:
    return Path(os.environ.get("SPHFDM_CACHE", Path.home() / ".cache" / "sphfdm" / "references"))


def _identity(problem: Problem, n: int, settings: ReferenceSettings) -> dict:
    return {"problem": problem.describe(), "method": "fem-p2", "scheme": settings.scheme,
            "dt_factor": settings.dt_factor, "n": n, "version": CACHE_VERSION}


def cache_key(problem: Problem, n: int, settings: ReferenceSettings) -> str:
    """SHA-256 (hex) of the problem description and the solution-determining settings."""
    text = json.dumps(_identity(problem, n, settings), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _store(key: str, identity: dict, solution: Solution) -> None:
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write(folder / f"{key}.npz", lambda fh: np.savez(fh, values=solution.values))
    meta = {**identity, "dt": solution.dt, "steps": solution.steps, "dofs": solution.dofs,
            "wall_s": solution.wall_s}
    atomic_write(folder / f"{key}.json", lambda fh: fh.write(json.dumps(meta, indent=1).encode()))


def _load(key: str, problem: Problem, n: int) -> Solution | None:
    folder = cache_dir()
    try:
        meta = json.loads((folder / f"{key}.json").read_text())
        with np.load(folder / f"{key}.npz") as data:
            values = data["values"]
    except (OSError, ValueError, KeyError):
        return None
    basis = build_basis(problem, n, 2)
    if values.shape != (basis.N,):
        return None
    return fem.make_solution(problem, n, 2, basis, values, meta["dt"], meta["steps"],
                             meta["wall_s"], ReferenceOptions(scheme=meta["scheme"], dt_factor=meta["dt_factor"]))


def level_solution(problem: Problem, n: int, settings: ReferenceSettings) -> Solution:
    """The fem-p2 solution at level n, from the cache or solved (and then cached)."""
    key = cache_key(problem, n, settings)
    cached = _load(key, problem, n)
    if cached is not None:
        return cached
    solution = fem.solve_fem(problem, n, 2, settings.options)
    _store(key, _identity(problem, n, settings), solution)
    return solution


def gauss_points(solution: Solution) -> np.ndarray:
    """The 4 Gauss-Legendre points per axis of every element of a FEM solution's mesh, (m, d)."""
    basis = solution.interpolant.basis
    quad = Basis(basis.mesh, basis.elem, intorder=7)
    return np.asarray(quad.global_coordinates()).reshape(solution.dim, -1).T


def richardson_estimate(coarse: Solution, fine: Solution, order: float = ORDER) -> float:
    """max |T_fine - T_coarse| over the fine Gauss points, divided by 2^order - 1 (dx ratio 2)."""
    points = gauss_points(fine)
    diff = fine.interpolant(points) - coarse.interpolant(points)
    return float(np.max(np.abs(diff))) / (2.0 ** order - 1.0)


@dataclass(frozen=True, eq=False)
class ReferenceSolution:
    """A fem-p2 solution at t_end with its estimated L∞ error (K) and the coarser level used."""

    solution: Solution
    coarse_n: int
    error_estimate: float

    @property
    def n(self) -> int:
        return self.solution.n

    def interpolate(self, points: np.ndarray) -> np.ndarray:
        """T_ref at ``points`` (m, d) -> (m,)."""
        return self.solution.interpolant(points)

    def as_callable(self) -> Callable[[np.ndarray, np.ndarray, float], np.ndarray]:
        """T(x, y, t) usable as a norm reference; only t = t_end is available."""
        t_end, dim = self.solution.t, self.solution.dim

        def T(x, y, t: float) -> np.ndarray:
            if abs(t - t_end) > 1e-9 * max(1.0, abs(t_end)):
                raise ValueError(f"the FEM reference is only available at t_end = {t_end}, not t = {t}")
            x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
            points = np.column_stack([x.ravel(), y.ravel()][:dim])
            return self.interpolate(points).reshape(x.shape)

        return T


def reference_solution(problem: Problem, finest_sph_error: float,
                       settings: ReferenceSettings = ReferenceSettings(),
                       best_effort: bool = False) -> ReferenceSolution:
    """The coarsest level pair whose Richardson estimate is <= finest_sph_error / safety; at the
    cap, the finest pair if ``best_effort`` else ``ReferenceAccuracyError``."""
    if not (np.isfinite(finest_sph_error) and finest_sph_error > 0):
        raise ProblemError(f"finest_sph_error must be positive, got {finest_sph_error!r}")
    target = finest_sph_error / settings.safety
    n, cap = settings.start(problem.dim), settings.cap(problem.dim)
    coarse = level_solution(problem, n, settings)
    estimate = float("inf")
    while 2 * n - 1 <= cap:
        fine = level_solution(problem, 2 * n - 1, settings)
        estimate = richardson_estimate(coarse, fine)
        if estimate <= target:
            return ReferenceSolution(fine, n, estimate)
        coarse, n = fine, 2 * n - 1
    if best_effort and np.isfinite(estimate):
        return ReferenceSolution(coarse, (n + 1) // 2, estimate)
    raise ReferenceAccuracyError(
        f"FEM P2 reference for {problem.name!r}: estimated error {estimate:.3g} at n = {n} is above "
        f"the target {target:.3g} (= {finest_sph_error:.3g} / {settings.safety:g}) and the next "
        f"level exceeds the cap n = {cap}")
