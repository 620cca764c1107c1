"""The interface cases: a slab of two layers or with an imperfect contact, and its 2D extrusion.

composite-1d (perfect contact, a tenfold jump of k) and contact-1d (contact conductance h_c, a
temperature jump) have an exact solution: a steady piecewise-linear part plus the first mode of
the two-region eigenproblem (``CompositeSolution``, ``ContactSolution``). composite-2d has none
and is measured against a FEM P2 reference. Units and sign conventions: ``common``.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq

from ...core.case import Case
from ...core.problem import Dirichlet, Field, Interface, Material, Neumann, Problem
from .common import UNIT, XTOL, Array, declare, initial_from_exact, require_interface, require_positive, xy


def composite_eigenvalue(k1: float, rc1: float, k2: float, rc2: float,
                         a: float, length: float) -> float:
    """Smallest positive root beta of the two-layer (perfect contact) eigenvalue equation.

    D(beta) = (k1/sqrt(alpha1)) cot(beta a/sqrt(alpha1))
              + (k2/sqrt(alpha2)) cot(beta (L - a)/sqrt(alpha2)) = 0,
    for the modes X(x) exp(-beta^2 t) of the slab with T = 0 at both ends (see ``CompositeSolution``).

    Bracket: D is strictly decreasing on every interval free of poles (d cot/du = -csc^2 u), and
    it runs from +inf (right of a pole, and at beta -> 0+) to -inf (left of the next pole). So
    there is exactly one root between consecutive poles and none at a pole. The smallest root
    lies in (0, p1), p1 = min(pi sqrt(alpha1)/a, pi sqrt(alpha2)/(L - a)) the first pole; brentq
    runs on [1e-9 p1, (1 - 1e-12) p1], whose end values have the signs + and -.
    k = 1 | 10, rho_c = 1, a = 0.5, L = 1 gives 5.55479457.
    """
    require_positive(k1=k1, rc1=rc1, k2=k2, rc2=rc2)
    require_interface(a, length)
    s1, s2 = math.sqrt(k1 / rc1), math.sqrt(k2 / rc2)

    def d(beta: float) -> float:
        return (k1 / s1) / math.tan(beta * a / s1) + (k2 / s2) / math.tan(beta * (length - a) / s2)

    first_pole = min(math.pi * s1 / a, math.pi * s2 / (length - a))
    return brentq(d, 1e-9 * first_pole, (1.0 - 1e-12) * first_pole, xtol=XTOL)


def contact_eigenvalue(k: float, h_c: float, a: float, length: float) -> float:
    """Smallest positive root beta of ``k beta cos(beta a) cos(beta (L-a)) + h_c sin(beta L) = 0``.

    beta is the wavenumber of the mode sin(beta x) | A sin(beta (L - x)) of a slab of one
    material with an imperfect contact (conductance h_c) at x = a and T = 0 at both ends; the
    mode decays as exp(-alpha beta^2 t) (= exp(-beta^2 t) for alpha = 1, as in contact-1d).

    Derivation: flux continuity -k X'(a-) = -k X'(a+) gives A = -cos(beta a)/cos(beta (L-a));
    the contact law -k X'(a-) = h_c (X(a-) - X(a+)), multiplied by cos(beta (L-a)), gives
    G(beta) = k beta cos(beta a) cos(beta (L-a)) + h_c sin(beta L) = 0.

    Bracket: let m = max(a, L - a). Where the cosines do not vanish G = 0 is equivalent to
    H(beta) = k beta + h_c (tan(beta a) + tan(beta (L-a))) = 0, and H is strictly increasing
    between its poles. On (0, pi/(2m)) H > 0 and both cosines are positive, so G > 0: no root.
    The next pole of H is at p2 >= pi/L, so on (pi/(2m), pi/L] H has exactly one root. At the
    ends G(pi/(2m)) = h_c sin(pi L/(2m)) > 0 and G(pi/L) = -k (pi/L) cos^2(pi a/L) < 0 unless
    a = L/2; there both vanish and beta = pi/L is the root (mode sin(pi x/L), no jump).
    k = 1, h_c = 2, a = 0.4, L = 1 gives 3.01446789.
    """
    require_positive(k=k, h_c=h_c)
    require_interface(a, length)

    def g(beta: float) -> float:
        return k * beta * math.cos(beta * a) * math.cos(beta * (length - a)) \
            + h_c * math.sin(beta * length)

    lower = math.pi / (2.0 * max(a, length - a))
    upper = math.pi / length
    if lower == upper:  # a == L/2: G(pi/L) = 0 exactly
        return upper
    return brentq(g, lower, upper, xtol=XTOL)


@dataclass(frozen=True)
class _TwoRegionSolution(ABC):
    """T(x, t) = steady(x) + mode(x) exp(-decay_rate t) on [0, L] with an interface at x = a.

    Subclasses give each side's steady part and mode with their x-derivatives. At x == a the
    main callable (and steady, mode, grad by default) return the LEFT-side limit;
    ``right_limit=True`` (or ``right``) returns the right-side limit there. Elsewhere both agree.
    """

    a: float
    length: float

    @abstractmethod
    def _side(self, x: Array, right: bool) -> tuple[Array, Array, Array, Array]:
        """(steady, steady', mode, mode') of the left (right=False) or right side's formulas."""

    @property
    @abstractmethod
    def decay_rate(self) -> float:
        """Decay rate of the mode, 1/s."""

    def _pieces(self, x: ArrayLike, right_limit: bool) -> tuple[Array, Array, Array, Array]:
        x = np.asarray(x, dtype=float)
        on_right = x >= self.a if right_limit else x > self.a
        left, right = self._side(x, False), self._side(x, True)
        s, ds, m, dm = (np.where(on_right, r, l) for l, r in zip(left, right))
        return s, ds, m, dm

    def steady(self, x: ArrayLike, *, right_limit: bool = False) -> Array:
        """Steady (t -> infinity) part T_s(x)."""
        return self._pieces(x, right_limit)[0]

    def mode(self, x: ArrayLike, *, right_limit: bool = False) -> Array:
        """First mode X1(x), normalised by X1 = sin(...) on the left side."""
        return self._pieces(x, right_limit)[2]

    def _value(self, x: ArrayLike, y: ArrayLike, t: float, right_limit: bool) -> Array:
        x, _ = xy(x, y)
        s, _, m, _ = self._pieces(x, right_limit)
        return s + m * math.exp(-self.decay_rate * t)

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        return self._value(x, y, t, right_limit=False)

    def right(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        """As the main callable, but the right-side limit at x == a."""
        return self._value(x, y, t, right_limit=True)

    def grad(self, x: ArrayLike, y: ArrayLike, t: float, *,
             right_limit: bool = False) -> tuple[Array, Array]:
        x, y = xy(x, y)
        _, ds, _, dm = self._pieces(x, right_limit)
        return ds + dm * math.exp(-self.decay_rate * t), np.zeros_like(y)


@dataclass(frozen=True)
class CompositeSolution(_TwoRegionSolution):
    """Two layers in perfect contact at x = a: k1, rc1 on (0, a), k2, rc2 on (a, L).

    Steady part: linear on each side through T(0) = T0, T(a) = T_I, T(L) = TL with
    T_I = (k1 T0/a + k2 TL/(L-a)) / (k1/a + k2/(L-a)) (equal fluxes).
    Mode: X = sin(beta x/sqrt(alpha1)) for x < a, C sin(beta (L-x)/sqrt(alpha2)) for x > a,
    C = sin(beta a/sqrt(alpha1)) / sin(beta (L-a)/sqrt(alpha2)); decay exp(-beta^2 t) with
    beta = ``composite_eigenvalue`` (T and k dT/dx continuous at a).
    """

    k1: float
    rc1: float
    k2: float
    rc2: float
    T0: float
    TL: float
    beta: float

    @property
    def decay_rate(self) -> float:
        return self.beta ** 2

    @property
    def interface_steady_value(self) -> float:
        """T_I, the steady interface temperature."""
        g1, g2 = self.k1 / self.a, self.k2 / (self.length - self.a)
        return (g1 * self.T0 + g2 * self.TL) / (g1 + g2)

    @property
    def amplitude(self) -> float:
        """C, the right-side amplitude of the mode."""
        s1, s2 = math.sqrt(self.k1 / self.rc1), math.sqrt(self.k2 / self.rc2)
        return math.sin(self.beta * self.a / s1) / math.sin(self.beta * (self.length - self.a) / s2)

    def conductivity(self, x: ArrayLike) -> Array:
        """k1 for x <= a, k2 for x > a."""
        return np.where(np.asarray(x, dtype=float) > self.a, self.k2, self.k1)

    def interface_value(self, t: float) -> float:
        """T(a, t) = T_I + X1(a) exp(-beta^2 t)."""
        x_mode = math.sin(self.beta * self.a / math.sqrt(self.k1 / self.rc1))
        return self.interface_steady_value + x_mode * math.exp(-self.decay_rate * t)

    def _side(self, x: Array, right: bool) -> tuple[Array, Array, Array, Array]:
        t_i = self.interface_steady_value
        if not right:
            w = self.beta / math.sqrt(self.k1 / self.rc1)
            slope = (t_i - self.T0) / self.a
            return (self.T0 + slope * x, np.full_like(x, slope),
                    np.sin(w * x), w * np.cos(w * x))
        w = self.beta / math.sqrt(self.k2 / self.rc2)
        slope = (self.TL - t_i) / (self.length - self.a)
        c, r = self.amplitude, self.length - x
        return (t_i + slope * (x - self.a), np.full_like(x, slope),
                c * np.sin(w * r), -c * w * np.cos(w * r))


@dataclass(frozen=True)
class ContactSolution(_TwoRegionSolution):
    """One material (k, rc) with an imperfect contact of conductance h_c at x = a.

    Interface law: -k T'(a-) = h_c (T(a-) - T(a+)) = -k T'(a+).
    Steady part: flux q = (T0 - TL)/(L/k + 1/h_c); T_s = T0 - q x/k (x < a),
    TL + q (L - x)/k (x > a), with the jump T_s(a-) - T_s(a+) = q/h_c.
    Mode: X = sin(beta x) (x < a), A sin(beta (L - x)) (x > a); decay exp(-alpha beta^2 t) with
    beta = ``contact_eigenvalue``. A is taken from the contact law,
    A = (sin(beta a) + (k beta/h_c) cos(beta a)) / sin(beta (L-a)), which equals the
    flux-continuity amplitude -cos(beta a)/cos(beta (L-a)) at an eigenvalue and stays defined for
    a = L/2 (A = 1); sin(beta (L-a)) > 0 because beta <= pi/L.
    """

    k: float
    rc: float
    h_c: float
    T0: float
    TL: float
    beta: float

    @property
    def decay_rate(self) -> float:
        return self.k / self.rc * self.beta ** 2

    @property
    def steady_flux(self) -> float:
        """q, the steady heat flux in +x, W/m^2."""
        return (self.T0 - self.TL) / (self.length / self.k + 1.0 / self.h_c)

    @property
    def amplitude(self) -> float:
        """A, the right-side amplitude of the mode."""
        b, a = self.beta, self.a
        return (math.sin(b * a) + self.k * b / self.h_c * math.cos(b * a)) \
            / math.sin(b * (self.length - a))

    def _side(self, x: Array, right: bool) -> tuple[Array, Array, Array, Array]:
        b, slope = self.beta, -self.steady_flux / self.k
        if not right:
            return self.T0 + slope * x, np.full_like(x, slope), np.sin(b * x), b * np.cos(b * x)
        amp, r = self.amplitude, self.length - x
        return (self.TL - slope * r, np.full_like(x, slope),
                amp * np.sin(b * r), -amp * b * np.cos(b * r))


def composite_solution(k1: float = 1.0, rc1: float = 1.0, k2: float = 10.0, rc2: float = 1.0,
                       a: float = 0.5, length: float = 1.0, T0: float = 0.0,
                       TL: float = 1.0) -> CompositeSolution:
    """T = T_s(x) + X1(x) exp(-beta1^2 t), layers k1, rc1 | k2, rc2 at x = a (defaults: composite-1d).

    Initial: T0(x) = T_s(x) + X1(x). Boundary: T(0) = T0, T(L) = TL. Interface: T and k dT/dx
    continuous at x = a.
    """
    beta = composite_eigenvalue(k1, rc1, k2, rc2, a, length)
    return CompositeSolution(a=a, length=length, k1=k1, rc1=rc1, k2=k2, rc2=rc2,
                             T0=T0, TL=TL, beta=beta)


def contact_solution(k: float = 1.0, rc: float = 1.0, h_c: float = 2.0, a: float = 0.4,
                     length: float = 1.0, T0: float = 1.0, TL: float = 0.0) -> ContactSolution:
    """T = T_s(x) + X1(x) exp(-alpha beta1^2 t), imperfect contact h_c at x = a (defaults: contact-1d).

    Initial: T0(x) = T_s(x) + X1(x), two-valued at x = a. Boundary: T(0) = T0, T(L) = TL.
    Interface: -k T'(a-) = h_c (T(a-) - T(a+)) = -k T'(a+).
    """
    require_positive(k=k, rc=rc)
    beta = contact_eigenvalue(k, h_c, a, length)
    return ContactSolution(a=a, length=length, k=k, rc=rc, h_c=h_c, T0=T0, TL=TL, beta=beta)


CASES: list[Case] = []


@declare(CASES, "composite-1d", ("C4",), "a perfect-contact interface with a tenfold jump of k")
def composite_1d(name: str) -> Problem:
    """k = 1 | 10 split at x = 0.5 on [0, 1], T(0) = 0, T(1) = 1: ``composite_solution()``."""
    sol = composite_solution()
    return Problem(name=name, extent=(1.0,), material=UNIT,
                   boundaries={"left": Dirichlet(Field.constant(0.0)), "right": Dirichlet(Field.constant(1.0))},
                   initial=initial_from_exact(sol, name), t_end=0.05, exact=sol,
                   interface=Interface(0.5, Material(10.0, 1.0)),
                   description="k = 1 | 10 split at x = 0.5, T(0)=0, T(1)=1; steady + first mode")


@declare(CASES, "contact-1d", ("C4",), "an imperfect-contact interface (a temperature jump)")
def contact_1d(name: str) -> Problem:
    """h_c = 2 at x = 0.4 on [0, 1], k = rho_c = 1, T(0) = 1, T(1) = 0: ``contact_solution()``."""
    sol = contact_solution()
    return Problem(name=name, extent=(1.0,), material=UNIT,
                   boundaries={"left": Dirichlet(Field.constant(1.0)), "right": Dirichlet(Field.constant(0.0))},
                   initial=initial_from_exact(sol, name), t_end=0.1, exact=sol, exact_right=sol.right,
                   interface=Interface(0.4, UNIT, h_c=2.0),
                   description="imperfect contact h_c = 2 at x = 0.4, T(0)=1, T(1)=0; steady + first mode")


@declare(CASES, "composite-2d", ("C4",),
         "a 2D interface with a k jump; no exact solution, so measured against a fine FEM P2 reference")
def composite_2d(name: str) -> Problem:
    """No exact solution: compared against a FEM P2 reference with its own error estimate.

    composite-1d's layers on the unit square, insulated at y = 0, 1; T0 = T_s(x) + X1(x) cos(pi y).
    """
    sol = composite_solution()
    initial = Field.function(lambda x, y, t: sol.steady(x) + sol.mode(x) * np.cos(np.pi * y),
                             f"{name}:T_s(x)+X1(x)cos(pi y)", time_dependent=False)
    insulated = Neumann(Field.constant(0.0))
    return Problem(name=name, extent=(1.0, 1.0), material=UNIT,
                   boundaries={"left": Dirichlet(Field.constant(0.0)), "right": Dirichlet(Field.constant(1.0)),
                               "bottom": insulated, "top": insulated},
                   initial=initial, t_end=0.05, interface=Interface(0.5, Material(10.0, 1.0)),
                   description="k = 1 | 10 split at x = 0.5, T(0,y)=0, T(1,y)=1, insulated y = 0, 1")
