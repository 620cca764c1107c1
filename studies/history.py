"""The history of run families across commits: one JSON Lines file per commit in a directory.

``H/<name>.jsonl``, ``name`` = the commit (``git rev-parse HEAD``) or a ``--label``; one line per
run family of the store, a JSON object with ``sphfdm_history`` = ``FORMAT`` and ``FIELDS``.
Recording a commit writes its whole file atomically (``core.files.atomic_write``: a temporary
file, then a rename): recording the same commit twice replaces its entry, and an interrupted
write leaves the old file whole. A CI cache or artifact keeps the directory as it is.

Reading is strict: every file of ``H`` but the temporary files of a write in progress (``.*.tmp``)
must be a history file, each line a JSON object of this format whose fields have their types;
anything else is a ``HistoryError`` naming the file and line (one line, exit 2).
"""
from __future__ import annotations

import json
import math
import platform
import re
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from ..core.files import atomic_write
from ..core.inputs import InputError, read_text_file
from .calibration import calibrate
from .code_identity import family_code
from .store import git_output
from .tables import Family, families

FORMAT = 1
SUFFIX = ".jsonl"
MAX_FILE_BYTES = 16 * 1024 * 1024
_NAME_RE = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,99}", re.ASCII)

FIELDS: dict[str, tuple[type, ...]] = {
    "commit": (str, type(None)), "label": (str,), "dirty": (bool, type(None)), "commit_time": (str, type(None)),
    "timestamp_utc": (str,), "case": (str,), "method": (str,), "options": (dict,), "dim": (int,),
    "levels": (list,), "order": (float, int, type(None)), "order_ci": (list, type(None)),
    "order_half": (float, int, type(None)), "band_order": (float, int, type(None)), "finest_n": (int,),
    "finest_linf": (float, int, type(None)), "finest_band_linf": (float, int, type(None)),
    "wall_s": (float, int), "calibration": (dict,), "wall_ratio": (float, int, type(None)),
    "claims": (dict,), "machine": (dict,), "code_id": (str,), "code_deps": (str,),
}
"""Every field of a history line and its JSON types. ``order``, ``order_ci`` [low, high] and
``order_half`` (CI half-width): the fitted L-inf order over the asymptotic range; ``finest_*``: the
errors at the finest level ``finest_n`` (K); ``wall_s``: the family's total wall time (s);
``calibration``: {kernel, seconds} (``studies.calibration``); ``wall_ratio`` = wall_s / seconds;
``claims``: {claim id: {verdict, family}} for the claims this family is evidence of; ``machine``:
{node, arch, processor, python}; ``code_id``, ``code_deps``: as in the records ("mixed" or
"unknown" when its records differ or carry none)."""


class HistoryError(ValueError):
    """A history directory or file that cannot be used (one line, exit status 2)."""


@dataclass(frozen=True)
class Entry:
    """One line of a history: one family at one commit."""

    data: dict

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    @property
    def family(self) -> tuple[str, str, str]:
        return (self.data["case"], self.data["method"], json.dumps(self.data["options"], sort_keys=True))

    @property
    def name(self) -> str:
        """The commit or label it was recorded under."""
        return self.data["label"]

    @property
    def when(self) -> tuple[str, str]:
        """Sort key: the commit's time (else the recording time), then the recording time."""
        return (self.data.get("commit_time") or self.data["timestamp_utc"], self.data["timestamp_utc"])


def machine() -> dict:
    return {"node": platform.node(), "arch": platform.machine(), "processor": platform.processor() or None,
            "python": platform.python_version()}


def _number(value) -> float | None:
    return float(value) if value is not None and math.isfinite(float(value)) else None


def _claims_by_family(fams: list[Family]) -> dict[tuple, dict]:
    from .claims_json import claim_objects
    from .claims import CLAIMS, evaluate_claims

    out: dict[tuple, dict] = {}
    for claim in claim_objects(evaluate_claims(fams, CLAIMS)):
        for e in claim["evidence"]:
            key = (e["case"], e["method"], json.dumps(e["options"], sort_keys=True))
            out.setdefault(key, {})[claim["claim"]] = {"verdict": claim["verdict"], "family": e["verdict"]}
    return out


