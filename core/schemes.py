"""Time schemes, one class each in one registry (``@add_scheme``): the class is the behaviour.

A scheme owns its theta (None for forward Euler), its time-step rule for every discretisation
that takes it, the reason it is refused by the others, and its step-count estimate. Solvers ask
the scheme; no code outside this module compares scheme names.

Time-step rules (``DtRule``), C the dt factor (the ``dt_factor`` option, or the rule's default):

* a fraction of the stability limit (``exponent`` None): dt = C dt_stable with 0 < C <= 1, where
  the solver computes dt_stable (forward Euler on the assembled operator, or the near-front limit);
* a power of dx: dt = C (L^2 / alpha_max) (dx / L)^r with L the largest extent and alpha_max the
  largest diffusivity k / (rho c); r = 1 is dt = C dx L / alpha_max (proportional to dx, so that
  the time error of an O(dt^2) scheme scales like a second-order space error), r = 2 is
  dt = C dx^2 / alpha_max.

The number of steps is the fewest of at most the target over the span (a relative 1e-12 slack so
that an exact multiple is not rounded up), and dt is shrunk to land on t_end (``steps_for``).

Discretisations (the keys of the rules; a method's strategy names the one it integrates):

=====================  =============================================================
``particle``           the particle methods on a static lattice (and any method that declares none)
``front-tracking``     sph-fdm with a moving front (explicit, near-front stability limit)
``particle-enthalpy``  the enthalpy-form SPH baseline on moving fronts
``fem-p1``/``fem-p2``  the FEM references on fixed domains
``fvm``                the FVM reference on fixed domains
``reference-enthalpy`` the FEM and FVM enthalpy references on moving fronts
=====================  =============================================================
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, ClassVar, Mapping

from . import defects
from .problem import ProblemError

DEFAULT_DISCRETISATION = "particle"


@dataclass(frozen=True)
class DtRule:
    """The time-step rule of one scheme on one discretisation (module doc).

    ``factor``: the default C; ``exponent``: r, or None for a fraction of the stability limit (then
    C <= 1); ``extrapolated``: the discretisation integrates by two runs (dt and dt/2) combined by
    Richardson extrapolation; ``default``: this scheme is the discretisation's default."""

    factor: float
    exponent: float | None = None
    extrapolated: bool = False
    default: bool = False

    def target(self, C: float, dx: float, length: float, alpha_max: float,
               stable: Callable[[], float] | None) -> float:
        """The largest step (s) the rule allows with factor C."""
        if self.exponent is None:
            if stable is None:
                raise ValueError("a stability-limited rule needs the solver's stable step")
            return C * stable()
        if self.exponent == 1.0:
            return C * dx * length / alpha_max
        if self.exponent == 2.0:
            return C * (dx * dx) / alpha_max
        return C * length ** 2 / alpha_max * (dx / length) ** self.exponent


@dataclass(frozen=True)
class Step:
    """A run's time stepping: ``dt`` (s), the number of ``steps`` and the dt ``factor`` C used."""

    dt: float
    steps: int
    factor: float


MAX_STEP_COUNT = 1e15
"""Beyond any run (and beyond exact int64 step counters): refused even with --max-steps."""


def steps_for(span: float, target: float) -> tuple[float, int]:
    """(dt, steps): the fewest steps of at most ``target`` over ``span`` (at least one; a relative
    1e-12 slack so that an exact multiple is not rounded up), dt = span / steps."""
    if target <= 0:
        raise ProblemError(f"time step target {target!r} s is not positive")
    ratio = span / target
    if not (math.isfinite(ratio) and ratio < MAX_STEP_COUNT):
        raise ProblemError(f"{ratio:.3g} time steps of {target:.3g} s over {span:.3g} s: more than a run can take")
    steps = max(1, math.ceil(ratio * (1 - 1e-12)))
    return span / steps, steps


