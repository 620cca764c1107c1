"""The claims: in the main part one section per claim (its rule in two sentences, one figure that
carries the evidence, a compact table of the deciding families), and in the appendix the evidence
of every family under every claim, with the raw-vs-normalised and per-dimension findings."""
from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass
from html import escape

from ..claims import METRIC_NAMES, ClaimResult, FamilyRule, MoreRobust
from ..disorder import comparisons, disorder_points
from ..tables import Family
from .anchors import claim_anchor, family_anchor
from .figures import Picture, StyleBook, claim_evidence_figure, disorder_figure, fit_label
from .sections import Section, StudyView
from .summary import interval_text, short_options
from .template import details, figure, sci, table, verdict_badge

EVIDENCE_PANELS = 16
"""The most deciding families drawn in a claim's figure (every one is in its table)."""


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


class EvidenceSection(Section):
    """Appendix A: every claim's full rule and the evidence of each family under it."""

    anchor = "evidence"

    def title(self, view: StudyView) -> str:
        return f"Appendix A — {claims_span(view.claims)}: evidence per family"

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
                rows.append([f'<a href="#{claim_anchor(c.spec.id)}"><b>{escape(c.spec.id)}</b></a>' if lead else "",
                             escape(v.label), verdict_badge(v.verdict, c.spec.id, lead)
                             + ("" if lead else '<br><span class="note">shown, not deciding</span>'),
                             escape(c.reason if lead else v.reason) + (_dimensions_line(c) if lead else "")])
        out.append(details("Every claim's verdict with its full reason",
                           table(["claim", "families", "verdict", "decided by"], rows), open_=True))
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
        rows = [[_family_link(e.family, escape(e.case)), escape(e.family.method), escape(_short_options(e.family)),
                 escape(e.levels), escape(e.primary.text()), escape(e.secondary.text()), verdict_badge(e.verdict),
                 escape(e.why)] for e in v.evidence]
        out.append(details(f"{escape(v.label)}: {verdict_badge(v.verdict)} — {len(v.evidence)} families",
                           table(["case", "method", "options", "levels n", "fitted L∞ order [95 % CI] status",
                                  f"fitted {second} order [95 % CI] status", "verdict", "why"], rows)))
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


def _family_link(f: Family, text: str) -> str:
    """``text`` (HTML) linking to the family's every-level table in the appendix."""
    return f'<a href="#{family_anchor(f.case, f.method, f.options)}">{text}</a>'


@dataclass(frozen=True)
class ClaimView:
    result: ClaimResult
    figure: Picture | None
    drawn: int                       # deciding families drawn (at most EVIDENCE_PANELS)
    rows: list[list[str]]            # the compact table, cells HTML


class ClaimsSection(Section):
    """The main part's claims: one subsection per claim, anchored #C1, #C2, ..."""

    anchor, name = "claims", "Claims"

    def title(self, view: StudyView) -> str:
        return claims_span(view.claims)

    def entries(self, view: StudyView) -> list[tuple[str, str]]:
        return [(claim_anchor(c.spec.id), f"{c.spec.id} — {c.verdict}") for c in view.claims]

    def collect(self, view: StudyView) -> list[ClaimView]:
        return [_claim_view(c, view) for c in view.claims]

    def render(self, claims: list[ClaimView], book: StyleBook) -> list[str]:
        out = ['<p class="note">Each claim: its rule in two sentences, the figure that carries its evidence, and '
               'one row per deciding family. The full rule, every family\'s reason and the groups shown beside: '
               '<a href="#evidence">Appendix A</a>; every level of a family: its link.</p>']
        for cv in claims:
            out.append(_render_claim(cv))
        return out


def _rule_sentences(c: ClaimResult) -> str:
    """The rule in two sentences: what one family must show, and how the families combine."""
    first = c.spec.rule.short(c.spec)
    first = first[0].upper() + first[1:] + "."
    if isinstance(c.spec.rule, MoreRobust):
        return first + " Holds if Eq. 5 is more robust at every such point, fails if it is less robust at one."
    return first + (" The claim fails if any deciding family fails, is inconclusive if any is undecided or none "
                    "was run, and holds otherwise.")


