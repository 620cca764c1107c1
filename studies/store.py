"""Results store: one record per run, the single source of truth for reports and gates.

Layout under ``DIR``::

    sphfdm-store.json     the marker written when the store is created
    records/<key>.json    one run (identifiers, resolution, norms, status, provenance)
    fields/<key>.npz      optional per-node fields (nodes, values, exact, extras)
    studies/<name>.json   which records belong to which study (``manifest``)

Location (``store_location``): a store is opened only in a directory that is absent or empty (a
new store is created there, marker first), or that holds a store (the marker, or a ``records/``
folder: stores written before the marker). Anything else, ``/`` or a home directory, is a
``StoreError``, so that a wrong ``--store`` never scatters folders into it; so is an empty path
(``SPHFDM_STORE=`` does not mean the current directory), a part of the store that is a file, and
a path the system refuses (too long, not permitted).

Why one JSON file per record: a run is written once and read many times; a separate file per
key makes every write an independent atomic ``os.replace`` (temp file in the same directory,
fsync, rename), so concurrent sweeps — local processes or Dask workers on a shared disk —
cannot corrupt each other or a shared table, a crash leaves at worst a stray temp file, and a
damaged record is detected and recomputed alone. JSON is human-readable, needs no extra
dependency and keeps nested options intact. The record keys are in docs/formats.md; one
run's record is built by ``records.run_record``.

Key: the first 24 hex digits of SHA-256 over the canonical JSON (sorted keys, no spaces) of
{case_text = Problem.describe(), method, options, n, version = sphfdm package version}, with
``code`` = the hash of the source files and libraries the run depends on (``code_deps``,
``code_identity.run_code``) for a record that carries it (every run of a study), and, only for a
run made with injected defects (``core.defects``), ``defects`` = their sorted names: such a run
can never be taken for a clean one. A record without ``code_deps`` (written before records carried
it, or by ``put`` of a record that gives none) keeps the key it always had: it is "code unknown",
still read, and never the record of a study run, which recomputes it. Options are hashed as given:
``kappa=1`` and ``kappa=1.0`` are different keys.

Reading: a record counts only once it is validated whole (``record_schema``); a file that does
not count is a ``StoreProblem`` that says what the file is and that it is ignored.

Non-finite floats: the files are strict JSON; a nan/±inf anywhere in a record is written as
null and its JSON-pointer path listed under ``"_nonfinite"`` ({"/linf": "nan"}), restored on
read, so nan, inf and None all round-trip. A record with status "ok" but a non-finite norm is
stored with status "non-finite".
"""
from __future__ import annotations

import errno
import hashlib
import json
import math
import os
import platform
import re
import subprocess
import sys
import time
import zipfile
import zlib
from dataclasses import dataclass
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..core import defects as defect_hooks
from ..core.files import OutputError, atomic_write
from ..core.inputs import read_text_file
from .code_identity import package_identity
from .norms import NORM_KEYS
from .record_schema import STATUSES, legacy_case_tags, record_problem

KEY_LENGTH = 24
IDENTITY = ("key", "case", "case_text", "method", "n", "options")
RESOLUTION = ("dx", "dt", "steps", "dofs", "wall_s")
REQUIRED = IDENTITY + ("status", "sphfdm_version", "timestamp_utc")
_KEY_RE = re.compile(r"^[0-9a-f]{%d}$" % KEY_LENGTH)
_CODE_RE = re.compile(r"^[0-9a-f]{16}$")
_STALE_TEMP_S = 600.0
MAX_RECORD_BYTES = 4 * 1024 * 1024
"""The largest record file read (a record is a few KB)."""
STORE_ENV = "SPHFDM_STORE"
DEFAULT_STORE = "results/store"
MARKER = "sphfdm-store.json"
PARTS = ("records", "fields", "studies")


class StoreError(OutputError):
    """A store location that must not or cannot be used (one line naming the path)."""


def default_store() -> str:
    """The store a command uses without ``--store``: ``$SPHFDM_STORE``, else results/store (as
    given: ``store_location`` checks it)."""
    return os.environ.get(STORE_ENV, DEFAULT_STORE)


def _shown(path: Path) -> str:
    """``path`` for a message: control characters escaped, the middle of a very long one left out."""
    text = _printable(str(path))
    return text if len(text) <= 120 else text[:60] + "..." + text[-57:]


