"""Solver-agnostic description of a heat-conduction problem.

    rho_c dT/dt = div(k grad T) + q        on [0, Lx] (1D) or [0, Lx] x [0, Ly] (2D)

Units: lengths in m, k in W/(m K), rho_c in J/(m^3 K), q in W/m^3, fluxes in W/m^2, T in K
(or any consistent temperature unit). Every method receives the same frozen ``Problem``; none
of them is imported here.

A steady problem (``Problem.steady``) drops the time derivative: -div(k grad T) = q.

Boundary sign conventions (n is the outward normal):
  * ``Dirichlet(value)``:   T = value
  * ``Neumann(flux_in)``:   k dT/dn = flux_in   (heat flux *into* the body, W/m^2)
  * ``Robin(h, T_inf)``:    -k dT/dn = h (T - T_inf)  [+ emissivity sigma (T^4 - T_inf^4)]
  * ``Radiation(emissivity, T_inf)``: -k dT/dn = emissivity sigma (T^4 - T_inf^4), T in K

A problem is nonlinear (``Problem.nonlinear``) when a wall radiates or k or rho_c depends on T
(``Material`` with ``TemperatureLaw`` values). Only a method that declares ``nonlinear``
(``core.method.Method``) is given such a problem.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Callable, Mapping, Union

import numpy as np

from .domain import Box, Domain
from .errors import ProblemError
from .expressions import TEMPERATURE, Expression, ExpressionError, parse_expression

ArrayFn = Callable[..., np.ndarray]
"""f(x, y, t) -> values, vectorised; in 3D called as f(x, y, t, z=z)."""

EDGES_1D = ("left", "right")
EDGES_2D = ("left", "right", "bottom", "top")
FACES_3D = EDGES_2D + ("front", "back")
"""The faces of a 3D box: x = 0, Lx (left, right), y = 0, Ly (bottom, top), z = 0, Lz (front, back)."""

SIGMA = 5.670374419e-8
"""The Stefan-Boltzmann constant in W/(m^2 K^4) (CODATA 2018, exact in the 2019 SI)."""


@dataclass(frozen=True, eq=False)
class Field:
    """A scalar field f(x, y, t) (f(x, y, t, z) in 3D), vectorised over the coordinates.

    ``source`` is a stable text description (used to hash a case definition); ``time_dependent``
    lets solvers evaluate constant-in-time data once; ``at_points``, if given, takes points (m, d)
    and returns t -> the field there, with the bits of ``at`` (a case's own way of computing its
    parts that do not depend on t once: ``FieldAtPoints``).
    """

    fn: ArrayFn
    source: str
    time_dependent: bool = True
    at_points: Callable[[np.ndarray], Callable[[float], np.ndarray]] | None = dataclass_field(default=None, kw_only=True)

    def __call__(self, x, y, t, z=None) -> np.ndarray:
        """f at the points (x, y[, z]) and time t; t may be an array that broadcasts with the
        coordinates (a field whose function takes scalar t only then raises TypeError or
        ValueError). ``z`` is given in 3D only, and passed on as a keyword."""
        if isinstance(self.fn, Expression):  # already a new float64 array of the broadcast shape
            return self.fn(x, y, t, z)
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if z is None:
            shape = np.broadcast_shapes(x.shape, y.shape, np.shape(t))
            return np.broadcast_to(np.asarray(self.fn(x, y, t), dtype=float), shape).copy()
        z = np.asarray(z, dtype=float)
        shape = np.broadcast_shapes(x.shape, y.shape, z.shape, np.shape(t))
        return np.broadcast_to(np.asarray(self.fn(x, y, t, z=z), dtype=float), shape).copy()

    def at(self, points: np.ndarray, t) -> np.ndarray:
        """f at ``points`` (m, d) for d = 1, 2 or 3 (y = 0 in 1D)."""
        points = np.asarray(points, dtype=float)
        d = points.shape[1]
        y = points[:, 1] if d >= 2 else np.zeros(len(points))
        return self(points[:, 0], y, t, points[:, 2] if d == 3 else None)

    @classmethod
    def constant(cls, value: float) -> "Field":
        value = float(value)
        return cls(lambda x, y, t, z=None: np.full(np.broadcast_shapes(np.shape(x), np.shape(y), np.shape(z)), value),
                   repr(value), time_dependent=False)

    @classmethod
    def expression(cls, text: str) -> "Field":
        """Parse a whitelisted expression in x, y, t (see ``solver.expressions``)."""
        expr: Expression = parse_expression(text)
        return cls(expr, expr.text, time_dependent=expr.depends_on_time)

    @classmethod
    def function(cls, fn: ArrayFn, source: str, time_dependent: bool = True,
                 at_points: Callable[[np.ndarray], Callable[[float], np.ndarray]] | None = None) -> "Field":
        return cls(fn, source, time_dependent, at_points=at_points)

    @classmethod
    def coerce(cls, value: Union["Field", float, int, str]) -> "Field":
        if isinstance(value, Field):
            return value
        if isinstance(value, str):
            return cls.expression(value)
        return cls.constant(value)


class FieldAtPoints:
    """A Field at fixed ``points`` (m, d; copied), evaluated at many times: ``__call__(t)`` gives
    its values there at a scalar t (the bits of ``Field.at``), ``block(times)`` those at every
    time, (m, len(times)). An expression's parts that do not depend on t are computed once
    (``Expression.bind``), and a field constant in time once. A block's column k has the bits of
    ``Field.at`` evaluated with an array of times, which equal those at the scalar times except
    where t is in an exponent: numpy's power takes shortcuts for a scalar exponent of 2, 0.5 or
    -1 (the forcing block has always computed with the array)."""

    def __init__(self, field: Field, points: np.ndarray):
        self.field = field
        self.points = points = np.array(points, dtype=float)
        d = points.shape[1]
        # x, y (0 in 1D) and z (None below 3D) as columns, so that times broadcast along axis 1
        self._columns = (points[:, 0, None], points[:, 1, None] if d >= 2 else np.zeros((len(points), 1)),
                         points[:, 2, None] if d == 3 else None)
        self._bound = self._own = None
        if isinstance(field.fn, Expression):
            x, y, z = self._columns
            self._bound = field.fn.bind(x=x, y=y, z=0.0 if z is None else z)
        elif field.at_points is not None:
            self._own = field.at_points(points)
        self.static = None if field.time_dependent else self._at(0.0)

    def _at(self, t: float) -> np.ndarray:
        if self._bound is not None:
            return np.broadcast_to(self._bound(t=t), (len(self.points), 1))[:, 0].copy()
        if self._own is not None:
            return np.array(np.broadcast_to(self._own(t), (len(self.points),)), dtype=float)
        return self.field.at(self.points, t)

    def __call__(self, t: float) -> np.ndarray:
        return self.static.copy() if self.static is not None else self._at(t)

    def block(self, times: np.ndarray) -> np.ndarray:
        """The values at every time of ``times``, (points, times) (a view of (times, points) where
        the field is evaluated once per time: its own ``at_points``, or Python functions that take
        a scalar t only, which raise TypeError or ValueError on an array)."""
        times = np.asarray(times, dtype=float)
        if self.static is not None:
            return np.repeat(self.static[:, None], len(times), axis=1)
        if self._bound is not None:
            return np.broadcast_to(self._bound(t=times[None, :]), (len(self.points), len(times))).copy()
        if self._own is None:
            x, y, z = self._columns
            try:
                return self.field(x, y, times[None, :], z)
            except (TypeError, ValueError):
                pass
        return np.stack([self._at(t) for t in times]).T  # one row per time, seen as columns


@dataclass(frozen=True, eq=False)
class TemperatureLaw:
    """A material property as a function of temperature, e.g. k(T) = "52*(1 + 1e-3*(T - 300))"
    (T in K). Its text is its identity (``describe``); calling it evaluates elementwise."""

    text: str
    expression: Expression

    @classmethod
    def parse(cls, text: str, what: str) -> "TemperatureLaw":
        """The law of ``text`` in T alone; a ProblemError names ``what`` (e.g. 'material k')."""
        try:
            expr = parse_expression(text, TEMPERATURE)
        except ExpressionError as exc:
            raise ProblemError(f"{what}: {exc} (a material law is an expression in T only)") from None
        return cls(text, expr)

    def __call__(self, T) -> np.ndarray:
        return self.expression.of(T=T)

    def slope(self, T) -> np.ndarray:
        """d/dT of the law at T, elementwise (derived symbolically once, on first use)."""
        derivative = self.__dict__.get("_slope")
        if derivative is None:
            from .manufactured import law_slope  # sympy: imported on first use
            derivative = parse_expression(law_slope(self.expression), TEMPERATURE)
            object.__setattr__(self, "_slope", derivative)
        return derivative.of(T=np.asarray(T, dtype=float))

    def __repr__(self) -> str:
        return f"law({self.text!r})"


Property = Union[float, TemperatureLaw]


def _property_values(value: Property, T) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    return value(T) if isinstance(value, TemperatureLaw) else np.full(T.shape, float(value))


def _property_slopes(value: Property, T) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    return value.slope(T) if isinstance(value, TemperatureLaw) else np.zeros(T.shape)


@dataclass(frozen=True)
class Material:
    """Conductivity k (W/(m K)) and volumetric heat capacity rho_c (J/(m^3 K)), each a positive
    number or a ``TemperatureLaw`` (then the material is ``variable`` and its values are taken
    with ``k_of(T)`` and ``rho_c_of(T)``; their positivity is checked where they are evaluated)."""

    k: Property
    rho_c: Property

    def __post_init__(self) -> None:
        for name in ("k", "rho_c"):
            value = getattr(self, name)
            if isinstance(value, TemperatureLaw):
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ProblemError(f"material {name} must be a positive number, got {value!r}")
        if self.variable:
            return
        alpha = self.k / self.rho_c
        if not (math.isfinite(alpha) and alpha > 0):  # k tiny or rho_c huge: k / rho_c under/overflows
            raise ProblemError(f"material diffusivity k/rho_c = {self.k!r}/{self.rho_c!r} is not a positive "
                               f"finite number of m^2/s")

    @property
    def variable(self) -> bool:
        """True when k or rho_c depends on T."""
        return isinstance(self.k, TemperatureLaw) or isinstance(self.rho_c, TemperatureLaw)

    def k_of(self, T) -> np.ndarray:
        """k at temperatures T (K), W/(m K), elementwise."""
        return _property_values(self.k, T)

    def rho_c_of(self, T) -> np.ndarray:
        """rho_c at temperatures T (K), J/(m^3 K), elementwise."""
        return _property_values(self.rho_c, T)

    def dk_dT(self, T) -> np.ndarray:
        """dk/dT at temperatures T (K), W/(m K^2) (0 for a constant k)."""
        return _property_slopes(self.k, T)

    def drho_c_dT(self, T) -> np.ndarray:
        """d(rho_c)/dT at temperatures T (K), J/(m^3 K^2) (0 for a constant rho_c)."""
        return _property_slopes(self.rho_c, T)

    def check_positive(self, T, where: str = "") -> None:
        """A ProblemError naming the first temperature of T where k or rho_c is not a positive
        finite number (the reason a variable-material run fails)."""
        T = np.asarray(T, dtype=float)
        for name, values in (("k", self.k_of(T)), ("rho_c", self.rho_c_of(T))):
            bad = ~(np.isfinite(values) & (values > 0))
            if bad.any():
                i = int(np.flatnonzero(bad.ravel())[0])
                raise ProblemError(f"material {name}(T) = {values.ravel()[i]:.6g} at T = {T.ravel()[i]:.6g} K"
                                   f"{' ' + where if where else ''}: it must be positive")

    def alpha_range(self, T_low: float, T_high: float, samples: int = 257) -> tuple[float, float]:
        """(min, max) of k/rho_c in m^2/s over [T_low, T_high] K, sampled at ``samples`` points
        (exact for a constant material; the bound a variable material's time-step rule uses)."""
        T = np.linspace(T_low, T_high, samples)
        self.check_positive(T, f"(within the temperatures {T_low:.6g}-{T_high:.6g} K the problem's data span)")
        alpha = self.k_of(T) / self.rho_c_of(T)
        return float(alpha.min()), float(alpha.max())

    @property
    def alpha(self) -> float:
        """Diffusivity k / rho_c in m^2/s (a constant material only: a variable one has
        ``alpha_range``)."""
        if self.variable:
            raise ProblemError("the material depends on T: it has no single diffusivity (use alpha_range)")
        return self.k / self.rho_c


@dataclass(frozen=True)
class Dirichlet:
    """T = value on the edge."""

    value: Field
    kind = "dirichlet"


@dataclass(frozen=True)
class Neumann:
    """k dT/dn = flux_in (W/m^2 into the body; n outward)."""

    flux_in: Field
    kind = "neumann"


@dataclass(frozen=True)
class Robin:
    """-k dT/dn = h (T - T_inf) + emissivity sigma (T^4 - T_inf^4); h in W/(m^2 K) must not
    depend on t. ``emissivity`` 0 (the default) is pure convection; 0 < emissivity <= 1 adds
    radiation to surroundings at T_inf (then T and T_inf are absolute temperatures, K)."""

    h: Field
    T_inf: Field
    emissivity: float = 0.0
    kind = "robin"

    def __post_init__(self) -> None:
        if self.h.time_dependent:
            raise ProblemError("Robin h must not depend on t (the operator is assembled once)")
        e = self.emissivity
        if isinstance(e, bool) or not isinstance(e, (int, float)) or not (0.0 <= e <= 1.0):
            raise ProblemError(f"emissivity must be a number in (0, 1], got {e!r}")

    @property
    def radiates(self) -> bool:
        return self.emissivity > 0


@dataclass(frozen=True)
class Radiation(Robin):
    """-k dT/dn = emissivity sigma (T^4 - T_inf^4) (a Robin wall with h = 0 that radiates)."""

    kind = "radiation"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.emissivity > 0:
            raise ProblemError(f"a radiation wall needs an emissivity in (0, 1], got {self.emissivity!r}")

    @classmethod
    def of(cls, emissivity: float, T_inf: "Field | float") -> "Radiation":
        return cls(Field.constant(0.0), Field.coerce(T_inf), emissivity)


Condition = Union[Dirichlet, Neumann, Robin]


def robin_flux_in(h, T_inf, emissivity, T) -> tuple[np.ndarray, np.ndarray]:
    """(q, dq/dT) at a Robin or radiating wall at temperature T (K): the heat flux into the body
    q = -(h (T - T_inf) + emissivity sigma (T^4 - T_inf^4)) in W/m^2, and its slope in W/(m^2 K)
    (Newton's method on a wall balance needs both)."""
    e_sigma = emissivity * SIGMA
    return -(h * (T - T_inf) + e_sigma * (T ** 4 - T_inf ** 4)), -(h + 4.0 * e_sigma * T ** 3)


@dataclass(frozen=True)
class Interface:
    """A straight interface x = ``x`` (m; a vertical line in 2D) between ``Problem.material``
    (x < a) and ``right`` (x > a): perfect contact, or imperfect contact with conductance
    ``h_c`` (W/(m^2 K)): -k1 dT/dx(a-) = h_c (T(a-) - T(a+)) = -k2 dT/dx(a+)."""

    x: float
    right: Material
    h_c: float | None = None

    def __post_init__(self) -> None:
        if self.h_c is not None and not (math.isfinite(self.h_c) and self.h_c > 0):
            raise ProblemError(f"interface h_c must be a positive number, got {self.h_c!r}")


@dataclass(frozen=True)
class PhaseChange:
    """Solidification with a sharp front x = s(t): solid for x < s, liquid for x > s.

    ``T_m`` melting temperature, ``latent`` latent heat per unit volume (J/m^3), ``front`` the
    initial front position s(t_start) (m). Stefan condition: latent ds/dt = k_s dT_s/dx -
    k_l dT_l/dx at x = s.
    """

    T_m: float
    latent: float
    front: float
    solid: Material
    liquid: Material

    def __post_init__(self) -> None:
        if not (math.isfinite(self.latent) and self.latent > 0):
            raise ProblemError(f"latent heat must be positive, got {self.latent!r}")


@dataclass(frozen=True)
class Target:
    """A published value: T (K) at the point (x[, y]) (m) and time t (s), to be met within ``tol``
    (absolute, K) or ``rel_tol`` (a fraction of |T|); ``source`` cites where it comes from."""

    x: float
    y: float | None
    t: float
    T: float
    tol: float | None = None
    rel_tol: float | None = None
    source: str = ""

    def __post_init__(self) -> None:
        values = [self.x, self.t, self.T] + ([self.y] if self.y is not None else [])
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise ProblemError(f"target: x, y, t and T must be finite numbers, got {self!r}")
        if (self.tol is None) == (self.rel_tol is None):
            raise ProblemError("target: give exactly one tolerance, absolute (tol) or relative (rel_tol)")
        for name in ("tol", "rel_tol"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ProblemError(f"target: {name} must be a positive number, got {value!r}")

    @property
    def allowed(self) -> float:
        """The largest allowed |T_measured - T| (K)."""
        return self.tol if self.tol is not None else self.rel_tol * abs(self.T)


@dataclass(frozen=True)
class Problem:
    """A heat-conduction problem on a box with one material and per-edge conditions.

    ``exact`` (optional) is T(x, y, t); ``interface`` and ``phase_change`` are reserved for
    the interface and solidification cases. ``steady``: solve -div(k grad T) = q with the
    boundary conditions, no time (``_check_steady``: no t_end, data constant in time); a
    transient problem needs ``initial`` and ``t_end``.
    """

    name: str
    extent: tuple[float, ...]
    material: Material
    boundaries: Mapping[str, Condition]
    initial: Field | None = None
    t_end: float | None = None
    t_start: float = 0.0
    source: Field | None = None
    exact: ArrayFn | None = None
    description: str = ""
    interface: Interface | None = None
    phase_change: PhaseChange | None = None
    exact_front: Callable[[float], float] | None = None
    exact_right: ArrayFn | None = None
    targets: tuple[Target, ...] = ()
    domain: Domain | None = None
    steady: bool = False

    def __post_init__(self) -> None:
        if len(self.extent) not in (1, 2, 3):
            raise ProblemError(f"extent must have 1, 2 or 3 entries, got {len(self.extent)}")
        if not all(math.isfinite(L) and L > 0 for L in self.extent):
            raise ProblemError(f"extent must be positive, got {list(self.extent)}")
        if self.domain is None:
            object.__setattr__(self, "domain", Box(self.extent))
        elif not self.domain.fits_lattice:
            if self.dim != self.domain.dim:
                raise ProblemError(f"a {self.domain.shape} domain is {self.domain.dim}D, but dim is {self.dim}")
            if self.interface is not None or self.phase_change is not None:
                raise ProblemError(f"an interface or a phase change needs the box domain, not {self.domain.shape}")
        if self.dim == 3 and self.interface is not None:
            raise ProblemError("an interface is not supported in 3D")
        expected = set(self.edges)
        given = set(self.boundaries)
        if given != expected:
            missing = sorted(expected - given)
            extra = sorted(given - expected)
            detail = "; ".join(p for p in (missing and f"missing {missing}", extra and f"unknown {extra}") if p)
            raise ProblemError(f"boundary edges for dim {self.dim} must be {list(self.edges)}: {detail}")
        if self.steady:
            self._check_steady()
        elif self.t_end is None or self.initial is None:
            raise ProblemError("a transient problem needs t_end and an initial field (or steady = true)")
        if not self.steady and not (math.isfinite(self.t_end) and math.isfinite(self.t_start)
                                    and self.t_end > self.t_start):
            raise ProblemError(f"t_end ({self.t_end}) must be greater than t_start ({self.t_start})")
        if self.interface is not None and not 0 < self.interface.x < self.extent[0]:
            raise ProblemError(f"interface x = {self.interface.x} is outside the domain (0, {self.extent[0]})")
        if self.phase_change is not None:
            if self.dim != 1:
                raise ProblemError("phase change is supported in 1D only")
            if not 0 < self.phase_change.front < self.extent[0]:
                raise ProblemError(f"initial front {self.phase_change.front} is outside the domain")
        if self.nonlinear:
            self._check_nonlinear()
        if self.targets and self.dim == 3:
            raise ProblemError("published targets are not supported in 3D")
        for target in self.targets:
            point = (target.x,) if self.dim == 1 else (target.x, target.y)
            if (target.y is None) != (self.dim == 1) or not (
                    self.domain.signed_distance(np.array([point]))[0] <= 1e-12 * max(self.extent)):
                raise ProblemError(f"target at {point} is not a point of the {self.dim}D domain {list(self.extent)}")
            if not self.steady and abs(target.t - self.t_end) > 1e-9 * max(1.0, abs(self.t_end)):
                raise ProblemError(f"target at t = {target.t:g}: targets are evaluated at t_end = {self.t_end:g} "
                                   "(set t_end to the target's time)")

    def temperature_span(self, widen: float = 0.1) -> tuple[float, float]:
        """(T_low, T_high) K: the range of the initial field (17 points per axis), the Dirichlet
        values and T_inf on the walls, and the exact solution at t_start and t_end, widened by
        ``widen`` of its width on each side. Without a source the maximum principle keeps T in
        the unwidened range; the widening covers sources and the discrete overshoot. A variable
        material's time-step bound is taken over this span, and its solvers check that T stays
        in it."""
        axes = [np.linspace(0.0, L, 17) for L in self.extent]
        grid = np.meshgrid(*axes, indexing="ij")
        inside = np.stack([g.ravel() for g in grid], axis=1)
        inside = inside[self.domain.signed_distance(inside) <= 1e-12 * max(self.extent)] if self.dim == 2 else inside
        values = [self.initial.at(inside, self.t_start)]
        for edge in self.edges:
            cond = self.boundaries[edge]
            for name in ("value", "T_inf"):
                if hasattr(cond, name):
                    values.append(getattr(cond, name).at(self._wall_points(edge), self.t_end))
        if self.exact is not None:
            for t in (self.t_start, self.t_end):
                z = inside[:, 2] if self.dim == 3 else None
                y = inside[:, 1] if self.dim >= 2 else np.zeros(len(inside))
                values.append(np.asarray(self.exact(inside[:, 0], y, t, z=z) if z is not None
                                         else self.exact(inside[:, 0], y, t), dtype=float).ravel())
        every = np.concatenate([np.ravel(v) for v in values])
        low, high = float(np.min(every)), float(np.max(every))
        pad = widen * max(high - low, 1e-3 * max(1.0, abs(high)))
        return low - pad, high + pad

    def alpha_max(self) -> float:
        """The largest diffusivity k/rho_c (m^2/s) of the problem's materials: the time-step
        rules' bound (a variable material: over ``temperature_span``)."""
        materials = [self.material] + ([self.interface.right] if self.interface is not None else [])
        return max(m.alpha_range(*self.temperature_span())[1] if m.variable else m.alpha for m in materials)

    def _default_guess(self) -> float:
        """The starting guess of a steady solve without [initial]: 0 K for a linear problem (one
        solve, the guess is not used), and for a nonlinear one the mean of the wall temperatures
        the data give (Dirichlet values and T_inf, sampled on each wall), a positive absolute
        temperature near the solution where a radiating wall or k(T) needs one."""
        if not self.nonlinear:
            return 0.0
        values = [getattr(c, name).at(self._wall_points(e), self.t_start) for e, c in self.boundaries.items()
                  for name in ("value", "T_inf") if hasattr(c, name)]
        return float(np.mean(np.concatenate(values))) if values else 0.0

    def _wall_points(self, edge: str, count: int = 17) -> np.ndarray:
        """Sample points of the boundary segment ``edge`` (a box face by a count^(d-1) grid; a
        curved segment at spacing min(extent)/count), for checks of the data there."""
        if not self.domain.fits_lattice:
            return self.domain.sample(edge, min(self.extent) / count)
        axis = self.edges.index(edge) // 2
        axes = [np.linspace(0.0, L, count) for L in self.extent]
        axes[axis] = np.array([0.0 if self.edges.index(edge) % 2 == 0 else self.extent[axis]])
        grid = np.meshgrid(*axes, indexing="ij")
        return np.stack([g.ravel() for g in grid], axis=1)

    def _check_steady(self) -> None:
        """A steady problem: no t_end (it is set to t_start, so that data evaluated at t_end or
        t_start are the same), no phase change, data constant in time, and a wall that fixes the
        level of T (a Dirichlet or Robin one; with Neumann walls only, T is defined up to a
        constant and the steady system is singular). ``initial`` is only a starting guess (0 K
        by default)."""
        if self.t_end is not None and self.t_end != self.t_start:
            raise ProblemError("a steady problem has no t_end (remove t_end, or drop steady = true)")
        object.__setattr__(self, "t_end", self.t_start)
        if self.initial is None:
            object.__setattr__(self, "initial", Field.constant(self._default_guess()))
        if self.phase_change is not None:
            raise ProblemError("a phase change has no steady state here: steady = true needs a fixed domain")
        data = [(f"boundary {edge} {name}", getattr(cond, name)) for edge, cond in self.boundaries.items()
                for name in ("value", "flux_in", "h", "T_inf") if hasattr(cond, name)]
        data += [("source q", self.source)] if self.source is not None else []
        data += [("exact T", self.exact)] if self.exact is not None else []
        moving = [where for where, f in data if getattr(f, "time_dependent", False)]
        if moving:
            raise ProblemError(f"a steady problem's data must not depend on t: {moving[0]} does")
        if self.boundaries and all(c.kind == "neumann" for c in self.boundaries.values()):
            raise ProblemError("a steady problem with Neumann conditions on every wall is singular (T is fixed "
                               "only up to a constant): give one wall a Dirichlet or Robin condition")

    @property
    def dim(self) -> int:
        return len(self.extent)

    @property
    def nonlinear(self) -> tuple[str, ...]:
        """What makes the problem nonlinear, one phrase each ('radiation at right', 'k(T)',
        'rho_c(T)'); empty for a linear problem."""
        parts = [f"radiation at {edge}" for edge in self.edges
                 if isinstance(self.boundaries[edge], Robin) and self.boundaries[edge].radiates]
        parts += [f"{name}(T)" for name in ("k", "rho_c") if isinstance(getattr(self.material, name), TemperatureLaw)]
        return tuple(parts)

    def _check_nonlinear(self) -> None:
        """A radiating wall needs absolute temperatures: T_inf and the initial field must be
        positive there (sampled at the wall points); a variable material is supported on one
        medium in 1D and 2D boxes and curved domains, without an interface or a phase change."""
        for edge in self.edges:
            cond = self.boundaries[edge]
            if not (isinstance(cond, Robin) and cond.radiates):
                continue
            wall = self._wall_points(edge)
            for what, f in (("T_inf", cond.T_inf), ("the initial T", self.initial)):
                values = f.at(wall, self.t_start)
                if np.any(values <= 0):
                    raise ProblemError(f"boundary {edge} radiates, so temperatures are absolute (K): {what} "
                                       f"is {float(values.min()):.6g} there, not positive")
        if self.material.variable and (self.interface is not None or self.phase_change is not None):
            raise ProblemError("a temperature-dependent material is supported with one medium only "
                               "(no interface, no phase change)")

    @property
    def edges(self) -> tuple[str, ...]:
        """The boundary segment names (``Domain.names``): the box's edges by default."""
        return self.domain.names

    @property
    def has_exact(self) -> bool:
        return self.exact is not None

    def describe(self) -> str:
        """Stable one-line text of the whole definition (hashed by the results store)."""
        parts = [f"name={self.name}", f"extent={list(self.extent)}", f"k={self.material.k!r}",
                 f"rho_c={self.material.rho_c!r}", f"t=[{self.t_start!r},{self.t_end!r}]",
                 f"T0={self.initial.source}"]
        for edge in self.edges:
            cond = self.boundaries[edge]
            data = ",".join(f"{name}={getattr(cond, name).source}"
                            for name in ("value", "flux_in", "h", "T_inf") if hasattr(cond, name))
            if getattr(cond, "emissivity", 0.0):
                data += f",emissivity={cond.emissivity!r}"
            parts.append(f"{edge}={cond.kind}({data})")
        if self.source is not None:
            parts.append(f"q={self.source.source}")
        if self.interface is not None:
            parts.append(f"interface={self.interface!r}")
        if self.phase_change is not None:
            parts.append(f"phase_change={self.phase_change!r}")
        if not self.domain.fits_lattice:
            parts.append(f"domain={self.domain.describe()}")
        if self.steady:
            parts.append("steady")
        if self.targets:
            parts.append(f"targets={[(t.x, t.y, t.t, t.T, t.tol, t.rel_tol) for t in self.targets]!r}")
        return ";".join(parts)

    def conditions_summary(self) -> str:
        """Short text of the edge conditions and the internal physics, e.g. 'left=dirichlet right=robin'."""
        parts = [f"{edge}={self.boundaries[edge].kind}" for edge in self.edges]
        if self.interface is not None:
            i = self.interface
            parts.append(f"interface x={i.x:g} k={self.material.k:g}|{i.right.k:g}"
                         + (f" h_c={i.h_c:g}" if i.h_c is not None else ""))
        if self.phase_change is not None:
            parts.append(f"moving front T_m={self.phase_change.T_m:g}")
        if self.steady:
            parts.append("steady")
        return " ".join(parts)


def check_span(T: np.ndarray, span: tuple[float, float], t: float) -> None:
    """A ProblemError when T leaves ``span`` (``Problem.temperature_span``, K) at time t (s): a
    transient nonlinear run took its time step's stability bound over that span (a T-dependent
    material's ``Problem.alpha_max``; a radiating ghost's stiffness at the span's top), so it
    holds only there."""
    low, high = span
    t_min, t_max = float(np.min(T)), float(np.max(T))
    if t_min < low or t_max > high:
        bad = t_min if t_min < low else t_max
        raise ProblemError(f"T left the span {low:.6g}-{high:.6g} K the time step was chosen for (T = {bad:.6g} K "
                           f"at t = {t:g} s): the time step's stability bound holds only there")


def lattice_spacing(problem: Problem, n: int) -> float:
    """dx = 1/(n - 1) m, checked to divide every extent into a whole number of cells on a box
    (whose walls are lattice lines; a clipped domain takes any dx)."""
    if not isinstance(n, (int, np.integer)) or n < 2:
        raise ProblemError(f"n must be an integer >= 2, got {n!r}")
    dx = 1.0 / (n - 1)
    if not problem.domain.fits_lattice:
        return dx
    for L in problem.extent:
        cells = L / dx
        if abs(cells - round(cells)) > 1e-9 * max(1.0, cells):
            raise ProblemError(f"extent {L} is not a whole number of dx = 1/(n-1) = {dx:.6g} (n = {n})")
    return dx


def level_for_dx(problem: Problem, dx: float, where: str = "dx") -> int:
    """The level n with dx = 1/(n - 1) m for a physical spacing dx (m): 1/dx must be a whole
    number (the suite's levels are dx = 1/(n-1)) and dx must divide every extent."""
    if isinstance(dx, bool) or not isinstance(dx, (int, float)) or not (math.isfinite(dx) and dx > 0):
        raise ProblemError(f"{where} must be a positive number of m, got {dx!r}")
    cells = 1.0 / dx
    if not math.isfinite(cells):
        raise ProblemError(f"{where} = {dx!r} m is too small: 1/dx overflows")
    if abs(cells - round(cells)) > 1e-9 * max(1.0, cells) or round(cells) < 1:
        raise ProblemError(f"{where} = {dx:g} m: 1/dx = {cells:.6g} is not a whole number "
                           f"(levels are dx = 1/(n-1) m; e.g. {1 / max(1, round(cells)):g})")
    n = int(round(cells)) + 1
    lattice_spacing(problem, n)  # dx divides every extent
    return n


def initial_values(problem: Problem, points: np.ndarray) -> np.ndarray:
    """The initial field at ``points`` (m, d) and t_start; non-finite values are an error."""
    T0 = problem.initial.at(points, problem.t_start)
    if not np.all(np.isfinite(T0)):
        raise ProblemError("the initial field gives a non-finite value")
    return T0
