"""The per-case sections. In the main part, one page or less per case (anchored #case-<name>):
what the problem is, the convergence plot across methods (each method's default-options family),
the profile (1D) or error maps (2D, the 3D mid-plane, a curved domain) at the finest stored level,
and one table of the finest error and fitted orders of every family. In the appendix, every level:
the table of every run family (anchored #fam-…), published targets, the reference-free GCI opinion,
and the remaining plots (every family's convergence, midline profiles, the other 3D planes, the front)."""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, replace
from html import escape
from typing import Callable

import numpy as np

from ...core import registry
from ...core.band import DEFAULT_KAPPA, band_radius
from ..claims import metric, metric_fit
from ..code_identity import family_code
from ..disorder import is_lattice_eq5
from ..gci_opinion import GCIOpinion, gci_opinion
from ..norms import REGIONS
from ..orders import TwoTermFit, pairwise_orders
from ..tables import Family
from .collect import builtin_problem
from .anchors import case_anchor, family_anchor
from .domains import anchor, curved, curved_cases, curved_error_maps
from .figures import (
    StyleBook,
    convergence_figure,
    error_maps_2d,
    fit_label,
    front_figure,
    profile_figure_1d,
    profile_figure_2d,
)
from .sections import Section, StudyView, case_order, dim, opts
from .summary import short_options
from .template import details, figure, order_cell, sci, table

PROFILE_MAX = 6
WRAPPED = ("at", "regions")
"""Kinds of family-table columns whose cells may wrap (so that a 2D or 3D table fits the PDF page
width); the others are numbers, right-aligned and whole."""

Field = dict  # a stored field: nodes, values, exact (or None), extra (ResultStore.load_field)


@dataclass(frozen=True)
class CaseData:
    index: int
    name: str
    case_text: str
    what: str                                  # the problem in a sentence (and why it is here)
    dim: int | None
    failed: int                                # runs of the case that failed or went non-finite
    families: list[Family]                     # on the lattice with the Eq. 5 interior
    stefan: bool                               # a front error is stored
    opinions: list[tuple[Family, GCIOpinion]]  # cases without an exact solution
    profiles: list[tuple[Family, Field]]       # the families drawn, with their finest field
    omitted: list[Family]                      # more than PROFILE_MAX: not drawn in the profiles
    maps: list[tuple[Family, Field]]           # 2D: every family with a stored field
    widths: list[float]                        # 2D: the band width h of each map (m)
    bands: list[tuple[float, float]]           # x intervals of the band of the first drawn family
    exact_front: Callable[[float], float] | None
    domain_anchor: str | None = None           # a curved domain: its figures in the Curved domains section
    domain: object = None                      # a curved domain's Domain (for its error maps), else None
    others: tuple[Family, ...] = ()            # jittered or other-Laplacian families (Appendix B tables only)

    @property
    def per_method(self) -> list[Family]:
        """One family per method: its default-options family, else its first (the cross-method plot)."""
        best: dict[str, Family] = {}
        for f in self.families:
            if f.method not in best or (best[f.method].options and not f.options):
                best[f.method] = f
        return sorted(best.values(), key=lambda f: (f.method != "sph-fdm", f.method))

    @property
    def main_maps(self) -> list[tuple[Family, Field]]:
        """The maps of the main part: the per-method families' (all maps when none of those has one)."""
        keys = {f.key for f in self.per_method}
        chosen = [(f, fd) for f, fd in self.maps if f.key in keys]
        return chosen or self.maps


