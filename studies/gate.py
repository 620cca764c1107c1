"""Regression gate: expectations as data (``studies/gates.toml``) checked against a results store.

Each ``[[gate]]`` names a run family (case, method, requested options) and bounds:
  * ``min_order``        fitted L-inf order over the detected asymptotic range (point estimate of
                         the least-squares slope, ``studies.orders.asymptotic_fit``) >= bound
  * ``min_band_order``   the same for the boundary-band L-inf error
  * ``max_order``        an upper bound (documents a known defect-free stall, e.g. raw Morris)
  * ``max_error_ratio``  finest-level L-inf <= ratio x the committed baseline value
A gated family without ok runs in the store is a failure, not a pass. Baseline entries are matched
by family (case, method, options) and finest level, never by store key (the key holds the code
identity and changes with every edit of a run's code). The baseline
(``studies/gate_baseline.json``) is written only by ``--update-baseline``.

With a history (``--history``, ``history_checks``) each gated family is also compared with its last
recorded entry on the same machine (else on any machine, said so): its order must not drop and its
finest error not grow by the step rule (``history_check``), and its wall time, as a ratio to the
calibration kernel, not grow beyond the noise band of its history (``history_steps``). Timings are
checked only there.
"""
from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from ..core.files import atomic_write
from ..core.inputs import InputError, load_toml_file, read_text_file
from . import strict_json
from .history import Entry, by_family, machine
from .history_check import ERROR_RTOL, error_step, order_step
from .history_steps import time_band
from .store import ResultStore, provenance
from .tables import Family, families, family_key

HERE = Path(__file__).parent
DEFAULT_GATES = HERE / "gates.toml"
DEFAULT_BASELINE = HERE / "gate_baseline.json"
BOUNDS = ("min_order", "min_band_order", "max_order", "max_error_ratio")


class GateUsageError(ValueError):
    """Bad gate usage or a missing/mismatched store or file (exit status 2)."""


@dataclass(frozen=True)
class Gate:
    case: str
    method: str
    options: dict[str, Any]
    bounds: dict[str, float]
    targets: bool = False

    @property
    def name(self) -> str:
        opts = ",".join(f"{k}={v}" for k, v in sorted(self.options.items()))
        return f"{self.case}/{self.method}" + (f"[{opts}]" if opts else "")

    def identity(self) -> tuple:
        return family_key(self.case, self.method, self.options)


