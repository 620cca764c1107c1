"""The wall particles of a nonlinear problem on the box lattice: the Eq. 7-8 (or two-point)
closures solved per wall particle by Newton's method (docs/method.md, "Wall particles: the
nonlinear Eq. 7-8 closure"; the equations are in the module doc of ``solver.nonlinear``).

A variant's nonlinear wall relations (these, or the mirror ghosts of ``solver.ghosts``) offer
``algebraic`` (the points whose values they set), ``fill(T, t, sensitivities)`` (set them in the
full field, and return the triplets (point, point it reads, derivative) of their linearisation),
``max_iterations`` (the most wall Newton iterations taken) and ``stiffening`` (whether the
explicit step must also be bounded at the hottest field, ``solver.nonlinear``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..core.lattice import INWARD, Lattice
from ..core.problem import Dirichlet, FieldAtPoints, Problem, ProblemError, Robin, robin_flux_in

CLOSURE_RTOL = 1e-12
"""Wall Newton: stop when |dT0|_inf <= CLOSURE_RTOL max|T0| over a face's particles (~5000
rounding units of T0; the closure's own rounding is about eps |T0|)."""
CLOSURE_MAX = 50
"""Wall Newton iterations before the closure is a ProblemError (measured: 2-9 from the last value)."""
STENCILS = {"quadratic": (-1.5, 2.0, -0.5), "two-point": (-1.0, 1.0, 0.0)}
"""(a0, a1, a2) of dT/ds(0) = (a0 T0 + a1 T1 + a2 T2) / dx for each closure order."""


class NonlinearWalls(Protocol):
    """The nonlinear wall relations of a variant (module doc)."""

    algebraic: np.ndarray
    max_iterations: int
    stiffening: bool

    def fill(self, T: np.ndarray, t: float, sensitivities: bool = False): ...


def wall_nodes(problem: Problem, lattice: Lattice) -> dict[str, np.ndarray]:
    """The lattice particles on each face of the box, by face name."""
    return {face: lattice.edge_nodes(face) for face in problem.edges}


def dirichlet_counts(problem: Problem, lattice: Lattice, on: dict[str, np.ndarray]) -> np.ndarray:
    """How many Dirichlet faces each particle lies on (0 for most)."""
    dirichlet = np.zeros(lattice.size, dtype=np.int64)
    for face, nodes in on.items():
        if isinstance(problem.boundaries[face], Dirichlet):
            dirichlet[nodes] += 1
    return dirichlet


class DirichletParticles:
    """The particles on a Dirichlet face take its data; Dirichlet wins at an edge or corner, with
    the mean of the Dirichlet values where several meet (the corner rule of ``solver.boundary``)."""

    def __init__(self, problem: Problem, lattice: Lattice, on: dict[str, np.ndarray], dirichlet: np.ndarray):
        self.faces = []  # (nodes, weights, data) per Dirichlet face
        for face, nodes in on.items():
            cond = problem.boundaries[face]
            if isinstance(cond, Dirichlet):
                self.faces.append((nodes, 1.0 / dirichlet[nodes], FieldAtPoints(cond.value, lattice.nodes[nodes])))
        self.nodes = np.flatnonzero(dirichlet > 0)

    def fill(self, T: np.ndarray, t: float) -> None:
        """Set the Dirichlet particles of the full field ``T`` at time t."""
        for nodes, weights, data in self.faces:
            T[nodes] = 0.0
        for nodes, weights, data in self.faces:
            T[nodes] += weights * data(t)


@dataclass(frozen=True, eq=False)
class LevelClosure:
    """The face closures of the wall particles on ``level`` faces (1: a face, 2: an edge or a 2D
    corner, 3: a 3D corner), one entry per (particle, face) pair: the particle ``nodes``, the
    particles ``inner`` (2, m) at s = dx, 2dx along the face's inward normal, the film
    coefficient ``h`` and ``emissivity`` (0 for Neumann), ``neumann`` (the entries whose datum is
    a flux), the data (q or T_inf) per face, and ``members``/``where``: the distinct particles and
    each entry's place among them (a particle is the mean of its ``level`` entries)."""

    level: int
    faces: tuple[str, ...]
    face_of: np.ndarray
    nodes: np.ndarray
    inner: np.ndarray
    h: np.ndarray
    emissivity: np.ndarray
    neumann: np.ndarray
    data: tuple[FieldAtPoints, ...]
    members: np.ndarray
    where: np.ndarray

    def datum(self, t: float) -> np.ndarray:
        return np.concatenate([d(t) for d in self.data])

    def balance(self, material, T0, known, datum, a0, dx):
        """(F, dF/dT0, k(T0)) of the wall balances of the module doc; ``known`` is (a1 T1 + a2 T2)/dx."""
        k = material.k_of(T0)
        S = a0 * T0 / dx + known
        F = k * S
        dF = k * (a0 / dx)
        if material.variable:
            dF = dF + material.dk_dT(T0) * S
        q, dq = robin_flux_in(self.h, datum, self.emissivity, T0)
        F = F + np.where(self.neumann, datum, q)
        dF = dF + ~self.neumann * dq
        return F, dF, k

    def face(self, entry: int) -> str:
        return self.faces[self.face_of[entry]]


