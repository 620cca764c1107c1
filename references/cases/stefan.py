"""The moving-front cases: solidification from a cold wall, with Neumann's similarity solution.

stefan-1d (two phases) and stefan-1phase-1d (liquid at the melting point) on [0, 2] m from
t = 0.01 s to 1.01 s; the front s(t) = 2 lam sqrt(alpha_s t) with lam the root of the Stefan
condition (``stefan_lambda``, ``stefan_one_phase_lambda``). Units and sign conventions: ``common``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq
from scipy.special import erf, erfcx

from ...core.case import Case
from ...core.problem import Dirichlet, Field, Material, PhaseChange, Problem
from .common import UNIT, XTOL, Array, declare, require_positive, xy


def stefan_one_phase_lambda(stefan_number: float) -> float:
    """Root lam of ``sqrt(pi) lam exp(lam^2) erf(lam) = St`` (one-phase Neumann problem).

    The left side increases strictly from 0 (lam = 0). Bracket [0, max(1, sqrt(St))]: at
    lam = max(1, sqrt(St)) the left side is >= sqrt(pi) erf(1) lam exp(lam^2) >= 1.49 lam^2 > St
    (using exp(lam^2) >= lam). St = 1 gives 0.62006263.
    """
    require_positive(stefan_number=stefan_number)

    def f(lam: float) -> float:
        return math.sqrt(math.pi) * lam * math.exp(lam * lam) * math.erf(lam) - stefan_number

    return brentq(f, 0.0, max(1.0, math.sqrt(stefan_number)), xtol=XTOL)


def stefan_lambda(k_s: float, rc_s: float, k_l: float, rc_l: float, latent: float,
                  T_w: float, T_m: float, T_i: float) -> float:
    """Root lam of the two-phase Neumann (solidification) transcendental equation.

    exp(-lam^2)/erf(lam) - (k_l/k_s) nu ((T_i - T_m)/(T_m - T_w)) exp(-nu^2 lam^2)/erfc(nu lam)
        = lam sqrt(pi)/St,   nu = sqrt(alpha_s/alpha_l),  St = rc_s (T_m - T_w)/latent,

    which is the Stefan condition latent ds/dt = k_s dT_s/dx - k_l dT_l/dx at x = s(t) for
    s = 2 lam sqrt(alpha_s t) and the profiles of ``StefanSolution`` (divide the condition by
    k_s (T_m - T_w)/sqrt(pi alpha_s t); alpha_s/k_s = 1/rc_s). exp(-z^2)/erfc(z) is evaluated as
    1/erfcx(z). Requires T_w < T_m <= T_i.

    Bracket: every term of f(lam) = lhs - rhs decreases strictly with lam (exp(-z^2)/erfc(z)
    increases with z), f(0+) = +inf, and at the one-phase root lam1 (``stefan_one_phase_lambda``
    of the same St) the first and last terms cancel, so f(lam1) <= 0: the unique root is in
    (0, lam1]; brentq runs on [1e-300, 2 lam1]. The stefan-1d data give 0.39664166.
    """
    require_positive(k_s=k_s, rc_s=rc_s, k_l=k_l, rc_l=rc_l, latent=latent)
    if not T_w < T_m <= T_i:
        raise ValueError(f"need T_w < T_m <= T_i for solidification, got {T_w}, {T_m}, {T_i}")
    stefan = rc_s * (T_m - T_w) / latent
    nu = math.sqrt((k_s / rc_s) / (k_l / rc_l))
    liquid_weight = (k_l / k_s) * nu * (T_i - T_m) / (T_m - T_w)

    def f(lam: float) -> float:
        return (math.exp(-lam * lam) / math.erf(lam) - liquid_weight / float(erfcx(nu * lam))
                - lam * math.sqrt(math.pi) / stefan)

    return brentq(f, 1e-300, 2.0 * stefan_one_phase_lambda(stefan), xtol=XTOL)


@dataclass(frozen=True)
class StefanSolution:
    """Neumann similarity solution of solidification from a cold wall at x = 0.

    Solid (k_s, rc_s) on 0 <= x < s(t), liquid (k_l, rc_l) beyond; s(t) = 2 lam sqrt(alpha_s t),
    eta = x/(2 sqrt(alpha_s t)), nu = sqrt(alpha_s/alpha_l):
      T_s = T_w + (T_m - T_w) erf(eta)/erf(lam),
      T_l = T_i - (T_i - T_m) erfc(nu eta)/erfc(nu lam)   (T_l = T_m when T_i = T_m),
    with latent ds/dt = k_s dT_s/dx - k_l dT_l/dx at x = s. Valid for t > 0.
    ``solid`` and ``liquid`` evaluate each phase's formula for any x (used near the front);
    the main callable and ``grad`` take the solid for x < s and the liquid for x >= s.
    """

    k_s: float
    rc_s: float
    k_l: float
    rc_l: float
    latent: float
    T_w: float
    T_m: float
    T_i: float
    lam: float

    @property
    def alpha_s(self) -> float:
        return self.k_s / self.rc_s

    @property
    def nu(self) -> float:
        return math.sqrt(self.alpha_s / (self.k_l / self.rc_l))

    def front(self, t: float) -> float:
        """s(t) = 2 lam sqrt(alpha_s t), m."""
        return 2.0 * self.lam * np.sqrt(self.alpha_s * t)

    def front_speed(self, t: float) -> float:
        """ds/dt = lam sqrt(alpha_s/t), m/s."""
        return self.lam * math.sqrt(self.alpha_s / t)

    def _eta(self, x: ArrayLike, t: float) -> Array:
        return np.asarray(x, dtype=float) / (2.0 * np.sqrt(self.alpha_s * t))

    def solid(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        """Solid-phase formula T_s(x, t) (for any x)."""
        x, _ = xy(x, y)
        return self.T_w + (self.T_m - self.T_w) * erf(self._eta(x, t)) / math.erf(self.lam)

    def liquid(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        """Liquid-phase formula T_l(x, t) (for any x), with
        erfc(nu eta)/erfc(nu lam) = exp(nu^2 (lam^2 - eta^2)) erfcx(nu eta)/erfcx(nu lam)."""
        x, _ = xy(x, y)
        z, z_front = self.nu * self._eta(x, t), self.nu * self.lam
        ratio = np.exp(z_front ** 2 - z ** 2) * erfcx(z) / erfcx(z_front)
        return self.T_i - (self.T_i - self.T_m) * ratio

    def _dsolid_dx(self, x: Array, t: float) -> Array:
        eta = self._eta(x, t)
        return ((self.T_m - self.T_w) / math.erf(self.lam) * np.exp(-eta ** 2)
                / math.sqrt(math.pi * self.alpha_s * t))

    def _dliquid_dx(self, x: Array, t: float) -> Array:
        z, z_front = self.nu * self._eta(x, t), self.nu * self.lam
        return ((self.T_i - self.T_m) * self.nu * np.exp(z_front ** 2 - z ** 2)
                / (erfcx(z_front) * math.sqrt(math.pi * self.alpha_s * t)))

    def front_gradients(self, t: float) -> tuple[float, float]:
        """(dT_s/dx, dT_l/dx) at x = s(t), from each phase's side."""
        s = np.asarray(self.front(t))
        return float(self._dsolid_dx(s, t)), float(self._dliquid_dx(s, t))

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        x, y = xy(x, y)
        return np.where(x < self.front(t), self.solid(x, y, t), self.liquid(x, y, t))

    def grad(self, x: ArrayLike, y: ArrayLike, t: float) -> tuple[Array, Array]:
        x, y = xy(x, y)
        dtdx = np.where(x < self.front(t), self._dsolid_dx(x, t), self._dliquid_dx(x, t))
        return dtdx, np.zeros_like(y)