class CasesSection(Section):
    anchor, name = "cases", "Cases"

    def entries(self, view: StudyView) -> list[tuple[str, str]]:
        return [(case_anchor(c), c) for c in self._names(view)]

    @staticmethod
    def _names(view: StudyView) -> list[str]:
        return case_order({f.case for f in view.families if is_lattice_eq5(f)} | {r["case"] for r in view.failures})

    def collect(self, view: StudyView) -> list[CaseData]:
        return view.once("cases", lambda: _collect_cases(view))

    def render(self, cases: list[CaseData], book: StyleBook) -> list[str]:
        return ['<p class="note">One page or less per case: every method\'s default-options family against dx, the '
                'field at the finest level, and that family\'s finest error and fitted orders. The other families '
                'and every level: <a href="#levels">Appendix B</a>.</p>', *(_render_case(c, book) for c in cases)]


class LevelsSection(CasesSection):
    """Appendix B: every level of every family of every case, and the remaining plots."""

    anchor, name = "levels", "Appendix B — Cases: every level"

    def entries(self, view: StudyView) -> list[tuple[str, str]]:
        return []

    def render(self, cases: list[CaseData], book: StyleBook) -> list[str]:
        return [_render_levels(c, book) for c in cases]


def _collect_cases(view: StudyView) -> list[CaseData]:
    """Every case of the study, in report order (what the case sections and Appendix B show)."""
    case_fams: dict[str, list[Family]] = defaultdict(list)
    others: dict[str, list[Family]] = defaultdict(list)
    for f in view.families:  # disordered runs and other Laplacians: the disorder study, and their tables
        (case_fams if is_lattice_eq5(f) else others)[f.case].append(f)
    case_bad: dict[str, list[dict]] = defaultdict(list)
    for r in view.failures:
        case_bad[r["case"]].append(r)
    return [replace(_collect_case(i, case, case_fams.get(case, []), case_bad.get(case, []), view),
                    others=tuple(others.get(case, ())))
            for i, case in enumerate(case_order(list(case_fams) + list(case_bad)), 1)]


def _collect_case(idx: int, case: str, fams: list[Family], bad: list[dict], view: StudyView) -> CaseData:
    first = fams[0].records[0] if fams else bad[0]
    case_text = first["case_text"]
    builtin = builtin_problem(case)
    if builtin is not None and builtin.describe() == case_text:
        what = f"builtin case: {builtin.description or builtin.conditions_summary()}"
        purpose = registry.cases()[case].purpose
        if purpose:
            what += f". Why it is here: {purpose}"
    elif builtin is not None:
        builtin = None
        what = "named like a builtin case but stored with another definition (below)"
    else:
        what = "user case (definition below)"
    d = dim(first)
    stefan = any(r.get("front_error") is not None for f in fams for r in f.records)
    opinions = [(f, o) for f in fams if (o := gci_opinion(f)) is not None] \
        if (first.get("case_tags") or {}).get("exact") is False else []
    shown, omitted = _pick_profiles(fams)
    profiles = [(f, field) for f in shown if (field := view.field(f.records[-1]["key"])) is not None]
    maps, widths, bands = [], [], []
    if profiles:
        bands = _band_intervals(profiles[0][0], profiles[0][1], first)
        if d != 1:
            maps = profiles + [(f, fd) for f in omitted if (fd := view.field(f.records[-1]["key"])) is not None]
            widths = [band_radius(float(f.dx[-1]), float(f.option("kappa", DEFAULT_KAPPA))) for f, _ in maps]
    exact_front = getattr(builtin, "exact_front", None) if builtin is not None else None
    domain = anchor(curved_cases(view.records).index(case) + 1) if curved(first) else None
    shape = builtin.domain if (builtin is not None and curved(first)) else None
    return CaseData(idx, case, case_text, what, d, len(bad), fams, stefan, opinions, profiles, omitted, maps,
                    widths, bands, exact_front, domain, shape)


