"""Newton's method for the nonlinear FEM problems (``references.fem`` on a ``Problem.nonlinear``).

The terms of ``fem_assembly``'s weak form that depend on T are taken out of M and K (a
``TemperatureLaw`` property is 0 there) and evaluated at the quadrature points from the current
iterate U (``basis.interpolate``):

    N(U; v) = ∫ k(U) ∇U·∇v  (k(T))  +  Σ_radiating ∫_Γ emissivity sigma U^4 v,

its Jacobian dN(U) δ = ∫ k(U) ∇δ·∇v + ∫ k'(U) δ ∇U·∇v + Σ ∫_Γ 4 emissivity sigma U^3 δ v
(``Material.dk_dT``), and the mass ∫ rho_c(W) u v at W = theta U + (1 - theta) T^m (rho_c(T)).
The received radiation emissivity sigma T_inf^4 is part of the load F (``fem_assembly``).

Steady: G(U) = K U + N(U) - F = 0. Transient, one theta-step from P = T^m (the linear
scheme of ``references.fem`` with the nonlinear terms at the same time levels):

    G(U) = ∫ rho_c(W) (U - P) v + theta dt (K U + N(U) - F^{m+1}) + (1 - theta) dt (K P + N(P) - F^m),

Jacobian ∫ rho_c(W) δ v + theta ∫ rho_c'(W) (U - P) δ v + theta dt (K + dN(U)). With theta = 1/2
the scheme is symmetric in time (U <-> P, dt <-> -dt), so it stays second order and its global
error still expands in even powers of dt (fem-p2's Richardson step applies unchanged).

Newton's method on the free dofs (the Dirichlet dofs set to g first): J δ = -G(U), U += δ, from
the steady problem's ``initial`` field (its starting guess) or, in a time step, from the
extrapolation of the last steps' fields (``NEWTON_START_ORDER``: 3T^m - 3T^{m-1} + T^{m-2},
whose first correction is smaller than T^m's, so one iteration fewer is often enough), until
|δ|_inf <= ``NEWTON_TOL`` max|U| (the error left is then ~|δ|^2: Newton converges quadratically,
``tests/test_nonlinear_references.py``), at most ``NEWTON_MAX`` iterations (else a
``NewtonError``). The Jacobian is not symmetric with k(T) or rho_c(T): it is solved by the
caller's ``SizeRule`` (``references.fem.NEWTON_SOLVER``). Each iterate is checked: k(T) and
rho_c(T) positive at the quadrature points (``Material.check_positive``, a ProblemError naming
the temperature); the converged field positive at the radiating walls (absolute temperatures).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from skfem import BilinearForm, CellBasis, FacetBasis, LinearForm
from skfem.helpers import dot, grad

from ..core.linear_solve import SizeRule, SolveError, extrapolate
from ..core.problem import SIGMA, Problem, ProblemError, Robin, TemperatureLaw, check_span
from .fem_assembly import Discretisation, quadrature

NEWTON_TOL = 1e-10
"""Converged when the last Newton correction is at most this fraction of max|U| (K/K)."""
NEWTON_START_ORDER = 2
"""A time step's Newton starts from the polynomial through the last NEWTON_START_ORDER + 1 steps'
fields (``core.linear_solve.extrapolate``; lower orders on the first steps), not from T^m."""
NEWTON_MAX = 30
"""Newton iterations per solve (measured: 5-6 steady from T_inf, 13 on the disk of the tests, 2-5 per time step)."""


class NewtonError(SolveError):
    """Newton's method did not converge (a failed run, with the correction history)."""


@BilinearForm
def _weighted_mass(u, v, w):
    return w.c * u * v


@LinearForm
def _weighted_load(v, w):
    return w.c * v


@BilinearForm
def _conduction_jacobian(u, v, w):
    return w.k * dot(grad(u), grad(v)) + w.dk * u * dot(w.temp.grad, grad(v))


