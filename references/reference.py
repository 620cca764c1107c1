"""Fine FEM P2 reference solutions for cases without an exact solution, with their error estimate.

``reference_solution(problem, finest_sph_error)`` solves the problem with ``fem-p2`` (its default
scheme and dt rule: Richardson-extrapolated CN at dt ∝ dx^{3/4}, so space and time errors both
scale like dx^3, ``references.fem``) on levels
n_0, 2 n_0 - 1, 4 n_0 - 3, ... (dx halving) until the Richardson estimate of the finer level's
error,

    E = max_i |T_fine(x_i) - T_coarse(x_i)| / (2^p - 1),   p = 3,

over the common point set x_i = the 4 Gauss points per axis of every fine element (on the
triangles of a curved domain, the points of scikit-fem's order-7 rule; the coarse field there by
``fem._probes_triangles``, which evaluates a point just outside a coarse curved edge by its
nearest element), is at most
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
Directory: ``$SPHFDM_CACHE``, default ``~/.cache/sphfdm/references``; set but empty, or naming
something that is not a directory, it is a ``ReferenceCacheError`` (one line), never the current
directory. Files are written to a temporary name in the same directory and moved into place with
``os.replace``.

A cached entry is used only once validated whole, like a store record: its metadata is a JSON
object of at most ``MAX_META_BYTES`` whose identity (problem, method, scheme, dt factor, n, cache
version) is the one asked for and whose ``dt``, ``steps``, ``dofs`` and ``wall_s`` are numbers of
the right sign, and its values are a finite float array with one value per dof. Any other entry
(``{}``, a truncated file, a text saved as ``.npz``) is reported in one warning line and solved
again, which replaces it.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from skfem import Basis

from ..core.files import atomic_write
from ..core.inputs import read_text_file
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


CACHE_ENV = "SPHFDM_CACHE"
MAX_META_BYTES = 64 * 1024
"""The largest metadata file of a cache entry read (one is about 1 KB)."""


class ReferenceAccuracyError(ProblemError):
    """The requested reference accuracy was not reached below the refinement cap."""


class ReferenceCacheError(ProblemError):
    """The reference cache directory cannot be used (one line naming it)."""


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

    def levels(self, dim: int) -> list[int]:
        """The levels a reference may solve: n_0, 2 n_0 - 1, ... (dx halved) up to the cap."""
        out = [self.start(dim)]
        while 2 * out[-1] - 1 <= self.cap(dim):
            out.append(2 * out[-1] - 1)
        return out

    @property
    def options(self) -> ReferenceOptions:
        """The fem-p2 options these settings solve with."""
        return ReferenceOptions(scheme=self.scheme, dt_factor=self.dt_factor)


def cache_dir() -> Path:
    """The cache directory (module doc): ``$SPHFDM_CACHE``, else ~/.cache/sphfdm/references; it is
    a ReferenceCacheError if set but empty or if it names something that is not a directory."""
    text = os.environ.get(CACHE_ENV)
    if text == "":
        raise ReferenceCacheError(f"{CACHE_ENV} is set but empty: give the reference cache directory "
                                  "(or unset it for ~/.cache/sphfdm/references)")
    folder = Path(text) if text is not None else Path.home() / ".cache" / "sphfdm" / "references"
    try:
        if folder.exists() and not folder.is_dir():
            raise ReferenceCacheError(f"reference cache {folder} (${CACHE_ENV}) is not a directory")
    except OSError as err:
        raise ReferenceCacheError(f"reference cache {str(folder)[:120]}: {err.strerror or err}") from None
    return folder


def _identity(problem: Problem, n: int, settings: ReferenceSettings) -> dict:
    return {"problem": problem.describe(), "method": "fem-p2", "scheme": settings.scheme,
            "dt_factor": settings.dt_factor, "n": n, "version": CACHE_VERSION}


def cache_key(problem: Problem, n: int, settings: ReferenceSettings) -> str:
    """SHA-256 (hex) of the problem description and the solution-determining settings."""
    text = json.dumps(_identity(problem, n, settings), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _store(key: str, identity: dict, solution: Solution) -> None:
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ReferenceCacheError(f"reference cache {folder}: cannot create it: {err.strerror or err}") from None
    atomic_write(folder / f"{key}.npz", lambda fh: np.savez(fh, values=solution.values))
    meta = {**identity, "dt": solution.dt, "steps": solution.steps, "dofs": solution.dofs,
            "wall_s": solution.wall_s}
    atomic_write(folder / f"{key}.json", lambda fh: fh.write(json.dumps(meta, indent=1).encode()))


def _meta_problem(meta, identity: dict) -> str | None:
    """Why the metadata of a cache entry cannot be used (module doc), or None."""
    if not isinstance(meta, dict):
        return "the metadata is not a JSON object"
    for name, value in identity.items():
        if meta.get(name) != value or type(meta.get(name)) is not type(value):
            return f"{name}: not the {name} asked for"
    for name, low in (("dt", 0.0), ("wall_s", 0.0)):
        v = meta.get(name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < low \
                or (name == "dt" and v == 0):
            return f"{name}: {str(v)[:40]} is not a finite number {'> 0' if name == 'dt' else '>= 0'}"
    for name in ("steps", "dofs"):
        if type(meta.get(name)) is not int or meta[name] < 0:
            return f"{name}: {str(meta.get(name))[:40]} is not an integer >= 0"
    return None


def _unusable(path: Path, why: str) -> None:
    print(f"sphfdm: warning: reference cache: {path} is unusable ({why}): solved again", file=sys.stderr)


def _load(key: str, problem: Problem, n: int, identity: dict) -> Solution | None:
    """The cached level solution if its entry is complete and valid (module doc); None if there is
    none, and None with a warning if it is unusable."""
    folder = cache_dir()
    meta_path, values_path = folder / f"{key}.json", folder / f"{key}.npz"
    if not meta_path.exists():
        return None
    try:
        meta = json.loads(read_text_file(meta_path, "reference cache entry", MAX_META_BYTES))
    except (ValueError, RecursionError) as err:
        return _unusable(meta_path, " ".join(str(err).split())[:200] or type(err).__name__)
    why = _meta_problem(meta, identity)
    if why:
        return _unusable(meta_path, why)
    basis = build_basis(problem, n, 2)
    try:
        if not zipfile.is_zipfile(values_path):
            return _unusable(values_path, "not a field file: not an .npz archive")
        with np.load(values_path, allow_pickle=False) as data:
            values = data["values"]
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile, zlib.error) as err:
        return _unusable(values_path, " ".join(str(err).split())[:200] or type(err).__name__)
    if values.dtype.kind != "f" or values.shape != (basis.N,) or not np.all(np.isfinite(values)):
        return _unusable(values_path, f"values of dtype {values.dtype} and shape {values.shape}, expected "
                                      f"{basis.N} finite floats")
    return fem.make_solution(problem, n, 2, basis, values, meta["dt"], meta["steps"],
                             meta["wall_s"], ReferenceOptions(scheme=meta["scheme"], dt_factor=meta["dt_factor"]))


def level_solution(problem: Problem, n: int, settings: ReferenceSettings) -> Solution:
    """The fem-p2 solution at level n, from the cache or solved (and then cached)."""
    key, identity = cache_key(problem, n, settings), _identity(problem, n, settings)
    cached = _load(key, problem, n, identity)
    if cached is not None:
        return cached
    solution = fem.solve_fem(problem, n, 2, settings.options)
    _store(key, identity, solution)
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
    levels, cap = settings.levels(problem.dim), settings.cap(problem.dim)
    n = levels[0]
    coarse = level_solution(problem, n, settings)
    estimate = float("inf")
    for finer in levels[1:]:
        fine = level_solution(problem, finer, settings)
        estimate = richardson_estimate(coarse, fine)
        if estimate <= target:
            return ReferenceSolution(fine, n, estimate)
        coarse, n = fine, finer
    if best_effort and np.isfinite(estimate):
        return ReferenceSolution(coarse, (n + 1) // 2, estimate)
    raise ReferenceAccuracyError(
        f"FEM P2 reference for {problem.name!r}: estimated error {estimate:.3g} at n = {n} is above "
        f"the target {target:.3g} (= {finest_sph_error:.3g} / {settings.safety:g}) and the next "
        f"level exceeds the cap n = {cap}")
