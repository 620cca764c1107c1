"""The fixed-domain cases with a separable eigenfunction solution: the boundary closures alone.

dirichlet-1d, neumann-1d, robin-1d, robin-dirichlet-1d on [0, 1], dirichlet-2d, neumann-2d,
robin-2d, mixed-2d on the unit square and dirichlet-3d, robin-3d, mixed-3d on the unit cube,
k = rho_c = 1. Each exact solution is a harmonic linear part plus one decaying product of sines
and cosines, one factor per axis (``SeparableSolution``); the Robin
eigenvalues are roots of their transcendental equations (``robin_eigenvalue``,
``robin_dirichlet_eigenvalue``). Units and sign conventions: ``common``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq

from ...core.case import Case
from ...core.problem import FACES_3D, Condition, Dirichlet, Field, Neumann, Problem, Robin
from .common import UNIT, XTOL, Array, ExactSolution, declare, flux_into_body, initial_from_exact, require_positive, xy

Trig = Literal["sin", "cos"]

BIOT = 1.0
"""Bi = h L/k of every Robin edge of this family (h = 1 W/(m^2 K) on the unit length, k = 1)."""


def robin_eigenvalue(biot: float) -> float:
    """Smallest positive root of ``lam tan(lam) = Bi`` (Bi > 0).

    Solved as f(lam) = lam sin(lam) - Bi cos(lam) = 0, which has no poles. Bracket [0, pi/2]:
    f(0) = -Bi < 0, f(pi/2) = pi/2 > 0 and f' = (1 + Bi) sin(lam) + lam cos(lam) > 0 inside, so
    the root is unique there; it is the smallest positive one because for lam in (0, pi/2)
    lam tan(lam) grows from 0 through Bi only once. Bi = 1 gives 0.86033359.
    """
    require_positive(biot=biot)
    return brentq(lambda lam: lam * math.sin(lam) - biot * math.cos(lam),
                  0.0, 0.5 * math.pi, xtol=XTOL)


def robin_dirichlet_eigenvalue(biot: float) -> float:
    """Smallest positive root of ``beta cot(beta) = -Bi`` (Bi > 0).

    Solved as g(beta) = beta cos(beta) + Bi sin(beta) = 0 (no poles). On (0, pi/2] both terms
    are positive, so there is no root there. Bracket [pi/2, pi]: g(pi/2) = Bi > 0,
    g(pi) = -pi < 0 and g' = (1 + Bi) cos(beta) - beta sin(beta) < 0 inside, so the root is
    unique. Bi = 1 gives 2.02875784.
    """
    require_positive(biot=biot)
    return brentq(lambda beta: beta * math.cos(beta) + biot * math.sin(beta),
                  0.5 * math.pi, math.pi, xtol=XTOL)


def _trig(kind: Trig, w: float, s: Array) -> tuple[Array, Array]:
    """(f, f') for f(s) = sin(w s) or cos(w s)."""
    if kind == "sin":
        return np.sin(w * s), w * np.cos(w * s)
    return np.cos(w * s), -w * np.sin(w * s)


def _decay(rate: float, t: ArrayLike) -> float | Array:
    """exp(-rate t) by ``math.exp`` for a scalar t or elementwise over an array of times (the same
    bits per time either way: a time block of the forcing equals its scalar calls)."""
    if np.ndim(t) == 0:
        return math.exp(-rate * t)
    arg = -rate * np.asarray(t, dtype=float)
    return np.array([math.exp(a) for a in arg.ravel()]).reshape(arg.shape)


@dataclass(frozen=True)
class SeparableSolution:
    """T = offset + slope_x x + slope_y y + X(x) Y(y) Z(z) exp(-alpha (wx^2 + wy^2 + wz^2) t).

    X(x) = sin or cos(wx x), Y(y) = sin or cos(wy y), Z(z) = sin or cos(wz z); a 1D case has
    y_kind = "cos", wy = 0 (Y = 1), a 1D or 2D case wz = 0 (Z = 1, and z is not used). The linear
    part is harmonic and each trigonometric factor satisfies X'' = -wx^2 X, so
    rho_c T_t = k laplace(T) holds exactly with alpha = k/rho_c. A 3D solution is called with
    ``z=`` (without it, on the plane z = 0, as an expression takes z = 0); ``grad`` then gives
    (dT/dx, dT/dy, dT/dz).
    """

    offset: float
    slope_x: float
    slope_y: float
    x_kind: Trig
    wx: float
    y_kind: Trig = "cos"
    wy: float = 0.0
    k: float = 1.0
    rho_c: float = 1.0
    z_kind: Trig = "cos"
    wz: float = 0.0

    @property
    def decay_rate(self) -> float:
        """alpha (wx^2 + wy^2 + wz^2), 1/s."""
        return self.k / self.rho_c * (self.wx ** 2 + self.wy ** 2 + self.wz ** 2)

    def _z_factor(self, z: ArrayLike | None) -> tuple[Array | float, Array | float]:
        """(Z, Z'): (1, 0) when wz = 0 (multiplying by 1.0 leaves 1D and 2D values bit for bit)."""
        if self.wz == 0.0:
            return 1.0, 0.0
        return _trig(self.z_kind, self.wz, np.asarray(0.0 if z is None else z, dtype=float))

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float, z: ArrayLike | None = None) -> Array:
        x, y = xy(x, y)
        fx, _ = _trig(self.x_kind, self.wx, x)
        fy, _ = _trig(self.y_kind, self.wy, y)
        fz, _ = self._z_factor(z)
        return np.asarray(self.offset + self.slope_x * x + self.slope_y * y
                          + fx * fy * fz * _decay(self.decay_rate, t))

    def grad(self, x: ArrayLike, y: ArrayLike, t: float, z: ArrayLike | None = None) -> tuple[Array, ...]:
        x, y = xy(x, y)
        fx, dfx = _trig(self.x_kind, self.wx, x)
        fy, dfy = _trig(self.y_kind, self.wy, y)
        fz, dfz = self._z_factor(z)
        decay = _decay(self.decay_rate, t)
        planar = (np.asarray(self.slope_x + dfx * fy * fz * decay),
                  np.asarray(self.slope_y + fx * dfy * fz * decay))
        return planar if z is None else planar + (np.asarray(fx * fy * dfz * decay),)


