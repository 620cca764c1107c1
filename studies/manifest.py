"""Which store records belong to which study: ``DIR/studies/<name>.json`` (atomic writes).

The report and the gate read a study's records through its manifest, never by re-running it.

A study name becomes a file name, so it must be a plain name: letters, digits, ``.``, ``_`` and
``-``, not starting with a dot, at most 100 characters (``"../../x"``, ``"/tmp/x"`` or ``"a/b"``
are a ``StudyError``); a manifest is never read or written outside ``DIR/studies``.

A manifest is read whole or not at all: a regular file of at most ``MAX_MANIFEST_BYTES``, JSON
nested no deeper than a manifest is, whose ``name`` and ``notes`` are text and whose every run
names its case, method, options, level ``n`` and store key with values of those types, and whose
``calibration``, if present, is {kernel, seconds > 0} (``_Manifest``).
Anything else is a ``StudyError`` naming the file and the first field that is wrong.
"""
from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..core.files import atomic_write
from ..core.inputs import InputError, read_text_file
from .record_schema import MAX_DEPTH, depth
from .store import ResultStore
from .suites import RunSpec, Study, StudyError

_NAME_RE = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,99}", re.ASCII)
MAX_MANIFEST_BYTES = 64 * 1024 * 1024
"""The largest manifest read (the paper suite's is about 150 KB)."""


class _Run(BaseModel):
    model_config = ConfigDict(strict=True, extra="allow")
    case: str
    method: str
    options: dict[str, Any]
    n: int = Field(ge=1)
    key: str


class _Calibration(BaseModel):
    model_config = ConfigDict(strict=True, extra="allow")
    kernel: str
    seconds: float = Field(gt=0)


class _Manifest(BaseModel):
    model_config = ConfigDict(strict=True, extra="allow")
    name: str | None = None
    calibration: _Calibration | None = None
    notes: list[str] = []
    runs: list[_Run] = []


def check_study_name(name: object) -> str:
    """``name`` if it is a plain study name (see the module docstring), else a StudyError."""
    if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
        shown = repr(name) if len(repr(name)) <= 60 else repr(name)[:57] + "..."
        raise StudyError(f"study name {shown}: must be a plain name of letters, digits, '.', '_' and '-' "
                         "(not starting with '.', at most 100 characters)")
    return name


def manifest_path(store: ResultStore, name: str) -> Path:
    return store.path / "studies" / f"{check_study_name(name)}.json"


def write_manifest(store: ResultStore, study: Study, keys: dict[RunSpec, str], calibration: dict | None = None) -> Path:
    """The manifest of ``study``; ``calibration``: the calibration kernel's time measured with the
    study (``studies.calibration``), kept for the wall-time ratios of ``history``."""
    path = manifest_path(store, study.name)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"name": study.name, "notes": list(study.notes), **({"calibration": calibration} if calibration else {}),
            "runs": [{"case": s.case, "method": s.method, "options": s.options_dict, "n": s.n, "key": keys[s]}
                     for s in study.runs]}
    atomic_write(path, lambda fh: fh.write(json.dumps(data, indent=1).encode()))
    return path


def read_manifest(store: ResultStore, name: str) -> dict | None:
    """The manifest of study ``name``, or None if there is none; one that breaks its schema (module
    doc) is a StudyError naming the file and the field."""
    path = manifest_path(store, name)
    if not path.exists():
        return None
    try:
        data = json.loads(read_text_file(path, "study manifest", MAX_MANIFEST_BYTES))
    except InputError as err:
        raise StudyError(str(err)) from None
    except (ValueError, RecursionError) as err:
        raise StudyError(f"{path}: unreadable study manifest ({type(err).__name__})") from None
    if depth(data) > MAX_DEPTH:
        raise StudyError(f"{path}: unreadable study manifest (nested more than {MAX_DEPTH} levels deep)")
    try:
        _Manifest.model_validate(data)
    except ValidationError as err:
        first = err.errors(include_url=False)[0]
        where = ".".join(str(p) for p in first["loc"]) or "the manifest"
        raise StudyError(f"{path}: unreadable study manifest ({where}: {first['msg'].removeprefix('Value error, ')})") from None
    return data


def studies_in(store: ResultStore) -> list[str]:
    """The names of the manifests in the store (entries that are not plain names or not files are
    skipped)."""
    return sorted(p.stem for p in (store.path / "studies").glob("*.json") if _NAME_RE.fullmatch(p.stem) and p.is_file())
