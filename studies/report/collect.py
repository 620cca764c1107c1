"""Collect from the store: which records a report (and ``sphfdm claims``) shows — the study
chosen through its manifest, the latest record of every run, and case names made unique when two
definitions share a name."""
from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from ...core import registry
from ..manifest import manifest_path, read_manifest, studies_in
from ..store import ResultStore, StoreProblem


class ReportError(ValueError):
    """A report that cannot be built (one line)."""


@dataclass
class StudyData:
    """A study read from the store; ``records`` are its valid records with unique case labels."""

    name: str
    manifest: dict | None
    records: list[dict]
    missing: list[dict]            # manifest runs with no valid stored record
    problems: list[StoreProblem]   # record files that do not count
    store: ResultStore


def _choose(store: ResultStore, study: str | None) -> str | None:
    names = studies_in(store)
    if study is not None:
        if study in names:
            return study
        if study == "all":
            return None
        raise ReportError(f"no study {study!r} in {store.path} (studies: {', '.join(names) or 'none'}; "
                          "'all' = every record)")
    if "paper" in names:
        return "paper"
    if names:
        return max(names, key=lambda n: (manifest_path(store, n).stat().st_mtime, n))
    return None


def load_study(store_dir: Path, study: str | None = None) -> StudyData:
    store_dir = Path(store_dir)
    if not (store_dir / "records").is_dir():
        raise ReportError(f"no results store at {store_dir}")
    store = ResultStore(store_dir)
    records, problems = store.walk()
    store.warn(problems)
    if not records:
        raise ReportError(f"results store {store_dir} has no valid records")
    name = _choose(store, study)
    if name is None:
        return StudyData("all", None, disambiguate(_latest(records)), [], problems, store)
    manifest = read_manifest(store, name)
    by_key = {r["key"]: r for r in records}
    chosen, missing, seen = [], [], set()
    for run in manifest.get("runs", []):
        rec = by_key.get(run.get("key"))
        if rec is None:
            missing.append(run)
        elif rec["key"] not in seen:
            seen.add(rec["key"])
            chosen.append(rec)
    if not chosen:
        raise ReportError(f"study {name!r}: none of its {len(manifest.get('runs', []))} runs are in {store_dir}")
    return StudyData(name, manifest, disambiguate(chosen), missing, problems, store)


def _latest(records: list[dict]) -> list[dict]:
    """One record per (case definition, method, options, n): the most recent (the store keeps
    runs of other package versions under other keys; a family must not hold a level twice)."""
    best: dict[tuple, dict] = {}
    for r in records:
        ident = (r["case_text"], r["method"], json.dumps(r["options"], sort_keys=True), r["n"])
        if ident not in best or (r.get("timestamp_utc") or "") > (best[ident].get("timestamp_utc") or ""):
            best[ident] = r
    return sorted(best.values(), key=lambda r: r["key"])


def disambiguate(records: list[dict]) -> list[dict]:
    """Give records of different case definitions that share a name distinct case labels.

    The definition equal to the builtin case of that name keeps the name; the others become
    'name [definition 2]', ... so that runs of different problems never share a family.
    """
    texts: dict[str, list[str]] = defaultdict(list)
    for r in records:
        if r["case_text"] not in texts[r["case"]]:
            texts[r["case"]].append(r["case_text"])
    rename = {}
    for name, tx in texts.items():
        if len(tx) < 2:
            continue
        builtin = builtin_problem(name)
        own = builtin.describe() if builtin is not None else None
        ordered = sorted(tx, key=lambda t: (t != own, t))
        for i, t in enumerate(ordered):
            rename[(name, t)] = name if i == 0 and t == own else f"{name} [definition {i + 1}]"
    return [dict(r, case=rename.get((r["case"], r["case_text"]), r["case"])) for r in records]


def builtin_problem(name: str):
    """The registered (builtin or plugin) Problem of that name, built without solving, or None."""
    case = registry.cases().get(name)
    if case is None:
        return None
    try:
        return case.problem()
    except Exception:  # a broken case must not break the report
        return None