def _problem(name: str, sol: ExactSolution, extent, boundaries: dict[str, Condition], t_end: float,
             text: str) -> Problem:
    return Problem(name=name, extent=tuple(extent), material=UNIT, boundaries=boundaries,
                   initial=initial_from_exact(sol, name), t_end=t_end, exact=sol, description=text)


FIXED = "the boundary closures alone, against an exact eigenfunction solution"
CASES: list[Case] = []


@declare(CASES, "dirichlet-1d", ("C1", "C2"), f"first-type edges: {FIXED}")
def dirichlet_1d(name: str) -> Problem:
    """T = exp(-pi^2 t) sin(pi x) on [0, 1]; T0 = sin(pi x), T(0) = T(1) = 0."""
    sol = SeparableSolution(0.0, 0.0, 0.0, "sin", math.pi)
    return _problem(name, sol, [1.0], {"left": Dirichlet(Field.constant(0)), "right": Dirichlet(Field.constant(0))},
                    0.1, "T(0)=T(1)=0, T0 = sin(pi x); exact e^{-pi^2 t} sin(pi x)")


@declare(CASES, "neumann-1d", ("C1", "C3"), f"second-type edges with a net flux through the slab: {FIXED}")
def neumann_1d(name: str) -> Problem:
    """T = 1 - x/2 + exp(-pi^2 t) cos(pi x) on [0, 1]; q_in(0) = 0.5, q_in(1) = -0.5 for all t."""
    sol = SeparableSolution(1.0, -0.5, 0.0, "cos", math.pi)
    return _problem(name, sol, [1.0], {"left": Neumann(Field.constant(0.5)), "right": Neumann(Field.constant(-0.5))},
                    0.1, "q_in(0)=0.5, q_in(1)=-0.5; exact 1 - x/2 + e^{-pi^2 t} cos(pi x)")


@declare(CASES, "robin-1d", ("C1", "C3"), f"an insulated edge and a third-type edge: {FIXED}")
def robin_1d(name: str) -> Problem:
    """T = T_inf + cos(lam x) exp(-lam^2 t), lam tan(lam) = Bi, T_inf = 0.5.

    Insulated x = 0; Robin at x = 1 with h = Bi k and T_inf.
    """
    t_inf = 0.5
    sol = SeparableSolution(t_inf, 0.0, 0.0, "cos", robin_eigenvalue(BIOT))
    return _problem(name, sol, [1.0], {"left": Neumann(Field.constant(0)),
                                       "right": Robin(Field.constant(BIOT), Field.constant(t_inf))},
                    0.1, "insulated x=0; Robin x=1 (Bi=1, T_inf=0.5); exact T_inf + cos(lambda x) e^{-lambda^2 t}")


