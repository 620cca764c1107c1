"""Code identity: which source files and library versions a run's numbers depend on, as hashes.

Two hashes (16 hex digits of SHA-256 each):

* ``package_identity()`` (``code_id`` in a record): every ``*.py`` and ``*.toml`` file of the
  installed package (``sphfdm/``, ``core/``, ``solver/``, ``references/``, ``studies/``) and the
  versions of the numerical libraries. It names the code a record was written with.
* ``run_code(method, exact)`` (``code_deps``, part of the store key): only the groups of files a
  run of ``method`` depends on (``GROUPS``, chosen by ``groups_for``), with their libraries. A
  study on an old store therefore recomputes exactly the runs whose code changed.

The dependency rule is declared per method kind, not traced by import (an import graph is known
only after a run, and the key is needed before it): a particle run depends on the core, the
particle solver, the builtin case definitions and the study code that measures a run; a
reference or exact run on the references instead of the solver; a run of a case without an exact
solution also on the references (its FEM P2 reference); a plugin method on the whole package. The
report, the renderer, the gate, the claims, the tables, the CLI and the history read stored
numbers and are in no group: editing them recomputes nothing. ``core/budget.py`` only refuses a
run before it starts and is left out too. The hashes are computed once per process.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import lru_cache
from importlib import metadata, util
from pathlib import Path

from ..core import registry

ROOMS = ("sphfdm", "sphfdm.core", "sphfdm.solver", "sphfdm.references", "sphfdm.studies")
HASH_LENGTH = 16


@dataclass(frozen=True)
class Group:
    """Files of one room (``include``: globs relative to it; ``exclude``: names left out) and the
    distributions whose versions count with them."""

    room: str
    include: tuple[str, ...]
    exclude: tuple[str, ...] = ()
    libraries: tuple[str, ...] = ()


GROUPS = {
    "core": Group("sphfdm.core", ("*.py",), ("budget.py",), ("numpy", "scipy", "shapely", "sympy")),
    "solver": Group("sphfdm.solver", ("**/*.py",), (), ("numba",)),
    "references": Group("sphfdm.references", ("*.py",), (), ("scikit-fem", "fipy", "triangle")),
    "cases": Group("sphfdm.references", ("cases/*.py",)),
    "run": Group("sphfdm.studies", ("sweep.py", "norms.py", "probes.py", "records.py", "gci_opinion.py")),
}
"""The dependency groups (module doc). ``run``: the study code that solves a run and measures it."""

LIBRARIES = ("numpy", "scipy", "numba", "scikit-fem", "fipy", "shapely", "sympy", "triangle")


@dataclass(frozen=True)
class RunCode:
    """The code a run depends on: its group names and their hash (``code_deps`` in the store key)."""

    groups: tuple[str, ...]
    digest: str

    def as_record(self) -> dict:
        return {"code_deps": self.digest, "code_groups": list(self.groups)}


def room_folder(room: str) -> Path:
    """The folder the installed subpackage ``room`` is loaded from."""
    spec = util.find_spec(room)
    return Path(next(iter(spec.submodule_search_locations)))


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _update(h, label: str, data: bytes) -> None:
    h.update(len(label).to_bytes(4, "big") + label.encode() + len(data).to_bytes(8, "big") + data)


def _files(group: Group) -> list[tuple[str, Path]]:
    folder = room_folder(group.room)
    found = {p for pattern in group.include for p in folder.glob(pattern)
             if p.is_file() and "__pycache__" not in p.parts and p.name not in group.exclude}
    return sorted((f"{group.room}/{p.relative_to(folder).as_posix()}", p) for p in found)


def _digest(files: list[tuple[str, Path]], libraries: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    for label, path in files:
        _update(h, label, path.read_bytes())
    for lib in sorted(set(libraries)):
        _update(h, "lib:" + lib, str(_version(lib)).encode())
    return h.hexdigest()[:HASH_LENGTH]


@lru_cache(maxsize=None)
def group_digest(names: tuple[str, ...]) -> str:
    """The hash of the files and libraries of the groups ``names`` (sorted, distinct)."""
    files = sorted({f for name in names for f in _files(GROUPS[name])})
    return _digest(files, tuple(lib for name in names for lib in GROUPS[name].libraries))


@lru_cache(maxsize=None)
def package_identity() -> str:
    """The hash of the whole installed package and the numerical libraries (``code_id``)."""
    whole = [Group(room, ("**/*.py", "**/*.toml")) for room in ROOMS]
    files = sorted({f for g in whole for f in _files(g)})
    return _digest(files, LIBRARIES)


def groups_for(method: str, exact: bool | None) -> tuple[str, ...]:
    """The groups a run of ``method`` depends on (module doc); ``exact``: whether the case has an
    exact solution (None: unknown, counted as without). A method that is not builtin: every group
    and the whole package (``all``)."""
    if not registry.is_builtin(method):
        return ("all",)
    kind = registry.get_method(method).kind
    own = ("solver",) if kind == "particle" else ("references",)
    extra = () if exact or kind != "particle" else ("references",)
    return tuple(sorted({"core", "cases", "run", *own, *extra}))


def run_code(method: str, exact: bool | None) -> RunCode:
    """The code a run of ``method`` on a case with (or without) an exact solution depends on."""
    groups = groups_for(method, exact)
    digest = package_identity() if groups == ("all",) else group_digest(groups)
    return RunCode(groups, digest)


def family_code(records: list[dict]) -> dict:
    """What the report and ``sphfdm results`` show of a run family's code: ``code_id`` and
    ``code_deps`` (the value shared by its records, "mixed" when they differ, "unknown" for records
    written before records carried it), ``git_commit`` (with ``dirty``) and a one-line ``text``."""
    def shared(key: str) -> str | None:
        values = {r.get(key) for r in records}
        if values == {None}:
            return None
        return values.pop() if len(values) == 1 else "mixed"

    code_id, deps, commit = shared("code_id"), shared("code_deps"), shared("git_commit")
    dirty_values = {r.get("git_dirty") for r in records}
    dirty = True if True in dirty_values else (False if dirty_values == {False} else None)
    shown_commit = "unknown" if commit is None else (commit[:12] if commit != "mixed" else commit)
    text = (f"code {code_id or 'unknown'} (deps {deps or 'unknown'}), commit {shown_commit}"
            + (" dirty" if dirty else ""))
    return {"code_id": code_id or "unknown", "code_deps": deps or "unknown", "git_commit": commit,
            "git_dirty": dirty, "text": text}