def summaries(records: list[dict], label: str, calibration: dict) -> list[dict]:
    """One history line per run family of ``records`` (module doc), recorded under ``label``."""
    fams = families(records)
    claims = _claims_by_family(fams)
    commit = git_output("rev-parse", "HEAD")
    dirty = git_output("status", "--porcelain", "--untracked-files=no") if commit else None
    commit_time = git_output("show", "-s", "--format=%cI", "HEAD") if commit else None
    now = datetime.now(timezone.utc).isoformat(timespec="seconds")
    out = []
    for fam in fams:
        finest = int(np.argmax(fam.n))
        fit = fam.fit.fit
        code = family_code(list(fam.records))
        wall = float(np.nansum(fam.wall_s))
        out.append({"sphfdm_history": FORMAT, "commit": commit, "label": label,
                    "dirty": None if dirty is None else bool(dirty), "commit_time": commit_time,
                    "timestamp_utc": now, "case": fam.case, "method": fam.method, "options": fam.options,
                    "dim": fam.dim, "levels": [int(n) for n in fam.n],
                    "order": _number(fam.fit.order),
                    "order_ci": None if fit is None or not math.isfinite(fit.half_width)
                    else [float(fit.ci_low), float(fit.ci_high)],
                    "order_half": None if fit is None else _number(fit.half_width),
                    "band_order": _number(fam.band_fit.order), "finest_n": int(fam.n[finest]),
                    "finest_linf": _number(fam.linf[finest]), "finest_band_linf": _number(fam.band_linf[finest]),
                    "wall_s": wall, "calibration": calibration,
                    "wall_ratio": wall / calibration["seconds"] if calibration["seconds"] > 0 else None,
                    "claims": claims.get(fam.key, {}), "machine": machine(),
                    "code_id": code["code_id"], "code_deps": code["code_deps"]})
    return out


def history_name(label: str | None) -> str:
    """The name a recording is filed under: ``label``, else the commit; a HistoryError if neither."""
    name = label if label is not None else git_output("rev-parse", "HEAD")
    if name is None:
        raise HistoryError("history record: not in a git checkout: give --label NAME")
    if not _NAME_RE.fullmatch(name):
        raise HistoryError(f"--label {name!r}: must be a plain name of letters, digits, '.', '_' and '-' "
                           "(not starting with '.', at most 100 characters)")
    return name


def history_dir(path: Path, create: bool) -> Path:
    """``path`` as a history directory (created if ``create`` and absent), else a HistoryError."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise HistoryError(f"history {path}: not a directory")
    if not path.exists():
        if not create:
            raise HistoryError(f"history {path}: no such directory")
        try:
            path.mkdir(parents=True)
        except OSError as err:
            raise HistoryError(f"history {path}: cannot create: {err.strerror or err}") from None
    return path


def write_entries(path: Path, name: str, lines: list[dict]) -> Path:
    """The file of ``name`` in history ``path``, written whole and atomically (module doc)."""
    target = history_dir(path, create=True) / f"{name}{SUFFIX}"
    text = "".join(json.dumps(line, sort_keys=True, allow_nan=False) + "\n" for line in lines)
    atomic_write(target, lambda fh: fh.write(text.encode()))
    return target


def record(records: list[dict], path: Path, label: str | None, calibration: dict | None = None) -> Path:
    """Append (or replace) the current commit's summaries in history ``path``; ``calibration``:
    the kernel time measured with the study (its manifest), else measured now."""
    name = history_name(label)
    if not records:
        raise HistoryError("history record: the store has no valid records")
    return write_entries(path, name, summaries(records, name, calibration or calibrate()))


def _check_line(data: Any, where: str) -> dict:
    if not isinstance(data, dict):
        raise HistoryError(f"{where}: not a history line (a JSON object)")
    if data.get("sphfdm_history") != FORMAT:
        raise HistoryError(f"{where}: not a sphfdm history line (no \"sphfdm_history\": {FORMAT})")
    for key, types in FIELDS.items():
        if key not in data:
            raise HistoryError(f"{where}: {key}: missing")
        value = data[key]
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            raise HistoryError(f"{where}: {key}: must be {' or '.join(t.__name__ for t in types)}, "
                               f"got {type(value).__name__}")
    if not isinstance(data["calibration"].get("seconds"), (int, float)):
        raise HistoryError(f"{where}: calibration: seconds missing")
    return data


def read_history(path: Path) -> list[Entry]:
    """Every entry of history ``path``, oldest first (``Entry.when``); module doc for what fails."""
    folder = history_dir(path, create=False)
    entries: list[Entry] = []
    for file in sorted(folder.iterdir()):
        if file.name.startswith(".") and file.name.endswith(".tmp"):
            continue
        if file.suffix != SUFFIX or not file.is_file():
            raise HistoryError(f"{file}: not a history file (a history holds <commit or label>{SUFFIX} files only)")
        try:
            text = read_text_file(file, "history file", MAX_FILE_BYTES)
        except InputError as err:
            raise HistoryError(str(err)) from None
        for i, line in enumerate(text.splitlines(), 1):
            if not line.strip():
                continue
            try:
                data = json.loads(line)
            except (ValueError, RecursionError) as err:
                raise HistoryError(f"{file}: line {i}: not JSON ({type(err).__name__})") from None
            entries.append(Entry(_check_line(data, f"{file}: line {i}")))
    return sorted(entries, key=lambda e: e.when)


def by_family(entries: list[Entry], case: str | None = None, method: str | None = None) -> dict[tuple, list[Entry]]:
    """The entries of each family (oldest first), those of ``case`` / ``method`` only if given."""
    out: dict[tuple, list[Entry]] = {}
    for e in entries:
        if (case is None or e["case"] == case) and (method is None or e["method"] == method):
            out.setdefault(e.family, []).append(e)
    return out
