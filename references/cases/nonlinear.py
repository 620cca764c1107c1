"""Nonlinear cases: radiating walls and a conductivity or heat capacity that depends on T.

None of them decides a claim (C1-C7): they are the report's extensions, which show whether second
order survives radiation and k(T) (issue 23). All data are in SI units with T in K (absolute
temperatures: a radiating wall's flux out of the body is e sigma (T^4 - T_inf^4), sigma =
``core.problem.SIGMA``).

* ``radiation-rod-1d`` and ``radiation-rod-kt-1d``: a steady rod, 600 K at x = 0 and radiating
  at x = L to surroundings at 300 K, with no source, in closed form (``RadiatingRod``): with
  k constant T is linear; with k(T) = k0 (1 + b (T - Tr)) the Kirchhoff transform
  Phi(T) = integral_Tr^T k is linear in x and T(x) = Tr + (sqrt(1 + 2 b Phi(x)/k0) - 1)/b. The
  radiating end's temperature T_L is the root of a quartic (``RadiatingRod.end_temperature``).
* ``mms-kt-1d``, ``mms-kt-2d``, ``mms-radiation-2d`` (transient) and ``steady-kt-radiation-2d``:
  manufactured case-file texts (``NONLINEAR_TOML``, by name), whose source and wall data
  ``core.manufactured`` derives with the law substituted (docs/manufactured.md); a radiation
  wall's T_inf is then (T^4 + k dT/dn / (e sigma))^(1/4).
* ``mms-convection-radiation-2d``: the manufactured plate of ``mms-radiation-2d`` with a wall that
  convects and radiates (Robin with an emissivity). ``[manufactured]`` refuses such a wall (its
  T_inf is the root of a quartic), so the case is built here: the text with that wall as Neumann
  gives the source, the exact field and k dT/dn, and T_inf is ``CombinedAmbient``, solved per
  point by Newton's method.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np
from numpy.polynomial import polynomial
from numpy.typing import ArrayLike

from ...core.case import Case
from ...core.problem import SIGMA, Dirichlet, Field, Material, Problem, ProblemError, Radiation, Robin, TemperatureLaw
from .common import Array, declare, declare_text, require_positive, xy

NONLINEAR_TOML: dict[str, str] = {}
"""Case name -> the TOML text of its case file (the manufactured nonlinear cases)."""
CASES: list[Case] = []

NEWTON_POLISH = 3
"""Newton steps after numpy's polynomial roots (the eigenvalues of the companion matrix, good to
~1e-13 relative): each at least doubles the correct digits, so three reach the rounding floor."""


@dataclass(frozen=True)
class RadiatingRod:
    """The steady rod 0 <= x <= L: T(0) = T0, the end x = L radiating to T_inf
    (-k dT/dx = e sigma (T^4 - T_inf^4) there), no source, k(T) = k0 (1 + b (T - Tr)) (b = 0:
    a constant k0).

    d/dx (k dT/dx) = 0 makes the Kirchhoff potential Phi(T) = k0 ((T - Tr) + b (T - Tr)^2 / 2)
    (dPhi/dx = k dT/dx) linear in x: Phi(x) = Phi(T0) - F x, F = e sigma (T_L^4 - T_inf^4) the
    heat flux through the rod (W/m^2), and T(x) the positive branch of the quadratic Phi(T) =
    Phi(x)."""

    T0: float
    T_inf: float
    emissivity: float
    length: float
    k0: float
    b: float = 0.0
    Tr: float = 300.0

    def __post_init__(self) -> None:
        require_positive(T_inf=self.T_inf, emissivity=self.emissivity, length=self.length, k0=self.k0)
        if not self.T0 > self.T_inf:
            raise ValueError(f"T0 = {self.T0!r} must exceed T_inf = {self.T_inf!r} (the rod loses heat)")
        if not self.k(self.T_inf) > 0 or not self.k(self.T0) > 0:
            raise ValueError("k(T) must be positive between T_inf and T0")

    def k(self, T: ArrayLike) -> Array:
        """k(T), W/(m K)."""
        return self.k0 * (1.0 + self.b * (np.asarray(T, dtype=float) - self.Tr))

    def phi(self, T: ArrayLike) -> Array:
        """The Kirchhoff potential integral_Tr^T k(s) ds, W/m."""
        u = np.asarray(T, dtype=float) - self.Tr
        return self.k0 * (u + 0.5 * self.b * u * u)

    def end_equation(self) -> np.ndarray:
        """The coefficients (increasing powers of T_L) of the quartic g(T_L) = Phi(T_L) - Phi(T0)
        + e sigma L (T_L^4 - T_inf^4), whose root in (T_inf, T0) is the radiating end's T (the
        flux Phi(T0) - Phi(T_L) = F L conducted equals the flux radiated)."""
        es_l = self.emissivity * SIGMA * self.length
        k0, b, Tr = self.k0, self.b, self.Tr
        constant = k0 * (0.5 * b * Tr * Tr - Tr) - float(self.phi(self.T0)) - es_l * self.T_inf ** 4
        return np.array([constant, k0 * (1.0 - b * Tr), 0.5 * k0 * b, 0.0, es_l])

    @property
    def end_temperature(self) -> float:
        """T_L: the root of ``end_equation`` in (T_inf, T0), from numpy's polynomial roots polished
        by Newton's method (g is increasing there, g(T_inf) < 0 < g(T0): the root is unique)."""
        cached = self.__dict__.get("_end")
        if cached is not None:
            return cached
        coefficients = self.end_equation()
        roots = polynomial.polyroots(coefficients)
        real = [r.real for r in roots if abs(r.imag) <= 1e-9 * abs(r) and self.T_inf < r.real < self.T0]
        if len(real) != 1:
            raise ValueError(f"expected one root of the radiating end's quartic in ({self.T_inf}, {self.T0}), "
                             f"got {roots}")
        T = real[0]
        slope = polynomial.polyder(coefficients)
        for _ in range(NEWTON_POLISH):
            T -= polynomial.polyval(T, coefficients) / polynomial.polyval(T, slope)
        object.__setattr__(self, "_end", float(T))
        return float(T)

    @property
    def flux(self) -> float:
        """F = e sigma (T_L^4 - T_inf^4), W/m^2, the heat flux along +x."""
        return self.emissivity * SIGMA * (self.end_temperature ** 4 - self.T_inf ** 4)

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        bx, _ = xy(x, y)
        potential = float(self.phi(self.T0)) - self.flux * bx
        if self.b == 0.0:
            return self.Tr + potential / self.k0
        return self.Tr + (np.sqrt(1.0 + 2.0 * self.b * potential / self.k0) - 1.0) / self.b

    def grad(self, x: ArrayLike, y: ArrayLike, t: float) -> tuple[Array, Array]:
        """(dT/dx, 0) = (-F / k(T), 0)."""
        bx, by = xy(x, y)
        return -self.flux / self.k(self(bx, by, t)), np.zeros_like(by)

    def material(self, rho_c: float) -> Material:
        """The rod's material: k0 alone, or the law k0 (1 + b (T - Tr)) as case-file text."""
        if self.b == 0.0:
            return Material(self.k0, rho_c)
        return Material(TemperatureLaw.parse(f"{self.k0!r}*(1 + {self.b!r}*(T - {self.Tr!r}))", "material k"), rho_c)

    def problem(self, name: str, rho_c: float, description: str) -> Problem:
        """The steady Problem: Dirichlet T0 at left, radiation to T_inf at right."""
        return Problem(name=name, extent=(self.length,), material=self.material(rho_c),
                       boundaries={"left": Dirichlet(Field.constant(self.T0)),
                                   "right": Radiation.of(self.emissivity, self.T_inf)},
                       exact=self, steady=True, description=description)


