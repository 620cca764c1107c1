"""The sections of the study report as HTML fragments (every text from records escaped)."""
from __future__ import annotations

import json
from collections import defaultdict
from datetime import datetime, timezone
from html import escape
from pathlib import Path
from typing import Iterable

import numpy as np

from . import figures
from .claims import ClaimResult, metric, metric_fit, short_rule
from .disorder import disorder_points, is_lattice_eq5
from .figures import StyleBook
from .gci_opinion import gci_opinion
from ..core import registry
from ..core.band import DEFAULT_KAPPA, band_radius
from .orders import TwoTermFit, pairwise_orders
from .report_data import StudyData, builtin_problem
from .report_template import figure, order_cell, sci, table, verdict_badge
from .tables import Family

PROFILE_MAX = 6
WRAPPED = ("largest error at", "L∞ corner")
"""Family-table columns whose cells may wrap (so that a 2D table fits the PDF page width)."""
PROVENANCE = (("code", (("commit", "git_commit"), ("uncommitted changes", "git_dirty"), ("sphfdm", "sphfdm_version"))),
              ("libraries", (("Python", "python_version"), ("NumPy", "numpy_version"), ("SciPy", "scipy_version"),
                             ("Numba", "numba_version"), ("scikit-fem", "scikit_fem_version"),
                             ("FiPy", "fipy_version"))),
              ("machine", (("node", "machine_node"), ("arch", "machine_arch"), ("processor", "machine_processor"))))
RECONSTRUCTION = ("The source paper (Bai, Rao, Xu, Chen, “SPH-FDM boundary for the analysis of thermal process in "
                  "homogeneous media with a discontinuous interface”, Int. J. Heat Mass Transfer 117 (2018) "
                  "517–526) survives only up to its Eq. (8). The paper's examples after Eq. (8) are reconstructed: "
                  "the cases, their exact solutions and everything the method does beyond Eq. (8) here are a "
                  "faithful reconstruction (docs/method.md, docs/cases.md, docs/claims.md), not the paper's own numbers.")


def _opts(options: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in sorted(options.items())) or "defaults"


def _resolved(f: Family) -> str:
    shown = {k: v for k, v in f.resolved.items() if v is not None}
    return _opts(shown)


def _short_options(f: Family) -> str:
    """'κ=1.2, normalised, explicit' from the resolved options (others as key=value)."""
    r = {k: v for k, v in f.resolved.items() if v is not None}
    parts = []
    if "kappa" in r:
        parts.append(f"κ={r.pop('kappa')}")
    if "normalize" in r:
        parts.append("normalised" if r.pop("normalize") else "raw Morris")
    if "scheme" in r:
        parts.append(str(r.pop("scheme")))
    parts += [f"{k}={v}" for k, v in sorted(r.items())]
    return ", ".join(parts) or "defaults"


def _dim(record: dict) -> int | None:
    """The dimension of a record's case (None for a failed run whose case did not load)."""
    return (record.get("case_tags") or {}).get("dim")


def _interface_x(record: dict) -> float | None:
    return (record.get("case_tags") or {}).get("interface_x")


def case_order(names: Iterable[str]) -> list[str]:
    """The registered cases in registry order, then the others by name."""
    rank = {n: i for i, n in enumerate(registry.cases())}
    return sorted(set(names), key=lambda n: (rank.get(n, len(rank)), n))


# ----------------------------------------------------------------------------------------------
# sections


