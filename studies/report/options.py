"""The studies across options: raw vs normalised interior and κ, explicit Euler vs Crank–Nicolson,
particle disorder, and work–precision (each a subsection: collect, then render)."""
from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass
from html import escape
from typing import Any

import numpy as np

from ...core.schemes import SCHEMES
from ..disorder import DisorderPoint, disorder_points, is_lattice_eq5
from ..tables import Family
from .figures import (
    StyleBook,
    convergence_figure,
    cost_figure,
    disorder_figure,
    fit_label,
    kappa_figure,
    work_precision_figure,
)
from .sections import Section, StudyView, case_order, dim
from .template import figure, sci, table


@dataclass(frozen=True)
class KappaCase:
    case: str
    families: list[Family]           # explicit sph-fdm on the lattice, by κ then normalised first
    kappas: set
    series: list[tuple[str, bool, Family, list[Family]]]  # label, normalised, the family styled, its families


def _explicit(f: Family) -> bool:
    """Whether the family stepped with an explicit scheme (no theta)."""
    scheme = SCHEMES.get(f.option("scheme"))
    return scheme is not None and not scheme.implicit


class KappaSection(Section):
    anchor, name, level = "kappa", "Raw vs normalised interior, and κ = h/dx", 3

    def collect(self, view: StudyView) -> list[KappaCase]:
        by_case: dict[str, list[Family]] = defaultdict(list)
        for f in view.families:
            if f.method == "sph-fdm" and _explicit(f) and is_lattice_eq5(f):
                by_case[f.case].append(f)
        out = []
        for case in case_order(by_case):
            group = by_case[case]
            if len({(f.option("kappa"), bool(f.option("normalize"))) for f in group}) < 2:
                continue
            group.sort(key=lambda f: (float(f.option("kappa")), not f.option("normalize")))
            series = []
            for normalize, label in ((True, "normalised"), (False, "raw Morris")):
                sel = [f for f in group if bool(f.option("normalize")) == normalize]
                if sel:
                    series.append((label, normalize, next((f for f in sel if not f.options), sel[0]), sel))
            out.append(KappaCase(case, group, {f.option("kappa") for f in group}, series))
        return out

    def render(self, cases: list[KappaCase], book: StyleBook) -> list[str]:
        out = []
        for c in cases:
            out.append(f"<h4>{escape(c.case)}</h4>")
            rows = [[escape(str(f.option("kappa"))), escape(str(f.option("normalize"))),
                     escape(", ".join(str(int(n)) for n in f.n)), sci(f.linf[-1]), sci(f.band_linf[-1]),
                     escape(fit_label(f.fit)), escape(f.fit.status), escape(fit_label(f.band_fit)),
                     escape(f.band_fit.status)] for f in c.families]
            out.append(table(["κ", "normalize", "levels n", "finest L∞ (K)", "finest band L∞ (K)", "L∞ order",
                              "status", "band order", "band status"], rows,
                             [True, False, False, True, True, True, False, True, False]))
            if len(c.kappas) >= 2:
                out.append(figure(kappa_figure([_kappa_series(s, book) for s in c.series]),
                                  f"kappa study on {c.case}",
                                  "Left: L∞ error at the finest level vs κ; right: fitted L∞ order with its 95 % CI "
                                  "(no bar: CI undefined); dashed line: order 2. Filled/solid: normalised; "
                                  "open/dashed: raw."))
            else:
                out.append(figure(convergence_figure(c.families, book), f"raw vs normalised on {c.case}",
                                  escape(f"One κ in this study (κ = {next(iter(c.kappas))}): raw vs normalised "
                                         "sph-fdm, error vs dx.")))
        if not cases:
            out.append('<p class="note">Not in this study: no case has sph-fdm families that differ in κ or '
                       'normalize.</p>')
        return out