# The lattice spacing is dx = 1/(n - 1) m and must divide every extent at every level, so the rods
# and plates are 1 m long: metal parts (k 11-20 W/(m K)) whose radiating walls matter (a radiative
# Biot number 4 e sigma T^3 L / k ~ 1.5-1.7), with diffusion times of days and manufactured time
# scales of hours (dt at n = 65 ~ 10-12 s: ~800 explicit steps).
INCONEL = 11.4
"""k of Inconel 718 at 300 K, W/(m K)."""
INCONEL_RHO_C = 3.7e6
"""rho_c of Inconel 718, J/(m^3 K) (8190 kg/m^3 x 435 J/(kg K)); a steady case does not use it."""
ROD = RadiatingRod(T0=600.0, T_inf=300.0, emissivity=0.8, length=1.0, k0=INCONEL)
"""A 1 m Inconel rod, 600 K at one end, radiating (e = 0.8, oxidised) to 300 K at the other:
4 e sigma T_L^3 L / k = 1.53, so the end cools well below 600 K (T_L = 457.66 K)."""
ROD_KT = RadiatingRod(T0=600.0, T_inf=300.0, emissivity=0.8, length=1.0, k0=INCONEL, b=1.5e-3, Tr=300.0)
"""The same rod with Inconel's k rising 1.5e-3 per K above 300 K (14.4-16.5 W/(m K) along the rod;
T_L = 474.73 K): T(x) is no polynomial, so the orders are meaningful."""


