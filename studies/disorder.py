"""The particle-disorder study: orders and errors against jitter, per Laplacian and kappa, and
the verdict of the more-robust rule (claim C6: the paper's sentence that Eq. 5 is less sensitive
to disorder than the kernel's second derivative, Eq. 4).

A *point* is one (case, method, kappa, Laplacian, jitter) over its seeds: the fitted L∞ orders of
the seed families (each over its asymptotic range) and their finest-level L∞ errors. Seeds are
independent draws of the particle positions, so the spread over them is the uncertainty of the
point; it is reported as min … max.

The rule, over every point with jitter > 0 that has both an eq5 and an eq4 family (same case,
kappa, jitter and finest level): Eq. 5 is *more robust* at the point when its worst finest-level
error over the seeds is below Eq. 4's best (the seed ranges do not overlap), *less robust* when
Eq. 4's worst is below Eq. 5's best, and *undecided* when the ranges overlap. The claim **holds**
if Eq. 5 is more robust at every such point; **fails** if it is less robust at one; otherwise it is
**inconclusive** (the rule and the counts are printed with the verdict).
"""
from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from ..core.band import DEFAULT_KAPPA
from .tables import Family


def is_lattice_eq5(f: Family) -> bool:
    """A family on the lattice with the Morris (Eq. 5) interior: what the claims judged family by
    family are about (a method without a jitter or a Laplacian option counts as one)."""
    return float(f.option("jitter", 0.0)) == 0.0 and f.option("laplacian", "eq5") == "eq5"


@dataclass(frozen=True)
class DisorderPoint:
    case: str
    method: str
    kappa: float
    laplacian: str
    jitter: float
    families: tuple[Family, ...]

    @property
    def orders(self) -> np.ndarray:
        return np.array([f.fit.order if f.fit.fit is not None else math.nan for f in self.families])

    @property
    def finest_errors(self) -> np.ndarray:
        return np.array([float(f.linf[-1]) for f in self.families])

    @property
    def finest_n(self) -> int:
        return int(min(f.n[-1] for f in self.families))

    def spread(self, values: np.ndarray) -> str:
        ok = values[np.isfinite(values)]
        if not ok.size:
            return "n/a"
        return f"{np.median(ok):.3g} [{ok.min():.3g} … {ok.max():.3g}]"


def disorder_points(fams: list[Family]) -> list[DisorderPoint]:
    """The points of every family that sets a jitter or a Laplacian (seeds grouped)."""
    groups: dict[tuple, list[Family]] = defaultdict(list)
    for f in fams:
        if "jitter" not in f.options and "laplacian" not in f.options:
            continue
        key = (f.case, f.method, float(f.option("kappa", DEFAULT_KAPPA)), str(f.option("laplacian", "eq5")),
               float(f.option("jitter", 0.0)))
        groups[key].append(f)
    return [DisorderPoint(*key, tuple(sorted(v, key=lambda f: int(f.option("seed", 0)))))
            for key, v in sorted(groups.items())]


@dataclass(frozen=True)
class Comparison:
    eq5: DisorderPoint
    eq4: DisorderPoint

    @property
    def outcome(self) -> str:
        a, b = self.eq5.finest_errors, self.eq4.finest_errors
        if np.max(a) < np.min(b):
            return "eq5 more robust"
        if np.max(b) < np.min(a):
            return "eq5 less robust"
        return "undecided"

    def text(self) -> str:
        p = self.eq5
        return (f"{p.case} κ={p.kappa:g} jitter={p.jitter:g} (n={p.finest_n}): eq5 error "
                f"{p.spread(p.finest_errors)}, eq4 {self.eq4.spread(self.eq4.finest_errors)} → {self.outcome}")


def comparisons(points: list[DisorderPoint]) -> list[Comparison]:
    by_key = {(p.case, p.method, p.kappa, p.jitter, p.laplacian): p for p in points}
    out = []
    for p in points:
        if p.laplacian == "eq5" and p.jitter > 0:
            other = by_key.get((p.case, p.method, p.kappa, p.jitter, "eq4"))
            if other is not None and other.finest_n == p.finest_n:
                out.append(Comparison(p, other))
    return out


def more_robust_verdict(points: list[DisorderPoint]) -> tuple[str, str, list[Comparison]]:
    """(verdict, reason, the comparisons) by the rule of the module doc."""
    comps = comparisons(points)
    if not comps:
        return "inconclusive", "not run: no eq5 and eq4 families at the same jitter > 0 in this study", comps
    outcomes = [c.outcome for c in comps]
    counts = {o: outcomes.count(o) for o in ("eq5 more robust", "undecided", "eq5 less robust")}
    summary = ", ".join(f"{k}: {v}" for k, v in counts.items())
    if counts["eq5 less robust"]:
        worst = next(c for c in comps if c.outcome == "eq5 less robust")
        return "fails", f"Eq. 4 has the smaller error at {counts['eq5 less robust']} point(s) ({summary}); e.g. {worst.text()}", comps
    if counts["undecided"]:
        return "inconclusive", f"the seed ranges overlap at {counts['undecided']} of {len(comps)} points ({summary})", comps
    return "holds", f"Eq. 5 has the smaller error at all {len(comps)} disordered points, beyond the seed spread", comps