def header_section(data: StudyData, records: list[dict]) -> str:
    m = data.manifest
    runs = m.get("runs", []) if m else [{"case": r["case"], "method": r["method"], "options": r["options"],
                                         "n": r["n"]} for r in records]
    by_status = defaultdict(int)
    for r in records:
        by_status[r["status"]] += 1
    case_of_key = {r["key"]: r for r in records}
    per_case: dict[str, dict] = {}
    for run in runs:
        rec = case_of_key.get(run.get("key"))
        label = rec["case"] if rec else str(run["case"])
        row = per_case.setdefault(label, {"methods": set(), "levels": set(), "options": set(),
                                          "dim": _dim(rec) if rec else None})
        row["methods"].add(run["method"])
        row["levels"].add(int(run["n"]))
        row["options"].add(_opts(run.get("options") or {}))
    option_values: dict[str, set] = defaultdict(set)
    for run in runs:
        for k, v in (run.get("options") or {}).items():
            option_values[k].add(str(v))
    case_rows = [(escape(c), str(d["dim"] or "?"), escape(", ".join(sorted(d["methods"]))),
                  escape(", ".join(map(str, sorted(d["levels"])))), escape("; ".join(sorted(d["options"]))))
                 for c, d in sorted(per_case.items(), key=lambda kv: case_order(per_case).index(kv[0]))]
    notes = (m or {}).get("notes") or []
    status_text = ", ".join(f"{k} {v}" for k, v in sorted(by_status.items()))
    parts = [f"<h1>SPH-FDM verification report — study “{escape(data.name)}”</h1>",
             f'<p class="lead">Does the SPH-FDM heat-conduction method converge at the order its paper claims? '
             f"Every number, figure and verdict below is read from the results store "
             f"<code>{escape(str(data.store.path))}</code>; no solver was run to build this report.</p>",
             f'<p class="reconstruction">{escape(RECONSTRUCTION)}</p>',
             _toc(), '<h2 class="first" id="run">What was run</h2>',
             table(["item", "value"], [
                 ["study", escape(data.name) + ("" if m else " (no manifest: every valid record in the store)")],
                 ["runs", escape(f"{len(runs)} in the study; {len(records)} stored ({status_text})"
                                 + (f"; {len(data.missing)} missing from the store" if data.missing else ""))],
                 ["methods", escape(", ".join(sorted({r['method'] for r in runs})))],
                 ["options swept", escape("; ".join(f"{k} ∈ {{{', '.join(sorted(v))}}}"
                                                    for k, v in sorted(option_values.items())) or
                                          "none (each method's defaults)")],
                 ["notes", "<br>".join(escape(str(n)) for n in notes) or "none"],
             ], cls="kv"),
             "<h4>Cases, methods, levels and options</h4>",
             table(["case", "dim", "methods", "levels n (dx = 1/(n−1) m)", "option sets"], case_rows),
             '<p class="note">Options not listed take each method\'s defaults; the resolved options of every '
             "family are shown in its table below.</p>",
             "<h4>Provenance</h4>", _provenance(records)]
    return "\n".join(parts)


def _toc() -> str:
    items = [("run", "What was run"), ("claims", "Claims C1–C6"), ("cases", "Cases"),
             ("options", "Studies across options"), ("failures", "Failures")]
    return '<nav class="toc"><ol>' + "".join(f'<li><a href="#{a}">{escape(t)}</a></li>' for a, t in items) + "</ol></nav>"


def _provenance(records: list[dict]) -> str:
    """Distinct values of the provenance fields over the study's records (several = mixed runs)."""
    rows = []
    for group, fields in PROVENANCE:
        parts = []
        for label, key in fields:
            values = list(dict.fromkeys(str(r.get(key)) for r in sorted(records, key=lambda r: str(r.get(key)))))
            text = " | ".join(values)
            parts.append(f"{escape(label)} <span class=\"mono\">{escape(text)}</span>"
                         + (f' <span class="note">({len(values)} different)</span>' if len(values) > 1 else ""))
        rows.append([escape(group), "; ".join(parts)])
    stamps = sorted(r.get("timestamp_utc") or "" for r in records)
    rows.append(["dates (UTC)", escape(f"runs stored {stamps[0][:19]} … {stamps[-1][:19]}; report built "
                                       f"{datetime.now(timezone.utc).isoformat(timespec='seconds')[:19]}")])
    return table(["item", "value"], rows, cls="kv")