def _render_case(c: CaseData, book: StyleBook) -> str:
    """The case in one page or less: the problem, the cross-method convergence plot, the field at
    the finest level, one table."""
    out = [f'<h3 id="{case_anchor(c.name)}">{escape(c.name)}</h3>', f'<p class="note">{escape(c.what)} '
           f'<a href="#case-{c.index}">Every level</a>.</p>']
    if c.failed:
        out.append(f'<p class="note">{c.failed} run(s) of this case failed or went non-finite: see '
                   '<a href="#failures">Failures</a>.</p>')
    if not c.families:
        return '<div class="case">' + "\n".join(out) + "</div>"
    extra = ("front_error", "front error |s − s_exact| (m)") if c.stefan else None
    out.append(figure(convergence_figure(c.per_method, book, extra, compact=True), f"convergence on {c.name}",
                      "Error at t_end against dx, one line per method (its default options); the legend gives the "
                      "fitted orders: parallel to the grey slope-2 guide is second order, flattening is an error "
                      "floor."))
    out.append(_main_field(c, book))
    rows = [[f'<a href="#{family_anchor(f.case, f.method, f.options)}">{escape(f.method)}</a>',
             escape(short_options(f)), escape(", ".join(str(int(n)) for n in f.n)), sci(f.linf[-1], 2),
             escape(fit_label(f.fit)), escape(f.fit.status), escape(fit_label(f.band_fit))] for f in c.per_method]
    out.append(table(["method", "options", "levels n", "finest L∞ (K)", "L∞ order", "status", "band L∞ order"],
                     rows, [False, False, False, True, True, False, True]))
    if len(c.families) > len(c.per_method):
        out.append(f'<p class="note">{len(c.families) - len(c.per_method)} more families of this case (other options): '
                   f'<a href="#case-{c.index}">every level</a>.</p>')
    return '<div class="case">' + "\n".join(out) + "</div>"


def _main_field(c: CaseData, book: StyleBook) -> str:
    """The field at the finest level: the 1D profile and its error, else the error maps (the 3D
    z mid-plane; a curved domain on its own outline)."""
    if not c.profiles:
        return '<p class="note">No stored field for this case (fields are kept for the finest level).</p>'
    if c.dim == 1:
        keys = {f.key for f in c.per_method}
        shown = [(f, fd) for f, fd in c.profiles if f.key in keys] or c.profiles
        return figure(profile_figure_1d(shown, book, c.bands), f"profile on {c.name}",
                      escape("Left: T(x) at t_end at each method's finest level, with the exact solution (thick grey). "
                             "Right: pointwise |T − T_exact| (log); hatched: the band within 2h of a boundary or "
                             "interface, where the boundary treatment acts."))
    maps = c.main_maps
    if c.domain_anchor is not None:
        return figure(curved_error_maps(maps, c.domain, per_row=4), f"error maps on {c.name}",
                      escape("|T − T_exact| at t_end on one log colour scale for all panels, each node a square of "
                             "its spacing; look for where the largest errors sit (wall, corners, interior)."),
                      "no exact solution stored, so no pointwise error")
    if c.dim == 3:
        maps = [(f, mid_plane(fd, 2)) for f, fd in maps]
    widths = [band_radius(float(f.dx[-1]), float(f.option("kappa", DEFAULT_KAPPA))) for f, _ in maps]
    where = "on the z mid-plane (axes x, y)" if c.dim == 3 else ""
    return figure(error_maps_2d(maps, widths, per_row=min(len(maps), 7) if len(maps) <= 7 else 5,
                                interface_x=_interface_x(c.families[0].records[0])),
                  f"error maps on {c.name}" + (", z mid-plane" if c.dim == 3 else ""),
                  escape(f"|T − T_exact| at t_end {where} at each method's finest level, one log colour scale for all "
                         "panels: compare the colours across methods; dashed white: the inner edge of the 2h band; "
                         "red ×: the largest error."), "no exact solution stored, so no pointwise error")


