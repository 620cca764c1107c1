"""Mirror (ghost) particles for the ``sph-ghost`` baseline.

Every lattice point outside the box within the kernel support of a particle gets a ghost whose
value is reflected across the first violated wall (x walls first, then y, then z in 3D), so a
ghost beyond an edge is reflected twice and one beyond a 3D corner three times. With p' the
mirror point, d the distance of the ghost to the wall and f the foot of the perpendicular on the
wall (sign conventions of ``core.problem``):
  * Dirichlet: T(p) = 2 g(f) - T(p')                     (odd reflection about g)
  * Neumann:   T(p) = T(p') + 2 d q(f) / k               (T(-s) = T(s) - 2 s dT/ds, dT/ds = -q/k)
  * Robin:     T(p) = T(p') - 2 d h (T(f) - T_inf(f)) / k

``GhostValues`` gives these as affine relations (linear problems). ``MirrorClosures`` is their
nonlinear form (``solver.nonlinear``): a ghost's value is set so that the wall flux of the
ghost-mirror difference, k(T_w) (T(p') - T(p)) / (2 d), equals the wall's condition at the foot's
value T_w of the wall particle at the foot f (beyond an edge or a corner, where f is itself
outside the box, the wall particle nearest f: the edge or corner particle). The linear relation
reads the ghost at f there; as a wall temperature that ghost is an extrapolation, which at a
radiating face falls through 0 K or makes the explicit operator unstable on ordinary problems
(a 3D cube at 700 K radiating to 300 K, a 2D plate heated by 3000 K surroundings), at a cost in
order at the corners (docs/method.md)::

    T(p) = T(p') + 2 d q_in(T_w) / k(T_w),
    q_in = q (Neumann),  -(h (T_w - T_inf) + e sigma (T_w^4 - T_inf^4)) (Robin, radiation)

(the Robin line above for e = 0 and a constant k). T_w is the foot's own value, not the ghost's,
so the relation is explicit: there is no root to find (a Newton iteration would end in one step).
A radiating face needs T_w > 0 (a ProblemError naming the face otherwise).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.lattice import Lattice
from ..core.problem import SIGMA, Dirichlet, FieldAtPoints, Neumann, Problem, ProblemError, Robin, robin_flux_in
from .affine import Affine
from .nonlinear_walls import DirichletParticles, dirichlet_counts, wall_nodes

FACES = (("left", "right"), ("bottom", "top"), ("front", "back"))
"""The (low, high) faces of each axis, in the order ghosts are reflected."""


def ghost_points(lattice: Lattice, radius: float) -> np.ndarray:
    """Lattice-aligned points outside the box within ``radius`` of it, shape (m, d)."""
    margin = int(math.ceil(radius / lattice.dx))
    axes = [np.arange(-margin, m + margin) * lattice.dx for m in lattice.shape]
    grids = np.meshgrid(*axes[::-1], indexing="ij")  # x fastest, as the lattice's flat order
    pts = np.column_stack([g.ravel() for g in grids[::-1]])
    tol = 1e-9 * lattice.dx
    outside = np.zeros(len(pts), dtype=bool)
    gap = np.zeros(len(pts))
    for axis, L in enumerate(lattice.extent):
        below = np.maximum(0.0, -pts[:, axis])
        above = np.maximum(0.0, pts[:, axis] - L)
        outside |= (below > tol) | (above > tol)
        gap += (below + above) ** 2
    keep = outside & (np.sqrt(gap) < radius - tol)
    return pts[keep]


class GhostValues:
    """Affine value of any lattice-aligned point, real (a node) or ghost (reflected)."""

    def __init__(self, problem: Problem, lattice: Lattice):
        self.problem = problem
        self.lattice = lattice

    def _node_or_reflect(self, p: np.ndarray) -> Affine:
        lat = self.lattice
        ij = np.rint(p / lat.dx).astype(int)
        if all(0 <= ij[a] < lat.shape[a] for a in range(lat.dim)):
            return Affine.node(lat.index(*ij))
        return self.value(p)

    def value(self, p: np.ndarray) -> Affine:
        lat, prob = self.lattice, self.problem
        edge, mirror, foot, d = reflection(lat, p)
        fx, fy = foot[0], (foot[1] if lat.dim >= 2 else 0.0)
        fz = foot[2] if lat.dim == 3 else None
        cond, k = prob.boundaries[edge], prob.material.k
        inner = self._node_or_reflect(mirror)
        if isinstance(cond, Dirichlet):
            return Affine.datum(cond.value, fx, fy, 2.0, fz) - inner
        if isinstance(cond, Neumann):
            return inner + Affine.datum(cond.flux_in, fx, fy, 2.0 * d / k, fz)
        if isinstance(cond, Robin):
            c = 2.0 * d * float(cond.h(fx, fy, prob.t_start, fz)) / k
            return inner - c * self._node_or_reflect(foot) + Affine.datum(cond.T_inf, fx, fy, c, fz)
        raise TypeError(f"unknown condition {cond!r}")


def reflection(lattice: Lattice, p: np.ndarray) -> tuple[str, np.ndarray, np.ndarray, float]:
    """(face, mirror point p', foot f, distance d) of the ghost ``p``, reflected across its first
    violated wall (module doc); ValueError for a point inside the box."""
    tol = 1e-9 * lattice.dx
    for axis, (low, high) in enumerate(FACES[: lattice.dim]):
        L = lattice.extent[axis]
        if p[axis] < -tol:
            edge, wall = low, 0.0
        elif p[axis] > L + tol:
            edge, wall = high, L
        else:
            continue
        mirror = p.copy()
        mirror[axis] = 2.0 * wall - p[axis]
        foot = p.copy()
        foot[axis] = wall
        return edge, mirror, foot, abs(p[axis] - wall)
    raise ValueError(f"point {p} is inside the domain, not a ghost")


@dataclass(frozen=True, eq=False)
class MirrorGroup:
    """The ghosts of one face reflected ``level``-th (1: across a face; 2, 3: beyond an edge or a
    corner, whose mirror is a ghost of the level before): point indices of the ``ghosts``, their
    ``mirror`` points and ``foot`` wall particles (module doc), distances ``d`` to the wall (m), and
    the face's data at the feet (g, q or T_inf) with h and the emissivity (Robin)."""

    level: int
    face: str
    kind: str  # "dirichlet", "neumann" or "robin"
    ghosts: np.ndarray
    mirror: np.ndarray
    foot: np.ndarray
    d: np.ndarray
    data: FieldAtPoints
    h: np.ndarray
    emissivity: float


class MirrorClosures:
    """The nonlinear wall relations of ``sph-ghost`` (module doc; the interface of
    ``solver.nonlinear_walls``): the Dirichlet particles held, every ghost set from its mirror and
    foot, level by level."""

    max_iterations = 0  # explicit relations: no wall Newton

    def __init__(self, problem: Problem, lattice: Lattice, ghosts: np.ndarray):
        self.problem = problem
        N = lattice.size
        on = wall_nodes(problem, lattice)
        self.dirichlet = DirichletParticles(problem, lattice, on, dirichlet_counts(problem, lattice, on))
        tol = 1e-9 * lattice.dx
        ij = np.rint(ghosts / lattice.dx).astype(np.int64)
        number = {tuple(g): N + m for m, g in enumerate(ij.tolist())}

        def index(point: np.ndarray) -> int:
            at = np.rint(point / lattice.dx).astype(np.int64)
            if all(0 <= at[a] < lattice.shape[a] for a in range(lattice.dim)):
                return lattice.index(*at)
            return number[tuple(at.tolist())]

        outside = ((ghosts < -tol) | (ghosts > np.array(lattice.extent) + tol)).sum(axis=1)
        rows: dict[tuple[int, str], list] = {}
        for m, p in enumerate(ghosts):
            face, mirror, foot, d = reflection(lattice, p)
            wall = index(np.clip(foot, 0.0, lattice.extent))  # the wall particle nearest the foot
            rows.setdefault((int(outside[m]), face), []).append((N + m, index(mirror), wall, d, foot))
        self.groups: list[MirrorGroup] = []
        for (level, face), entries in sorted(rows.items(), key=lambda item: item[0][0]):
            g, mirror, foot, d, feet = (np.array(column) for column in zip(*entries))
            cond = problem.boundaries[face]
            kind = ("dirichlet" if isinstance(cond, Dirichlet) else "neumann" if isinstance(cond, Neumann)
                    else "robin")
            datum = {"dirichlet": getattr(cond, "value", None), "neumann": getattr(cond, "flux_in", None),
                     "robin": getattr(cond, "T_inf", None)}[kind]
            robin = kind == "robin"
            self.groups.append(MirrorGroup(
                level, face, kind, g, mirror, foot, d.astype(float), FieldAtPoints(datum, feet),
                cond.h.at(feet, problem.t_start) if robin else np.zeros(len(g)), cond.emissivity if robin else 0.0))
        self.algebraic = np.concatenate([self.dirichlet.nodes, N + np.arange(len(ghosts))]).astype(np.int64)
        # a radiating ghost's weight on its wall particle, -2 d (h + 4 e sigma T_w^3) / k, grows
        # with T_w: the explicit step is bounded at the span's top too (solver.nonlinear)
        self.stiffening = any(group.emissivity > 0 for group in self.groups)

    def fill(self, T: np.ndarray, t: float, sensitivities: bool = False):
        """Set the Dirichlet particles and the ghosts of the full field ``T`` (particles, then
        ghosts) at time t; with ``sensitivities`` return the triplets (ghost, point it reads,
        derivative) of the relations (``solver.nonlinear_walls``)."""
        self.dirichlet.fill(T, t)
        material = self.problem.material
        rows, cols, vals = [], [], []
        for g in self.groups:
            datum = g.data(t)
            if g.kind == "dirichlet":
                T[g.ghosts] = 2.0 * datum - T[g.mirror]
                parts = ((g.mirror, -1.0),)
            else:
                T_w = T[g.foot]
                e_sigma = g.emissivity * SIGMA
                if e_sigma > 0 and not np.all(T_w > 0):
                    entry = int(np.argmin(T_w > 0))
                    raise ProblemError(f"boundary {g.face} radiates, but its wall temperature fell to "
                                       f"{T_w[entry]:.6g} K at t = {t:g} s: radiation needs absolute "
                                       f"temperatures (K) above 0")
                if g.kind == "neumann":
                    q, dq = datum, 0.0
                else:
                    q, dq = robin_flux_in(g.h, datum, g.emissivity, T_w)
                k = material.k_of(T_w)
                T[g.ghosts] = T[g.mirror] + 2.0 * g.d * q / k
                dk = material.dk_dT(T_w)
                parts = ((g.mirror, 1.0), (g.foot, 2.0 * g.d * (dq * k - q * dk) / k ** 2))
            if sensitivities:
                for col, val in parts:
                    rows.append(g.ghosts)
                    cols.append(col)
                    vals.append(np.broadcast_to(val, g.ghosts.shape))
        if sensitivities:
            return (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)) if rows else None
        return None