def claims_section(results: list[ClaimResult], fams: list[Family]) -> str:
    out = ['<h2 id="claims">Claims C1–C6: evidence and verdicts</h2>',
           '<p>Each verdict is computed from the stored errors by the rule next to it (fitted orders: '
           "least-squares slope of ln e against ln dx over the asymptotic range, 95 % confidence "
           "interval; see docs/claims.md). Nothing here is set by hand.</p>"]
    rows = []
    for c in results:
        for v in c.variants:
            lead = v.deciding
            rows.append([f'<a href="#claim-{escape(c.spec.id)}"><b>{escape(c.spec.id)}</b></a>' if lead else "",
                         escape(c.spec.statement) if lead else "",
                         escape(short_rule(c.spec)) if lead else "same rule",
                         escape(v.label),
                         verdict_badge(v.verdict, c.spec.id, lead)
                         + ("" if lead else '<br><span class="note">shown, not deciding</span>'),
                         escape(c.reason if lead else v.reason)])
    out.append(table(["claim", "statement", "rule (in full below)", "families", "verdict", "decided by"], rows))
    out.append(_findings(fams))
    for c in results:
        out.append(f'<h3 id="claim-{escape(c.spec.id)}">{escape(c.spec.id)}: {verdict_badge(c.verdict)}</h3>')
        out.append(f"<p>{escape(c.spec.statement)}</p><p><b>Rule.</b> {escape(c.rule)}</p>")
        if c.cases_missing:
            out.append(f'<p class="note">Not run in this study: {escape(", ".join(c.cases_missing))}.</p>')
        for v in c.variants:
            if not v.evidence:
                out.append(f"<p>{escape(v.label)}: {verdict_badge(v.verdict)} — {escape(v.reason)}</p>")
                continue
            second = v.evidence[0].secondary.name
            rows = [[escape(e.case), escape(e.family.method), escape(_short_options(e.family)), escape(e.levels),
                     escape(e.primary.text()), escape(e.secondary.text()), verdict_badge(e.verdict), escape(e.why)]
                    for e in v.evidence]
            out.append(f"<h4>{escape(v.label)}: {verdict_badge(v.verdict)}</h4>")
            out.append(table(["case", "method", "options", "levels n", "fitted L∞ order [95 % CI] status",
                               f"fitted {second} order [95 % CI] status", "verdict", "why"], rows))
    return "\n".join(out)


def _findings(fams: list[Family]) -> str:
    """Raw vs normalised sph-fdm at equal κ and scheme, as sentences from the stored numbers."""
    groups: dict[tuple, dict[bool, Family]] = defaultdict(dict)
    for f in fams:
        if f.method != "sph-fdm":
            continue
        r = f.resolved
        groups[(f.case, r.get("kappa"), r.get("scheme"), r.get("dt_factor"))][bool(r.get("normalize", True))] = f
    items = []
    for (case, kappa, scheme, _), pair in sorted(groups.items(), key=lambda kv: json.dumps(kv[0], default=str)):
        if True not in pair or False not in pair:
            continue
        norm, raw = pair[True], pair[False]

        def say(f: Family) -> str:
            fit = f.fit
            tail = (f"error floor at {fit.floor_value:.2e} K" if fit.status == "floor" else
                    "error growing under refinement" if fit.status == "diverging" else
                    f"fitted order {figures.fit_label(fit)}")
            return f"L∞ {sci(f.linf[-1], 2)} K at n={int(f.n[-1])}, {tail}"

        items.append(f"<li>{escape(case)}, κ = {escape(str(kappa))}, {escape(str(scheme))}: normalised "
                     f"{escape(say(norm))}; raw Morris {escape(say(raw))}.</li>")
    if not items:
        return ('<p class="note">Raw vs normalised interior: this study has no pair of sph-fdm families that '
                "differ only in normalize.</p>")
    return ("<h4>Finding: raw vs moment-normalised Morris Laplacian</h4><p>On a lattice the raw Morris weights' "
            "second moment is not 1 for most κ (≈ 1.022 at κ = 1.2 in 1D, docs/method.md), a consistency error that "
            "does not shrink with dx; the normalised operator removes it. Stored results, same κ and scheme:</p><ul>"
            + "".join(items) + "</ul>")