def _kappa_series(series: tuple[str, bool, Family, list[Family]], book: StyleBook) -> tuple:
    """(label, style, [(κ, finest L∞, order, CI low, CI high)]) for ``kappa_figure``."""
    label, normalize, styled, sel = series
    st = book.style(styled)
    st = {**st, **({"markerfacecolor": "white", "linestyle": (0, (4, 2))} if not normalize else
                   {"markerfacecolor": st["color"], "linestyle": "-"})}
    return label, st, [(float(f.option("kappa")), float(f.linf[-1]), float(f.fit.order),
                        *((f.fit.fit.ci_low, f.fit.fit.ci_high) if f.fit.fit else (np.nan, np.nan))) for f in sel]


class SchemeSection(Section):
    anchor, name, level = "scheme", "Explicit Euler vs Crank–Nicolson", 3

    def collect(self, view: StudyView) -> list[tuple[tuple, list[Family]]]:
        """((case, κ, normalize), its sph-fdm families) where they ran with more than one scheme."""
        groups: dict[tuple, list[Family]] = defaultdict(list)
        for f in view.families:
            if f.method == "sph-fdm" and is_lattice_eq5(f):
                groups[(f.case, f.option("kappa"), bool(f.option("normalize")))].append(f)
        return [(key, group) for key, group in sorted(groups.items(), key=lambda kv: json.dumps(kv[0], default=str))
                if len({f.option("scheme") for f in group}) >= 2]

    def render(self, groups: list[tuple[tuple, list[Family]]], book: StyleBook) -> list[str]:
        out = []
        for (case, kappa, normalize), group in groups:
            out.append(f"<h4>{escape(case)} (κ = {escape(str(kappa))}, normalize = {escape(str(normalize))})</h4>")
            rows = [[escape(str(f.option("scheme"))), escape(str(f.option("dt_factor"))), str(int(f.n[-1])),
                     sci(f.dt[-1]), escape(str(f.records[-1].get("steps"))), f"{f.wall_s[-1]:.3f}", sci(f.linf[-1]),
                     escape(fit_label(f.fit)), escape(fit_label(f.band_fit))] for f in group]
            out.append(table(["scheme", "dt factor", "finest n", "dt (s)", "steps", "wall (s)", "L∞ (K)",
                              "L∞ order", "band order"], rows, [False, True, True, True, True, True, True, True, True]))
            out.append(figure(convergence_figure(group, book), f"schemes on {case}",
                              "Error vs dx for each time scheme (explicit: dt ∝ dx², CN: dt ∝ dx)."))
        if not groups:
            out.append('<p class="note">Not in this study: no sph-fdm family was run with more than one time '
                       'scheme.</p>')
        return out


class DisorderSection(Section):
    """Orders and errors against jitter per Laplacian and κ (seeds grouped), the FEM P1 error at
    the same level for scale, and the table behind the more-robust claim (C6)."""

    anchor, name, level = "disorder", "Particle disorder: jitter, κ and the interior Laplacian", 3

    def collect(self, view: StudyView) -> tuple[list[DisorderPoint], dict[tuple[str, int], float]]:
        """The disorder points and the fem-p1 (default options) L∞ error at each point's (case, finest n)."""
        points = disorder_points(view.families)
        fem = {(f.case, int(n)): float(e) for f in view.families if f.method == "fem-p1" and not f.options
               for n, e in zip(f.n, f.linf)}
        return points, {(p.case, p.finest_n): fem[(p.case, p.finest_n)] for p in points if (p.case, p.finest_n) in fem}

    def render(self, data: tuple[list[DisorderPoint], dict], book: StyleBook) -> list[str]:
        points, scale = data
        if not points:
            return ['<p class="note">No run with jitter or another interior Laplacian in this study '
                    "(sphfdm study --study-file studies/disorder.toml).</p>"]
        rows = [[escape(p.case), f"{p.kappa:g}", escape(p.laplacian), f"{p.jitter:g}", str(len(p.families)),
                 str(p.finest_n), escape(p.spread(p.orders)), escape(p.spread(p.finest_errors)),
                 sci(scale.get((p.case, p.finest_n)))] for p in points]
        return [figure(disorder_figure(points, scale), "disorder study",
                       escape("Interior particles jittered by up to E·dx per axis (band particles stay on the "
                              "lattice). Left: fitted L∞ order; right: finest-level L∞ error; median over the seeds, "
                              "bars from the smallest to the largest seed value; dashed orange: fem-p1 at the same n.")),
                table(["case", "κ", "Laplacian", "jitter", "seeds", "finest n", "L∞ order (median [min … max])",
                       "finest L∞ (K) (median [min … max])", "fem-p1 L∞ at that n"], rows,
                      [False, True, False, True, True, True, False, False, True])]


