"""Convergence tables from stored records: one run family per (case, method, options)."""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

from ..core import registry
from .orders import AsymptoticFit, asymptotic_fit, pairwise_orders


@dataclass(frozen=True)
class Family:
    """The ok runs of one (case, method, options), sorted coarse to fine, with fitted orders."""

    case: str
    method: str
    options: dict[str, Any]
    resolved: dict[str, Any]
    n: np.ndarray
    dx: np.ndarray
    dt: np.ndarray
    linf: np.ndarray
    l2: np.ndarray
    band_linf: np.ndarray
    wall_s: np.ndarray
    fit: AsymptoticFit
    band_fit: AsymptoticFit
    records: tuple[dict, ...]

    @property
    def key(self) -> tuple[str, str, str]:
        return family_key(self.case, self.method, self.options)

    def option(self, name: str, fallback: Any = None) -> Any:
        """The value of option ``name`` in this family's runs: as resolved and stored, else as
        requested, else the method's declared default (``Method.defaults``); ``fallback`` when none
        gives a value (a method without that option, or one no longer installed)."""
        method = registry.methods().get(self.method)
        declared = method.defaults if method is not None else {}
        for value in (self.resolved.get(name), self.options.get(name), declared.get(name)):
            if value is not None:
                return value
        return fallback

    @property
    def steady(self) -> bool:
        """Whether the family's case is steady (its runs' ``case_tags.steady``): no dt, no steps."""
        return any((r.get("case_tags") or {}).get("steady") for r in self.records)

    @property
    def nonlinear(self) -> tuple[str, ...]:
        """What makes the family's case nonlinear (its runs' ``case_tags.nonlinear``: radiation
        walls, k(T), rho_c(T)); empty for a linear case."""
        return tuple((self.records[-1].get("case_tags") or {}).get("nonlinear") or ()) if self.records else ()

    @property
    def dim(self) -> int:
        """The case's dimension (1, 2 or 3) as its runs stored it (1 for records without tags)."""
        return int((self.records[-1].get("case_tags") or {}).get("dim") or 1)

    @property
    def label(self) -> str:
        opts = ", ".join(f"{k}={v}" for k, v in sorted(self.options.items()))
        return f"{self.method}" + (f" ({opts})" if opts else "")


def family_key(case: str, method: str, options: dict) -> tuple[str, str, str]:
    """The identity of a run family: (case, method, options as canonical JSON)."""
    return (case, method, json.dumps(options, sort_keys=True))


def _floats(records, key) -> np.ndarray:
    return np.array([np.nan if r.get(key) is None else float(r[key]) for r in records])


def families(records: Iterable[dict]) -> list[Family]:
    """Group ok records into families (failed runs are listed by ``failures``), one run per level:
    a store may hold a level twice (runs of another package version, or of two case definitions
    that share a name, have other keys), and a family holds the most recent of them, so that its
    levels have distinct dx."""
    groups: dict[tuple, dict[int, dict]] = {}
    for r in records:
        if r.get("status") != "ok":
            continue
        levels = groups.setdefault(family_key(r["case"], r["method"], r["options"]), {})
        if r["n"] not in levels or (r.get("timestamp_utc") or "") > (levels[r["n"]].get("timestamp_utc") or ""):
            levels[r["n"]] = r
    out = []
    for (case, method, opts), by_n in groups.items():
        rs = [by_n[n] for n in sorted(by_n)]
        n = np.array([r["n"] for r in rs])
        dx = _floats(rs, "dx")
        linf, band = _floats(rs, "linf"), _floats(rs, "band_linf")
        out.append(Family(case, method, json.loads(opts), dict(rs[-1].get("resolved_options") or rs[-1]["options"]),
                          n, dx, _floats(rs, "dt"), linf, _floats(rs, "l2"), band, _floats(rs, "wall_s"),
                          asymptotic_fit(dx, linf, labels=list(n)) if len(rs) >= 2 else _none_fit(),
                          asymptotic_fit(dx, band, labels=list(n)) if len(rs) >= 2 else _none_fit(),
                          tuple(rs)))
    return sorted(out, key=lambda f: f.key)


def _none_fit() -> AsymptoticFit:
    return AsymptoticFit(None, "insufficient", "fewer than two levels", (), (), (), False, None, np.array([]))


def failures(records: Iterable[dict]) -> list[dict]:
    return [r for r in records if r.get("status") != "ok"]


def _fit_text(fit: AsymptoticFit) -> str:
    if fit.fit is None:
        return "n/a"
    return f"{fit.fit} {fit.status}"


def _e(v: float) -> str:
    return "       n/a" if not np.isfinite(v) else f"{v:10.3e}"


def format_family(f: Family) -> str:
    p = pairwise_orders(f.dx, f.linf)
    pb = pairwise_orders(f.dx, f.band_linf)
    lines = [f"  {f.label}",
             f"    {'n':>5} {'dx':>10} {'dt':>10} {'linf':>10} {'p':>5} {'l2':>10} {'band_linf':>10} {'p':>5} {'wall_s':>8}"]
    for k in range(len(f.n)):
        o = f"{p[k - 1]:5.2f}" if k and np.isfinite(p[k - 1]) else "     "
        ob = f"{pb[k - 1]:5.2f}" if k and np.isfinite(pb[k - 1]) else "     "
        dt = f"{'steady':>10}" if f.steady else f"{f.dt[k]:10.3e}"
        lines.append(f"    {f.n[k]:>5} {f.dx[k]:10.3e} {dt} {_e(f.linf[k])} {o} {_e(f.l2[k])} "
                     f"{_e(f.band_linf[k])} {ob} {f.wall_s[k]:8.3f}")
    lines.append(f"    fitted linf order {_fit_text(f.fit)}; band {_fit_text(f.band_fit)}")
    if f.fit.reason:
        lines.append(f"    ({f.fit.reason})")
    return "\n".join(lines)


def format_study(records: list[dict]) -> str:
    """Per case: every family's table; then the failed runs with their reasons."""
    fams = families(records)
    out: list[str] = []
    case = None
    for f in fams:
        if f.case != case:
            case = f.case
            out.append(f"\n== {case} ==")
        out.append(format_family(f))
    bad = failures(records)
    if bad:
        out.append("\n== failed or non-finite runs ==")
        out += [f"  {r['case']} {r['method']} n={r['n']} {r['options']}: {r['status']}: {r.get('reason')}" for r in bad]
    return "\n".join(out).lstrip("\n")
