"""Which store records belong to which study: ``DIR/studies/<name>.json`` (atomic writes).

The report and the gate read a study's records through its manifest, never by re-running it.
"""
from __future__ import annotations

import json
from pathlib import Path

from .store import ResultStore, atomic_write
from .suites import RunSpec, Study


def manifest_path(store: ResultStore, name: str) -> Path:
    return store.path / "studies" / f"{name}.json"


def write_manifest(store: ResultStore, study: Study, keys: dict[RunSpec, str]) -> Path:
    path = manifest_path(store, study.name)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"name": study.name, "notes": list(study.notes),
            "runs": [{"case": s.case, "method": s.method, "options": s.options_dict, "n": s.n, "key": keys[s]}
                     for s in study.runs]}
    atomic_write(path, lambda fh: fh.write(json.dumps(data, indent=1).encode()))
    return path


def read_manifest(store: ResultStore, name: str) -> dict | None:
    path = manifest_path(store, name)
    return json.loads(path.read_text()) if path.exists() else None


def studies_in(store: ResultStore) -> list[str]:
    return sorted(p.stem for p in (store.path / "studies").glob("*.json"))
