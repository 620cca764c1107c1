"""Results store: one record per run, the single source of truth for reports and gates.

Layout under ``DIR``::

    records/<key>.json    one run (identifiers, resolution, norms, status, provenance)
    fields/<key>.npz      optional per-node fields (nodes, values, exact, extras)

Why one JSON file per record: a run is written once and read many times; a separate file per
key makes every write an independent atomic ``os.replace`` (temp file in the same directory,
fsync, rename), so concurrent sweeps — local processes or Dask workers on a shared disk —
cannot corrupt each other or a shared table, a crash leaves at worst a stray temp file, and a
damaged record is detected and recomputed alone. JSON is human-readable, needs no extra
dependency and keeps nested options intact. The record keys are in docs/formats.md; one
run's record is built by ``records.run_record``.

Key: the first 24 hex digits of SHA-256 over the canonical JSON (sorted keys, no spaces) of
{case_text = Problem.describe(), method, options, n, version = sphfdm package version}.
Options are hashed as given: ``kappa=1`` and ``kappa=1.0`` are different keys.

Non-finite floats: the files are strict JSON; a nan/±inf anywhere in a record is written as
null and its JSON-pointer path listed under ``"_nonfinite"`` ({"/linf": "nan"}), restored on
read, so nan, inf and None all round-trip. A record with status "ok" but a non-finite norm is
stored with status "non-finite".
"""
from __future__ import annotations

import hashlib
import json
import math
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

from ..core.files import atomic_write
from .norms import NORM_KEYS