def _family_table(f: Family) -> str:
    p, pb = pairwise_orders(f.dx, f.linf), pairwise_orders(f.dx, f.band_linf)
    front = [r.get("front_error") for r in f.records]
    has_front = any(v is not None for v in front)
    frontv = np.array([np.nan if v is None else float(v) for v in front])
    pf = pairwise_orders(f.dx, frontv)
    dim = _dim(f.records[0])
    where = dim == 2 and any(r.get("linf_at") for r in f.records)
    regions = dim == 2 and any(r.get("corner_linf") is not None for r in f.records)
    head = ["n", "dx (m)", "dt (s)", "steps", "L∞ (K)", "p"] + (["largest error at (x, y)"] if where else []) + (
            ["L∞ corner / edge / interior (K)"] if regions else []) + [
            "L2 (K·√m)" if dim == 1 else "L2 (K·m)", "band L∞ (K)", "p band"] + (
            ["front (m)", "p front"] if has_front else []) + ["wall (s)"]
    rows = []
    for k in range(len(f.n)):
        rec = f.records[k]
        row = [str(int(f.n[k])), sci(f.dx[k]), sci(f.dt[k]), escape(str(rec.get("steps"))), sci(f.linf[k]),
               order_cell(p[k - 1]) if k else ""]
        if where:
            at = rec.get("linf_at")
            row.append(escape(f"({at[0]:.4g}, {at[1]:.4g})") if isinstance(at, list) and len(at) == 2 else "")
        if regions:
            row.append(" / ".join(sci(rec.get(k)) for k in ("corner_linf", "edge_linf", "interior_linf")))
        row += [sci(f.l2[k]), sci(f.band_linf[k]), order_cell(pb[k - 1]) if k else ""]
        if has_front:
            row += [sci(frontv[k]), order_cell(pf[k - 1]) if k else ""]
        row.append(f"{f.wall_s[k]:.3f}" if np.isfinite(f.wall_s[k]) else "n/a")
        rows.append(row)
    fits = [f"fitted L∞ order <b>{escape(figures.fit_label(f.fit))}</b> ({escape(f.fit.status)})",
            f"band L∞ order <b>{escape(figures.fit_label(f.band_fit))}</b> ({escape(f.band_fit.status)})"]
    if has_front:
        ff = metric_fit(f, "front_error")
        fits.append(f"front order <b>{escape(figures.fit_label(ff))}</b> ({escape(ff.status)})")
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
    kappa = fam.resolved.get("kappa")
    if kappa is None:
        return []
    width = band_radius(float(fam.dx[-1]), float(kappa))
    x = np.asarray(field["nodes"], float)[:, 0]
    out = [(float(x.min()), float(x.min()) + width), (float(x.max()) - width, float(x.max()))]
    a = _interface_x(record)
    if a is not None:
        out.append((a - width, a + width))
    return out