@declare(CASES, "radiation-rod-1d", (),
         "steady: a 1 m Inconel rod (k = 11.4), 600 K at x = 0, radiating (e = 0.8) to 300 K at x = 1; "
         "exact (T linear, the end's 457.66 K the root of a quartic); no claim (extensions)")
def radiation_rod(name: str) -> Problem:
    """A linear exact field: second-order methods are exact on it, so it tests the radiation
    closure and the Newton solve, not the order."""
    return ROD.problem(name, INCONEL_RHO_C, "steady rod with a radiating end, k constant (exact)")


@declare(CASES, "radiation-rod-kt-1d", (),
         "steady: the radiating rod of radiation-rod-1d with k(T) = 11.4 (1 + 1.5e-3 (T - 300)); exact by "
         "the Kirchhoff transform (T a square root in x, the end at 474.73 K); no claim (extensions)")
def radiation_rod_kt(name: str) -> Problem:
    return ROD_KT.problem(name, INCONEL_RHO_C, "steady rod with a radiating end and k(T) (exact, Kirchhoff)")


_nonlinear = partial(declare_text, CASES, NONLINEAR_TOML)
"""Declare a manufactured nonlinear case from the text of its case file (``common.declare_text``)."""

# Stainless steel (AISI 304): k 14.9 W/(m K) at 300 K rising ~1.1e-3 per K, rho_c ~ 3.8e6 J/(m^3 K)
# rising slowly; alpha ~ 4-5e-6 m^2/s.
_nonlinear("mms-kt-1d", (),
           "manufactured 1D: a 1 m stainless-steel bar with k(T) and rho_c(T), a Dirichlet and a Neumann end, "
           "T 465-610 K over 8000 s; no claim (extensions)", '''dim = 1
extent = [1.0]
t_end = 8000.0
[material]
k = "14.9*(1 + 1.1e-3*(T - 300))"
rho_c = "3.8e6*(1 + 2e-4*(T - 300))"
[boundary.left]
type = "dirichlet"
[boundary.right]
type = "neumann"
[manufactured]
T = "450 + 120*exp(-t/8000)*sin(2.5*x + 0.4) + 75*x*(1 + t/20000)"
''')

_nonlinear("mms-kt-2d", (),
           "manufactured 2D: a 1 m stainless-steel plate with k(T), a Robin edge (h 50-250 W/(m^2 K) along "
           "it), a Neumann and two Dirichlet edges, T 405-555 K over 8000 s; no claim (extensions)", '''dim = 2
extent = [1.0, 1.0]
t_end = 8000.0
[material]
k = "14.9*(1 + 1.1e-3*(T - 300))"
rho_c = 3.8e6
[boundary.left]
type = "dirichlet"
[boundary.right]
type = "robin"
h = "50 + 200*y"
[boundary.bottom]
type = "neumann"
[boundary.top]
type = "dirichlet"
[manufactured]
T = "450 + 100*exp(-t/8000)*cos(2*x + 1.2*y) + 100*x*y*(1 + t/20000)"
''')

_STEEL_PLATE = '''dim = 2
extent = [1.0, 1.0]
t_end = 10000.0
[material]
k = 15.0
rho_c = 3.8e6
[boundary.left]
type = "dirichlet"
[boundary.right]
{right}
[boundary.bottom]
type = "neumann"
[boundary.top]
type = "dirichlet"
[manufactured]
T = "560 - 100*x + 15*exp(-t/10000)*cos(x + 2*y) + 5*x*y"
'''
"""The stainless-steel plate of mms-radiation-2d and mms-convection-radiation-2d, with its right
wall ``{right}`` to fill in."""

_nonlinear("mms-radiation-2d", (),
           "manufactured 2D: a 1 m stainless-steel plate (k = 15) with one radiating edge (e = 0.9, "
           "surroundings 320-360 K), a Neumann and two Dirichlet edges, T 450-575 K over 10000 s; no claim "
           "(extensions)", _STEEL_PLATE.format(right='type = "radiation"\nemissivity = 0.9'))

