"""A reference-free second opinion for cases without an exact solution: Celik's GCI.

Each run records T at a monitor point (``monitor``: x = L_x/4, y = L_y/2 — a lattice node at
every level whose n - 1 is a multiple of 4 — read by ``studies.probes``). From a family's three
finest levels, ``studies.gci`` gives the apparent order p, the extrapolated value and GCI_fine
(Celik et al. 2008, Fs = 1.25). The report shows p next to the order fitted against the FEM P2
reference: the two *agree* when p lies inside that fit's 95 % confidence interval (or within
``TOLERANCE`` of it when the CI is undefined), and the report says when they disagree.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .gci import GCIError, GCIResult, gci
from .tables import Family

TOLERANCE = 0.2


def monitor_point(problem) -> tuple[float, ...]:
    """Where a run's monitor value is read: (Lx/4[, Ly/2[, Lz/2]]) on the box; on another domain
    the point of a 17 x 17 grid over its bounds farthest inside (the centre of a disk, mid-radius
    on an annulus), so that it is never on or beyond a wall."""
    extent = problem.extent
    if problem.domain.fits_lattice:
        return (extent[0] / 4,) + tuple(L / 2 for L in extent[1:])
    xmin, ymin, xmax, ymax = problem.domain.bounds
    gx, gy = np.meshgrid(np.linspace(xmin, xmax, 17), np.linspace(ymin, ymax, 17))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    best = grid[int(np.argmin(problem.domain.signed_distance(grid)))]
    return float(best[0]), float(best[1])


@dataclass(frozen=True)
class GCIOpinion:
    result: GCIResult | None
    levels: tuple[int, int, int]
    point: tuple[float, ...]
    reference_order: float
    reference_ci: tuple[float, float]
    reason: str = ""

    @property
    def agrees(self) -> bool | None:
        if self.result is None or not math.isfinite(self.reference_order):
            return None
        lo, hi = self.reference_ci
        if not (math.isfinite(lo) and math.isfinite(hi)):
            lo, hi = self.reference_order - TOLERANCE, self.reference_order + TOLERANCE
        return lo <= self.result.p <= hi

    def text(self) -> str:
        where = ", ".join(f"{v:g}" for v in self.point)
        levels = "/".join(str(n) for n in self.levels)
        if self.result is None:
            return f"GCI at ({where}) over n = {levels}: no apparent order ({self.reason})"
        r = self.result
        lo, hi = self.reference_ci
        ref = f"{self.reference_order:.2f}" + (f" [{lo:.2f}, {hi:.2f}]" if math.isfinite(lo) else "")
        verdict = {True: "agrees with", False: "DISAGREES with", None: "cannot be compared with"}[self.agrees]
        return (f"GCI (reference-free) at ({where}) over n = {levels}: apparent order p = {r.p:.2f}"
                f"{' (oscillatory)' if r.oscillatory else ''}, extrapolated T = {r.phi_ext:.6g}, "
                f"GCI_fine = {100 * r.gci_fine:.2g} %; it {verdict} the order fitted against the FEM reference, {ref}")


def gci_opinion(family: Family) -> GCIOpinion | None:
    """The opinion from the three finest levels with a monitor value, or None if fewer."""
    rows = [(int(r["n"]), float(r["dx"]), r["monitor"]) for r in family.records
            if isinstance(r.get("monitor"), dict) and r["monitor"].get("T") is not None]
    if len(rows) < 3:
        return None
    rows = sorted(rows)[-3:]
    dim = len(rows[0][2].get("point", [0.0]))
    point = tuple(rows[-1][2]["point"])
    fit = family.fit.fit
    ref = (fit.order, (fit.ci_low, fit.ci_high)) if fit is not None else (math.nan, (math.nan, math.nan))
    levels = tuple(n for n, _, _ in rows)
    try:
        result = gci([(1.0 / dx) ** dim for _, dx, _ in rows], [m["T"] for _, _, m in rows], dim, 1.0)
    except (GCIError, ValueError, ZeroDivisionError) as err:
        return GCIOpinion(None, levels, point, ref[0], ref[1], str(err))
    return GCIOpinion(result, levels, point, ref[0], ref[1])