def case_section(idx: int, case: str, fams: list[Family], bad: list[dict], data: StudyData,
                  book: StyleBook) -> str:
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
    dim = _dim(first)
    out = [f'<h3 id="case-{idx}">{escape(case)}</h3>', f"<p><b>Problem.</b> {escape(what)}</p>",
           f'<p class="note">Definition: <span class="mono">{escape(case_text)}</span></p>']
    if bad:
        out.append(f'<p class="note">{len(bad)} run(s) of this case failed or went non-finite: see '
                   '<a href="#failures">Failures</a>.</p>')
    if not fams:
        return "\n".join(out)
    stefan = any(r.get("front_error") is not None for f in fams for r in f.records)
    extra = ("front_error", "front error |s − s_exact| (m)") if stefan else None
    out.append(figure(figures.convergence_figure(fams, book, extra), f"convergence on {case}",
                    "Error at t_end vs lattice spacing, one line per method family (finest-level errors "
                    "against the exact solution); fitted orders over the asymptotic range in the legend; "
                    "thin grey lines: reference slopes 1 and 2."))
    out += [_family_table(f) for f in fams]
    out += _targets_table(fams)
    if (first.get("case_tags") or {}).get("exact") is False:
        opinions = [(f, gci_opinion(f)) for f in fams]
        lines = [f"<li><b>{escape(f.label)}</b>: {escape(o.text())}</li>" for f, o in opinions if o is not None]
        if lines:
            out.append("<p><b>Second opinion without the reference.</b> Celik's GCI from each family's own three "
                       "finest levels (docs/claims.md):</p><ul>" + "".join(lines) + "</ul>")
    shown, omitted = _pick_profiles(fams)
    entries = []
    for f in shown:
        field = data.store.load_field(f.records[-1]["key"])
        if field is not None:
            entries.append((f, field))
    note = (f" Not drawn (more than {PROFILE_MAX} families): {', '.join(f.label for f in omitted)}." if omitted else "")
    if not entries:
        out.append('<p class="note">No stored field for this case (fields are kept for the finest level).</p>')
        return "\n".join(out)
    bands = _band_intervals(entries[0][0], entries[0][1], first)
    if dim == 1:
        out.append(figure(figures.profile_figure_1d(entries, book, bands), f"profile on {case}",
                        escape("Top: T(x) at t_end at each family's finest level, with the exact solution. Bottom: "
                               "pointwise |T − T_exact| (log scale); hatched: the band within 2h of a boundary or "
                               "interface (h = κ dx of the first family)." + note)))
    else:
        out.append(figure(figures.profile_figure_2d(entries, book, bands), f"midline profile on {case}",
                        escape("Midline profile at t_end and the pointwise error along it; hatched: band." + note)))
        maps = entries + [(f, fd) for f in omitted if (fd := data.store.load_field(f.records[-1]["key"])) is not None]
        widths = [band_radius(float(f.dx[-1]), float(f.resolved.get("kappa") or DEFAULT_KAPPA)) for f, _ in maps]
        n_maps = sum(fd.get("exact") is not None for _, fd in maps)
        out.append(figure(figures.error_maps_2d(maps, widths, interface_x=_interface_x(first)), f"error maps on {case}",
                        escape("|T − T_exact| at t_end (one log colour scale for all panels); dashed white: the inner edge "
                               "of the 2h band of the boundary (and of an interface); red ×: the largest error. "
                               "h = κ dx, κ = 1.2 for the methods without a kernel; every family with a stored field "
                               "is drawn; the family tables give the node of the largest error at every level."), 100 if n_maps > 1 else 55,
                        "no exact solution stored, so no pointwise error"))
    if stefan:
        exact_front = getattr(builtin, "exact_front", None) if builtin is not None else None
        fig = figures.front_figure(entries, book, np.vectorize(exact_front) if exact_front else None)
        out.append(figure(fig, f"front on {case}", "Front position s(t) and its error against the exact front."))
    return "\n".join(out)


def disorder_section(fams: list[Family]) -> str:
    """Orders and errors against jitter per Laplacian and κ (seeds grouped), the FEM P1 error at
    the same level for scale, and the table behind claim C6."""
    points = disorder_points(fams)
    out = ['<h3 id="disorder">Particle disorder: jitter, κ and the interior Laplacian</h3>']
    if not points:
        out.append('<p class="note">No run with jitter or another interior Laplacian in this study '
                   "(sphfdm study --study-file studies/disorder.toml).</p>")
        return "\n".join(out)
    fem = {}
    for f in fams:
        if f.method == "fem-p1" and not f.options:
            for n, e in zip(f.n, f.linf):
                fem[(f.case, int(n))] = float(e)
    scale = {(p.case, p.finest_n): fem[(p.case, p.finest_n)] for p in points if (p.case, p.finest_n) in fem}
    out.append(figure(figures.disorder_figure(points, scale), "disorder study",
                      escape("Interior particles jittered by up to E·dx per axis (band particles stay on the lattice). "
                             "Left: fitted L∞ order; right: finest-level L∞ error; median over the seeds, bars from "
                             "the smallest to the largest seed value; dashed orange: fem-p1 at the same n.")))
    rows = [[escape(p.case), f"{p.kappa:g}", escape(p.laplacian), f"{p.jitter:g}", str(len(p.families)),
             str(p.finest_n), escape(p.spread(p.orders)), escape(p.spread(p.finest_errors)),
             sci(scale.get((p.case, p.finest_n)))] for p in points]
    out.append(table(["case", "κ", "Laplacian", "jitter", "seeds", "finest n", "L∞ order (median [min … max])",
                      "finest L∞ (K) (median [min … max])", "fem-p1 L∞ at that n"], rows,
                     [False, True, False, True, True, True, False, False, True]))
    return "\n".join(out)