_nonlinear("steady-kt-radiation-2d", (),
           "steady manufactured 2D: a 1 m Inconel plate with k(T) = 11.4 (1 + 1.5e-3 (T - 300)), a radiating "
           "edge (e = 0.85, surroundings 470-480 K), a Robin (h = 25), a Neumann and a Dirichlet edge, "
           "T 520-610 K; no claim (extensions)", '''dim = 2
extent = [1.0, 1.0]
steady = true
[material]
k = "11.4*(1 + 1.5e-3*(T - 300))"
rho_c = 3.7e6
[boundary.left]
type = "dirichlet"
[boundary.right]
type = "radiation"
emissivity = 0.85
[boundary.bottom]
type = "robin"
h = 25.0
[boundary.top]
type = "neumann"
[manufactured]
T = "600 - 80*x + 10*cos(x + 1.5*y) + 10*x*x*y"
''')


@dataclass(frozen=True, eq=False)
class CombinedAmbient:
    """T_inf(x, y, t) of a wall that convects (h) and radiates (emissivity e) with the flux k dT/dn
    into the body of a known field T: the positive root s of f(s) = h s + e sigma s^4 = R,
    R = h T + e sigma T^4 + k dT/dn (from -k dT/dn = h (T - T_inf) + e sigma (T^4 - T_inf^4)).

    f is increasing and convex for s > 0, and f(s) >= h s, f(s) >= e sigma s^4, so min(R/h,
    (R/(e sigma))^(1/4)) is at or above the root, and Newton's method from there descends to it
    monotonically, vectorised over the points (to a step of ``TOLERANCE`` relative). R <= 0 has no
    positive root: nan there (the builtin data keep R > 0, as the tests check)."""

    h: float
    emissivity: float
    T: Field
    flux_in: Field

    TOLERANCE = 1e-14
    MAX_ITERATIONS = 60

    def rhs(self, x, y, t) -> Array:
        """R = h T + e sigma T^4 + k dT/dn (W/m^2)."""
        T = self.T(x, y, t)
        return self.h * T + self.emissivity * SIGMA * T ** 4 + self.flux_in(x, y, t)

    def __call__(self, x, y, t) -> Array:
        R = np.asarray(self.rhs(x, y, t), dtype=float)
        es = self.emissivity * SIGMA
        positive = R > 0
        safe = np.where(positive, R, 1.0)
        s = np.minimum(safe / self.h, (safe / es) ** 0.25)
        for _ in range(self.MAX_ITERATIONS):
            step = (self.h * s + es * s ** 4 - safe) / (self.h + 4.0 * es * s ** 3)
            s = s - step
            if np.all(np.abs(step) <= self.TOLERANCE * s):
                return np.where(positive, s, np.nan)
        raise ProblemError(f"the combined wall's T_inf: Newton's method did not converge in {self.MAX_ITERATIONS} "
                           f"steps (largest last step {float(np.max(np.abs(step))):.3g} K)")


FURNACE_WALL = (10.0, 0.9)
"""(h W/(m^2 K), emissivity): natural convection and radiation from a hot oxidised steel wall."""


@declare(CASES, "mms-convection-radiation-2d", (),
         "manufactured 2D: the plate of mms-radiation-2d with a wall that convects (h = 10) and "
         "radiates (e = 0.9) to surroundings at 385-410 K (T_inf by Newton per point); no claim (extensions)")
def convection_radiation(name: str) -> Problem:
    from dataclasses import replace

    from ...core.case_file import load_case_text  # sympy is imported only when the case is built

    # the plate with its right wall Neumann: the source, the exact field and the k dT/dn that the
    # combined wall must carry
    base = load_case_text(f'name = "{name}"\n' + _STEEL_PLATE.format(right='type = "neumann"'), f"builtin:{name}")
    h, emissivity = FURNACE_WALL
    ambient = CombinedAmbient(h, emissivity, base.exact, base.boundaries["right"].flux_in)
    wall = Robin(Field.constant(h), Field.function(ambient, f"combined-ambient:{name}:right"), emissivity)
    return replace(base, boundaries={**base.boundaries, "right": wall},
                   description="manufactured plate with a convecting and radiating wall (T_inf by Newton)")
