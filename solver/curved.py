"""The particle methods on a curved or polygonal domain: the lattice clipped to the domain
(``core.cut_lattice``) and a wall treatment per variant (docs/method.md, "Curved walls").

``sph-fdm`` keeps the paper's idea: SPH (Morris) away from the wall, finite differences in the
band, and Neumann and Robin conditions turned into Dirichlet ones by the quadratic of Eq. 7-8
taken along the wall normal.

* Band rows (particles closer to the wall than 2h + DROP dx, so that every interior support holds
  particles only): the Shortley-Weller 5-point stencil. Along each axis the two arms reach the
  lattice neighbours, or, where a neighbour is not a particle, a *stencil point*: the wall
  crossing of that axis (arm theta dx, DROP < theta <= 1) when the neighbour lies outside, or the
  dropped neighbour node itself (arm dx, within DROP dx of the wall) when it lies inside. With
  arms a, b: T_xx = 2/(a + b) [(T_b - T_0)/b - (T_0 - T_a)/a].
* Stencil points are algebraic: with f the nearest wall point (the point itself for a crossing),
  n the outward normal there and delta = |p - f|, the quadratic T(s) along the inward normal
  through T(0) = T_w, T(d) = T1 and T(2d) = T2 (d = ``PROBE`` dx) gives
  T_p = T(delta) = L0(delta) T_w + L1(delta) T1 + L2(delta) T2 (Lagrange weights; T_p = T_w on
  the wall). T_w is the condition's value (Dirichlet) or Eq. 7-8 along the normal (Neumann:
  T_w = (4 T1 - T2 + 2 d q / k) / 3; Robin: T_w = (k (4 T1 - T2) + 2 d h T_inf) / (3 k + 2 d h)),
  and T1, T2 at f - d n and f - 2d n come from the least-squares quadratic through the nearest
  particles (``solver.interpolation``), exact on quadratics, so that the closure keeps its
  second order off the lattice lines.

The SPH baselines take wall particles on the boundary instead (the domain's boundary polylines
at spacing dx, ``Domain.rings``), valued by their closures (``sph``: two-point, ``cspm``: Eq. 7-8)
along the normal with the same interpolated T1, T2, and the variant's Morris operator over the
particles and the wall particles: the kernel is truncated at the wall as on the box. The mirror
particles of ``sph-ghost`` need a straight wall; the variant says so (``domain_reason``).
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..core.band import SUPPORT
from ..core.cut_lattice import DROP, CutLattice
from ..core.problem import Dirichlet, Problem, ProblemError, initial_values, lattice_spacing
from ..core.schemes import scheme_for
from ..core.solution import Solution
from . import disorder, linear_rule, stepping
from .affine import Affine, reduce_system
from .boundary import ClosureOrder, closure
from .interpolation import quadratic_weights
from .operators import morris_rows
from .options import DISCRETISATION, ParticleOptions
from .sph import particle_source
from .variants import ParticleVariant
from .steady import steady_state

PROBE = 1.0
"""The closure's probe spacing d along the normal, in dx (T1 at d, T2 at 2d, as on the box)."""


@dataclass(frozen=True, eq=False)
class WallPoints:
    """Points whose values the wall gives: ``points`` (m, 2), their nearest wall points ``feet``,
    the outward unit ``normals`` there, the wall segment index ``segments`` and the distance
    ``depth`` = |point - foot| (0 on the wall), all in m."""

    points: np.ndarray
    feet: np.ndarray
    normals: np.ndarray
    segments: np.ndarray
    depth: np.ndarray

    @classmethod
    def on_wall(cls, cut: CutLattice, points: np.ndarray, segments: np.ndarray) -> "WallPoints":
        normals = cut.domain.normal(points, segments)
        return cls(points, points, normals, segments, np.zeros(len(points)))

    @classmethod
    def near_wall(cls, cut: CutLattice, points: np.ndarray) -> "WallPoints":
        segments, feet = cut.domain.nearest(points)
        return cls(points, feet, cut.domain.normal(feet, segments), segments, np.hypot(*(points - feet).T))

    def __len__(self) -> int:
        return len(self.points)

    @staticmethod
    def join(parts: list["WallPoints"]) -> "WallPoints":
        return WallPoints(*(np.concatenate([getattr(p, f.name) for p in parts])
                            for f in dataclasses.fields(WallPoints)))


@dataclass(frozen=True, eq=False)
class Arms:
    """The Shortley-Weller arms of every particle: ``cols[a, s]`` the column (a particle, or
    ``size + k`` for stencil point k) and ``lengths[a, s]`` (m) along axis a, side s (0: -, 1: +)."""

    cols: np.ndarray
    lengths: np.ndarray
    points: WallPoints