def kappa_section(fams: list[Family], book: StyleBook) -> str:
    out = ['<h3 id="kappa">Raw vs normalised interior, and κ = h/dx</h3>']
    by_case: dict[str, list[Family]] = defaultdict(list)
    for f in fams:
        if f.method == "sph-fdm" and f.resolved.get("scheme", "explicit") == "explicit" and is_lattice_eq5(f):
            by_case[f.case].append(f)
    shown = False
    for case in case_order(by_case):
        group = by_case[case]
        variants = {(f.resolved.get("kappa"), bool(f.resolved.get("normalize", True))) for f in group}
        if len(variants) < 2:
            continue
        shown = True
        group.sort(key=lambda f: (float(f.resolved.get("kappa") or 0), not f.resolved.get("normalize", True)))
        out.append(f"<h4>{escape(case)}</h4>")
        rows = [[escape(str(f.resolved.get("kappa"))), escape(str(f.resolved.get("normalize"))),
                 escape(", ".join(str(int(n)) for n in f.n)), sci(f.linf[-1]), sci(f.band_linf[-1]),
                 escape(figures.fit_label(f.fit)), escape(f.fit.status), escape(figures.fit_label(f.band_fit)),
                 escape(f.band_fit.status)] for f in group]
        out.append(table(["κ", "normalize", "levels n", "finest L∞ (K)", "finest band L∞ (K)", "L∞ order",
                           "status", "band order", "band status"], rows,
                          [True, False, False, True, True, True, False, True, False]))
        kappas = {f.resolved.get("kappa") for f in group}
        if len(kappas) >= 2:
            series = []
            for normalize, label in ((True, "normalised"), (False, "raw Morris")):
                sel = [f for f in group if bool(f.resolved.get("normalize", True)) == normalize]
                if not sel:
                    continue
                st = book.style(next((f for f in sel if not f.options), sel[0]))
                st = {**st, **({"markerfacecolor": "white", "linestyle": (0, (4, 2))} if not normalize else
                               {"markerfacecolor": st["color"], "linestyle": "-"})}
                series.append((label, st, [(float(f.resolved["kappa"]), float(f.linf[-1]),
                                            float(f.fit.order), *(
                                                (f.fit.fit.ci_low, f.fit.fit.ci_high) if f.fit.fit else (np.nan, np.nan)))
                                           for f in sel]))
            out.append(figure(figures.kappa_figure(series), f"kappa study on {case}",
                            "Left: L∞ error at the finest level vs κ; right: fitted L∞ order with its 95 % CI "
                            "(no bar: CI undefined); dashed line: order 2. Filled/solid: normalised; open/dashed: raw."))
        else:
            out.append(figure(figures.convergence_figure(group, book), f"raw vs normalised on {case}",
                            escape(f"One κ in this study (κ = {next(iter(kappas))}): raw vs normalised sph-fdm, "
                                   "error vs dx.")))
    if not shown:
        out.append('<p class="note">Not in this study: no case has sph-fdm families that differ in κ or normalize.</p>')
    return "\n".join(out)