KEY_LENGTH = 24
STATUSES = ("ok", "failed", "non-finite")
IDENTITY = ("key", "case", "case_text", "method", "n", "options")
RESOLUTION = ("dx", "dt", "steps", "dofs", "wall_s")
REQUIRED = IDENTITY + ("status", "sphfdm_version", "timestamp_utc")
_KEY_RE = re.compile(r"^[0-9a-f]{%d}$" % KEY_LENGTH)
_STALE_TEMP_S = 600.0


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=Path(__file__).resolve().parent, timeout=10,
                             capture_output=True, text=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def provenance() -> dict[str, Any]:
    """Code, library and machine identification added to every record (timestamp excluded)."""
    commit = _git("rev-parse", "HEAD")
    dirty = _git("status", "--porcelain", "--untracked-files=no") if commit else None
    return {"sphfdm_version": _version("sphfdm"), "git_commit": commit,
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


def make_key(case_text: str, method: str, options: Mapping, n: int, version: str | None) -> str:
    text = canonical_json({"case_text": case_text, "method": method, "options": dict(options),
                           "n": int(n), "version": version})
    return hashlib.sha256(text.encode()).hexdigest()[:KEY_LENGTH]


def legacy_case_tags(case_text: str) -> dict:
    """The case tags of a record written before records carried ``case_tags`` (the only place
    that reads a ``Problem.describe()`` text): the dimension from ``extent=[..]``, the interface
    position from ``interface=Interface(x=..``; the other tags are unknown (None)."""
    extent = re.search(r"(?:^|;)extent=\[([^\]]*)\]", case_text)
    iface = re.search(r";interface=Interface\(x=([-+0-9.eE]+)", case_text)
    return {"dim": len(extent.group(1).split(",")) if extent else None, "conditions": None,
            "interface": iface is not None, "contact": None, "phase_change": ";phase_change=" in case_text,
            "exact": None, "interface_x": float(iface.group(1)) if iface else None}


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


_STRINGS = ("key", "case", "case_text", "method", "timestamp_utc")
_OPTIONAL_STRINGS = ("sphfdm_version", "reason", "defects")
_OPTIONAL_INTS = ("steps", "dofs")
_OPTIONAL_NUMBERS = ("dx", "dt", "wall_s", "front_error", "energy_error", "interface_linf") + NORM_KEYS


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _brief(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _wrong_types(rec: dict) -> str | None:
    """The first standard field of a decoded record with the wrong type, as "field: problem",
    or None. Such a record does not count (it is reported and recomputed), so that readers
    (tables, report, gate) can rely on the types."""
    for k in _STRINGS:
        if not isinstance(rec[k], str):
            return f"{k}: must be a string, got {_brief(rec[k])}"
    for k in _OPTIONAL_STRINGS:
        if rec.get(k) is not None and not isinstance(rec[k], str):
            return f"{k}: must be a string or null, got {_brief(rec[k])}"
    if type(rec["n"]) is not int or rec["n"] < 1:
        return f"n: must be a positive integer, got {_brief(rec['n'])}"
    if not isinstance(rec["options"], dict):
        return f"options: must be an object, got {_brief(rec['options'])}"
    if not isinstance(rec["status"], str) or rec["status"] not in STATUSES:
        return f"status: must be one of {', '.join(STATUSES)}, got {_brief(rec['status'])}"
    for k in _OPTIONAL_INTS:
        if rec.get(k) is not None and (type(rec[k]) is not int or rec[k] < 0):
            return f"{k}: must be a non-negative integer or null, got {_brief(rec[k])}"
    for k in _OPTIONAL_NUMBERS:
        if rec.get(k) is not None and not _is_number(rec[k]):
            return f"{k}: must be a number or null, got {_brief(rec[k])}"
    tags = rec.get("case_tags")
    if isinstance(tags, dict):
        if tags.get("dim") is not None and tags["dim"] not in (1, 2) or isinstance(tags.get("dim"), bool):
            return f"case_tags.dim: must be 1, 2 or null, got {_brief(tags.get('dim'))}"
        if tags.get("interface_x") is not None and not _is_number(tags["interface_x"]):
            return f"case_tags.interface_x: must be a number or null, got {_brief(tags['interface_x'])}"
    elif tags is not None:
        return f"case_tags: must be an object or null, got {_brief(tags)}"
    return None


@dataclass(frozen=True)
class StoreProblem:
    """A record file that does not count as stored (it will be recomputed)."""

    path: str
    kind: str      # "bad-json", "missing-keys", "key-mismatch", "bad-value", "stale-temp"
    detail: str


class ResultStore:
    """Records under ``path/records``, fields under ``path/fields`` (created on demand)."""

    def __init__(self, path):
        self.path = Path(path)
        self.records_dir = self.path / "records"
        self.fields_dir = self.path / "fields"
        self.records_dir.mkdir(parents=True, exist_ok=True)
        self._provenance: dict | None = None
        self.version = _version("sphfdm")

    # keys -----------------------------------------------------------------------------------
    def key_for(self, problem_description: str, method: str, options: Mapping, n: int) -> str:
        return make_key(problem_description, method, options, n, self.version)

    def _record_path(self, key: str) -> Path:
        if not isinstance(key, str) or not _KEY_RE.match(key):
            raise ValueError(f"not a store key: {key!r}")
        return self.records_dir / f"{key}.json"

    # records --------------------------------------------------------------------------------
    def put(self, record: Mapping) -> str:
        """Validate, add provenance and timestamp, write atomically; returns the key.

        Required: case, case_text (Problem.describe()), method, n, options, status; for status
        "ok" also dx, dt, steps, dofs, wall_s and the norms (values may be None). ``key`` is
        computed if absent and must match if given. Missing standard columns become None.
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
        key = self.key_for(rec["case_text"], rec["method"], rec["options"], rec["n"])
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
        try:
            rec = json.loads(path.read_text())
            if not isinstance(rec, dict):
                raise ValueError("not a JSON object")
            rec = _decode(rec)
        except (OSError, ValueError, KeyError, IndexError, TypeError, AttributeError) as err:
            return None, StoreProblem(str(path), "bad-json", f"{type(err).__name__}: {err}")
        missing = [k for k in REQUIRED if k not in rec]
        if missing:
            return None, StoreProblem(str(path), "missing-keys", ", ".join(missing))
        wrong = _wrong_types(rec)
        if wrong:
            return None, StoreProblem(str(path), "bad-value", wrong)
        try:
            own = make_key(rec["case_text"], rec["method"], rec["options"], rec["n"],
                           rec["sphfdm_version"])
        except (TypeError, ValueError) as err:
            return None, StoreProblem(str(path), "bad-value", str(err))
        if not (rec["key"] == path.stem == own):
            return None, StoreProblem(str(path), "key-mismatch",
                                      f"file {path.stem}, record {rec['key']}, identifiers {own}")
        if not isinstance(rec.get("case_tags"), dict):
            rec["case_tags"] = legacy_case_tags(str(rec["case_text"]))
        return rec, None

    def get(self, key: str) -> dict | None:
        """The valid record for ``key``, or None (absent or corrupt)."""
        path = self._record_path(key)
        return self._load(path)[0] if path.exists() else None

    def walk(self) -> tuple[list[dict], list[StoreProblem]]:
        """(valid records, files that do not count) in one pass over the store."""
        good, bad = [], []
        for path in sorted(self.records_dir.glob("*.json")):
            rec, problem = self._load(path)
            (good.append(rec) if rec is not None else bad.append(problem))
        now = time.time()
        for tmp in sorted(self.records_dir.glob(".*.tmp")):
            try:
                age = now - tmp.stat().st_mtime
            except FileNotFoundError:
                continue
            if age > _STALE_TEMP_S:
                bad.append(StoreProblem(str(tmp), "stale-temp", f"abandoned write, {age:.0f} s old"))
        return good, bad

    def scan(self) -> list[StoreProblem]:
        """Every record file that does not count (corrupt, partial, mismatched), never raising."""
        return self.walk()[1]

    def records(self) -> list[dict]:
        """All valid records, sorted by file name; warns once about files that do not count."""
        good, bad = self.walk()
        if bad:
            print(f"sphfdm: warning: {len(bad)} record file(s) in {self.records_dir} ignored: "
                  + "; ".join(f"{Path(p.path).name}: {p.kind}" for p in bad[:5]), file=sys.stderr)
        return good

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
            detail = f"{type(err).__name__}: {' '.join(str(err).split())[:200]}"
            print(f"sphfdm: warning: store: unusable field file {path} ignored ({detail})", file=sys.stderr)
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
    if nodes.ndim != 2 or nodes.shape[1] not in (1, 2) or nodes.shape[0] == 0:
        return f"nodes: shape {nodes.shape}, expected (N, 1) or (N, 2) with N > 0"
    for name, arr in (("values", values), ("exact", exact)):
        if arr is not None and arr.shape != (nodes.shape[0],):
            return f"{name}: shape {arr.shape}, expected ({nodes.shape[0]},)"
    return None