@dataclass(frozen=True)
class Check:
    gate: str
    check: str
    expected: str
    measured: float | None
    margin: float | None
    passed: bool
    detail: str = ""


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value).replace("\n", " ")
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _finite(value: Any) -> float | None:
    """``value`` as a finite float if it is a real number (not a bool), else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def _options(value: Any, fail) -> dict[str, Any]:
    """A table of options whose values are JSON data (they identify a run family)."""
    if not isinstance(value, dict):
        raise fail("options", f"must be a table of options, got {_short(value)}")
    try:
        json.dumps(value, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as err:
        raise fail("options", f"values must be strings, numbers, booleans, lists or tables ({err})")
    return dict(value)


def _read(read, path: Path, what: str):
    """``read(path, what)`` of ``core.inputs`` (the bounded reader), its error a GateUsageError."""
    try:
        return read(path, what)
    except InputError as err:
        raise GateUsageError(str(err)) from None


def _entry_label(word: str, i: int, entry: Any) -> str:
    """'gate 3 (robin-1d/sph-fdm)': how an error names the i-th entry of a gates or baseline file."""
    label = f"{word} {i + 1}"
    if isinstance(entry, dict) and isinstance(entry.get("case"), str) and isinstance(entry.get("method"), str):
        label += f" ({entry['case']}/{entry['method']})"
    return label


def load_gates(path: Path = DEFAULT_GATES) -> list[Gate]:
    """The ``[[gate]]`` entries of a gates TOML file; any bad entry is a GateUsageError naming the
    file, the entry (1-based, with its case/method when known) and the key."""
    path = Path(path)
    data = _read(load_toml_file, path, "gates file")
    unknown_top = sorted(set(data) - {"gate"})
    if unknown_top:
        raise GateUsageError(f"{path}: {unknown_top[0]}: unknown key (a gates file holds [[gate]] entries)")
    entries = data.get("gate", [])
    if not isinstance(entries, list):
        raise GateUsageError(f"{path}: gate: must be an array of tables [[gate]], got {_short(entries)}")
    allowed = {"case", "method", "options", "targets", *BOUNDS}
    gates = []
    for i, entry in enumerate(entries):
        label = _entry_label("gate", i, entry)

        def fail(key: str, problem: str, label=label) -> GateUsageError:
            return GateUsageError(f"{path}: {label}: {key}: {problem}")

        if not isinstance(entry, dict):
            raise GateUsageError(f"{path}: {label}: must be a table [[gate]], got {_short(entry)}")
        unknown = sorted(set(entry) - allowed)
        if unknown:
            raise fail(unknown[0], f"unknown key (allowed: {', '.join(sorted(allowed))})")
        for key in ("case", "method"):
            if key not in entry:
                raise fail(key, "missing (every gate needs case and method)")
            if not isinstance(entry[key], str) or not entry[key]:
                raise fail(key, f"must be a non-empty string, got {_short(entry[key])}")
        bounds = {}
        for key in BOUNDS:
            if key in entry:
                bound = _finite(entry[key])
                if bound is None:
                    raise fail(key, f"must be a finite number, got {_short(entry[key])}")
                if key == "max_error_ratio" and bound <= 0:
                    raise fail(key, f"must be > 0, got {_short(entry[key])}")
                bounds[key] = bound
        targets = entry.get("targets", False)
        if not isinstance(targets, bool):
            raise fail("targets", f"must be true or false, got {_short(targets)}")
        if not bounds and not targets:
            raise fail("bounds", f"no bound given (one or more of {', '.join(BOUNDS)}, or targets = true)")
        gates.append(Gate(entry["case"], entry["method"], _options(entry.get("options", {}), fail), bounds, targets))
    if not gates:
        raise GateUsageError(f"{path}: no [[gate]] entries")
    return gates


def _store_families(store_dir: Path, allow_defects: bool = False) -> dict[tuple, Family]:
    if not (Path(store_dir) / "records").is_dir():
        raise GateUsageError(f"no results store at {store_dir}")
    records = ResultStore(store_dir).records()
    if not records:
        raise GateUsageError(f"the results store at {store_dir} is empty")
    poisoned = sorted({r["defects"] for r in records if r.get("defects")})
    if poisoned and not allow_defects:
        raise GateUsageError(f"the store holds runs made with injected defects ({', '.join(poisoned)})")
    return {f.key: f for f in families(records)}


def _bound_check(gate: Gate, name: str, measured: float, bound: float, lower: bool, detail: str) -> Check:
    ok = math.isfinite(measured) and (measured >= bound if lower else measured <= bound)
    margin = (measured - bound if lower else bound - measured) if math.isfinite(measured) else None
    return Check(gate.name, name, f"{'>=' if lower else '<='} {bound:g}", measured, margin, ok, detail)


def check_gates(gates: list[Gate], store_dir: Path, baseline: dict | None,
                allow_defects: bool = False) -> list[Check]:
    """Every bound of every gate against the store (and the baseline for error ratios)."""
    fams = _store_families(store_dir, allow_defects)
    base = {family_key(e["case"], e["method"], e["options"]): e
            for e in (baseline or {}).get("entries", [])}
    checks: list[Check] = []
    for gate in gates:
        fam = fams.get(gate.identity())
        if fam is None:
            checks.append(Check(gate.name, "present", "ok runs in the store", None, None, False,
                                "missing run family (a missing run is a failure)"))
            continue
        reason = fam.fit.reason
        if gate.targets:
            checks += _target_checks(gate, fam)
        if "min_order" in gate.bounds:
            checks.append(_bound_check(gate, "linf order", fam.fit.order, gate.bounds["min_order"], True, reason))
        if "max_order" in gate.bounds:
            checks.append(_bound_check(gate, "linf order", fam.fit.order, gate.bounds["max_order"], False, reason))
        if "min_band_order" in gate.bounds:
            checks.append(_bound_check(gate, "band order", fam.band_fit.order, gate.bounds["min_band_order"], True,
                                       fam.band_fit.reason))
        if "max_error_ratio" in gate.bounds:
            entry = base.get(gate.identity())
            if entry is None:
                checks.append(Check(gate.name, "error ratio", "baseline entry", None, None, False,
                                    "no baseline entry: run 'sphfdm gate --update-baseline'"))
            else:
                finest = int(np.argmax(fam.n))
                base_linf = _finite(entry.get("linf"))
                if base_linf is None or base_linf <= 0:
                    checks.append(Check(gate.name, "error ratio", "baseline linf > 0", None, None, False,
                                        f"unusable baseline linf {entry.get('linf')!r} (must be a finite number > 0)"))
                elif int(fam.n[finest]) != entry.get("n"):
                    checks.append(Check(gate.name, "error ratio", f"finest n = {entry.get('n')}", float(fam.n[finest]),
                                        None, False, "finest level differs from the baseline's"))
                else:
                    ratio = float(fam.linf[finest]) / base_linf
                    checks.append(_bound_check(gate, "error ratio", ratio, gate.bounds["max_error_ratio"], False,
                                               f"linf {fam.linf[finest]:.4e} vs baseline {entry['linf']:.4e} at n={entry['n']}"))
    return sorted(checks, key=lambda c: c.passed)


def _last_entry(entries: list[Entry], node: str, current: set) -> tuple[Entry | None, bool]:
    """(the last entry not of the store's own commit, on machine ``node`` if any is, whether it is)."""
    earlier = [e for e in entries if e["commit"] not in current and e["label"] not in current]
    same = [e for e in earlier if e["machine"].get("node") == node]
    if same:
        return same[-1], True
    return (earlier[-1] if earlier else None), False


def history_checks(gates: list[Gate], store_dir: Path, entries: list[Entry], baseline: dict | None,
                   calibration: dict, rtol: float = ERROR_RTOL) -> list[Check]:
    """Each gated family against its last entry in the history (module doc); ``calibration``: the
    kernel time of the store's study (or measured now), for the wall-time ratio."""
    fams = _store_families(store_dir)
    node = machine()["node"]
    checks: list[Check] = []
    base_node = ((baseline or {}).get("provenance") or {}).get("machine_node")
    if base_node is not None and base_node != node:
        checks.append(Check("machine", "machine", f"baseline's {base_node}", None, None, True,
                            f"this machine {node} differs from the baseline's {base_node}: timings use the "
                            "ratio to the calibration kernel"))
    history = by_family(entries)
    for gate in gates:
        fam = fams.get(gate.identity())
        if fam is None:
            continue
        current = {r.get("git_commit") for r in fam.records} - {None}
        last, same = _last_entry(history.get(gate.identity(), []), node, current)
        if last is None:
            checks.append(Check(gate.name, "history", "an earlier entry", None, None, True,
                                "no earlier entry of this family in the history"))
            continue
        where = f"vs {last.name[:12]}" + ("" if same else f" on machine {last['machine'].get('node')} (none on {node})")
        fit = fam.fit.fit
        order, half = float(fam.fit.order), (None if fit is None else float(fit.half_width))
        dropped = order_step(last["order"], last["order_half"], order, half) and not (
            math.isfinite(order) and last["order"] is not None and order > last["order"])
        checks.append(Check(gate.name, "hist order", f"~ {last['order'] if last['order'] is None else round(last['order'], 3)}",
                            order, None if last["order"] is None else order - last["order"], not dropped, where))
        finest = int(np.argmax(fam.n))
        linf = float(fam.linf[finest])
        if int(fam.n[finest]) == last["finest_n"]:
            grew = error_step(last["finest_linf"], linf, rtol) and not (
                last["finest_linf"] is not None and linf < last["finest_linf"])
            checks.append(Check(gate.name, "hist error", f"<= {1 + rtol:g} x last", linf,
                                None, not grew, f"{where}: last {last['finest_linf']!r} at n={last['finest_n']}"))
        ratio = float(np.nansum(fam.wall_s)) / calibration["seconds"]
        if last["wall_ratio"]:
            band = time_band([math.log(e["wall_ratio"]) for e in history[gate.identity()] if e["wall_ratio"]])
            limit = last["wall_ratio"] * math.exp(band)
            checks.append(Check(gate.name, "hist time", f"ratio <= {limit:.4g}", ratio, limit - ratio, ratio <= limit,
                                f"{where}: wall/calibration {last['wall_ratio']:.4g}, noise band x{math.exp(band):.3g}"))
    return sorted(checks, key=lambda c: c.passed)


def _target_checks(gate: Gate, fam: Family) -> list[Check]:
    """Each published target of the case within its tolerance at the family's finest level."""
    finest = fam.records[int(np.argmax(fam.n))]
    stored = finest.get("targets")
    if not isinstance(stored, list) or not stored:
        return [Check(gate.name, "target", "published targets stored", None, None, False,
                      f"the run at n={finest['n']} has no targets (the case defines none)")]
    checks = []
    for t in stored:
        allowed = t["tol"] if t.get("tol") is not None else t["rel_tol"] * abs(t["T_target"])
        where = f"x={t['x']:g}" + (f",y={t['y']:g}" if "y" in t else "") + f",t={t['t']:g}"
        checks.append(Check(gate.name, f"target {where}", f"T = {t['T_target']:g} ± {allowed:g}", float(t["T"]),
                            allowed - abs(float(t["error"])), bool(t["within"]),
                            f"n={finest['n']}: T = {t['T']:.6g}, error {t['error']:+.3g}; {t.get('source', '')}"))
    return checks


def make_baseline(gates: list[Gate], store_dir: Path) -> dict:
    """Finest-level errors of every gated family, with the provenance of the store's runs.

    Only what ``load_baseline`` accepts is written: the entry's linf divides the error ratio, so a
    family whose finest linf is 0 or not finite (``exact`` has no error) gets no entry, and a
    GateUsageError if its gate has ``max_error_ratio`` (a ratio to 0 checks nothing); a non-finite
    band_linf is written as null."""
    fams = _store_families(store_dir)
    entries = []
    for gate in gates:
        fam = fams.get(gate.identity())
        if fam is None:
            raise GateUsageError(f"cannot write a baseline: {gate.name} has no ok runs in {store_dir}")
        finest = int(np.argmax(fam.n))
        linf = _finite(float(fam.linf[finest]))
        if linf is None or linf <= 0:
            if "max_error_ratio" in gate.bounds:
                raise GateUsageError(f"cannot write a baseline: {gate.name} has linf {float(fam.linf[finest])!r} at "
                                     f"n={int(fam.n[finest])}, and max_error_ratio needs a finite linf > 0 to divide "
                                     "by: remove max_error_ratio from this gate")
            continue
        entries.append({"case": gate.case, "method": gate.method, "options": gate.options, "n": int(fam.n[finest]),
                        "linf": linf, "band_linf": _finite(float(fam.band_linf[finest])),
                        "key": fam.records[finest]["key"]})
    return {"created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "provenance": provenance(), "entries": entries}


def load_baseline(path: Path, required: bool = True) -> dict | None:
    """The baseline JSON at ``path``, validated: an object with ``entries``, a list of objects with
    case and method (non-empty strings), options (an object), n (an integer >= 2) and linf (a
    finite number > 0, the divisor of the error ratio); band_linf, if present, a finite number or
    null. A missing file is a GateUsageError if ``required`` (an explicitly given baseline), else
    None (no baseline: every max_error_ratio check then fails with "no baseline entry")."""
    path = Path(path)
    if not path.exists() and not required:
        return None
    text = _read(read_text_file, path, "baseline file")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise GateUsageError(f"{path}: invalid baseline JSON: {err}") from None
    except RecursionError:
        raise GateUsageError(f"{path}: invalid baseline JSON: nested too deeply") from None
    if not isinstance(data, dict):
        raise GateUsageError(f"{path}: a baseline must be a JSON object with \"entries\", got a "
                             f"{type(data).__name__}")
    entries = data.get("entries")
    if not isinstance(entries, list):
        raise GateUsageError(f"{path}: entries: " + ("missing" if entries is None else
                                                     f"must be a list, got {_short(entries)}"))
    for i, entry in enumerate(entries):
        label = _entry_label("entry", i, entry)

        def fail(key: str, problem: str, label=label) -> GateUsageError:
            return GateUsageError(f"{path}: {label}: {key}: {problem}")

        if not isinstance(entry, dict):
            raise GateUsageError(f"{path}: {label}: must be a JSON object, got {_short(entry)}")
        for key in ("case", "method"):
            if not isinstance(entry.get(key), str) or not entry[key]:
                raise fail(key, "missing" if key not in entry else f"must be a non-empty string, "
                                                                    f"got {_short(entry[key])}")
        if "options" not in entry:
            raise fail("options", "missing")
        _options(entry["options"], fail)
        n = entry.get("n")
        if type(n) is not int or n < 2:
            raise fail("n", "missing" if "n" not in entry else f"must be an integer >= 2, got {_short(n)}")
        linf = _finite(entry.get("linf"))
        if linf is None or linf <= 0:
            raise fail("linf", "missing" if "linf" not in entry else
                       f"must be a finite number > 0 (it divides the error ratio), got {_short(entry['linf'])}")
        if entry.get("band_linf") is not None and _finite(entry["band_linf"]) is None:
            raise fail("band_linf", f"must be a finite number or null, got {_short(entry['band_linf'])}")
    return data


def format_checks(checks: list[Check]) -> str:
    head = f"{'result':<6} {'gate':<44} {'check':<12} {'expected':<18} {'measured':>10} {'margin':>9}"
    lines = [head, "-" * len(head)]
    for c in checks:
        measured = "missing" if c.measured is None else f"{c.measured:10.4g}"
        margin = "" if c.margin is None else f"{c.margin:+9.3g}"
        lines.append(f"{'PASS' if c.passed else 'FAIL':<6} {c.gate:<44} {c.check:<12} {c.expected:<18} "
                     f"{measured:>10} {margin:>9}" + (f"  {c.detail}" if not c.passed and c.detail else ""))
    failed = sum(not c.passed for c in checks)
    lines.append(f"{len(checks) - failed} passed, {failed} failed")
    return "\n".join(lines)


def _write_text(path: Path, text: str) -> None:
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))