def _render_levels(c: CaseData, book: StyleBook) -> str:
    """Appendix B for one case: what was in the case section before the report was reorganised,
    less the plots the main part shows (the per-method convergence plot, the main maps)."""
    out = [f'<h3 id="case-{c.index}">{escape(c.name)} — every level</h3>',
           f'<p class="note"><a href="#{case_anchor(c.name)}">Case section</a>. Definition: '
           f'<span class="mono">{escape(c.case_text)}</span></p>']
    if c.failed:
        out.append(f'<p class="note">{c.failed} run(s) of this case failed or went non-finite: see '
                   '<a href="#failures">Failures</a>.</p>')
    if not c.families:
        return "\n".join(out)
    fams = c.families
    extra = ("front_error", "front error |s − s_exact| (m)") if c.stefan else None
    if len(fams) > len(c.per_method):
        out.append(figure(convergence_figure(fams, book, extra), f"convergence on {c.name}, every family",
                          "Every family of the case (the case section draws one per method): error at t_end vs dx; "
                          "fitted orders in the legend; slopes of 2 mean second order; thin grey lines: reference "
                          "slopes 1 and 2."))
    out.append(details(f"{len(fams)} families, every level", "".join(_family_table(f) for f in fams)))
    if c.others:
        out.append(details(f"{len(c.others)} families with jittered particles or another interior Laplacian, every "
                           'level (their study: <a href="#disorder">particle disorder</a>)',
                           "".join(_family_table(f) for f in c.others)))
    out += _targets_table(fams)
    if c.opinions:
        out.append("<p><b>Second opinion without the reference.</b> Celik's GCI from each family's own three "
                   "finest levels (docs/claims.md):</p><ul>"
                   + "".join(f"<li><b>{escape(f.label)}</b>: {escape(o.text())}</li>" for f, o in c.opinions) + "</ul>")
    note = (f" Not drawn (more than {PROFILE_MAX} families): {', '.join(f.label for f in c.omitted)}."
            if c.omitted else "")
    if not c.profiles:
        out.append('<p class="note">No stored field for this case (fields are kept for the finest level).</p>')
        return "\n".join(out)
    if c.dim == 1:
        if len(c.profiles) > len(c.per_method):
            out.append(figure(profile_figure_1d(c.profiles, book, c.bands), f"profile on {c.name}",
                              escape("T(x) at t_end and pointwise |T − T_exact| (log) of every drawn family at its "
                                     "finest level; hatched: the band within 2h of a boundary or interface." + note)))
    elif c.dim == 3:
        sliced = [(f, mid_plane(fd, 2)) for f, fd in c.profiles]
        out.append(figure(profile_figure_2d(sliced, book, c.bands), f"midline profile on {c.name}",
                          escape("Midline profile (y and z at mid-plane) at t_end and the pointwise error along it; "
                                 "hatched: band." + note)))
    else:
        out.append(figure(profile_figure_2d(c.profiles, book, c.bands), f"midline profile on {c.name}",
                          escape("Midline profile at t_end and the pointwise error along it; hatched: band." + note)))
    if c.domain_anchor is not None and c.dim != 1:
        out.append(f'<p class="note">The particles, band, wall points, FEM mesh and error maps of this domain: '
                   f'<a href="#{c.domain_anchor}">Curved domains</a>.</p>')
    elif c.dim == 3:
        for axis, plane in ((1, "y"), (0, "x")):
            shown = [(f, mid_plane(fd, axis)) for f, fd in c.maps]
            out.append(figure(error_maps_2d(shown, c.widths), f"error maps on {c.name}, {plane} mid-plane",
                              escape(f"|T − T_exact| at t_end on the mid-plane of {plane} (the node plane nearest "
                                     f"the middle; axes: the other two coordinates), one log colour scale for all "
                                     f"panels; dashed white: the inner edge of the 2h band of the walls; red ×: the "
                                     f"largest error on the plane."),
                              "no exact solution stored, so no pointwise error"))
    elif c.dim == 2 and len(c.maps) > len(c.main_maps):
        out.append(figure(error_maps_2d(c.maps, c.widths, interface_x=_interface_x(fams[0].records[0])),
                          f"error maps on {c.name}, every family",
                          escape("|T − T_exact| at t_end of every family with a stored field (the case section "
                                 "draws one per method), one log colour scale; dashed white: the inner edge of the 2h "
                                 "band; red ×: the largest error."), "no exact solution stored, so no pointwise error"))
    if c.stefan:
        fig = front_figure(c.profiles, book, np.vectorize(c.exact_front) if c.exact_front else None)
        out.append(figure(fig, f"front on {c.name}", "Front position s(t) and its error against the exact front."))
    return "\n".join(out)


