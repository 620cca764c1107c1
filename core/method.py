"""Methods as objects: a name, a summary, typed options, what they support, and their solvers.

Every method — the particle methods, the FEM/FVM references, ``exact`` and any plugin — is a
``Method``. Its options are one frozen dataclass whose fields carry a default, a help text and
(optionally) the allowed values (``option``); the command line's ``sphfdm run`` flags and the
study files' option grids are generated from those fields, so a method declares an option in
one place. A method has up to three solving strategies: ``fixed`` (static domain),
``moving_front`` (a ``Problem.phase_change``) and ``steady`` (a ``Problem.steady``: one solve of
-div(k grad T) = q, no time steps); ``supports`` says, before any work, why a problem cannot be
solved (a missing strategy, or the method's own ``check``).
"""
from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from functools import cache
from typing import Any, Callable, Mapping

from .problem import Problem, ProblemError
from .solution import Solution

KINDS = ("particle", "reference", "exact")
"""``particle``: a particle method on the lattice; ``reference``: a mesh-based reference (FEM,
FVM); ``exact``: the exact solution sampled (no discretisation error in space or time)."""

OPTION_TYPES = (bool, int, float, str)
TIME_OPTIONS = ("scheme", "dt_factor")
"""Options that set the time step; on a steady problem a value other than the declared default is
refused (there is no time step for it to change)."""


def option(default: Any, help: str, choices: tuple | None = None, bounds: tuple | None = None):
    """A field of a method's options dataclass: ``default`` (None = the method chooses), a help
    text for ``sphfdm run --help``, and optionally the allowed values: ``choices``, or for a
    number ``bounds = (lo, hi)`` meaning lo < value <= hi (None = unbounded on that side)."""
    return field(default=default, metadata={"help": help, "choices": tuple(choices) if choices else None,
                                            "bounds": tuple(bounds) if bounds else None})


@dataclass(frozen=True)
class OptionSpec:
    """One option of a method: its name (a Python identifier; the flag is ``--name-with-dashes``),
    its value type, default, help text and allowed values."""

    name: str
    kind: type
    default: Any
    help: str
    choices: tuple | None = None
    bounds: tuple | None = None

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    def check(self, value: Any, method: str) -> Any:
        """``value`` converted to ``kind`` (an int is a float where a float is asked), or a
        ProblemError naming the method and the option."""
        if value is None:
            return None
        where = f"method {method!r} option {self.name!r}"
        if self.kind is float and isinstance(value, (int, float)) and not isinstance(value, bool):
            value = float(value)
            if not math.isfinite(value):
                raise ProblemError(f"{where}: must be a finite number, got {value!r}")
        elif self.kind is int and isinstance(value, int) and not isinstance(value, bool):
            pass
        elif not isinstance(value, self.kind) or (self.kind is not bool and isinstance(value, bool)):
            raise ProblemError(f"{where}: must be {self.kind.__name__}, got {value!r}")
        if self.choices is not None and value not in self.choices:
            raise ProblemError(f"{where}: {value!r} is not one of {list(self.choices)}")
        if self.bounds is not None:
            lo, hi = self.bounds
            if (lo is not None and not value > lo) or (hi is not None and not value <= hi):
                raise ProblemError(f"{where}: {value!r} is outside ({'-inf' if lo is None else lo}, "
                                   f"{'inf' if hi is None else hi}]")
        return value