def _refused(path: Path, err: OSError) -> StoreError:
    reason = "the path is longer than the system allows" if err.errno == errno.ENAMETOOLONG \
        else (err.strerror or str(err))
    return StoreError(f"results store {_shown(path)}: {reason}")


def store_location(path: str | os.PathLike) -> Path:
    """``path`` as a store directory if a store may be opened there (module doc), else a
    StoreError saying why."""
    if str(path) == "":
        raise StoreError(f"the results store path is empty (--store '' or {STORE_ENV} set but empty): "
                         "give a directory")
    path = Path(path)
    try:
        if not path.exists():
            return path
        if not path.is_dir():
            raise StoreError(f"results store {_shown(path)} is not a directory")
        with os.scandir(path) as entries:
            names = {e.name for e in entries}
        for part in PARTS:
            if part in names and not (path / part).is_dir():
                raise StoreError(f"results store {_shown(path)}: {part} is not a directory")
        if names and MARKER not in names and "records" not in names:
            raise StoreError(f"{_shown(path)} is not a results store (no {MARKER} and no records/ folder) and not empty: "
                             "give a new or empty directory, or an existing store")
    except OSError as err:
        if isinstance(err, StoreError):
            raise
        raise _refused(path, err) from None
    return path


def defect_names(text: str | None) -> list[str]:
    """The sorted, distinct defect names of a ``SPHFDM_DEFECTS``-style text (None: none)."""
    return sorted({d.strip() for d in (text or "").split(",") if d.strip()})


def active_defects() -> str | None:
    """The defects injected into this process (``core.defects``), comma-separated, else None."""
    return ",".join(sorted(defect_hooks.active_set())) or None


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def git_output(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=Path(__file__).resolve().parent, timeout=10,
                             capture_output=True, text=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def provenance() -> dict[str, Any]:
    """Code, library and machine identification added to every record (timestamp excluded)."""
    commit = git_output("rev-parse", "HEAD")
    dirty = git_output("status", "--porcelain", "--untracked-files=no") if commit else None
    return {"sphfdm_version": _version("sphfdm"), "code_id": package_identity(), "git_commit": commit,
            "git_dirty": None if dirty is None else bool(dirty),
            **{f"{d.replace('-', '_')}_version": _version(d)
               for d in ("numpy", "scipy", "numba", "scikit-fem", "fipy")},
            "python_version": platform.python_version(), "machine_node": platform.node(),
            "machine_arch": platform.machine(), "machine_processor": platform.processor() or None}


def _plain(obj):
    """numpy scalars/arrays and tuples to plain JSON types (floats stay floats)."""
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_plain(v) for v in (obj.tolist() if isinstance(obj, np.ndarray) else obj)]
    if isinstance(obj, np.generic):
        return obj.item()
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(f"cannot store {type(obj).__name__} value {obj!r} in a record")


