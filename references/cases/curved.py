"""The curved and polygonal domains: the boundary closures on walls that are not lattice lines.

disk-dirichlet-2d (a Bessel mode in the unit disk), annulus-robin-2d (a J0/Y0 mode with a steady
logarithmic part between a Dirichlet inner rim and a Robin outer rim), hole-neumann-2d (a
manufactured field in a box with a circular hole carrying a given flux) and lshape-2d (the
re-entrant-corner singular function plus a smooth transient part, with its declared order below
2). Every solution is derived in docs/cases.md; the eigenvalues are roots found with brentq on
brackets derived in their docstrings. Units and sign conventions: ``common``.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq
from scipy.special import j0, j1, y0, y1

from ...core.case import Case
from ...core.domain import Annulus, Disk, Polygon
from ...core.problem import Dirichlet, Field, Problem, Robin
from .common import UNIT, XTOL, Array, declare, initial_from_exact, require_positive, xy


def bessel_j0_zero() -> float:
    """j01, the first positive zero of J0 (2.404826).

    Bracket [2, 3]: J0(2) = 0.224 > 0 and J0(3) = -0.260 < 0; J0' = -J1 < 0 on (0, j11 = 3.83),
    so J0 falls from J0(0) = 1 through exactly one zero before 3.83, and it lies in [2, 3].
    """
    return brentq(j0, 2.0, 3.0, xtol=XTOL)


def annulus_eigenvalue(a: float, b: float, k: float, h: float) -> float:
    """The smallest mu > 0 with k U'(b) + h U(b) = 0 for U(r) = J0(mu r) Y0(mu a) - Y0(mu r) J0(mu a)
    (U(a) = 0: Dirichlet at the inner radius a; Robin -k U' = h U at the outer radius b).

    Bracket: the radial eigenvalues of (a, b) are separated by about pi/(b - a) (they tend to
    mu_n ~ n pi/(b - a) + O(1/n)), so a scan of f(mu) = k U'(b) + h U(b) in steps of
    pi/(64 (b - a)) from mu = 0 meets the first sign change in the cell of the first root and
    steps over none; brentq refines it. That it is the first eigenvalue is checked by its mode
    having no zero inside (a, b) (Sturm: only the first eigenfunction has none;
    tests/test_curved_cases.py).
    """
    require_positive(a=a, span=b - a, k=k, h=h)

    def f(mu):
        U, dU = _annulus_mode(mu, a, np.asarray(b))
        return k * dU + h * U

    step = math.pi / (64.0 * (b - a))
    grid = step * np.arange(1, 64 * 64)
    values = f(grid)
    cell = int(np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))[0])
    return brentq(f, grid[cell], grid[cell + 1], xtol=XTOL)


def _annulus_mode(mu, a: float, r: Array) -> tuple[Array, Array]:
    """(U, dU/dr) of U(r) = J0(mu r) Y0(mu a) - Y0(mu r) J0(mu a)."""
    ja, ya = j0(mu * a), y0(mu * a)
    return j0(mu * r) * ya - y0(mu * r) * ja, -mu * (j1(mu * r) * ya - y1(mu * r) * ja)


class RadialSolution:
    """An exact field T(r, t) about ``center``; subclasses give ``profile(r, t) -> (T, dT/dr)``.
    The gradient is dT/dr times the unit radial vector (0 at the centre, where dT/dr = 0 for the
    disk's smooth mode)."""

    center: tuple[float, float] = (0.0, 0.0)

    def profile(self, r: Array, t: float) -> tuple[Array, Array]:
        raise NotImplementedError

    def _polar(self, x: ArrayLike, y: ArrayLike) -> tuple[Array, Array, Array]:
        x, y = xy(x, y)
        dx, dy = x - self.center[0], y - self.center[1]
        return dx, dy, np.hypot(dx, dy)

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        return np.asarray(self.profile(self._polar(x, y)[2], t)[0])

    def grad(self, x: ArrayLike, y: ArrayLike, t: float) -> tuple[Array, Array]:
        dx, dy, r = self._polar(x, y)
        dTdr = self.profile(r, t)[1]
        safe = np.where(r > 0, r, 1.0)
        return np.where(r > 0, dTdr * dx / safe, 0.0), np.where(r > 0, dTdr * dy / safe, 0.0)


@dataclass(frozen=True)
class DiskMode(RadialSolution):
    """T = J0(j01 r/R) exp(-alpha j01^2 t/R^2): J0(mu r) solves T'' + T'/r = -mu^2 T, so
    rho_c T_t = k lap T with alpha = k/rho_c, and T = 0 on r = R."""

    radius: float
    alpha: float = 1.0

    @cached_property
    def mu(self) -> float:
        return bessel_j0_zero() / self.radius

    def profile(self, r, t):
        mu, decay = self.mu, math.exp(-self.alpha * self.mu ** 2 * t)
        return j0(mu * r) * decay, -mu * j1(mu * r) * decay


@dataclass(frozen=True)
class AnnulusMode(RadialSolution):
    """T = T_a + B ln(r/a) + U(r)/U(r_mid) exp(-alpha mu^2 t) in a < r < b: the steady part meets
    T(a) = T_a and -k T'(b) = h (T(b) - T_inf) with B = -h (T_a - T_inf)/(k/b + h ln(b/a)); the mode
    U of ``annulus_eigenvalue`` vanishes at a and meets the homogeneous Robin condition at b; it is
    scaled to 1 at r_mid = (a + b)/2."""

    inner: float
    outer: float
    h: float
    T_a: float
    T_inf: float
    k: float = 1.0
    alpha: float = 1.0

    @cached_property
    def mu(self) -> float:
        return annulus_eigenvalue(self.inner, self.outer, self.k, self.h)

    @cached_property
    def slope(self) -> float:
        """B of the steady part T_a + B ln(r/a)."""
        return -self.h * (self.T_a - self.T_inf) / (self.k / self.outer + self.h * math.log(self.outer / self.inner))

    @cached_property
    def mid_value(self) -> float:
        """U(r_mid), the scale of the mode (nonzero: the first mode has no zero inside (a, b))."""
        return float(_annulus_mode(self.mu, self.inner, np.asarray(0.5 * (self.inner + self.outer)))[0])

    def profile(self, r, t):
        mu, B = self.mu, self.slope
        scale = math.exp(-self.alpha * mu ** 2 * t) / self.mid_value
        U, dU = _annulus_mode(mu, self.inner, r)
        with np.errstate(divide="ignore", invalid="ignore"):  # r = 0 lies outside the annulus
            return self.T_a + B * np.log(r / self.inner) + scale * U, B / r + scale * dU


CORNER_EXPONENT = 2.0 / 3.0
"""lambda = pi/omega of the L-shape's re-entrant corner (omega = 3 pi/2)."""


@dataclass(frozen=True)
class LShapeSolution:
    """T = S + U on the L [0, 2]^2 minus (1, 2]^2, k = rho_c = 1.

    S = r^(2/3) sin(2 phi/3) about the re-entrant corner c = (1, 1), phi in [0, 3 pi/2] measured
    from the edge towards (1, 2) through the domain to the edge towards (2, 1), where S = 0 on both;
    written with the branch cut on the bisector of the missing quadrant (never inside the domain):
    phi = atan2(x - y, 2 - x - y) + 3 pi/4, so S = r^(2/3) cos(2/3 atan2(x - y, 2 - x - y)). S is
    harmonic and steady. U = 0.5 + exp(-2 t) cos(x/2 + y) is the smooth transient part; the source
    is q = rho_c U_t - k lap U = -0.75 exp(-2 t) cos(x/2 + y) (lap S = 0).
    """

    def _singular(self, x, y) -> tuple[Array, Array, Array]:
        """(S, dS/dx, dS/dy): with theta = phi + pi/2 the polar angle about c,
        grad S = lambda r^(lambda - 1) (sin(lambda phi - theta), cos(lambda phi - theta))."""
        x, y = xy(x, y)
        lam = CORNER_EXPONENT
        r = np.hypot(x - 1.0, y - 1.0)
        phi = np.arctan2(x - y, 2.0 - x - y) + 0.75 * math.pi
        S = r ** lam * np.sin(lam * phi)
        with np.errstate(divide="ignore", invalid="ignore"):
            g = lam * r ** (lam - 1.0)
        arg = lam * phi - (phi + 0.5 * math.pi)
        return S, g * np.sin(arg), g * np.cos(arg)

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array:
        x, y = xy(x, y)
        return self._singular(x, y)[0] + 0.5 + math.exp(-2.0 * t) * np.cos(0.5 * x + y)

    def at_points(self, points: np.ndarray) -> Callable[[float], Array]:
        """t -> T at ``points`` (m, 2), the parts without t computed once: the bits of ``__call__``."""
        x, y = xy(points[:, 0], points[:, 1])
        steady, mode = self._singular(x, y)[0] + 0.5, np.cos(0.5 * x + y)
        return lambda t: steady + math.exp(-2.0 * t) * mode

    def grad(self, x: ArrayLike, y: ArrayLike, t: float) -> tuple[Array, Array]:
        x, y = xy(x, y)
        _, Sx, Sy = self._singular(x, y)
        s = math.exp(-2.0 * t) * np.sin(0.5 * x + y)
        return Sx - 0.5 * s, Sy - s

    @staticmethod
    def source(x: ArrayLike, y: ArrayLike, t: float) -> Array:
        x, y = xy(x, y)
        return -0.75 * math.exp(-2.0 * t) * np.cos(0.5 * x + y)

    @staticmethod
    def source_at_points(points: np.ndarray) -> Callable[[float], Array]:
        """t -> the source at ``points`` (m, 2), its cosine computed once: the bits of ``source``."""
        x, y = xy(points[:, 0], points[:, 1])
        mode = np.cos(0.5 * x + y)
        return lambda t: -0.75 * math.exp(-2.0 * t) * mode


L_SHAPE = ((0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 2.0), (0.0, 2.0))
"""The L-shape's vertices, counter-clockwise; the re-entrant corner is vertex 4, (1, 1)."""

HOLE_TOML = '''dim = 2
extent = [1.0, 1.0]
t_end = 0.05
[domain]
shape = "box-with-hole"
center = [0.5, 0.5]
radius = 0.25
[material]
k = 1.0
rho_c = 1.0
[boundary.left]
type = "dirichlet"
[boundary.bottom]
type = "dirichlet"
[boundary.right]
type = "robin"
h = 2.0
[boundary.top]
type = "robin"
h = 2.0
[boundary.hole]
type = "neumann"
[manufactured]
T = "1 + exp(-t)*sin(2*x + y) + 0.3*x*x*y*(1 + t)"
'''
"""The case file of hole-neumann-2d (without its name line), derived by ``core.manufactured``."""


def _problem(name: str, sol, domain, boundaries, t_end: float, text: str, source: Field | None = None) -> Problem:
    xmin, ymin, xmax, ymax = domain.bounds
    return Problem(name=name, extent=(xmax - xmin, ymax - ymin), material=UNIT, boundaries=boundaries,
                   initial=initial_from_exact(sol, name), t_end=t_end, exact=sol, description=text,
                   source=source, domain=domain)


CURVED = "the closures along the wall normal on walls that are not lattice lines"
CASES: list[Case] = []


@declare(CASES, "disk-dirichlet-2d", ("C1", "C7"),
         f"a first-type convex arc cutting the lattice at every angle: {CURVED}, against an exact Bessel mode")
def disk_dirichlet_2d(name: str) -> Problem:
    """T = J0(j01 r) exp(-j01^2 t) in the unit disk about the origin; T = 0 on the rim."""
    sol = DiskMode(radius=1.0)
    return _problem(name, sol, Disk((0.0, 0.0), 1.0), {"outer": Dirichlet(Field.constant(0))}, 0.1,
                    "T=0 on r=1; exact J0(j01 r) e^{-j01^2 t}")


@declare(CASES, "annulus-robin-2d", ("C1", "C7"),
         f"a first-type concave arc (inner rim) and a third-type convex arc (outer rim): {CURVED}, "
         "against an exact J0/Y0 mode on a steady logarithmic profile")
def annulus_robin_2d(name: str) -> Problem:
    """0.5 < r < 1 about the origin: T = 1 on r = 0.5; Robin h = 2, T_inf = 0 on r = 1 (``AnnulusMode``)."""
    sol = AnnulusMode(inner=0.5, outer=1.0, h=2.0, T_a=1.0, T_inf=0.0)
    return _problem(name, sol, Annulus((0.0, 0.0), 0.5, 1.0),
                    {"inner": Dirichlet(Field.constant(1.0)),
                     "outer": Robin(Field.constant(2.0), Field.constant(0.0))}, 0.05,
                    "T=1 on r=0.5; Robin h=2, T_inf=0 on r=1; exact 1 + B ln(2r) + U(r)/U(0.75) e^{-mu^2 t}")


@declare(CASES, "hole-neumann-2d", ("C1", "C7"),
         "manufactured: a circular hole with a given flux varying along the arc and in time, inside a box with "
         f"first- and third-type edges, and a source: {CURVED}")
def hole_neumann_2d(name: str) -> Problem:
    """The manufactured case ``HOLE_TOML``."""
    from ...core.case_file import load_case_text  # sympy is imported only when the case is built

    problem = load_case_text(f'name = "{name}"\n' + HOLE_TOML, f"builtin:{name}")
    return replace(problem, description="manufactured: Neumann hole r=0.25 at (0.5, 0.5) in the unit square; "
                                        "Dirichlet x=0, y=0; Robin h=2 x=1, y=1")


@declare(CASES, "lshape-2d", ("C7",),
         "a re-entrant corner of 3 pi/2: the singular part r^(2/3) sin(2 phi/3) limits any second-order method "
         "to L-infinity order 2/3 at the nodes next to the corner (4/3 at a fixed distance from it); the claims "
         "judge it against that declared order, so that lower order as theory predicts is told apart from a "
         "defect", expected_order=CORNER_EXPONENT)
def lshape_2d(name: str) -> Problem:
    """T = r^(2/3) sin(2 phi/3) + 0.5 + exp(-2 t) cos(x/2 + y) on the L (``LShapeSolution``);
    Dirichlet data from the exact solution on all six edges."""
    sol = LShapeSolution()
    domain = Polygon(L_SHAPE)
    wall = Dirichlet(Field.function(sol, f"exact:{name}", at_points=sol.at_points))
    return _problem(name, sol, domain, dict.fromkeys(domain.names, wall), 0.05,
                    "T from the exact r^(2/3) sin(2 phi/3) + 0.5 + e^{-2t} cos(x/2 + y) on every edge",
                    source=Field.function(LShapeSolution.source, f"source:{name}",
                                          at_points=LShapeSolution.source_at_points))
