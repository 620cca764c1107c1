"""The claims section: every claim the report is given, its rule, evidence and verdict, and the
stored raw-vs-normalised finding beside them."""
from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass
from html import escape

from ..claims import ClaimResult
from ..tables import Family
from .figures import StyleBook, fit_label
from .sections import Section, StudyView
from .template import sci, table, verdict_badge


def claims_span(results: list[ClaimResult]) -> str:
    """'Claims C1–C6' from the ids of the claims given (first to last)."""
    ids = [c.spec.id for c in results]
    return "Claims" + ("" if not ids else f" {ids[0]}" if len(ids) == 1 else f" {ids[0]}–{ids[-1]}")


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


@dataclass(frozen=True)
class ClaimsData:
    results: list[ClaimResult]
    pairs: list[tuple[str, object, object, Family, Family]]  # case, κ, scheme, normalised, raw


class ClaimsSection(Section):
    anchor = "claims"

    def title(self, view: StudyView) -> str:
        return claims_span(view.claims)

    def heading(self, view: StudyView) -> str:
        return f"{self.title(view)}: evidence and verdicts"

    def collect(self, view: StudyView) -> ClaimsData:
        """The verdicts, and the sph-fdm families that differ only in normalize (same κ, scheme, dt factor)."""
        groups: dict[tuple, dict[bool, Family]] = defaultdict(dict)
        for f in view.families:
            if f.method == "sph-fdm":
                key = (f.case, f.option("kappa"), f.option("scheme"), f.option("dt_factor"))
                groups[key][bool(f.option("normalize"))] = f
        ordered = sorted(groups.items(), key=lambda kv: json.dumps(kv[0], default=str))
        pairs = [(case, kappa, scheme, pair[True], pair[False])
                 for (case, kappa, scheme, _), pair in ordered if True in pair and False in pair]
        return ClaimsData(view.claims, pairs)

    def render(self, d: ClaimsData, book: StyleBook) -> list[str]:
        out = ['<p>Each verdict is computed from the stored errors by the rule next to it (fitted orders: '
               "least-squares slope of ln e against ln dx over the asymptotic range, 95 % confidence "
               "interval; see docs/claims.md). Nothing here is set by hand.</p>"]
        rows = []
        for c in d.results:
            for v in c.variants:
                lead = v.deciding
                rows.append([f'<a href="#claim-{escape(c.spec.id)}"><b>{escape(c.spec.id)}</b></a>' if lead else "",
                             escape(c.spec.statement) if lead else "",
                             escape(c.spec.rule.short(c.spec)) if lead else "same rule",
                             escape(v.label),
                             verdict_badge(v.verdict, c.spec.id, lead)
                             + ("" if lead else '<br><span class="note">shown, not deciding</span>'),
                             escape(c.reason if lead else v.reason) + (_dimensions_line(c) if lead else "")])
        out.append(table(["claim", "statement", "rule (in full below)", "families", "verdict", "decided by"], rows))
        out.append(_dimension_findings(d.results))
        out.append(_findings(d.pairs))
        for c in d.results:
            out += _claim(c)
        return out


def _claim(c: ClaimResult) -> list[str]:
    """One claim in full: statement, rule, and a table of evidence per variant."""
    out = [f'<h3 id="claim-{escape(c.spec.id)}">{escape(c.spec.id)}: {verdict_badge(c.verdict)}</h3>',
           f"<p>{escape(c.spec.statement)}</p><p><b>Rule.</b> {escape(c.rule)}</p>"]
    if c.cases_missing:
        out.append(f'<p class="note">Not run in this study: {escape(", ".join(c.cases_missing))}.</p>')
    if len(c.by_dimension) > 1:
        out.append("<p><b>By dimension</b> (the same rule on the deciding families of one dimension):</p><ul>"
                   + "".join(f"<li>{v.dim}D: {verdict_badge(v.verdict)} — {escape(v.reason)}</li>"
                             for v in c.by_dimension) + "</ul>")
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
    return out


def _dimensions_line(c: ClaimResult) -> str:
    """'<br>by dimension: 1D holds · 3D inconclusive' when the claim's families span dimensions."""
    if len(c.by_dimension) < 2:
        return ""
    return ('<br><span class="note">by dimension: '
            + " · ".join(f"{v.dim}D {escape(v.verdict)}" for v in c.by_dimension) + "</span>")


def _dimension_findings(results: list[ClaimResult]) -> str:
    """The claims whose verdict differs between dimensions, one sentence each (empty if none)."""
    found = [c for c in results if c.dimension_finding]
    if not found:
        return ""
    return ("<h4>Finding: the dimension changes a verdict</h4><ul>"
            + "".join(f'<li><a href="#claim-{escape(c.spec.id)}">{escape(c.dimension_finding)}</a>: '
                      + escape("; ".join(f"{v.dim}D: {v.reason}" for v in c.by_dimension))
                      + "</li>" for c in found) + "</ul>")


def _findings(pairs: list[tuple[str, object, object, Family, Family]]) -> str:
    """Raw vs normalised sph-fdm at equal κ and scheme, as sentences from the stored numbers."""
    if not pairs:
        return ('<p class="note">Raw vs normalised interior: this study has no pair of sph-fdm families that '
                "differ only in normalize.</p>")

    def say(f: Family) -> str:
        fit = f.fit
        tail = (f"error floor at {fit.floor_value:.2e} K" if fit.status == "floor" else
                "error growing under refinement" if fit.status == "diverging" else
                f"fitted order {fit_label(fit)}")
        return f"L∞ {sci(f.linf[-1], 2)} K at n={int(f.n[-1])}, {tail}"

    items = [f"<li>{escape(case)}, κ = {escape(str(kappa))}, {escape(str(scheme))}: normalised "
             f"{escape(say(norm))}; raw Morris {escape(say(raw))}.</li>" for case, kappa, scheme, norm, raw in pairs]
    return ("<h4>Finding: raw vs moment-normalised Morris Laplacian</h4><p>On a lattice the raw Morris weights' "
            "second moment is not 1 for most κ (≈ 1.022 at κ = 1.2 in 1D, docs/method.md), a consistency error that "
            "does not shrink with dx; the normalised operator removes it. Stored results, same κ and scheme:</p><ul>"
            + "".join(items) + "</ul>")