class WallClosures:
    """Every wall particle's value from the free particles (module doc), with its sensitivities.
    Not ``stiffening``: a wall particle is algebraic, and its linearised closure's weight on the
    free particles falls as the wall stiffens (docs/method.md, "Transient")."""

    stiffening = False

    def __init__(self, problem: Problem, lattice: Lattice, order: str):
        self.problem, self.dx = problem, lattice.dx
        self.stencil = STENCILS[order]
        N = lattice.size
        on = wall_nodes(problem, lattice)
        count = np.zeros(N, dtype=np.int64)
        for face, nodes in on.items():
            count[nodes] += 1
        dirichlet = dirichlet_counts(problem, lattice, on)
        self.dirichlet = DirichletParticles(problem, lattice, on, dirichlet)
        self.levels: list[LevelClosure] = []
        for level in range(1, lattice.dim + 1):
            parts = []
            for f, (face, nodes) in enumerate(on.items()):
                cond = problem.boundaries[face]
                nodes = nodes[(dirichlet[nodes] == 0) & (count[nodes] == level)]
                if isinstance(cond, Dirichlet) or nodes.size == 0:
                    continue
                axis, sign = INWARD[face]
                step = sign * int(np.prod(lattice.shape[:axis]))
                points = lattice.nodes[nodes]
                robin = isinstance(cond, Robin)
                h = cond.h.at(points, problem.t_start) if robin else np.zeros(nodes.size)
                e = np.full(nodes.size, cond.emissivity if robin else 0.0)
                data = FieldAtPoints(cond.T_inf if robin else cond.flux_in, points)
                parts.append((f, nodes, np.stack([nodes + step, nodes + 2 * step]), h, e, not robin, data))
            if not parts:
                continue
            nodes = np.concatenate([p[1] for p in parts])
            members = np.unique(nodes)
            self.levels.append(LevelClosure(
                level, tuple(on), np.concatenate([np.full(p[1].size, p[0]) for p in parts]), nodes,
                np.concatenate([p[2] for p in parts], axis=1), np.concatenate([p[3] for p in parts]),
                np.concatenate([p[4] for p in parts]), np.concatenate([np.full(p[1].size, p[5]) for p in parts]),
                tuple(p[6] for p in parts), members, np.searchsorted(members, nodes)))
        self.algebraic = np.flatnonzero(count > 0)
        self.max_iterations = 0

    def fill(self, T: np.ndarray, t: float, sensitivities: bool = False):
        """Set the wall values of the full field ``T`` (free values given; the wall entries are
        the Newton starts) at time t; with ``sensitivities`` return the triplets (particle, inner
        particle, dT_particle/dT_inner) of the linearised closures."""
        self.dirichlet.fill(T, t)
        a0, a1, a2 = self.stencil
        rows, cols, vals = [], [], []
        for g in self.levels:
            known = (a1 * T[g.inner[0]] + a2 * T[g.inner[1]]) / self.dx
            T0, dF, k = self._root(g, T[g.nodes], known, g.datum(t), t)
            T[g.members] = np.bincount(g.where, T0, minlength=g.members.size) / g.level
            if sensitivities:
                for m, a in ((0, a1), (1, a2)):
                    if a != 0.0:
                        rows.append(g.nodes)
                        cols.append(g.inner[m])
                        vals.append(-(k * (a / self.dx)) / dF / g.level)
        if sensitivities:
            return (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)) if rows else None
        return None

    def _root(self, g: LevelClosure, T0: np.ndarray, known: np.ndarray, datum: np.ndarray, t: float):
        """(T0, dF/dT0, k(T0)) of the entries of ``g`` by Newton (module doc)."""
        a0 = self.stencil[0]
        material = self.problem.material
        for iteration in range(1, CLOSURE_MAX + 1):
            F, dF, k = g.balance(material, T0, known, datum, a0, self.dx)
            step = F / dF
            T0 = T0 - step
            finite = np.isfinite(T0)
            if not finite.all():
                raise ProblemError(f"boundary {g.face(int(np.argmin(finite)))}: the wall temperature is not finite "
                                   f"at t = {t:g} s (its closure has no root)")
            if np.max(np.abs(step)) <= CLOSURE_RTOL * np.max(np.abs(T0)):
                break
        else:
            raise ProblemError(f"boundary {g.face(int(np.argmax(np.abs(step))))}: the wall temperature did not "
                               f"converge in {CLOSURE_MAX} Newton iterations at t = {t:g} s "
                               f"(last |dT0| = {np.max(np.abs(step)):.3g} K)")
        self.max_iterations = max(self.max_iterations, iteration)
        cold = (g.emissivity > 0) & (T0 <= 0)
        if cold.any():
            entry = int(np.argmax(cold))
            raise ProblemError(f"boundary {g.face(entry)} radiates, but its wall temperature fell to "
                               f"{T0[entry]:.6g} K at t = {t:g} s: radiation needs absolute temperatures (K) above 0")
        return T0, dF, k
