"""The one registry of methods: ``solve(problem, n, **options) -> Solution`` by name.

Methods register themselves with ``@register``; modules that provide methods are listed in
``_PROVIDERS`` and imported on first use (so importing the solver does not import FiPy).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from .problem import Problem, ProblemError
from .solution import Solution

_PROVIDERS = ("solver.sph", "references.exact_method", "references.fem", "references.fvm")


@dataclass(frozen=True)
class Method:
    """A registered method: its solve function, default options and a one-line summary."""

    name: str
    solve: Callable[..., Solution]
    defaults: Mapping[str, Any]
    summary: str


_METHODS: dict[str, Method] = {}


def register(name: str, defaults: Mapping[str, Any], summary: str):
    """Decorator registering ``fn(problem, n, **options)`` under ``name``."""
    def wrap(fn):
        _METHODS[name] = Method(name, fn, dict(defaults), summary)
        return fn
    return wrap


def _load() -> None:
    for module in _PROVIDERS:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as err:
            if err.name != module:  # a provider that exists but fails to import is a bug
                raise


def methods() -> dict[str, Method]:
    """All registered methods by name."""
    _load()
    return dict(_METHODS)


def get(name: str) -> Method:
    found = methods().get(name)
    if found is None:
        raise ProblemError(f"unknown method {name!r}; known: {', '.join(sorted(_METHODS))}")
    return found


def resolve_options(method: Method, options: Mapping[str, Any]) -> dict[str, Any]:
    """Defaults overlaid by ``options`` (None means 'use the default'); unknown keys are errors."""
    unknown = sorted(set(options) - set(method.defaults))
    if unknown:
        raise ProblemError(f"method {method.name!r} has no option(s) {unknown}; "
                           f"options: {sorted(method.defaults)}")
    merged = dict(method.defaults)
    merged.update({k: v for k, v in options.items() if v is not None})
    return merged


def solve(problem: Problem, n: int, method: str = "sph-fdm", **options: Any) -> Solution:
    """Solve ``problem`` at resolution n (dx = 1/(n-1)) with a registered method."""
    m = get(method)
    return m.solve(problem, n, **resolve_options(m, options))