@declare(CASES, "robin-dirichlet-1d", ("C1", "C3"), f"a first-type edge against a third-type edge: {FIXED}")
def robin_dirichlet_1d(name: str) -> Problem:
    """T = sin(beta x) exp(-beta^2 t), beta cot(beta) = -Bi; T(0) = 0, Robin at x = 1 with T_inf = 0."""
    sol = SeparableSolution(0.0, 0.0, 0.0, "sin", robin_dirichlet_eigenvalue(BIOT))
    return _problem(name, sol, [1.0], {"left": Dirichlet(Field.constant(0)),
                                       "right": Robin(Field.constant(BIOT), Field.constant(0.0))},
                    0.1, "T(0)=0; Robin x=1 (Bi=1, T_inf=0); exact sin(beta x) e^{-beta^2 t}")


@declare(CASES, "dirichlet-2d", ("C1", "C2"), f"first-type edges and corners in 2D: {FIXED}")
def dirichlet_2d(name: str) -> Problem:
    """T = sin(pi x) sin(pi y) exp(-2 pi^2 t) on the unit square; T = 0 on all four edges."""
    sol = SeparableSolution(0.0, 0.0, 0.0, "sin", math.pi, "sin", math.pi)
    zero = Dirichlet(Field.constant(0))
    return _problem(name, sol, [1.0, 1.0], dict.fromkeys(("left", "right", "bottom", "top"), zero),
                    0.05, "T=0 on all edges; exact sin(pi x) sin(pi y) e^{-2 pi^2 t}")


@declare(CASES, "neumann-2d", ("C1", "C3"),
         f"four second-type edges (every corner joins two Neumann edges) in 2D: {FIXED}. It approaches "
         "second order slowly: its decay-rate error -2.17 dx^2 + 35 dx^3 has a large next term of the "
         "opposite sign (from the Eq. 7-8 closure and the band), and explicit Euler adds +1.23 dx^2 of the "
         "opposite sign, so C3 is decided on its Crank-Nicolson family with the two-term fit (docs/cases.md)")
def neumann_2d(name: str) -> Problem:
    """T = 1 - x/2 + y/4 + cos(pi x) cos(pi y) exp(-2 pi^2 t) on the unit square.

    The edge fluxes q_in = k dT/dn_out come from the exact gradient; they are constant in time
    (the mode has zero normal derivative on every edge): left 0.5, right -0.5, bottom -0.25,
    top 0.25.
    """
    sol = SeparableSolution(1.0, -0.5, 0.25, "cos", math.pi, "cos", math.pi)
    edges = {e: Neumann(Field.function(flux_into_body(sol, e), f"exact-flux:{name}:{e}"))
             for e in ("left", "right", "bottom", "top")}
    return _problem(name, sol, [1.0, 1.0], edges, 0.05,
                    "edge fluxes from the exact 1 - x/2 + y/4 + cos(pi x) cos(pi y) e^{-2 pi^2 t}")


@declare(CASES, "robin-2d", ("C1", "C3", "C6"), f"insulated and third-type edges meeting at corners in 2D: {FIXED}")
def robin_2d(name: str) -> Problem:
    """T = T_inf + cos(lam x) cos(lam y) exp(-2 lam^2 t), lam tan(lam) = Bi, T_inf = 0.5.

    Insulated x = 0 and y = 0; Robin at x = 1 and y = 1 with h = Bi k and T_inf.
    """
    t_inf = 0.5
    lam = robin_eigenvalue(BIOT)
    sol = SeparableSolution(t_inf, 0.0, 0.0, "cos", lam, "cos", lam)
    robin = Robin(Field.constant(BIOT), Field.constant(t_inf))
    insulated = Neumann(Field.constant(0))
    return _problem(name, sol, [1.0, 1.0], {"left": insulated, "bottom": insulated, "right": robin, "top": robin},
                    0.05, "insulated x=0, y=0; Robin x=1, y=1 (Bi=1, T_inf=0.5)")


