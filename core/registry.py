"""The registries of methods and cases: the builtins and the plugins of installed distributions.

Builtins: ``METHODS`` of ``sphfdm.solver.methods`` and ``sphfdm.references.methods``, ``CASES`` of
``sphfdm.references.cases``. Plugins: entry points of the groups ``sphfdm.methods`` and
``sphfdm.cases`` (``importlib.metadata``); an entry point names a ``Method`` / ``Case``, a
list or tuple of them, or a callable without arguments returning either. A plugin that fails to load,
is of the wrong type, reuses a registered name, declares an option that clashes with another
method's option of the same name (another type or another meaning of the flag) or is named like one
of the command line's own flags (``RESERVED_OPTIONS``) is left out, and
one line naming the plugin and its distribution is kept in ``plugin_problems()`` (the CLI prints
them); everything else keeps working.
"""
from __future__ import annotations

import importlib
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable

from .case import Case
from .case_file import load_case_file
from .method import Method, OptionSpec
from .problem import Problem, ProblemError
from .solution import Solution

BUILTIN_METHODS = ("sphfdm.solver.methods", "sphfdm.references.methods")
BUILTIN_CASES = ("sphfdm.references.cases",)
METHOD_GROUP = "sphfdm.methods"
CASE_GROUP = "sphfdm.cases"
RESERVED_OPTIONS = frozenset({
    "action", "allow_defects", "bad", "baseline", "case", "case_file", "command", "dx", "executor", "format", "gates",
    "good", "h", "help", "history", "json", "json_out", "junit", "label", "level", "levels", "max_memory", "max_runs",
    "max_steps", "method", "n", "option", "out", "oversubscribe", "probe", "report_url", "repo", "rtol", "run", "save",
    "save_front", "scheduler", "self_test", "store", "study", "study_file", "suite", "summary", "toml",
    "update_baseline", "workers"})
"""The names (flags with "_" for "-", and their values) the ``sphfdm`` commands declare besides the
method options, in one place: a method option of one of these names would be a second ``--json``
or ``--n``, so a plugin declaring one is left out (tests/test_plugins.py keeps this set equal to
what the parser declares)."""


class UnknownCase(ProblemError):
    """A case name that is neither registered nor a case file."""


_problems: list[str] = []


def plugin_problems() -> list[str]:
    """One line per plugin that was left out (empty when every plugin loaded)."""
    methods()
    cases()
    return list(_problems)


def _builtin(modules: tuple[str, ...], attribute: str) -> list:
    return [obj for module in modules for obj in getattr(importlib.import_module(module), attribute)]


def _entry_points(group: str):
    return metadata.entry_points(group=group)


def _entry_objects(group: str, kind: type) -> Iterable[tuple[Any, str]]:
    """(object, 'plugin NAME (distribution D)') of every entry point of ``group``; a failing one
    adds its line to ``_problems``."""
    for ep in _entry_points(group):
        dist = getattr(ep, "dist", None)
        origin = f"plugin {ep.name!r} ({ep.value}, distribution {dist.name if dist else 'unknown'})"
        try:
            obj = ep.load()
            if callable(obj) and not isinstance(obj, (Method, Case, type)):
                obj = obj()
            items = list(obj) if isinstance(obj, (list, tuple)) else [obj]
        except Exception as err:  # a broken plugin must not break the suite: report it in one line
            _problems.append(f"{origin}: failed to load: {type(err).__name__}: {err}")
            continue
        for item in items:
            if not isinstance(item, kind):
                _problems.append(f"{origin}: not a {kind.__name__}: {item!r}")
                continue
            yield item, origin


def _flags(spec: OptionSpec) -> set[str]:
    """The flags of an option: --name, and --no-name for a bool."""
    return {spec.flag} | ({f"--no-{spec.flag[2:]}"} if spec.kind is bool else set())


def _of_kind(value: Any, kind: type) -> bool:
    return type(value) is kind or (kind is float and type(value) is int)