def mid_plane(field: dict, axis: int) -> dict:
    """A 3D field's nodes on the node plane of ``axis`` nearest the middle, as a 2D field over the
    other two coordinates (values, exact kept; extras dropped)."""
    nodes = np.asarray(field["nodes"], float)
    coords = nodes[:, axis]
    planes = np.unique(coords)
    middle = planes[np.argmin(np.abs(planes - 0.5 * (planes[0] + planes[-1])))]
    keep = np.abs(coords - middle) <= 1e-9 * max(1.0, abs(planes[-1] - planes[0]))
    others = [a for a in range(3) if a != axis]
    exact = field.get("exact")
    return {"nodes": nodes[keep][:, others], "values": np.asarray(field["values"])[keep],
            "exact": None if exact is None else np.asarray(exact)[keep], "extra": {}}


def _interface_x(record: dict) -> float | None:
    return (record.get("case_tags") or {}).get("interface_x")


def _resolved(f: Family) -> str:
    return opts({k: v for k, v in f.resolved.items() if v is not None})


def _family_table(f: Family) -> str:
    p, pb = pairwise_orders(f.dx, f.linf), pairwise_orders(f.dx, f.band_linf)
    front = [r.get("front_error") for r in f.records]
    has_front = any(v is not None for v in front)
    frontv = np.array([np.nan if v is None else float(v) for v in front])
    pf = pairwise_orders(f.dx, frontv)
    d = dim(f.records[0])
    where = d in (2, 3) and any(r.get("linf_at") for r in f.records)
    regions = d in (2, 3) and any(r.get("corner_linf") is not None for r in f.records)
    names = REGIONS[d][::-1] if regions else ()
    columns = [("n", "n"), ("dx (m)", "sci"), ("dt (s)", "sci"), ("steps", "steps"), ("L∞ (K)", "sci"), ("p", "p")] + (
        [(f"largest error at ({', '.join('xyz'[:d])})", "at")] if where else []) + (
        [(f"L∞ {' / '.join(names)} (K)", "regions")] if regions else []) + [
        ("L2 (K·√m)" if d == 1 else "L2 (K·m)", "sci"), ("band L∞ (K)", "sci"), ("p band", "p")] + (
        [("front (m)", "sci"), ("p front", "p")] if has_front else []) + [("wall (s)", "wall")]
    head, cols = [h for h, _ in columns], [kind for _, kind in columns]
    rows = []
    for k in range(len(f.n)):
        rec = f.records[k]
        row = [str(int(f.n[k])), sci(f.dx[k]), "steady" if f.steady else sci(f.dt[k]), escape(str(rec.get("steps"))),
               sci(f.linf[k]), order_cell(p[k - 1]) if k else ""]
        if where:
            at = rec.get("linf_at")
            row.append(escape("(" + ", ".join(f"{v:.4g}" for v in at) + ")") if isinstance(at, list) and len(at) == d
                       else "")
        if regions:
            row.append(" / ".join(sci(rec.get(f"{k}_linf")) for k in names))
        row += [sci(f.l2[k]), sci(f.band_linf[k]), order_cell(pb[k - 1]) if k else ""]
        if has_front:
            row += [sci(frontv[k]), order_cell(pf[k - 1]) if k else ""]
        row.append(f"{f.wall_s[k]:.3f}" if np.isfinite(f.wall_s[k]) else "n/a")
        rows.append(row)
    fits = [f"fitted L∞ order <b>{escape(fit_label(f.fit))}</b> ({escape(f.fit.status)})",
            f"band L∞ order <b>{escape(fit_label(f.band_fit))}</b> ({escape(f.band_fit.status)})"]
    if has_front:
        ff = metric_fit(f, "front_error")
        fits.append(f"front order <b>{escape(fit_label(ff))}</b> ({escape(ff.status)})")
    fits += [_two_term_text(f, m.two_term, name) for key, name in (("linf", "L∞"), ("band_linf", "band L∞"))
             if (m := metric(f, key)).interval()[2] == "two-term"]  # where one power leaves 1.8 undecided
    reason = f'<p class="note">{escape(f.fit.reason)}</p>' if f.fit.reason else ""
    code = f'<p class="note">{escape(family_code(list(f.records))["text"])}</p>'
    return (f'<div class="family"><h4 id="{family_anchor(f.case, f.method, f.options)}">{escape(f.label)} '
            f'<span class="note">— resolved: {escape(_resolved(f))}</span></h4>'
            + table(head, rows, [kind not in WRAPPED for kind in cols], cls="runs", cols=cols)
            + f'<p class="fit">{"; ".join(fits)}</p>{reason}{code}</div>')


