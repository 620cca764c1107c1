"""Exact solutions of the builtin cases of docs/cases.md.

Heat equation ``rho_c T_t = div(k grad T)`` in SI units: lengths in m, t in s, T in K,
k in W/(m K), rho_c in J/(m^3 K), alpha = k/rho_c in m^2/s, h and h_c in W/(m^2 K),
latent heat per unit volume in J/m^3.

Every solution is a callable ``T(x, y, t) -> ndarray``: x and y are arrays or scalars that
broadcast together (y is accepted and ignored by the 1D cases), t is a float. Every solution
also has an analytic ``grad(x, y, t) -> (dT/dx, dT/dy)`` so that boundary fluxes can be
computed exactly (see ``flux_into_body``).

Sign conventions (SPEC section 2), with n the outward normal of the body:
  * Neumann: ``-k dT/dn = -q``, q the heat flux INTO the body, i.e. ``q = k dT/dn``.
  * Robin:   ``-k dT/dn = h (T - T_inf)``; the 1D/2D cases use ``h = Bi k`` on a unit length.

All eigenvalues and similarity constants are computed with ``scipy.optimize.brentq`` on
brackets derived in the docstrings; nothing is a typed-in constant.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq
from scipy.special import erf, erfcx

Array = NDArray[np.float64]
Trig = Literal["sin", "cos"]
Edge = Literal["left", "right", "bottom", "top"]

_XTOL = 1e-15  # absolute root tolerance; brentq's default relative tolerance (4 eps) also applies

_OUTWARD_NORMALS: dict[str, tuple[float, float]] = {
    "left": (-1.0, 0.0),
    "right": (1.0, 0.0),
    "bottom": (0.0, -1.0),
    "top": (0.0, 1.0),
}


class ExactSolution(Protocol):
    """What every exact solution offers: its value and its analytic gradient."""

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array: ...

    def grad(self, x: ArrayLike, y: ArrayLike, t: float) -> tuple[Array, Array]: ...


def _xy(x: ArrayLike, y: ArrayLike) -> tuple[Array, Array]:
    """x and y as float arrays broadcast to a common shape."""
    bx, by = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return bx, by


def _require_positive(**values: float) -> None:
    for name, value in values.items():
        if not value > 0.0:
            raise ValueError(f"{name} must be positive, got {value!r}")


def _require_interface(a: float, length: float) -> None:
    _require_positive(length=length)
    if not 0.0 < a < length:
        raise ValueError(f"interface a = {a!r} must lie strictly inside (0, {length!r})")


# --------------------------------------------------------------------------------------------
# Eigenvalues and similarity constants
# --------------------------------------------------------------------------------------------


def robin_eigenvalue(biot: float) -> float:
    """Smallest positive root of ``lam tan(lam) = Bi`` (Bi > 0).

    Solved as f(lam) = lam sin(lam) - Bi cos(lam) = 0, which has no poles. Bracket [0, pi/2]:
    f(0) = -Bi < 0, f(pi/2) = pi/2 > 0 and f' = (1 + Bi) sin(lam) + lam cos(lam) > 0 inside, so
    the root is unique there; it is the smallest positive one because for lam in (0, pi/2)
    lam tan(lam) grows from 0 through Bi only once. Bi = 1 gives 0.86033359.
    """
    _require_positive(biot=biot)
    return brentq(lambda lam: lam * math.sin(lam) - biot * math.cos(lam),
                  0.0, 0.5 * math.pi, xtol=_XTOL)


def robin_dirichlet_eigenvalue(biot: float) -> float:
    """Smallest positive root of ``beta cot(beta) = -Bi`` (Bi > 0).

    Solved as g(beta) = beta cos(beta) + Bi sin(beta) = 0 (no poles). On (0, pi/2] both terms
    are positive, so there is no root there. Bracket [pi/2, pi]: g(pi/2) = Bi > 0,
    g(pi) = -pi < 0 and g' = (1 + Bi) cos(beta) - beta sin(beta) < 0 inside, so the root is
    unique. Bi = 1 gives 2.02875784.
    """
    _require_positive(biot=biot)
    return brentq(lambda beta: beta * math.cos(beta) + biot * math.sin(beta),
                  0.5 * math.pi, math.pi, xtol=_XTOL)


def composite_eigenvalue(k1: float, rc1: float, k2: float, rc2: float,
                         a: float, length: float) -> float:
    """Smallest positive root beta of the two-layer (perfect contact) eigenvalue equation.

    D(beta) = (k1/sqrt(alpha1)) cot(beta a/sqrt(alpha1))
              + (k2/sqrt(alpha2)) cot(beta (L - a)/sqrt(alpha2)) = 0,
    for the modes X(x) exp(-beta^2 t) of the slab with T = 0 at both ends (see ``composite_1d``).

    Bracket: D is strictly decreasing on every interval free of poles (d cot/du = -csc^2 u), and
    it runs from +inf (right of a pole, and at beta -> 0+) to -inf (left of the next pole). So
    there is exactly one root between consecutive poles and none at a pole. The smallest root
    lies in (0, p1), p1 = min(pi sqrt(alpha1)/a, pi sqrt(alpha2)/(L - a)) the first pole; brentq
    runs on [1e-9 p1, (1 - 1e-12) p1], whose end values have the signs + and -.
    k = 1 | 10, rho_c = 1, a = 0.5, L = 1 gives 5.55479457.
    """
    _require_positive(k1=k1, rc1=rc1, k2=k2, rc2=rc2)
    _require_interface(a, length)
    s1, s2 = math.sqrt(k1 / rc1), math.sqrt(k2 / rc2)

    def d(beta: float) -> float:
        return (k1 / s1) / math.tan(beta * a / s1) + (k2 / s2) / math.tan(beta * (length - a) / s2)

    first_pole = min(math.pi * s1 / a, math.pi * s2 / (length - a))
    return brentq(d, 1e-9 * first_pole, (1.0 - 1e-12) * first_pole, xtol=_XTOL)


def contact_eigenvalue(k: float, h_c: float, a: float, length: float) -> float:
    """Smallest positive root beta of ``k beta cos(beta a) cos(beta (L-a)) + h_c sin(beta L) = 0``.

    beta is the wavenumber of the mode sin(beta x) | A sin(beta (L - x)) of a slab of one
    material with an imperfect contact (conductance h_c) at x = a and T = 0 at both ends; the
    mode decays as exp(-alpha beta^2 t) (= exp(-beta^2 t) for alpha = 1, SPEC's contact-1d).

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
    _require_positive(k=k, h_c=h_c)
    _require_interface(a, length)

    def g(beta: float) -> float:
        return k * beta * math.cos(beta * a) * math.cos(beta * (length - a)) \
            + h_c * math.sin(beta * length)

    lower = math.pi / (2.0 * max(a, length - a))
    upper = math.pi / length
    if lower == upper:  # a == L/2: G(pi/L) = 0 exactly
        return upper
    return brentq(g, lower, upper, xtol=_XTOL)


def stefan_one_phase_lambda(stefan_number: float) -> float:
    """Root lam of ``sqrt(pi) lam exp(lam^2) erf(lam) = St`` (one-phase Neumann problem).

    The left side increases strictly from 0 (lam = 0). Bracket [0, max(1, sqrt(St))]: at
    lam = max(1, sqrt(St)) the left side is >= sqrt(pi) erf(1) lam exp(lam^2) >= 1.49 lam^2 > St
    (using exp(lam^2) >= lam). St = 1 gives 0.62006263.
    """
    _require_positive(stefan_number=stefan_number)

    def f(lam: float) -> float:
        return math.sqrt(math.pi) * lam * math.exp(lam * lam) * math.erf(lam) - stefan_number

    return brentq(f, 0.0, max(1.0, math.sqrt(stefan_number)), xtol=_XTOL)


def stefan_lambda(k_s: float, rc_s: float, k_l: float, rc_l: float, latent: float,
                  T_w: float, T_m: float, T_i: float) -> float:
    """Root lam of the two-phase Neumann (solidification) transcendental equation.

    exp(-lam^2)/erf(lam) - (k_l/k_s) nu ((T_i - T_m)/(T_m - T_w)) exp(-nu^2 lam^2)/erfc(nu lam)
        = lam sqrt(pi)/St,   nu = sqrt(alpha_s/alpha_l),  St = rc_s (T_m - T_w)/latent,

    which is the Stefan condition latent ds/dt = k_s dT_s/dx - k_l dT_l/dx at x = s(t) for
    s = 2 lam sqrt(alpha_s t) and the profiles of ``stefan_two_phase`` (divide the condition by
    k_s (T_m - T_w)/sqrt(pi alpha_s t); alpha_s/k_s = 1/rc_s). exp(-z^2)/erfc(z) is evaluated as
    1/erfcx(z). Requires T_w < T_m <= T_i.

    Bracket: every term of f(lam) = lhs - rhs decreases strictly with lam (exp(-z^2)/erfc(z)
    increases with z), f(0+) = +inf, and at the one-phase root lam1 (``stefan_one_phase_lambda``
    of the same St) the first and last terms cancel, so f(lam1) <= 0: the unique root is in
    (0, lam1], bracketed by [1e-300, lam1]. The SPEC stefan-1d data give 0.39664166.
    """
    _require_positive(k_s=k_s, rc_s=rc_s, k_l=k_l, rc_l=rc_l, latent=latent)
    if not T_w < T_m <= T_i:
        raise ValueError(f"need T_w < T_m <= T_i for solidification, got {T_w}, {T_m}, {T_i}")
    stefan = rc_s * (T_m - T_w) / latent
    nu = math.sqrt((k_s / rc_s) / (k_l / rc_l))
    liquid_weight = (k_l / k_s) * nu * (T_i - T_m) / (T_m - T_w)

    def f(lam: float) -> float:
        return (math.exp(-lam * lam) / math.erf(lam) - liquid_weight / float(erfcx(nu * lam))
                - lam * math.sqrt(math.pi) / stefan)

    return brentq(f, 1e-300, 2.0 * stefan_one_phase_lambda(stefan), xtol=_XTOL)


# --------------------------------------------------------------------------------------------
# Solution classes
# --------------------------------------------------------------------------------------------


def _trig(kind: Trig, w: float, s: Array) -> tuple[Array, Array]:
    """(f, f') for f(s) = sin(w s) or cos(w s)."""
    if kind == "sin":
        return np.sin(w * s), w * np.cos(w * s)
    return np.cos(w * s), -w * np.sin(w * s)


@dataclass(frozen=True)
class SeparableSolution:
    """T = offset + slope_x x + slope_y y + X(x) Y(y) exp(-alpha (wx^2 + wy^2) t).

    X(x) = sin or cos(wx x), Y(y) = sin or cos(wy y); a 1D case has y_kind = "cos", wy = 0
    (Y = 1). The linear part is harmonic and each trigonometric factor satisfies X'' = -wx^2 X,
    so rho_c T_t = k laplace(T) holds exactly with alpha = k/rho_c.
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

    @property
    def decay_rate(self) -> float:
        """alpha (wx^2 + wy^2), 1/s."""
        return self.k / self.rho_c * (self.wx ** 2 + self.wy ** 2)

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        x, y = _xy(x, y)
        fx, _ = _trig(self.x_kind, self.wx, x)
        fy, _ = _trig(self.y_kind, self.wy, y)
        return np.asarray(self.offset + self.slope_x * x + self.slope_y * y
                          + fx * fy * math.exp(-self.decay_rate * t))

    def grad(self, x: ArrayLike, y: ArrayLike, t: float) -> tuple[Array, Array]:
        x, y = _xy(x, y)
        fx, dfx = _trig(self.x_kind, self.wx, x)
        fy, dfy = _trig(self.y_kind, self.wy, y)
        decay = math.exp(-self.decay_rate * t)
        return (np.asarray(self.slope_x + dfx * fy * decay),
                np.asarray(self.slope_y + fx * dfy * decay))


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
        x, _ = _xy(x, y)
        s, _, m, _ = self._pieces(x, right_limit)
        return s + m * math.exp(-self.decay_rate * t)

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        return self._value(x, y, t, right_limit=False)

    def right(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        """As the main callable, but the right-side limit at x == a."""
        return self._value(x, y, t, right_limit=True)

    def grad(self, x: ArrayLike, y: ArrayLike, t: float, *,
             right_limit: bool = False) -> tuple[Array, Array]:
        x, y = _xy(x, y)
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
    A = (sin(beta a) + (k beta/h_c) cos(beta a)) / sin(beta (L-a)), which equals SPEC's
    -cos(beta a)/cos(beta (L-a)) at an eigenvalue and stays defined for a = L/2 (A = 1);
    sin(beta (L-a)) > 0 because beta <= pi/L.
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
        x, _ = _xy(x, y)
        return self.T_w + (self.T_m - self.T_w) * erf(self._eta(x, t)) / math.erf(self.lam)

    def liquid(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        """Liquid-phase formula T_l(x, t) (for any x), with
        erfc(nu eta)/erfc(nu lam) = exp(nu^2 (lam^2 - eta^2)) erfcx(nu eta)/erfcx(nu lam)."""
        x, _ = _xy(x, y)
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
        x, y = _xy(x, y)
        return np.where(x < self.front(t), self.solid(x, y, t), self.liquid(x, y, t))

    def grad(self, x: ArrayLike, y: ArrayLike, t: float) -> tuple[Array, Array]:
        x, y = _xy(x, y)
        dtdx = np.where(x < self.front(t), self._dsolid_dx(x, t), self._dliquid_dx(x, t))
        return dtdx, np.zeros_like(y)


# --------------------------------------------------------------------------------------------
# Builders of the docs/cases.md cases
# --------------------------------------------------------------------------------------------


def dirichlet_1d() -> SeparableSolution:
    """dirichlet-1d: T = exp(-pi^2 t) sin(pi x) on [0, 1], k = rho_c = 1.

    Initial: T0 = sin(pi x). Boundary: T(0) = T(1) = 0.
    """
    return SeparableSolution(0.0, 0.0, 0.0, "sin", math.pi)


def neumann_1d() -> SeparableSolution:
    """neumann-1d: T = 1 - x/2 + exp(-pi^2 t) cos(pi x) on [0, 1], k = rho_c = 1.

    Initial: T0 = 1 - x/2 + cos(pi x). Boundary: q_in(0) = 0.5, q_in(1) = -0.5 for all t.
    """
    return SeparableSolution(1.0, -0.5, 0.0, "cos", math.pi)


def robin_1d(biot: float = 1.0, T_inf: float = 0.5) -> SeparableSolution:
    """robin-1d: T = T_inf + cos(lam x) exp(-lam^2 t), lam tan(lam) = Bi (wx is lam).

    Initial: T0 = T_inf + cos(lam x). Boundary: insulated x = 0; Robin at x = 1 with h = Bi k
    and T_inf.
    """
    return SeparableSolution(T_inf, 0.0, 0.0, "cos", robin_eigenvalue(biot))


def robin_dirichlet_1d(biot: float = 1.0) -> SeparableSolution:
    """robin-dirichlet-1d: T = sin(beta x) exp(-beta^2 t), beta cot(beta) = -Bi (wx is beta).

    Initial: T0 = sin(beta x). Boundary: T(0) = 0; Robin at x = 1 with h = Bi k, T_inf = 0.
    """
    return SeparableSolution(0.0, 0.0, 0.0, "sin", robin_dirichlet_eigenvalue(biot))


def dirichlet_2d() -> SeparableSolution:
    """dirichlet-2d: T = sin(pi x) sin(pi y) exp(-2 pi^2 t) on the unit square.

    Initial: T0 = sin(pi x) sin(pi y). Boundary: T = 0 on all four edges.
    """
    return SeparableSolution(0.0, 0.0, 0.0, "sin", math.pi, "sin", math.pi)


def neumann_2d() -> SeparableSolution:
    """neumann-2d: T = 1 - x/2 + y/4 + cos(pi x) cos(pi y) exp(-2 pi^2 t) on the unit square.

    Initial: T0 = 1 - x/2 + y/4 + cos(pi x) cos(pi y). Boundary (q_in = k dT/dn_out, constant in
    time since the mode has zero normal derivative on every edge): left 0.5, right -0.5,
    bottom -0.25, top 0.25 (see ``neumann_2d_flux_in``).
    """
    return SeparableSolution(1.0, -0.5, 0.25, "cos", math.pi, "cos", math.pi)


def robin_2d(biot: float = 1.0, T_inf: float = 0.5) -> SeparableSolution:
    """robin-2d: T = T_inf + cos(lam x) cos(lam y) exp(-2 lam^2 t), lam tan(lam) = Bi.

    Initial: T0 = T_inf + cos(lam x) cos(lam y). Boundary: insulated x = 0 and y = 0; Robin at
    x = 1 and y = 1 with h = Bi k and T_inf.
    """
    lam = robin_eigenvalue(biot)
    return SeparableSolution(T_inf, 0.0, 0.0, "cos", lam, "cos", lam)


def mixed_2d(biot: float = 1.0) -> SeparableSolution:
    """mixed-2d: T = sin(beta x) cos(lam y) exp(-(beta^2 + lam^2) t) on the unit square.

    beta cot(beta) = -Bi (wx), lam tan(lam) = Bi (wy). Initial: T0 = sin(beta x) cos(lam y).
    Boundary: T = 0 at x = 0; Robin h = Bi k, T_inf = 0 at x = 1 and y = 1; insulated y = 0.
    """
    return SeparableSolution(0.0, 0.0, 0.0, "sin", robin_dirichlet_eigenvalue(biot),
                             "cos", robin_eigenvalue(biot))


def composite_1d(k1: float = 1.0, rc1: float = 1.0, k2: float = 10.0, rc2: float = 1.0,
                 a: float = 0.5, length: float = 1.0, T0: float = 0.0,
                 TL: float = 1.0) -> CompositeSolution:
    """composite-1d: T = T_s(x) + X1(x) exp(-beta1^2 t), layers k1, rc1 | k2, rc2 at x = a.

    Initial: T0(x) = T_s(x) + X1(x). Boundary: T(0) = T0, T(L) = TL. Interface: T and k dT/dx
    continuous at x = a.
    """
    beta = composite_eigenvalue(k1, rc1, k2, rc2, a, length)
    return CompositeSolution(a=a, length=length, k1=k1, rc1=rc1, k2=k2, rc2=rc2,
                             T0=T0, TL=TL, beta=beta)


def contact_1d(k: float = 1.0, rc: float = 1.0, h_c: float = 2.0, a: float = 0.4,
               length: float = 1.0, T0: float = 1.0, TL: float = 0.0) -> ContactSolution:
    """contact-1d: T = T_s(x) + X1(x) exp(-alpha beta1^2 t), imperfect contact h_c at x = a.

    Initial: T0(x) = T_s(x) + X1(x), two-valued at x = a. Boundary: T(0) = T0, T(L) = TL.
    Interface: -k T'(a-) = h_c (T(a-) - T(a+)) = -k T'(a+).
    """
    _require_positive(k=k, rc=rc)
    beta = contact_eigenvalue(k, h_c, a, length)
    return ContactSolution(a=a, length=length, k=k, rc=rc, h_c=h_c, T0=T0, TL=TL, beta=beta)


def stefan_two_phase(k_s: float = 2.0, rc_s: float = 1.0, k_l: float = 1.0, rc_l: float = 1.0,
                     latent: float = 2.0, T_w: float = -1.0, T_m: float = 0.0,
                     T_i: float = 0.5) -> StefanSolution:
    """stefan-1d: two-phase Neumann solution on [0, 2], t from 0.01 to 1.01.

    Initial: the exact field at t = 0.01 (front at s(0.01)). Boundary: T(0, t) = T_w;
    T(2, t) from the exact solution.
    """
    lam = stefan_lambda(k_s, rc_s, k_l, rc_l, latent, T_w, T_m, T_i)
    return StefanSolution(k_s, rc_s, k_l, rc_l, latent, T_w, T_m, T_i, lam)


def stefan_one_phase(k: float = 1.0, rc: float = 1.0, latent: float = 1.0,
                     T_w: float = -1.0, T_m: float = 0.0) -> StefanSolution:
    """stefan-1phase-1d: one-phase Neumann solution (liquid at T_m), on [0, 2], t 0.01 -> 1.01.

    lam from sqrt(pi) lam exp(lam^2) erf(lam) = St, St = rc (T_m - T_w)/latent.
    Initial: the exact field at t = 0.01 (T = T_m beyond the front). Boundary: T(0, t) = T_w;
    T(2, t) = T_m.
    """
    _require_positive(k=k, rc=rc, latent=latent)
    if not T_w < T_m:
        raise ValueError(f"need T_w < T_m for solidification, got {T_w}, {T_m}")
    lam = stefan_one_phase_lambda(rc * (T_m - T_w) / latent)
    return StefanSolution(k, rc, k, rc, latent, T_w, T_m, T_m, lam)


# --------------------------------------------------------------------------------------------
# Boundary fluxes
# --------------------------------------------------------------------------------------------


def flux_into_body(solution: ExactSolution, edge: Edge,
                   k: float = 1.0) -> Callable[[ArrayLike, ArrayLike, float], Array]:
    """q_in(x, y, t) = k grad(T) . n_out on the named edge, from the analytic gradient.

    Edges: "left" (n = -x), "right" (+x), "bottom" (-y), "top" (+y); 1D uses left/right. This
    is the Neumann datum q of SPEC (-k dT/dn = -q, q the heat flux into the body), W/m^2.
    """
    nx, ny = _OUTWARD_NORMALS[edge]

    def q_in(x: ArrayLike, y: ArrayLike, t: float) -> Array:
        dtdx, dtdy = solution.grad(x, y, t)
        return k * (nx * dtdx + ny * dtdy)

    return q_in


def neumann_2d_flux_in(edge: Edge) -> Callable[[ArrayLike, ArrayLike, float], Array]:
    """neumann-2d's flux into the body on an edge (k = 1): left 0.5, right -0.5,
    bottom -0.25, top 0.25, evaluated from the exact solution."""
    return flux_into_body(neumann_2d(), edge)