def _option_clash(method: Method, known: dict[str, OptionSpec]) -> str | None:
    """Why ``method``'s options cannot join the one set of flags every method shares (``known``:
    the options registered so far), or None."""
    for spec in method.specs:
        if spec.name in RESERVED_OPTIONS:
            return f"option {spec.name!r} is named like the command line's own {spec.flag}"
        if spec.choices and not all(_of_kind(c, spec.kind) for c in spec.choices):
            return f"option {spec.name!r} is {spec.kind.__name__} but its choices {spec.choices!r} are not"
        taken = next((o for o in known.values() if o.name != spec.name and _flags(o) & _flags(spec)), None)
        if taken is not None:
            return f"option {spec.name!r} takes the flag {min(_flags(taken) & _flags(spec))} of option {taken.name!r}"
        other = known.get(spec.name)
        if other is not None and other.kind is not spec.kind:
            return (f"option {spec.name!r} is {spec.kind.__name__} but another method's {spec.name!r} is "
                    f"{other.kind.__name__} (one flag {spec.flag} serves every method)")
    return None


@cache
def methods() -> dict[str, Method]:
    """Every registered method by name: the builtins, then the plugins."""
    found = {m.name: m for m in _builtin(BUILTIN_METHODS, "METHODS")}
    known = {s.name: s for m in found.values() for s in m.specs}
    for method, origin in _entry_objects(METHOD_GROUP, Method):
        clash = _option_clash(method, known)
        if method.name in found:
            _problems.append(f"{origin}: method name {method.name!r} is already registered")
        elif clash:
            _problems.append(f"{origin}: method {method.name!r}: {clash}")
        else:
            found[method.name] = method
            known.update({s.name: s for s in method.specs if s.name not in known})
    return found


@cache
def cases() -> dict[str, Case]:
    """Every registered case by name: the builtins (in report order), then the plugins."""
    found = {c.name: c for c in _builtin(BUILTIN_CASES, "CASES")}
    for case, origin in _entry_objects(CASE_GROUP, Case):
        if case.name in found:
            _problems.append(f"{origin}: case name {case.name!r} is already registered")
            continue
        try:
            case.problem()
        except Exception as err:  # a plugin case that cannot build its problem is left out
            _problems.append(f"{origin}: case {case.name!r} does not build: {type(err).__name__}: {err}")
            continue
        found[case.name] = Case(case.name, case.build, case.claims, case.purpose, case.expected_order, origin=origin)
    return found


def is_builtin(method: str) -> bool:
    """Whether ``method`` is one of this project's own (not a plugin's)."""
    return any(m.name == method for m in _builtin(BUILTIN_METHODS, "METHODS"))


def option_specs() -> dict[str, OptionSpec]:
    """Every option of every registered method by name (the first declaration's help)."""
    specs: dict[str, OptionSpec] = {}
    for method in methods().values():
        for spec in method.specs:
            specs.setdefault(spec.name, spec)
    return specs


def get_method(name: str) -> Method:
    found = methods().get(name)
    if found is None:
        raise ProblemError(f"unknown method {name!r}; known: {', '.join(sorted(methods()))}")
    return found


def get_case(name: str) -> Problem:
    """The Problem of a registered case."""
    case = cases().get(name)
    if case is None:
        raise UnknownCase(f"unknown case {name!r}; known: {', '.join(cases())}")
    return case.problem()


def load_case(name_or_path: str | Path) -> Problem:
    """A registered case name or the path of a user TOML case file."""
    if str(name_or_path) in cases():
        return get_case(str(name_or_path))
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return load_case_file(path)
    return get_case(str(name_or_path))


def solve(problem: Problem, n: int, method: str = "sph-fdm", **options: Any) -> Solution:
    """Solve ``problem`` at resolution n (dx = 1/(n-1)) with a registered method; ``options``
    by name (None = the method's default)."""
    return get_method(method).solve(problem, n, options)
