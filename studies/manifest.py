"""Which store records belong to which study: ``DIR/studies/<name>.json`` (atomic writes).

The report and the gate read a study's records through its manifest, never by re-running it.

A study name becomes a file name, so it must be a plain name: letters, digits, ``.``, ``_`` and
``-``, not starting with a dot, at most 100 characters (``"../../x"``, ``"/tmp/x"`` or ``"a/b"``
are a ``StudyError``); a manifest is never read or written outside ``DIR/studies``.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

from ..core.files import atomic_write
from .store import ResultStore
from .suites import RunSpec, Study, StudyError

_NAME_RE = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,99}", re.ASCII)


def check_study_name(name: object) -> str:
    """``name`` if it is a plain study name (see the module docstring), else a StudyError."""
    if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
        shown = repr(name) if len(repr(name)) <= 60 else repr(name)[:57] + "..."
        raise StudyError(f"study name {shown}: must be a plain name of letters, digits, '.', '_' and '-' "
                         "(not starting with '.', at most 100 characters)")
    return name


def manifest_path(store: ResultStore, name: str) -> Path:
    return store.path / "studies" / f"{check_study_name(name)}.json"


def write_manifest(store: ResultStore, study: Study, keys: dict[RunSpec, str]) -> Path:
    path = manifest_path(store, study.name)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"name": study.name, "notes": list(study.notes),
            "runs": [{"case": s.case, "method": s.method, "options": s.options_dict, "n": s.n, "key": keys[s]}
                     for s in study.runs]}
    atomic_write(path, lambda fh: fh.write(json.dumps(data, indent=1).encode()))
    return path


def read_manifest(store: ResultStore, name: str) -> dict | None:
    """The manifest of study ``name``, or None if there is none; an unreadable one (not a JSON
    object whose "runs" is a list of objects) is a StudyError naming the file."""
    path = manifest_path(store, name)
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as err:
        raise StudyError(f"{path}: unreadable study manifest ({type(err).__name__})") from None
    if not isinstance(data, dict) or not isinstance(data.get("runs", []), list) \
            or not all(isinstance(r, dict) for r in data.get("runs", [])):
        raise StudyError(f"{path}: unreadable study manifest (expected an object with a list of runs)")
    return data


def studies_in(store: ResultStore) -> list[str]:
    """The names of the manifests in the store (files that are not plain names are skipped)."""
    return sorted(p.stem for p in (store.path / "studies").glob("*.json") if _NAME_RE.fullmatch(p.stem))