def stefan_two_phase(k_s: float = 2.0, rc_s: float = 1.0, k_l: float = 1.0, rc_l: float = 1.0,
                     latent: float = 2.0, T_w: float = -1.0, T_m: float = 0.0,
                     T_i: float = 0.5) -> StefanSolution:
    """The two-phase Neumann solution (defaults: stefan-1d)."""
    lam = stefan_lambda(k_s, rc_s, k_l, rc_l, latent, T_w, T_m, T_i)
    return StefanSolution(k_s, rc_s, k_l, rc_l, latent, T_w, T_m, T_i, lam)


def stefan_one_phase(k: float = 1.0, rc: float = 1.0, latent: float = 1.0,
                     T_w: float = -1.0, T_m: float = 0.0) -> StefanSolution:
    """The one-phase Neumann solution, liquid at T_m (defaults: stefan-1phase-1d).

    lam from sqrt(pi) lam exp(lam^2) erf(lam) = St, St = rc (T_m - T_w)/latent.
    """
    require_positive(k=k, rc=rc, latent=latent)
    if not T_w < T_m:
        raise ValueError(f"need T_w < T_m for solidification, got {T_w}, {T_m}")
    lam = stefan_one_phase_lambda(rc * (T_m - T_w) / latent)
    return StefanSolution(k, rc, k, rc, latent, T_w, T_m, T_m, lam)


def _stefan(name: str, sol: StefanSolution, solid: Material, liquid: Material, latent: float, T_m: float,
            text: str) -> Problem:
    """[0, 2] m from t0 = 0.01 s to 1.01 s: initial field the exact one at t0 (front at s(t0)),
    T(0, t) = -1, T(2, t) from the exact solution."""
    t0, t1, length = 0.01, 1.01, 2.0
    far = Field.function(lambda x, y, t: sol(x, y, t), f"exact:{name}:far-field")
    return Problem(name=name, extent=(length,), material=solid,
                   boundaries={"left": Dirichlet(Field.constant(-1.0)), "right": Dirichlet(far)},
                   initial=Field.function(lambda x, y, t: sol(x, y, t0), f"exact:{name}@t0", False),
                   t_end=t1, t_start=t0, exact=sol, exact_front=sol.front,
                   phase_change=PhaseChange(T_m=T_m, latent=latent, front=sol.front(t0), solid=solid, liquid=liquid),
                   description=text)


CASES: list[Case] = []


@declare(CASES, "stefan-1d", ("C5",), "two-phase solidification with a moving front (Neumann's solution)")
def stefan_1d(name: str) -> Problem:
    """Wall T = -1, T_m = 0, T_i = 0.5, k_s = 2, k_l = 1, rho_c = 1, L = 2: ``stefan_two_phase()``."""
    return _stefan(name, stefan_two_phase(), Material(2.0, 1.0), Material(1.0, 1.0), 2.0, 0.0,
                   "two-phase Neumann solidification: wall T=-1, T_m=0, T_i=0.5, k_s=2, k_l=1, L=2")


@declare(CASES, "stefan-1phase-1d", ("C5",),
         "one-phase solidification (liquid at the melting point) with a moving front")
def stefan_1phase_1d(name: str) -> Problem:
    """Wall T = -1, T_m = T_i = 0, k = rho_c = 1, L = 1: ``stefan_one_phase()``."""
    return _stefan(name, stefan_one_phase(), UNIT, UNIT, 1.0, 0.0,
                   "one-phase Neumann solidification: wall T=-1, T_m=T_i=0, k=1, L=1")