def _claim_view(c: ClaimResult, view: StudyView) -> ClaimView:
    head = c.variants[0] if c.variants and c.variants[0].deciding else None
    if isinstance(c.spec.rule, MoreRobust):
        fams = [f for f in view.families if f.method == c.spec.method and f.case in c.spec.cases]
        points = disorder_points(fams)
        rows = [[escape(cmp.eq5.case), f"{cmp.eq5.kappa:g}", f"{cmp.eq5.jitter:g}", str(cmp.eq5.finest_n),
                 escape(cmp.eq5.spread(cmp.eq5.finest_errors)), escape(cmp.eq4.spread(cmp.eq4.finest_errors)),
                 verdict_badge({"eq5 more robust": "holds", "eq5 less robust": "fails"}.get(cmp.outcome,
                                                                                           "inconclusive"))]
                for cmp in comparisons(points)]
        return ClaimView(c, disorder_figure(points, {}) if points else None, 0, rows)
    evidence = list(head.evidence) if head else []
    second = c.spec.rule.secondary if isinstance(c.spec.rule, FamilyRule) else "band_linf"
    mark = {"holds": "✓", "fails": "✗", "inconclusive": "?"}
    entries = [(e.family, second, f"{e.case}, {short_options(e.family)}", f"{interval_text(e)} {mark[e.verdict]}")
               for e in evidence[:EVIDENCE_PANELS]]
    rows = [[_family_link(e.family, escape(e.case)), escape(e.family.method), escape(short_options(e.family)),
             escape(e.levels), escape(interval_text(e)), escape(e.secondary.text()), verdict_badge(e.verdict)]
            for e in evidence]
    return ClaimView(c, claim_evidence_figure(entries, StyleBook([e.family for e in evidence])), len(entries), rows)


def _render_claim(cv: ClaimView) -> str:
    c = cv.result
    a = claim_anchor(c.spec.id)
    out = [f'<h3 id="{a}">{escape(c.spec.id)} {verdict_badge(c.verdict, c.spec.id, True)}</h3>',
           f"<p><b>{escape(c.spec.statement)}</b></p>", f"<p><b>Rule.</b> {escape(_rule_sentences(c))}</p>"]
    if len(c.by_dimension) > 1:
        out.append('<p class="note">By dimension: ' + " · ".join(
            f"{v.dim}D {verdict_badge(v.verdict)} ({v.families})" for v in c.by_dimension)
            + (f" — {escape(c.dimension_finding)}." if c.dimension_finding else "") + "</p>")
    if c.cases_missing:
        out.append(f'<p class="note">Not run in this study: {escape(", ".join(c.cases_missing))}.</p>')
    if isinstance(c.spec.rule, MoreRobust):
        out.append(figure(cv.figure, f"disorder evidence of {c.spec.id}",
                          escape("Look at the right panel: eq5 (blue circles) should lie below eq4 (vermillion "
                                 "squares) at every jitter; the bars span the seeds. Left: the fitted L∞ order of "
                                 "each; dashed: order 2."), "no jittered runs in this study"))
        if cv.rows:
            out.append(table(["case", "κ", "jitter", "finest n", "eq5 finest L∞ (K)", "eq4 finest L∞ (K)",
                              "verdict"], cv.rows, [False, True, True, True, False, False, False]))
    else:
        second = METRIC_NAMES.get(c.spec.rule.secondary, c.spec.rule.secondary)
        n = len(cv.rows)
        more = f" The first {cv.drawn} of {n} are drawn; the table lists all." if cv.drawn < n else ""
        out.append(figure(cv.figure, f"convergence of the deciding families of {c.spec.id}",
                          escape(f"One panel per deciding family: L∞ error (filled, solid) and {second} error (open, "
                                 "dashed) against dx; dotted grey: slope 2 through the finest point. A line parallel "
                                 f"to the guide is second order; the title gives the deciding fitted L∞ slope with its "
                                 f"95 % CI and the verdict (✓ holds, ? undecided, ✗ fails).{more}"), "no deciding family in this study"))
        if cv.rows:
            out.append(table(["case", "method", "options", "levels n", "L∞ order [95 % CI]",
                              f"{second} order [95 % CI] status", "verdict"], cv.rows))
    for v in c.variants:
        if not v.deciding or v is not c.variants[0]:
            out.append(f'<p class="note">Shown beside, not deciding — {escape(v.label)}: '
                       f"{verdict_badge(v.verdict, c.spec.id, False)} ({len(v.evidence)} families; "
                       f'<a href="#claim-{escape(c.spec.id)}">evidence</a>).</p>')
    return '<div class="claim">' + "\n".join(out) + "</div>"