def _two_term_text(f: Family, t: TwoTermFit, name: str) -> str:
    """A warranted two-term fit of one metric of ``f`` (docs/claims.md), with its levels."""
    used = f"n = {int(f.n[t.levels_used[0]])}..{int(f.n[t.levels_used[-1]])}"
    return (f"two-term {escape(name)} order <b>{t.order:.2f} [{t.ci_low:.2f}, {t.ci_high:.2f}]</b> "
            f"(e ≈ C dx^p (1 + D dx), D = {t.correction:.3g} /m, over {used})")


def _targets_table(fams: list[Family]) -> list[str]:
    """Published targets against the measured probe values, per family and level."""
    rows, sources = [], set()
    for f in fams:
        for rec in f.records:
            for t in rec.get("targets") or []:
                allowed = t["tol"] if t.get("tol") is not None else t["rel_tol"] * abs(t["T_target"])
                where = f"({t['x']:g}" + (f", {t['y']:g}" if "y" in t else "") + f"), t = {t['t']:g}"
                rows.append([escape(f.label), str(rec["n"]), escape(where), f"{t['T_target']:.6g}", f"{t['T']:.6g}",
                             f"{t['error']:+.3g}", f"± {allowed:.3g}", "yes" if t["within"] else "<b>no</b>"])
                sources.add(t.get("source", ""))
    if not rows:
        return []
    head = ["family", "n", "point (m), time (s)", "published T", "measured T", "error", "tolerance", "within"]
    cite = "; ".join(escape(s) for s in sorted(sources) if s)
    return [f"<p><b>Published targets.</b> {cite}</p>", table(head, rows, [True] * len(head))]


def _pick_profiles(fams: list[Family]) -> tuple[list[Family], list[Family]]:
    """Up to PROFILE_MAX families for the profile plots: default options of each method first."""
    ordered = sorted(fams, key=lambda f: (bool(f.options), f.method != "sph-fdm", f.method, f.label))
    return ordered[:PROFILE_MAX], ordered[PROFILE_MAX:]


def _band_intervals(fam: Family, field: dict, record: dict) -> list[tuple[float, float]]:
    kappa = fam.option("kappa")
    if kappa is None:
        return []
    width = band_radius(float(fam.dx[-1]), float(kappa))
    x = np.asarray(field["nodes"], float)[:, 0]
    out = [(float(x.min()), float(x.min()) + width), (float(x.max()) - width, float(x.max()))]
    a = _interface_x(record)
    if a is not None:
        out.append((a - width, a + width))
    return out