def canonical_json(obj) -> str:
    return json.dumps(_plain(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def make_key(case_text: str, method: str, options: Mapping, n: int, version: str | None,
             defects: str | None = None, code: str | None = None) -> str:
    """The store key (module doc); ``defects``: the injected defects, comma-separated, or None;
    ``code``: the run's ``code_deps``, or None (code unknown: the key of before code identity)."""
    identity = {"case_text": case_text, "method": method, "options": dict(options), "n": int(n), "version": version}
    if code is not None:
        if not isinstance(code, str) or not _CODE_RE.match(code):
            raise ValueError(f"code_deps must be 16 hex digits, got {code!r}")
        identity["code"] = code
    if defect_names(defects):
        identity["defects"] = defect_names(defects)
    text = canonical_json(identity)
    return hashlib.sha256(text.encode()).hexdigest()[:KEY_LENGTH]


def _ptr(path: str, key: str) -> str:
    return f"{path}/{key.replace('~', '~0').replace('/', '~1')}"


def _encode(obj, path: str, nonfinite: dict):
    if isinstance(obj, float) and not math.isfinite(obj):
        nonfinite[path] = "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
        return None
    if isinstance(obj, dict):
        return {k: _encode(v, _ptr(path, k), nonfinite) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_encode(v, f"{path}/{i}", nonfinite) for i, v in enumerate(obj)]
    return obj


def _decode(record: dict) -> dict:
    for path, value in record.pop("_nonfinite", {}).items():
        parts = [p.replace("~1", "/").replace("~0", "~") for p in path.split("/")[1:]]
        node = record
        for p in parts[:-1]:
            node = node[int(p)] if isinstance(node, list) else node[p]
        last = parts[-1]
        node[int(last) if isinstance(node, list) else last] = float(value)
    return record


_RECOMPUTED = "ignored; the next study that has its run recomputes it"
_WHAT = {"bad-json": "is not a readable record", "missing-keys": "is a record that lacks keys",
         "bad-value": "is a record with a bad value", "key-mismatch": "is a record that does not match its key",
         "stale-temp": "is a temporary file left by an interrupted write",
         "stray": "is not a record file (a record is named <24 hex digits>.json)"}


@dataclass(frozen=True)
class StoreProblem:
    """A file in ``records/`` that does not count: a corrupt record (recomputed by the next study
    that has its run), an abandoned temporary file or a stray file (only ignored)."""

    path: str
    kind: str      # "bad-json", "missing-keys", "key-mismatch", "bad-value", "stale-temp", "stray"
    detail: str

    @property
    def recomputed(self) -> bool:
        """Whether the file stands for a run that a study recomputes (a corrupt record)."""
        return self.kind not in ("stale-temp", "stray")

    def __str__(self) -> str:
        """One line: the file, what it is, why, and what becomes of it."""
        name = Path(self.path)
        detail = f" ({_printable(self.detail)})" if self.detail else ""
        fate = _RECOMPUTED if self.recomputed else "ignored" + ("; it may be deleted" if self.kind == "stale-temp" else "")
        return f"{_printable(name.parent.name)}/{_printable(name.name)} {_WHAT[self.kind]}{detail}: {fate}"


def _printable(text: str) -> str:
    """``text`` with its control characters escaped (a file name may hold a newline or an escape)."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class ResultStore:
    """Records under ``path/records``, fields under ``path/fields``; a new store is created in an
    absent or empty directory, and any other location that holds no store is a StoreError
    (``store_location``)."""

    def __init__(self, path):
        self.path = store_location(path)
        self.records_dir = self.path / "records"
        self.fields_dir = self.path / "fields"
        if not self.records_dir.is_dir():
            self._create()
        self._provenance: dict | None = None
        self.version = _version("sphfdm")

    def _create(self) -> None:
        """The marker first, then records/: a directory with the marker is a store even if the
        creation is interrupted."""
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            if not (self.path / MARKER).exists():
                marker = {"sphfdm_store": 1, "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                          "sphfdm_version": _version("sphfdm")}
                atomic_write(self.path / MARKER, lambda fh: fh.write(json.dumps(marker, indent=1).encode()))
            self.records_dir.mkdir(exist_ok=True)
        except StoreError:
            raise
        except OSError as err:
            raise _refused(self.path, err) from None

    # keys -----------------------------------------------------------------------------------
    def key_for(self, problem_description: str, method: str, options: Mapping, n: int,
                code: str | None = None) -> str:
        """The key of a run made by this process (with the defects injected into it, if any);
        ``code``: its ``code_deps`` (``code_identity.run_code``), None for a key without code."""
        return make_key(problem_description, method, options, n, self.version, active_defects(), code)

    def _record_path(self, key: str) -> Path:
        if not isinstance(key, str) or not _KEY_RE.match(key):
            raise ValueError(f"not a store key: {key!r}")
        return self.records_dir / f"{key}.json"

    # records --------------------------------------------------------------------------------
    def put(self, record: Mapping) -> str:
        """Validate, add provenance and timestamp, write atomically; returns the key.

        Required: case, case_text (Problem.describe()), method, n, options, status; for status
        "ok" also dx, dt, steps, dofs, wall_s and the norms (values may be None). ``key`` is
        computed if absent (with the record's ``defects``) and must match if given. Missing
        standard columns become None.
        """
        rec = _plain(dict(record))
        missing = [k for k in IDENTITY[1:] + ("status",) if k not in rec]
        if rec.get("status") == "ok":
            missing += [k for k in RESOLUTION + NORM_KEYS if k not in rec]
        if missing:
            raise ValueError(f"record lacks required keys: {', '.join(missing)}")
        if rec["status"] not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {rec['status']!r}")
        if not isinstance(rec["options"], dict):
            raise ValueError("options must be a mapping")
        key = make_key(rec["case_text"], rec["method"], rec["options"], rec["n"], self.version, rec.get("defects"),
                       rec.get("code_deps"))
        if rec.get("key", key) != key:
            raise ValueError(f"record key {rec['key']} does not match its identifiers ({key})")
        bad = [k for k in NORM_KEYS if isinstance(rec.get(k), float) and not math.isfinite(rec[k])]
        if rec["status"] == "ok" and bad:
            rec["status"] = "non-finite"
            rec["reason"] = "; ".join(filter(None, [rec.get("reason"), "non-finite " + ", ".join(bad)]))
        for k in RESOLUTION + NORM_KEYS + ("reason",):
            rec.setdefault(k, None)
        if self._provenance is None:
            self._provenance = provenance()
        rec.update(self._provenance, key=key,
                   timestamp_utc=datetime.now(timezone.utc).isoformat(timespec="microseconds"))
        nonfinite: dict[str, str] = {}
        data = _encode(rec, "", nonfinite)
        if nonfinite:
            data["_nonfinite"] = nonfinite
        text = json.dumps(data, indent=1, allow_nan=False).encode()
        atomic_write(self._record_path(key), lambda fh: fh.write(text))
        return key

    def _load(self, path: Path) -> tuple[dict | None, StoreProblem | None]:
        """The record in ``path`` if it counts (validated whole: ``record_schema``), else why not."""
        try:
            rec = json.loads(read_text_file(path, "record", MAX_RECORD_BYTES))
            if not isinstance(rec, dict):
                raise ValueError("not a JSON object")
            rec = _decode(rec)
        except (OSError, ValueError, KeyError, IndexError, TypeError, AttributeError, RecursionError) as err:
            detail = " ".join(str(err).split())[:200] if isinstance(err, ValueError) else type(err).__name__
            return None, StoreProblem(str(path), "bad-json", detail)
        missing = [k for k in REQUIRED if k not in rec]
        if missing:
            return None, StoreProblem(str(path), "missing-keys", ", ".join(missing))
        wrong = record_problem(rec)
        if wrong:
            return None, StoreProblem(str(path), "bad-value", wrong)
        try:
            own = make_key(rec["case_text"], rec["method"], rec["options"], rec["n"],
                           rec["sphfdm_version"], rec.get("defects"), rec.get("code_deps"))
        except (TypeError, ValueError) as err:
            return None, StoreProblem(str(path), "bad-value", str(err))
        if not (rec["key"] == path.stem == own):
            return None, StoreProblem(str(path), "key-mismatch",
                                      f"file {path.stem}, record {rec['key']}, identifiers {own}")
        if rec.get("case_tags") is None:
            rec["case_tags"] = legacy_case_tags(rec["case_text"])
        return rec, None

    def get(self, key: str) -> dict | None:
        """The valid record for ``key``, or None (absent or corrupt)."""
        path = self._record_path(key)
        return self._load(path)[0] if path.exists() else None

    def walk(self) -> tuple[list[dict], list[StoreProblem]]:
        """(valid records, files that do not count) in one pass over ``records/``: every
        ``<key>.json`` is read; a temporary file older than ``_STALE_TEMP_S`` (a younger one may be
        a write in progress) and any other file are reported, and ignored."""
        good, bad = [], []
        now = time.time()
        try:
            paths = sorted(self.records_dir.iterdir())
        except OSError as err:
            raise _refused(self.records_dir, err) from None
        for path in paths:
            if path.suffix == ".json" and _KEY_RE.match(path.stem):
                rec, problem = self._load(path)
                (good.append(rec) if rec is not None else bad.append(problem))
            elif path.name.startswith(".") and path.name.endswith(".tmp"):
                try:
                    age = now - path.stat().st_mtime
                except OSError:
                    continue
                if age > _STALE_TEMP_S:
                    bad.append(StoreProblem(str(path), "stale-temp", f"{age:.0f} s old"))
            else:
                bad.append(StoreProblem(str(path), "stray", ""))
        return good, bad

    def scan(self) -> list[StoreProblem]:
        """Every file in ``records/`` that does not count (corrupt, partial, mismatched, stray)."""
        return self.walk()[1]

    def records(self) -> list[dict]:
        """All valid records, sorted by file name; warns once about files that do not count."""
        good, bad = self.walk()
        self.warn(bad)
        return good

    def warn(self, problems: list[StoreProblem]) -> None:
        """One warning line on stderr naming the files that do not count (the first three)."""
        if problems:
            print(f"sphfdm: warning: {len(problems)} file(s) in {_printable(str(self.records_dir))} ignored: "
                  + "; ".join(str(p) for p in problems[:3])
                  + (f"; and {len(problems) - 3} more" if len(problems) > 3 else ""), file=sys.stderr)

    # per-node fields ------------------------------------------------------------------------
    def save_field(self, key: str, nodes, values, exact=None, extra: Mapping | None = None) -> Path:
        """nodes (N, d), values (N,), optional exact (N,) and named extra arrays → .npz."""
        self._record_path(key)  # validates the key
        arrays = {"nodes": np.asarray(nodes, dtype=float), "values": np.asarray(values, dtype=float)}
        if exact is not None:
            arrays["exact"] = np.asarray(exact, dtype=float)
        for name, arr in (extra or {}).items():
            arrays[f"extra__{name}"] = np.asarray(arr)
        if any(a.dtype == object for a in arrays.values()):
            raise TypeError("field arrays must be numeric")
        self.fields_dir.mkdir(parents=True, exist_ok=True)
        path = self.fields_dir / f"{key}.npz"
        atomic_write(path, lambda fh: np.savez_compressed(fh, **arrays))
        return path

    def has_field(self, key: str) -> bool:
        """Whether a per-node field is stored for ``key`` (without reading it)."""
        self._record_path(key)
        return (self.fields_dir / f"{key}.npz").exists()

    def load_field(self, key: str) -> dict | None:
        """{"nodes", "values", "exact" (or None), "extra": {name: array}} or None if absent or
        unusable. An unusable file (not an npz, truncated, missing arrays, non-numeric arrays or
        wrong shapes: nodes (N, d) with d = 1 or 2, values (N,), exact (N,)) is treated as absent
        and reported once per call as a ``sphfdm: warning:`` line on stderr; it never raises."""
        self._record_path(key)
        path = self.fields_dir / f"{key}.npz"
        if not path.exists():
            return None
        try:
            if not zipfile.is_zipfile(path):
                raise ValueError("not a field file: not an .npz archive")
            with np.load(path, allow_pickle=False) as data:
                files = set(data.files)
                missing = [k for k in ("nodes", "values") if k not in files]
                if missing:
                    raise ValueError(f"missing array(s) {', '.join(missing)}")
                out = {"nodes": data["nodes"], "values": data["values"],
                       "exact": data["exact"] if "exact" in files else None,
                       "extra": {k[len("extra__"):]: data[k] for k in sorted(files) if k.startswith("extra__")}}
            problem = _field_shape_problem(out)
            if problem:
                raise ValueError(problem)
        except (OSError, EOFError, ValueError, KeyError, TypeError, zipfile.BadZipFile, zlib.error) as err:
            detail = " ".join(str(err).split())[:200] if isinstance(err, ValueError) else type(err).__name__
            print(f"sphfdm: warning: store: {_printable(str(path))} is unusable ({detail}): ignored", file=sys.stderr)
            return None
        return out


def _field_shape_problem(field: dict) -> str | None:
    """Why the arrays of a loaded field are unusable, or None."""
    nodes, values, exact = field["nodes"], field["values"], field["exact"]
    arrays = {"nodes": nodes, "values": values, **({"exact": exact} if exact is not None else {}),
              **{f"extra__{k}": v for k, v in field["extra"].items()}}
    for name, arr in arrays.items():
        if arr.dtype.kind not in "biuf":
            return f"{name}: not a numeric array (dtype {arr.dtype})"
    if nodes.ndim != 2 or nodes.shape[1] not in (1, 2, 3) or nodes.shape[0] == 0:
        return f"nodes: shape {nodes.shape}, expected (N, d) with d in 1, 2, 3 and N > 0"
    for name, arr in (("values", values), ("exact", exact)):
        if arr is not None and arr.shape != (nodes.shape[0],):
            return f"{name}: shape {arr.shape}, expected ({nodes.shape[0]},)"
    return None