class TimeScheme:
    """A time scheme: ``name``, ``summary``, ``theta`` (None = forward Euler), its ``order`` of
    accuracy in time, ``rules`` by discretisation and, for the discretisations it cannot serve,
    the ``refusals`` saying why."""

    name: ClassVar[str]
    summary: ClassVar[str]
    theta: ClassVar[float | None]
    order: ClassVar[int]
    rules: ClassVar[Mapping[str, DtRule]]
    refusals: ClassVar[Mapping[str, str]] = {}

    @property
    def implicit(self) -> bool:
        return self.theta is not None

    def step_theta(self) -> float:
        """The theta the particle methods' implicit steps use (the gate self-test may alter it)."""
        if self.theta is None:
            raise ValueError(f"{self.name} has no theta")
        return self.theta

    def supports(self, discretisation: str) -> str | None:
        """None if the scheme serves ``discretisation``, else why not (one line)."""
        if discretisation in self.rules:
            return None
        return self.refusals.get(discretisation, f"no {self.name} time-step rule for {discretisation}")

    def rule(self, discretisation: str) -> DtRule:
        reason = self.supports(discretisation)
        if reason is not None:
            allowed = [s.name for s in SCHEMES.values() if discretisation in s.rules]
            raise ProblemError(f"time scheme {self.name!r} is not available here ({discretisation}): {reason}; "
                               f"choose one of {allowed}")
        return self.rules[discretisation]

    def factor(self, discretisation: str, dt_factor: float | None) -> float:
        """The dt factor C: ``dt_factor`` or the rule's default, checked (ProblemError)."""
        rule = self.rule(discretisation)
        C = rule.factor if dt_factor is None else float(dt_factor)
        if not (math.isfinite(C) and C > 0):
            raise ProblemError(f"dt factor must be positive, got {dt_factor!r}")
        if rule.exponent is None and C > 1.0:
            raise ProblemError(f"dt factor {C} exceeds the {self.name} stability limit (must be <= 1: "
                               f"dt is that fraction of the stable step)")
        return C

    def step(self, discretisation: str, dt_factor: float | None, *, span: float, dx: float, length: float,
             alpha_max: float, stable: Callable[[], float] | None = None) -> Step:
        """The run's ``Step`` by this scheme's rule for ``discretisation`` (module doc); ``stable``
        computes the stability limit (s) for the stability-limited rules."""
        C = self.factor(discretisation, dt_factor)
        dt, steps = steps_for(span, self.rule(discretisation).target(C, dx, length, alpha_max, stable))
        return Step(dt, steps, C)

    def estimate_steps(self, discretisation: str, dt_factor: float | None, *, span: float, dx: float,
                       length: float, alpha_max: float, dim: int) -> float:
        """Steps the run will take, estimated before any assembly: a stability-limited rule is
        estimated with the limit of the 2d+1 point stencil, dt_stable = dx^2 / (2 d alpha_max);
        an extrapolated rule counts both runs (3 steps of dt per step)."""
        rule = self.rules.get(discretisation) or self.rules.get(DEFAULT_DISCRETISATION)
        if rule is None:
            return math.inf
        C = rule.factor if dt_factor is None else dt_factor
        dt = rule.target(C, dx, length, alpha_max, lambda: dx * dx / (2 * dim * alpha_max))
        return (3.0 if rule.extrapolated else 1.0) * span / dt if dt > 0 else math.inf


SCHEMES: dict[str, TimeScheme] = {}
"""Every time scheme by name, in registration order."""


def add_scheme(cls: type[TimeScheme]) -> type[TimeScheme]:
    """Class decorator: register one instance of ``cls`` under ``cls.name``."""
    SCHEMES[cls.name] = cls()
    return cls


def get_scheme(name: str) -> TimeScheme:
    """The scheme called ``name``, or a ProblemError listing the schemes."""
    scheme = SCHEMES.get(name)
    if scheme is None:
        raise ProblemError(f"unknown time scheme {name!r}; choose one of {list(SCHEMES)}")
    return scheme


def scheme_for(name: str | None, discretisation: str) -> TimeScheme:
    """The scheme ``name`` (None: the discretisation's default), checked to serve ``discretisation``."""
    if name is None:
        return default_scheme(discretisation)
    scheme = get_scheme(name)
    scheme.rule(discretisation)
    return scheme


def default_scheme(discretisation: str) -> TimeScheme:
    return next(s for s in SCHEMES.values() if discretisation in s.rules and s.rules[discretisation].default)


def scheme_names(discretisation: str | None = None) -> tuple[str, ...]:
    """The names of the schemes (that serve ``discretisation``), for an option's choices."""
    return tuple(n for n, s in SCHEMES.items() if discretisation is None or discretisation in s.rules)


_MOVING_OPERATOR = "the front position makes the operator change every step"
_IMPLICIT_REFERENCES = "the FEM and FVM references integrate implicitly (be or cn)"


@add_scheme
class ForwardEuler(TimeScheme):
    name = "explicit"
    summary = "forward Euler at a fraction of the stable step"
    theta = None
    order = 1
    rules = {"particle": DtRule(0.5, default=True),
             "front-tracking": DtRule(1.0, default=True),
             "particle-enthalpy": DtRule(0.5, default=True)}
    refusals = {"fem-p1": _IMPLICIT_REFERENCES, "fem-p2": _IMPLICIT_REFERENCES, "fvm": _IMPLICIT_REFERENCES,
                "reference-enthalpy": "the enthalpy references take backward Euler"}


@add_scheme
class BackwardEuler(TimeScheme):
    name = "be"
    summary = "backward Euler (theta = 1), first order, L-stable"
    theta = 1.0
    order = 1
    rules = {"particle": DtRule(0.05, 1.0),
             "fem-p1": DtRule(0.05, 2.0), "fem-p2": DtRule(0.05, 2.0),
             "fvm": DtRule(0.5, 2.0),
             "reference-enthalpy": DtRule(0.05, 1.0, default=True)}
    refusals = {"front-tracking": _MOVING_OPERATOR, "particle-enthalpy": _MOVING_OPERATOR}


@add_scheme
class CrankNicolson(TimeScheme):
    name = "cn"
    summary = "Crank-Nicolson (theta = 1/2), second order"
    theta = 0.5
    order = 2
    rules = {"particle": DtRule(0.05, 1.0),
             "fem-p1": DtRule(0.05, 1.0, default=True),
             "fem-p2": DtRule(0.05, 0.75, extrapolated=True, default=True),
             "fvm": DtRule(0.05, 1.0, default=True)}
    refusals = {"front-tracking": _MOVING_OPERATOR, "particle-enthalpy": _MOVING_OPERATOR,
                "reference-enthalpy": "Crank-Nicolson oscillates on the enthalpy jump (backward Euler only)"}

    def step_theta(self) -> float:
        return 1.0 if defects.active("cn-as-be") else self.theta  # gate self-test hook