@LinearForm
def _conduction_residual(v, w):
    return w.k * dot(w.temp.grad, grad(v))


@dataclass(frozen=True, eq=False)
class RadiatingWall:
    """The facets of a radiating wall: emitted flux emissivity sigma U^4 (W/m^2)."""

    name: str
    basis: FacetBasis
    emissivity: float


@dataclass
class NewtonLog:
    """The iteration counts and correction norms |δ|_inf (K) of every Newton solve of a run."""

    iterations: list[int] = field(default_factory=list)
    corrections: list[list[float]] = field(default_factory=list)

    def summary(self) -> dict:
        """Solution.diagnostics entries: totals, the largest count, the first solve's history."""
        return {"newton_solves": len(self.iterations), "newton_iterations": int(sum(self.iterations)),
                "newton_max_iterations": int(max(self.iterations, default=0)),
                "newton_tol": NEWTON_TOL, "newton_corrections": self.corrections[0] if self.corrections else []}


class NonlinearSystem:
    """N(U), dN(U) and the variable mass of ``problem`` on ``basis`` (module doc)."""

    def __init__(self, problem: Problem, disc: Discretisation, solver: SizeRule):
        self.problem, self.disc, self.solver = problem, disc, solver
        self.basis: CellBasis = disc.basis
        self.material = problem.material
        self.k_varies = isinstance(self.material.k, TemperatureLaw)
        self.rho_c_varies = isinstance(self.material.rho_c, TemperatureLaw)
        mesh, elem = self.basis.mesh, self.basis.elem
        self.walls = tuple(RadiatingWall(edge, FacetBasis(mesh, elem, facets=mesh.boundaries[edge], **quadrature(elem)),
                                         cond.emissivity)
                           for edge, cond in problem.boundaries.items() if isinstance(cond, Robin) and cond.radiates)
        self.free = disc.free_dofs
        self.log = NewtonLog()

    def _checked(self, Tq: np.ndarray, where: str) -> np.ndarray:
        self.material.check_positive(Tq, where)
        return Tq

    def terms(self, U: np.ndarray, where: str, jacobian: bool = True) -> tuple[np.ndarray, sp.csr_matrix | None]:
        """(N(U), dN(U)) as a dof vector and a matrix (None without ``jacobian``)."""
        N = np.zeros(self.basis.N)
        J = sp.csr_matrix((self.basis.N, self.basis.N))
        if self.k_varies:
            temp = self.basis.interpolate(U)
            Tq = self._checked(np.asarray(temp), where)
            k = self.material.k_of(Tq)
            N += _conduction_residual.assemble(self.basis, k=k, temp=temp)
            if jacobian:
                J = J + _conduction_jacobian.assemble(self.basis, k=k, dk=self.material.dk_dT(Tq), temp=temp)
        for wall in self.walls:
            Tb = np.asarray(wall.basis.interpolate(U))
            c = wall.emissivity * SIGMA
            N += _weighted_load.assemble(wall.basis, c=c * Tb ** 4)
            if jacobian:
                J = J + _weighted_mass.assemble(wall.basis, c=4.0 * c * Tb ** 3)
        return N, (J.tocsr() if jacobian else None)

    def mass(self, U: np.ndarray, P: np.ndarray, theta: float, where: str) -> tuple[np.ndarray, sp.csr_matrix]:
        """(∫ rho_c(W)(U - P) v, its Jacobian in U) with W = theta U + (1 - theta) P."""
        if not self.rho_c_varies:
            return self.disc.mass @ (U - P), self.disc.mass
        W = np.asarray(self.basis.interpolate(theta * U + (1.0 - theta) * P))
        self._checked(W, where)
        change = np.asarray(self.basis.interpolate(U - P))
        rho_c = self.material.rho_c_of(W)
        residual = _weighted_load.assemble(self.basis, c=rho_c * change)
        J = _weighted_mass.assemble(self.basis, c=rho_c + theta * self.material.drho_c_dT(W) * change)
        return residual, J.tocsr()

    def newton(self, U: np.ndarray, system, where: str) -> np.ndarray:
        """Newton's method on the free dofs of U (the Dirichlet dofs already set) for
        ``system(U) -> (G, J)``; returns the converged U (module doc for the rule)."""
        free = self.free
        corrections: list[float] = []
        for iteration in range(1, NEWTON_MAX + 1):
            at = f"({where}, Newton iteration {iteration})"
            G, J = system(U, at)
            solve = self.solver.pick(self.basis.mesh.dim(), len(free)).factor(J[free][:, free])
            delta = solve(-G[free], None)
            U = U.copy()
            U[free] += delta
            size = float(np.max(np.abs(delta))) if len(delta) else 0.0
            corrections.append(size)
            if not np.all(np.isfinite(U)):
                raise NewtonError(f"Newton's method diverged {at}: corrections {_history(corrections)}")
            if size <= NEWTON_TOL * float(np.max(np.abs(U))):
                self.log.iterations.append(iteration)
                self.log.corrections.append(corrections)
                self._check_walls(U, where)
                return U
        raise NewtonError(f"Newton's method did not converge in {NEWTON_MAX} iterations ({where}): "
                          f"|dT|_inf {_history(corrections)} K")

    def _check_walls(self, U: np.ndarray, where: str) -> None:
        for wall in self.walls:
            Tb = np.asarray(wall.basis.interpolate(U))
            if np.min(Tb) <= 0:
                raise ProblemError(f"boundary {wall.name} radiates, so temperatures are absolute (K): T = "
                                   f"{float(np.min(Tb)):.6g} K there ({where})")

    def steady(self, guess: np.ndarray) -> np.ndarray:
        """The steady dof vector: K U + N(U) = F by Newton from ``guess`` (Dirichlet dofs set)."""
        disc, t = self.disc, self.problem.t_start
        K, F = disc.stiffness, disc.load(t)
        U = np.array(guess, dtype=float)
        U[disc.dirichlet_dofs] = disc.dirichlet_values(t)

        def system(V, at):
            N, dN = self.terms(V, at)
            return K @ V + N - F, (K + dN).tocsr()

        return self.newton(U, system, "steady solve")

    def theta_steps(self, T0: np.ndarray, t0: float, dt: float, steps: int, theta: float) -> np.ndarray:
        """``references.fem.theta_steps`` with the nonlinear terms, one Newton solve per step."""
        disc = self.disc
        K, fixed = disc.stiffness, disc.dirichlet_dofs
        T = np.array(T0, dtype=float)
        T[fixed] = disc.dirichlet_values(t0)
        F_old = disc.load(t0)
        span = self.problem.temperature_span() if self.material.variable else None
        history: list[np.ndarray] = []  # the last steps' fields, newest first: Newton's start
        for m in range(1, steps + 1):
            t = t0 + m * dt
            F_new = disc.load(t) if disc.load_varies else F_old
            old = 0.0
            if theta < 1.0:
                N_old, _ = self.terms(T, f"t = {t - dt:.6g} s", jacobian=False)
                old = (1.0 - theta) * dt * (K @ T + N_old - F_old)
            P = T

            def system(U, at, P=P, old=old, F_new=F_new):
                N, dN = self.terms(U, at)
                rho, dM = self.mass(U, P, theta, at)
                return rho + theta * dt * (K @ U + N - F_new) + old, (dM + theta * dt * (K + dN)).tocsr()

            history = [P, *history[:NEWTON_START_ORDER]]
            U = np.array(extrapolate(history, NEWTON_START_ORDER))
            U[fixed] = disc.dirichlet_values(t) if disc.dirichlet_varies else P[fixed]
            T = self.newton(U, system, f"step {m}, t = {t:.6g} s")
            if span is not None:
                check_span(T, span, t)
            F_old = F_new
        return T


def _history(values: list[float]) -> str:
    return ", ".join(f"{v:.2e}" for v in values[-6:])