def _value_type(annotation: Any) -> type:
    """``float``, ``float | None`` or ``Optional[float]`` → float (one of ``OPTION_TYPES``)."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType) and len(args) == 1:
        annotation = args[0]
    if annotation not in OPTION_TYPES:
        raise TypeError(f"option type {annotation!r} is not one of bool, int, float, str (or X | None)")
    return annotation


@cache
def option_specs(options: type) -> tuple[OptionSpec, ...]:
    """The ``OptionSpec`` of every field of an options dataclass (TypeError if it is not one);
    computed once per options class (a class's fields do not change; the command line asks for
    them for every method and flag)."""
    if not (isinstance(options, type) and dataclasses.is_dataclass(options)):
        raise TypeError(f"options must be a dataclass type, got {options!r}")
    hints = typing.get_type_hints(options)
    specs = []
    for f in dataclasses.fields(options):
        if f.default is dataclasses.MISSING:
            raise TypeError(f"option {f.name!r} has no default")
        kind = _value_type(hints[f.name])
        specs.append(OptionSpec(f.name, kind, f.default, f.metadata.get("help", ""), f.metadata.get("choices"),
                                f.metadata.get("bounds")))
    return tuple(specs)


@dataclass(frozen=True)
class NoOptions:
    """Options of a method that has none."""


Solver = Callable[[Problem, int, Any], Solution]


@dataclass(frozen=True, eq=False)
class Method:
    """A registered method: ``solve(problem, n, options) -> Solution`` at dx = 1/(n-1).

    ``fixed`` solves static domains and ``moving_front`` problems with a phase change; either
    may be None (not supported). ``check(problem)`` returns a reason the method cannot solve a
    problem it otherwise could (e.g. no contact resistance), or None. ``style`` holds optional
    matplotlib line properties (color, marker, linestyle) for the report's figures.
    ``discretisation`` and ``front_discretisation`` name the time-step rules (``core.schemes``)
    of the two strategies; None means the generic particle rule (used by the cost estimate).
    ``steady`` solves steady problems (None: the method steps in time only). ``nonlinear``
    says that its strategies solve nonlinear problems (``Problem.nonlinear``: radiating walls,
    k(T), rho_c(T)); a method without it is refused them, so that no method drops a term it
    does not know.
    """

    name: str
    summary: str
    options: type = NoOptions
    fixed: Solver | None = None
    moving_front: Solver | None = None
    check: Callable[[Problem], str | None] | None = None
    kind: str = "particle"
    style: Mapping[str, str] = field(default_factory=dict)
    discretisation: str | None = None
    front_discretisation: str | None = None
    steady: Solver | None = None
    nonlinear: bool = False

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and self.name and self.name.strip() == self.name):
            raise TypeError(f"method name must be a non-empty string, got {self.name!r}")
        if self.kind not in KINDS:
            raise TypeError(f"method {self.name!r}: kind must be one of {list(KINDS)}, got {self.kind!r}")
        if self.fixed is None and self.moving_front is None and self.steady is None:
            raise TypeError(f"method {self.name!r} has no solver")
        option_specs(self.options)

    @property
    def specs(self) -> tuple[OptionSpec, ...]:
        return option_specs(self.options)

    @property
    def defaults(self) -> dict[str, Any]:
        """Option name → default (None = the method chooses)."""
        return {s.name: s.default for s in self.specs}

    def resolved(self, given: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Option name -> value: the given values (None = not given) over the declared defaults."""
        return {**self.defaults, **{k: v for k, v in (given or {}).items() if v is not None}}

    def discretisation_for(self, problem: Problem) -> str | None:
        """The time-step rule key of the strategy that solves ``problem``."""
        return self.front_discretisation if problem.phase_change is not None else self.discretisation

    def supports(self, problem: Problem) -> str | None:
        """None if the method can solve ``problem``, else the reason it cannot (one line)."""
        if problem.steady:
            if self.steady is None:
                return "no steady strategy (it steps in time only)"
        elif problem.phase_change is not None and self.moving_front is None:
            return "no moving-front (phase-change) strategy"
        elif problem.phase_change is None and self.fixed is None:
            return "it solves moving-front (phase-change) problems only"
        if problem.nonlinear and not self.nonlinear:
            return f"it solves linear problems only (this one has {', '.join(problem.nonlinear)})"
        return self.check(problem) if self.check is not None else None

    def make_options(self, given: Mapping[str, Any] | None = None):
        """The options instance from ``given`` (None values = the default); unknown names and
        values of the wrong type are ProblemErrors naming the option."""
        given = dict(given or {})
        specs = {s.name: s for s in self.specs}
        unknown = sorted(set(given) - set(specs))
        if unknown:
            raise ProblemError(f"method {self.name!r} has no option(s) {unknown}; options: {sorted(specs)}")
        values = {k: specs[k].check(v, self.name) for k, v in given.items() if v is not None}
        return self.options(**values)

    def solve(self, problem: Problem, n: int, options: Mapping[str, Any] | Any = None) -> Solution:
        """Solve ``problem`` at resolution n with ``options`` (an options instance or a mapping)."""
        reason = self.supports(problem)
        if reason is not None:
            raise ProblemError(f"method {self.name!r} does not support case {problem.name!r}: {reason}")
        opts = options if isinstance(options, self.options) else self.make_options(options)
        if problem.steady:
            self._check_steady_options(problem, opts)
            return self.steady(problem, n, opts)
        solver = self.moving_front if problem.phase_change is not None else self.fixed
        return solver(problem, n, opts)

    def _check_steady_options(self, problem: Problem, opts: Any) -> None:
        """A ProblemError when a time option (``TIME_OPTIONS``) differs from its default."""
        for spec in self.specs:
            if spec.name in TIME_OPTIONS and getattr(opts, spec.name) != spec.default:
                raise ProblemError(f"case {problem.name!r} is steady: option {spec.name!r} has no meaning "
                                   "(there is no time step); leave it out")
