"""The per-case sections: what the problem is, the convergence plot and the table of every run
family, published targets, the reference-free GCI opinion, and the profile, error-map and front
plots of the finest stored field."""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from html import escape
from typing import Callable

import numpy as np

from ...core import registry
from ...core.band import DEFAULT_KAPPA, band_radius
from ..claims import metric, metric_fit
from ..disorder import is_lattice_eq5
from ..gci_opinion import GCIOpinion, gci_opinion
from ..norms import REGIONS
from ..orders import TwoTermFit, pairwise_orders
from ..tables import Family
from .collect import builtin_problem
from .domains import anchor, curved, curved_cases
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
from .template import figure, order_cell, sci, table

PROFILE_MAX = 6
WRAPPED = ("largest error at", "L∞ corner")
"""Family-table columns whose cells may wrap (so that a 2D table fits the PDF page width)."""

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


class CasesSection(Section):
    anchor, name = "cases", "Cases"

    def collect(self, view: StudyView) -> list[CaseData]:
        case_fams: dict[str, list[Family]] = defaultdict(list)
        for f in view.families:
            if is_lattice_eq5(f):  # disordered runs and other Laplacians: the disorder section
                case_fams[f.case].append(f)
        case_bad: dict[str, list[dict]] = defaultdict(list)
        for r in view.failures:
            case_bad[r["case"]].append(r)
        return [_collect_case(i, case, case_fams.get(case, []), case_bad.get(case, []), view)
                for i, case in enumerate(case_order(list(case_fams) + list(case_bad)), 1)]

    def render(self, cases: list[CaseData], book: StyleBook) -> list[str]:
        return [_render_case(c, book) for c in cases]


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
    store = view.data.store
    profiles = [(f, field) for f in shown if (field := store.load_field(f.records[-1]["key"])) is not None]
    maps, widths, bands = [], [], []
    if profiles:
        bands = _band_intervals(profiles[0][0], profiles[0][1], first)
        if d != 1:
            maps = profiles + [(f, fd) for f in omitted if (fd := store.load_field(f.records[-1]["key"])) is not None]
            widths = [band_radius(float(f.dx[-1]), float(f.option("kappa", DEFAULT_KAPPA))) for f, _ in maps]
    exact_front = getattr(builtin, "exact_front", None) if builtin is not None else None
    domain = anchor(curved_cases(view.records).index(case) + 1) if curved(first) else None
    return CaseData(idx, case, case_text, what, d, len(bad), fams, stefan, opinions, profiles, omitted, maps,
                    widths, bands, exact_front, domain)


def _render_case(c: CaseData, book: StyleBook) -> str:
    out = [f'<h3 id="case-{c.index}">{escape(c.name)}</h3>', f"<p><b>Problem.</b> {escape(c.what)}</p>",
           f'<p class="note">Definition: <span class="mono">{escape(c.case_text)}</span></p>']
    if c.failed:
        out.append(f'<p class="note">{c.failed} run(s) of this case failed or went non-finite: see '
                   '<a href="#failures">Failures</a>.</p>')
    if not c.families:
        return "\n".join(out)
    fams = c.families
    extra = ("front_error", "front error |s − s_exact| (m)") if c.stefan else None
    out.append(figure(convergence_figure(fams, book, extra), f"convergence on {c.name}",
                      "Error at t_end vs lattice spacing, one line per method family (finest-level errors "
                      "against the exact solution); fitted orders over the asymptotic range in the legend; "
                      "thin grey lines: reference slopes 1 and 2."))
    out += [_family_table(f) for f in fams]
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
        out.append(figure(profile_figure_1d(c.profiles, book, c.bands), f"profile on {c.name}",
                          escape("Top: T(x) at t_end at each family's finest level, with the exact solution. Bottom: "
                                 "pointwise |T − T_exact| (log scale); hatched: the band within 2h of a boundary or "
                                 "interface (h = κ dx of the first family)." + note)))
    elif c.dim == 3:
        sliced = [(f, mid_plane(fd, 2)) for f, fd in c.profiles]
        out.append(figure(profile_figure_2d(sliced, book, c.bands), f"midline profile on {c.name}",
                          escape("Midline profile (y and z at mid-plane) at t_end and the pointwise error along it; "
                                 "hatched: band." + note)))
    else:
        out.append(figure(profile_figure_2d(c.profiles, book, c.bands), f"midline profile on {c.name}",
                          escape("Midline profile at t_end and the pointwise error along it; hatched: band." + note)))
    if c.domain_anchor is not None:
        out.append(f'<p class="note">The particles, band, wall points, FEM mesh and error maps of this domain: '
                   f'<a href="#{c.domain_anchor}">Curved domains</a>.</p>')
    elif c.dim == 3:
        n_maps = sum(fd.get("exact") is not None for _, fd in c.maps)
        for axis, plane in ((2, "z"), (1, "y"), (0, "x")):
            shown = [(f, mid_plane(fd, axis)) for f, fd in c.maps]
            out.append(figure(error_maps_2d(shown, c.widths), f"error maps on {c.name}, {plane} mid-plane",
                              escape(f"|T − T_exact| at t_end on the mid-plane of {plane} (the node plane nearest "
                                     f"the middle; axes: the other two coordinates), one log colour scale for all "
                                     f"panels; dashed white: the inner edge of the 2h band of the walls; red ×: the "
                                     f"largest error on the plane."),
                              100 if n_maps > 1 else 55, "no exact solution stored, so no pointwise error"))
    elif c.dim != 1:
        n_maps = sum(fd.get("exact") is not None for _, fd in c.maps)
        out.append(figure(error_maps_2d(c.maps, c.widths, interface_x=_interface_x(fams[0].records[0])),
                          f"error maps on {c.name}",
                          escape("|T − T_exact| at t_end (one log colour scale for all panels); dashed white: the inner "
                                 "edge of the 2h band of the boundary (and of an interface); red ×: the largest error. "
                                 "h = κ dx, κ = 1.2 for the methods without a kernel; every family with a stored field "
                                 "is drawn; the family tables give the node of the largest error at every level."),
                          100 if n_maps > 1 else 55, "no exact solution stored, so no pointwise error"))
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
    head = ["n", "dx (m)", "dt (s)", "steps", "L∞ (K)", "p"] + (
            [f"largest error at ({', '.join('xyz'[:d])})"] if where else []) + (
            [f"L∞ {' / '.join(names)} (K)"] if regions else []) + [
            "L2 (K·√m)" if d == 1 else "L2 (K·m)", "band L∞ (K)", "p band"] + (
            ["front (m)", "p front"] if has_front else []) + ["wall (s)"]
    rows = []
    for k in range(len(f.n)):
        rec = f.records[k]
        row = [str(int(f.n[k])), sci(f.dx[k]), sci(f.dt[k]), escape(str(rec.get("steps"))), sci(f.linf[k]),
               order_cell(p[k - 1]) if k else ""]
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
    return (f'<div class="family"><h4>{escape(f.label)} <span class="note">— resolved: {escape(_resolved(f))}</span></h4>'
            + table(head, rows, [not h.startswith(WRAPPED) for h in head]) + f'<p class="fit">{"; ".join(fits)}</p>{reason}</div>')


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
