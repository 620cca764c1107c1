"""Option sets in compact form: a product over the swept values with its exceptions, never the
expanded list ("jitter ∈ {0.05, 0.1} × laplacian ∈ {eq4, eq5} × seed ∈ {1, 2, 3}").

``compact(sets)`` writes a list of option dicts (as a study requests them: an option left at its
default is not named) as lines; ``expand(lines)`` reads them back, and ``expand(compact(sets))``
equals ``sets`` as a set of dicts. Every option any set names is an axis; a set that does not name
it takes the value ``default`` there. A group of sets is written as the product of its swept
values with the missing combinations listed after "except", or split on one option ("kappa = 2.0:
…", values whose remaining lines are equal merged: "jitter ∈ {0.1, 0.2}: …"), whichever reads
shorter; an axis that is ``default`` throughout is left out, and a line with no axis left is
"defaults". Values are written as JSON scalars without the quotes of strings (``false``, ``0.05``,
``eq4``) and read back as JSON where they parse, else as text (so an option whose value is the
text "default" is not told from its default).
"""
from __future__ import annotations

import itertools
import json
import re
from functools import lru_cache
from typing import Any, Iterable

DEFAULTS = "defaults"
TIMES, IN, EXCEPT = " × ", " ∈ ", "; except "
Options = dict[str, Any]


class _Default:
    """The value of an option a set does not name."""

    def __repr__(self) -> str:
        return "default"


DEFAULT = _Default()


def value_text(v: Any) -> str:
    return "default" if v is DEFAULT else v if isinstance(v, str) else json.dumps(v)


def _value(text: str) -> Any:
    if text == "default":
        return DEFAULT
    try:
        return json.loads(text)
    except ValueError:
        return text


def _ident(options: Options) -> tuple:
    return tuple(sorted((k, value_text(v)) for k, v in options.items()))


def _sort_values(values: Iterable[Any]) -> list[Any]:
    def key(v: Any) -> tuple:
        if v is DEFAULT:
            return (0, 0.0, "")
        number = isinstance(v, (int, float))
        return (1, float(v), "") if number else (2, 0.0, value_text(v))
    return sorted({value_text(v): v for v in values}.values(), key=key)


def _combo(options: Options, keys: Iterable[str]) -> str:
    return "(" + ", ".join(f"{k}={value_text(options[k])}" for k in keys) + ")"


def _axis(key: str, values: list[Any]) -> str:
    return f"{key} = {value_text(values[0])}" if len(values) == 1 else \
        f"{key}{IN}{{{', '.join(value_text(v) for v in values)}}}"


def _size(lines: tuple[str, ...]) -> int:
    return sum(len(line) for line in lines) + 40 * (len(lines) - 1)  # a line costs a row of the table


def _product(keys: tuple[str, ...], sets: frozenset[tuple]) -> tuple[str, ...]:
    """The shortest lines for a group of option sets (each a sorted tuple of (key, value text))
    over the axes ``keys``: the product of the swept values with its missing combinations, or a
    split on one option, whichever reads shorter."""
    return _shortest(keys, sets)


@lru_cache(maxsize=4096)
def _shortest(keys: tuple[str, ...], sets: frozenset[tuple]) -> tuple[str, ...]:
    rows = [dict(s) for s in sets]
    axes = {k: _sort_values(_value(r[k]) for r in rows) for k in keys}
    shown = [k for k in keys if axes[k] != [DEFAULT]]
    missing = [combo for combo in itertools.product(*(axes[k] for k in shown))
               if tuple(sorted(zip(shown, map(value_text, combo)))) not in
               {tuple((k, r[k]) for k in sorted(shown)) for r in rows}]
    text = TIMES.join(_axis(k, axes[k]) for k in shown) or DEFAULTS
    best = (text + (EXCEPT + ", ".join(_combo(dict(zip(shown, m)), shown) for m in missing) if missing else ""),)
    if not missing or len(shown) == 1:
        return best
    for split in shown:
        rest = tuple(k for k in keys if k != split)
        parts: dict[tuple[str, ...], list[Any]] = {}
        for v in axes[split]:
            sub = frozenset(tuple((k, r[k]) for k in rest) for r in rows if r[split] == value_text(v))
            parts.setdefault(_shortest(rest, sub), []).append(v)
        lines = tuple(line if values == [DEFAULT] else f"{_axis(split, values)}: {line}"  # default: not named
                      for sub, values in parts.items() for line in sub)
        if _size(lines) < _size(best):
            best = lines
    return best


def compact(sets: Iterable[Options]) -> list[str]:
    """The option sets as compact lines (module docstring)."""
    unique = {_ident(s): dict(s) for s in sets}
    keys = tuple(sorted({k for s in unique.values() for k in s}))
    rows = frozenset(tuple((k, value_text(s.get(k, DEFAULT))) for k in keys) for s in unique.values())
    return list(_product(keys, rows)) if rows else []


_PREFIX = re.compile(r"^([^=:∈×;{]+?)(?: = ([^:{]*?)| ∈ \{([^}]*)\}): (.*)$")


def _expand_line(line: str) -> list[Options]:
    m = _PREFIX.match(line)
    if m:
        key, one, many, rest = m.groups()
        values = [one] if one is not None else many.split(", ")
        return [{key: _value(v), **o} for v in values for o in _expand_line(rest)]
    if line == DEFAULTS:
        return [{}]
    body, _, exceptions = line.partition(EXCEPT)
    axes = []
    for part in body.split(TIMES):
        key, _, values = part.partition(IN) if IN in part else part.partition(" = ")
        axes.append((key, [_value(v) for v in (values[1:-1].split(", ") if IN in part else [values])]))
    keys = [k for k, _ in axes]
    out = [dict(zip(keys, combo)) for combo in itertools.product(*(vals for _, vals in axes))]
    skip = set(re.findall(r"\(([^)]*)\)", exceptions))
    return [o for o in out if _combo(o, keys)[1:-1] not in skip]


def expand(lines: Iterable[str]) -> list[Options]:
    """The option sets that compact ``lines`` stand for (the inverse of ``compact``)."""
    return [{k: v for k, v in o.items() if v is not DEFAULT} for line in lines for o in _expand_line(line)]