@declare(CASES, "mixed-2d", ("C1", "C3", "C6"), f"all three edge types on one square: {FIXED}")
def mixed_2d(name: str) -> Problem:
    """T = sin(beta x) cos(lam y) exp(-(beta^2 + lam^2) t), beta cot(beta) = -Bi, lam tan(lam) = Bi.

    T = 0 at x = 0; Robin h = Bi k, T_inf = 0 at x = 1 and y = 1; insulated y = 0.
    """
    sol = SeparableSolution(0.0, 0.0, 0.0, "sin", robin_dirichlet_eigenvalue(BIOT), "cos", robin_eigenvalue(BIOT))
    robin = Robin(Field.constant(BIOT), Field.constant(0.0))
    return _problem(name, sol, [1.0, 1.0], {"left": Dirichlet(Field.constant(0)), "bottom": Neumann(Field.constant(0)),
                                            "right": robin, "top": robin},
                    0.05, "T=0 at x=0; Robin (Bi=1, T_inf=0) at x=1, y=1; insulated y=0")


@declare(CASES, "dirichlet-3d", ("C1", "C2"), f"first-type faces, edges and corners in 3D: {FIXED}")
def dirichlet_3d(name: str) -> Problem:
    """T = sin(pi x) sin(pi y) sin(pi z) exp(-3 pi^2 t) on the unit cube; T = 0 on all six faces."""
    sol = SeparableSolution(0.0, 0.0, 0.0, "sin", math.pi, "sin", math.pi, z_kind="sin", wz=math.pi)
    zero = Dirichlet(Field.constant(0))
    return _problem(name, sol, [1.0, 1.0, 1.0], dict.fromkeys(FACES_3D, zero),
                    0.05, "T=0 on all faces; exact sin(pi x) sin(pi y) sin(pi z) e^{-3 pi^2 t}")


@declare(CASES, "robin-3d", ("C1", "C3"), f"insulated and third-type faces meeting at edges and corners in 3D: {FIXED}")
def robin_3d(name: str) -> Problem:
    """T = T_inf + cos(lam x) cos(lam y) cos(lam z) exp(-3 lam^2 t), lam tan(lam) = Bi, T_inf = 0.5.

    Insulated x = 0, y = 0, z = 0 (left, bottom, front); Robin at x = 1, y = 1, z = 1 (right, top,
    back) with h = Bi k and T_inf: each factor is the robin-1d mode of its axis.
    """
    t_inf = 0.5
    lam = robin_eigenvalue(BIOT)
    sol = SeparableSolution(t_inf, 0.0, 0.0, "cos", lam, "cos", lam, z_kind="cos", wz=lam)
    robin = Robin(Field.constant(BIOT), Field.constant(t_inf))
    insulated = Neumann(Field.constant(0))
    return _problem(name, sol, [1.0, 1.0, 1.0],
                    {"left": insulated, "bottom": insulated, "front": insulated,
                     "right": robin, "top": robin, "back": robin},
                    0.05, "insulated x=0, y=0, z=0; Robin x=1, y=1, z=1 (Bi=1, T_inf=0.5)")


@declare(CASES, "mixed-3d", ("C1", "C3"),
         f"all three face types on one cube, meeting at edges and corners of every kind in 3D: {FIXED}")
def mixed_3d(name: str) -> Problem:
    """T = sin(beta x) cos(lam y) sin(pi z / 2) exp(-(beta^2 + lam^2 + pi^2/4) t), beta cot(beta) = -Bi,
    lam tan(lam) = Bi.

    x: T = 0 at x = 0 (left), Robin at x = 1 (right); y: insulated y = 0 (bottom), Robin y = 1 (top);
    z: T = 0 at z = 0 (front), insulated z = 1 (back). Robin h = Bi k, T_inf = 0. Its edges join
    every pair of kinds (D-D, D-N, D-R, N-N, N-R, R-R) and two corners join all three
    (left-top-back D-R-N, right-bottom-front R-N-D).
    """
    sol = SeparableSolution(0.0, 0.0, 0.0, "sin", robin_dirichlet_eigenvalue(BIOT), "cos", robin_eigenvalue(BIOT),
                            z_kind="sin", wz=0.5 * math.pi)
    robin = Robin(Field.constant(BIOT), Field.constant(0.0))
    held, insulated = Dirichlet(Field.constant(0)), Neumann(Field.constant(0))
    return _problem(name, sol, [1.0, 1.0, 1.0],
                    {"left": held, "right": robin, "bottom": insulated, "top": robin,
                     "front": held, "back": insulated},
                    0.05, "T=0 at x=0, z=0; Robin (Bi=1, T_inf=0) at x=1, y=1; insulated y=0, z=1")