def write_baseline(path: Path, baseline: dict) -> None:
    """The baseline as JSON, atomically: the old file stays whole if the write fails."""
    _write_text(path, strict_json.dumps(baseline, indent=1) + "\n")


def write_json(path: Path, checks: list[Check]) -> None:
    data = [c.__dict__ for c in checks]
    _write_text(path, strict_json.dumps({"passed": all(c.passed for c in checks), "checks": data}, indent=1))


def write_junit(path: Path, checks: list[Check]) -> None:
    suite = ET.Element("testsuite", name="sphfdm-gate", tests=str(len(checks)),
                       failures=str(sum(not c.passed for c in checks)))
    for c in checks:
        case = ET.SubElement(suite, "testcase", classname=c.gate, name=c.check)
        if not c.passed:
            failure = ET.SubElement(case, "failure", message=f"expected {c.expected}, measured {c.measured}")
            failure.text = c.detail
    atomic_write(path, lambda fh: ET.ElementTree(suite).write(fh, encoding="utf-8", xml_declaration=True))


def self_test(gates: list[Gate], baseline: dict | None, study, work_dir: Path, progress=None) -> list[tuple[str, int]]:
    """Run ``study`` clean and with each known defect injected (in fresh stores under
    ``work_dir``); returns (defect or "none", number of failed checks). The gate works when the
    clean run has 0 failures and every defect at least one."""
    import os

    from ..core import defects
    from .sweep import run_study

    results = []
    saved = os.environ.get(defects.ENV)
    try:
        for defect in ("",) + defects.KNOWN:
            os.environ[defects.ENV] = defect
            store_dir = Path(work_dir) / (defect or "clean")
            run_study(study, ResultStore(store_dir), progress=progress)
            checks = check_gates(gates, store_dir, baseline, allow_defects=True)
            results.append((defect or "none", sum(not c.passed for c in checks)))
    finally:
        if saved is None:
            os.environ.pop(defects.ENV, None)
        else:
            os.environ[defects.ENV] = saved
    return results