def shortley_weller_arms(cut: CutLattice) -> Arms:
    """The arms of every particle and the stencil points they end on (module doc)."""
    n, dx, domain = cut.size, cut.dx, cut.domain
    cols = np.empty((2, 2, n), dtype=np.int64)
    lengths = np.full((2, 2, n), dx)
    crossings, dropped_keys, dropped_where = [], [], []
    for axis in (0, 1):
        for side, sign in enumerate((-1, 1)):
            nb = cut.neighbour(axis, sign)
            cols[axis, side] = nb
            miss = np.flatnonzero(nb < 0)
            step = np.zeros(2)
            step[axis] = sign
            beyond = cut.nodes[miss] + step * dx
            inner = domain.signed_distance(beyond) < 0
            dist, seg = domain.ray_exit(cut.nodes[miss[~inner]], np.broadcast_to(step, (int((~inner).sum()), 2)))
            lengths[axis, side, miss[~inner]] = dist
            crossings.append((axis, side, miss[~inner], cut.nodes[miss[~inner]] + dist[:, None] * step, seg))
            grid = cut.grid[miss[inner]].copy()
            grid[:, axis] += sign
            dropped_keys.append(grid[:, 0] + cut.shape[0] * grid[:, 1])
            dropped_where.append((axis, side, miss[inner]))
    keys = np.concatenate(dropped_keys)
    unique, which = np.unique(keys, return_inverse=True)
    origin = np.array(cut.origin)
    grid_xy = np.column_stack([unique % cut.shape[0], unique // cut.shape[0]])
    parts = [WallPoints.near_wall(cut, origin + grid_xy * dx)]
    offset = n + len(unique)
    start = 0
    for axis, side, rows in dropped_where:
        cols[axis, side, rows] = n + which[start:start + len(rows)]
        start += len(rows)
    for axis, side, rows, points, seg in crossings:
        cols[axis, side, rows] = offset + np.arange(len(rows))
        offset += len(rows)
        parts.append(WallPoints.on_wall(cut, points, seg))
    if np.any(lengths <= 0) or not np.all(np.isfinite(lengths)):
        raise ProblemError("a wall crossing was not found for a particle beside the wall (degenerate domain)")
    return Arms(cols, lengths, WallPoints.join(parts))


def shortley_weller_rows(arms: Arms, rows: np.ndarray, alpha: float):
    """alpha * Laplacian triplets of the Shortley-Weller stencils of the particles ``rows``."""
    r_parts, c_parts, v_parts = [], [], []
    diag = np.zeros(len(rows))
    for axis in (0, 1):
        a, b = arms.lengths[axis, 0, rows], arms.lengths[axis, 1, rows]
        for side, coef in ((0, 2.0 / (a * (a + b))), (1, 2.0 / (b * (a + b)))):
            r_parts.append(rows)
            c_parts.append(arms.cols[axis, side, rows])
            v_parts.append(alpha * coef)
        diag -= 2.0 / (a * b)
    r_parts.append(rows)
    c_parts.append(rows)
    v_parts.append(alpha * diag)
    return np.concatenate(r_parts), np.concatenate(c_parts), np.concatenate(v_parts)


def _probe_values(positions: np.ndarray, targets: np.ndarray, dx: float) -> list[Affine]:
    idx, w = quadratic_weights(positions, targets, dx)
    return [Affine(dict(zip(i.tolist(), c.tolist()))) for i, c in zip(idx, w)]


def wall_relations(problem: Problem, positions: np.ndarray, wall: WallPoints, dx: float, first: int,
                   order: ClosureOrder) -> dict[int, Affine]:
    """The affine relation of each wall point (index ``first + k``): the normal quadratic of the
    module doc evaluated at its depth, the wall value by the closure of ``order``."""
    d = PROBE * dx
    k = problem.material.k
    names = problem.domain.names
    needs = np.array([wall.depth[j] > 0 or not isinstance(problem.boundaries[names[s]], Dirichlet)
                      for j, s in enumerate(wall.segments)], dtype=bool)
    probe = np.flatnonzero(needs)
    T1 = _probe_values(positions, wall.feet[probe] - d * wall.normals[probe], dx)
    T2 = _probe_values(positions, wall.feet[probe] - 2 * d * wall.normals[probe], dx)
    probes = {int(j): (t1, t2) for j, t1, t2 in zip(probe, T1, T2)}
    relations = {}
    for j in range(len(wall)):
        cond = problem.boundaries[names[wall.segments[j]]]
        fx, fy = float(wall.feet[j, 0]), float(wall.feet[j, 1])
        t1, t2 = probes.get(j, (Affine(), Affine()))
        value = closure(cond, k, d, fx, fy, t1, t2, order, problem.t_start)
        s = float(wall.depth[j]) / d
        if s > 0:
            value = (0.5 * (s - 1) * (s - 2)) * value + (s * (2 - s)) * t1 + (0.5 * s * (s - 1)) * t2
        relations[first + j] = value
    return relations


def _check_width(cut: CutLattice) -> None:
    """The narrowest part of the domain must hold a closure's probes (at d and 2d along the
    normal) with a spacing to spare before the opposite wall."""
    need = 2 * PROBE + 2
    width = cut.domain.min_width() / cut.dx
    if width < need:
        raise ProblemError(f"n too small for the domain: its narrowest part is {width:.3g} dx, but the wall closures "
                           f"need at least {need:.3g} dx (probes at {PROBE:g} and {2 * PROBE:g} dx along the normal)")


def _positions(cut: CutLattice, options: ParticleOptions, fixed_reach: float) -> np.ndarray:
    """The particles' positions: the lattice, jittered beyond ``fixed_reach`` of the wall."""
    jitter, seed = disorder.check_jitter(options.jitter, options.seed)
    if jitter == 0.0:
        return cut.nodes
    move = disorder.offsets(cut, jitter, seed)
    move[cut.wall_distance() < fixed_reach] = 0.0
    return cut.nodes + move


def assemble_curved(problem: Problem, cut: CutLattice, variant: ParticleVariant, options: ParticleOptions):
    """(reduced system, particle positions) of ``variant`` on the clipped lattice (module doc)."""
    dx, h, n = cut.dx, options.kappa * cut.dx, cut.size
    alpha = problem.material.alpha
    probe_reach = 2 * PROBE * dx + 2.5 * dx
    distance = cut.wall_distance()
    if variant.band_fdm:
        band_reach = SUPPORT * h + DROP * dx
        positions = _positions(cut, options, max(band_reach + dx, probe_reach))
        arms = shortley_weller_arms(cut)
        wall = arms.points
        band = np.flatnonzero(distance < band_reach)
        interior = np.flatnonzero(distance >= band_reach)
        parts = [shortley_weller_rows(arms, band, alpha)]
        points = positions
    else:
        positions = _positions(cut, options, max(SUPPORT * h, probe_reach))
        rings = problem.domain.rings(dx)
        wall = WallPoints.on_wall(cut, np.vstack([r.points for r in rings]), np.concatenate([r.segments for r in rings]))
        points = np.vstack([positions, wall.points])
        if options.laplacian == "eq5":
            band, interior = np.arange(n), np.arange(0)
        else:
            band, interior = np.flatnonzero(distance < SUPPORT * h), np.flatnonzero(distance >= SUPPORT * h)
        parts = [morris_rows(points, band, h, cut.volume, np.full(len(points), alpha), options.normalize,
                             variant.corrected)]
    if len(interior):
        parts.append(morris_rows(points, interior, h, cut.volume, np.full(len(points), alpha), options.normalize,
                                 variant.corrected, laplacian=options.laplacian))
    relations = wall_relations(problem, positions, wall, dx, n, variant.closure)
    rows, cols, vals = (np.concatenate(p) for p in zip(*parts))
    L = sp.csr_matrix((vals, (rows, cols)), shape=(n, n + len(wall)))
    free = np.arange(n)
    source = particle_source(problem, positions, np.full(n, problem.material.rho_c))
    return reduce_system(n + len(wall), free, relations, L, source), positions, wall


def solve_curved(problem: Problem, n: int, variant: ParticleVariant, options: ParticleOptions) -> Solution:
    """Solve ``problem`` (a non-box domain) with the particle ``variant`` (module doc)."""
    start = time.perf_counter()
    cut = CutLattice.for_domain(problem.domain, lattice_spacing(problem, n))
    _check_width(cut)
    system, positions, _ = assemble_curved(problem, cut, variant, options)
    T0 = initial_values(problem, positions)
    if problem.steady:
        T = steady_state(system, T0, problem.t_start, dim=problem.dim)
        dt, steps, factor = None, 0, None
    else:
        scheme = scheme_for(options.scheme, DISCRETISATION)
        step = scheme.step(DISCRETISATION, options.dt_factor, span=problem.t_end - problem.t_start, dx=cut.dx,
                           length=max(problem.extent), alpha_max=problem.material.alpha,
                           stable=lambda: stepping.stable_dt(system.A))
        T = stepping.integrate(system.A, system.forcing, system.forcing_time_dependent, T0,
                               problem.t_start, step.dt, step.steps, scheme,
                               solver=linear_rule.STEP.pick(problem.dim, system.A.shape[0]))
        dt, steps, factor = step.dt, step.steps, step.factor
    values = system.full_field(T, problem.t_end, cut.size)
    return Solution(method=variant.name, case=problem.name, n=n, nodes=positions, values=values,
                    t=problem.t_end, dx=cut.dx, dt=dt, steps=steps, dofs=cut.size,
                    wall_s=time.perf_counter() - start, options=dataclasses.replace(options, dt_factor=factor),
                    band=cut.band(options.kappa), volumes=cut.volumes)