@dataclass(frozen=True)
class WorkData:
    per_dim: list[tuple[int, str | None, list[Family]]]  # dim, the case with most methods, one family each
    cost: dict[str, list[tuple[float, float]]]           # method -> (unknowns, wall s) of its 2D runs


class WorkSection(Section):
    anchor, name, level = "work", "Work–precision", 3

    def collect(self, view: StudyView) -> WorkData:
        per_dim = []
        for d in (1, 2):
            by_case: dict[str, dict[str, Family]] = defaultdict(dict)
            for f in view.families:
                if dim(f.records[0]) != d or not np.any(np.isfinite(f.linf)):
                    continue
                current = by_case[f.case].get(f.method)
                if current is None or (current.options and not f.options):
                    by_case[f.case][f.method] = f
            if not by_case:
                per_dim.append((d, None, []))
                continue
            order = case_order(by_case)
            case = max(order, key=lambda c: (len(by_case[c]), -order.index(c)))
            per_dim.append((d, case, sorted(by_case[case].values(), key=lambda f: f.method)))
        cost: dict[str, list[tuple[float, float]]] = defaultdict(list)
        for f in view.families:
            if dim(f.records[0]) == 2 and not f.options:
                cost[f.method] += [(float(r.get("dofs") or 0), float(r.get("wall_s") or 0)) for r in f.records]
        return WorkData(per_dim, cost)

    def render(self, data: WorkData, book: StyleBook) -> list[str]:
        out = []
        for d, case, group in data.per_dim:
            if case is None:
                out.append(f'<p class="note">No {d}D case with stored errors in this study.</p>')
                continue
            out.append(figure(work_precision_figure(group, book), f"work-precision on {case}",
                              escape(f"{d}D, {case}: L∞ error vs stored wall time of each run, one line per method "
                                     "(its default-options family). Wall times are as stored: the first run of a "
                                     "process may include JIT compilation.")))
        out.append(figure(cost_figure(data.cost, book), "cost per level",
                          escape("What a level costs: wall time of every 2D run at default options against its "
                                 "unknowns (the lattice size, FEM nodes, FVM cells). Explicit particle steps cost "
                                 "N steps ∝ N² in 2D (dt ∝ dx²); the implicit references ∝ N^1.5 (dt ∝ dx, one "
                                 "factorisation). Larger sizes (to ~10⁶ unknowns) and peak memory: "
                                 "pytest tests/benchmarks/test_bench_scaling.py --benchmark-only.")))
        return out


class OptionsSection(Section):
    """The studies across options, one subsection each."""

    anchor, name = "options", "Appendix D — Studies across options"
    parts: tuple[Section, ...] = (KappaSection(), SchemeSection(), DisorderSection(), WorkSection())

    def collect(self, view: StudyView) -> list[tuple[str, Section, Any]]:
        return [(part.head(view), part, part.collect(view)) for part in self.parts]

    def render(self, data: list[tuple[str, Section, Any]], book: StyleBook) -> list[str]:
        return ["\n".join([head, *part.render(d, book)]) for head, part, d in data]