def scheme_section(fams: list[Family], book: StyleBook) -> str:
    out = ['<h3 id="scheme">Explicit Euler vs Crank–Nicolson</h3>']
    groups: dict[tuple, list[Family]] = defaultdict(list)
    for f in fams:
        if f.method == "sph-fdm" and is_lattice_eq5(f):
            groups[(f.case, f.resolved.get("kappa"), bool(f.resolved.get("normalize", True)))].append(f)
    shown = False
    for (case, kappa, normalize), group in sorted(groups.items(), key=lambda kv: json.dumps(kv[0], default=str)):
        if len({f.resolved.get("scheme") for f in group}) < 2:
            continue
        shown = True
        out.append(f"<h4>{escape(case)} (κ = {escape(str(kappa))}, normalize = {escape(str(normalize))})</h4>")
        rows = [[escape(str(f.resolved.get("scheme"))), escape(str(f.resolved.get("dt_factor"))), str(int(f.n[-1])),
                 sci(f.dt[-1]), escape(str(f.records[-1].get("steps"))), f"{f.wall_s[-1]:.3f}", sci(f.linf[-1]),
                 escape(figures.fit_label(f.fit)), escape(figures.fit_label(f.band_fit))] for f in group]
        out.append(table(["scheme", "dt factor", "finest n", "dt (s)", "steps", "wall (s)", "L∞ (K)",
                           "L∞ order", "band order"], rows, [False, True, True, True, True, True, True, True, True]))
        out.append(figure(figures.convergence_figure(group, book), f"schemes on {case}",
                        "Error vs dx for each time scheme (explicit: dt ∝ dx², CN: dt ∝ dx)."))
    if not shown:
        out.append('<p class="note">Not in this study: no sph-fdm family was run with more than one time scheme.</p>')
    return "\n".join(out)


def work_section(fams: list[Family], book: StyleBook) -> str:
    out = ['<h3 id="work">Work–precision</h3>']
    for dim in (1, 2):
        by_case: dict[str, dict[str, Family]] = defaultdict(dict)
        for f in fams:
            if _dim(f.records[0]) != dim or not np.any(np.isfinite(f.linf)):
                continue
            current = by_case[f.case].get(f.method)
            if current is None or (current.options and not f.options):
                by_case[f.case][f.method] = f
        if not by_case:
            out.append(f'<p class="note">No {dim}D case with stored errors in this study.</p>')
            continue
        case = max(case_order(by_case), key=lambda c: (len(by_case[c]), -case_order(by_case).index(c)))
        group = sorted(by_case[case].values(), key=lambda f: f.method)
        out.append(figure(figures.work_precision_figure(group, book), f"work-precision on {case}",
                        escape(f"{dim}D, {case}: L∞ error vs stored wall time of each run, one line per method "
                               "(its default-options family). Wall times are as stored: the first run of a "
                               "process may include JIT compilation."), 75))
    cost: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for f in fams:
        if _dim(f.records[0]) == 2 and not f.options:
            cost[f.method] += [(float(r.get("dofs") or 0), float(r.get("wall_s") or 0)) for r in f.records]
    out.append(figure(figures.cost_figure(cost, book), "cost per level",
                      escape("What a level costs: wall time of every 2D run at default options against its "
                             "unknowns (the lattice size, FEM nodes, FVM cells). Explicit particle steps cost "
                             "N steps ∝ N² in 2D (dt ∝ dx²); the implicit references ∝ N^1.5 (dt ∝ dx, one "
                             "factorisation). Larger sizes (to ~10⁶ unknowns) and peak memory: "
                             "pytest tests/benchmarks/test_bench_scaling.py --benchmark-only."), 75))
    return "\n".join(out)


def failures_section(data: StudyData, bad: list[dict]) -> str:
    out = ['<h2 id="failures">Failures</h2>']
    if bad:
        rows = [[escape(r["case"]), escape(r["method"]), str(r["n"]), escape(_opts(r["options"])),
                 escape(r["status"]), escape(str(r.get("reason") or ""))] for r in bad]
        out.append(table(["case", "method", "n", "options", "status", "reason"], rows))
    else:
        out.append("<p>No run of this study failed or went non-finite.</p>")
    if data.missing:
        rows = [[escape(str(r.get("case"))), escape(str(r.get("method"))), escape(str(r.get("n"))),
                 escape(_opts(r.get("options") or {})), f'<span class="mono">{escape(str(r.get("key")))}</span>']
                for r in data.missing]
        out.append("<h4>Runs of the study missing from the store</h4>")
        out.append(table(["case", "method", "n", "options", "key"], rows))
    if data.problems:
        rows = [[f'<span class="mono">{escape(Path(p.path).name)}</span>', escape(p.kind), escape(p.detail)]
                for p in data.problems]
        out.append("<h4>Record files that do not count (corrupt or partial)</h4>")
        out.append(table(["file", "kind", "detail"], rows))
    return "\n".join(out)
