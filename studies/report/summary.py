"""Page 1 of the report, and the one-page summary on its own: the title and provenance in two
lines, the verdict table (claim, statement, verdict, the deciding evidence in one line), one figure
of the fitted orders against each claim's threshold, and the findings beside the verdicts, each
one sentence linking to its section."""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from html import escape

import numpy as np

from ..claims import ClaimResult, Evidence, FamilyRule, LosesAccuracy, SECOND_ORDER
from ..disorder import disorder_points
from ..tables import Family
from .anchors import claim_anchor
from .figures import Picture, StyleBook, order_summary_figure
from .sections import Section, StudyView
from .template import figure, table, verdict_badge

RECONSTRUCTED = ("The paper's examples after its Eq. (8) are reconstructed (cases, exact solutions and the method "
                 "beyond Eq. (8)), not the paper's own numbers")
VERDICT_ORDER = {"fails": 0, "inconclusive": 1, "holds": 2}


def short_options(f: Family) -> str:
    """The requested options of a family that differ from the defaults, short ('κ=1.5, cn')."""
    names = {"kappa": "κ"}
    return ", ".join(f"{names.get(k, k)}={v}" if k not in ("scheme",) else str(v)
                     for k, v in sorted(f.options.items())) or "defaults"


def group_name(label: str) -> str:
    """A family group's label in a few words: 'raw Morris', 'explicit beside CN', 'plugin M'."""
    if " families where the case has a Crank-Nicolson family" in label:
        return label.split(" families where")[0] + " beside CN"
    if label.startswith("plugin method "):
        return "plugin " + label.split()[2]
    return label.split(",")[0].split(" (")[0].strip()


def interval_text(e: Evidence) -> str:
    """The L∞ order that decides, with its CI and model: 'two-term 1.95 [1.90, 2.00]'."""
    m = e.primary
    if m.fit.fit is None:
        return f"L∞ no fit ({m.status})"
    lo, hi, model = m.interval(e.threshold)
    order = m.two_term.order if model == "two-term" else m.order
    ci = f"[{lo:.2f}, {hi:.2f}]" if np.isfinite(lo) and np.isfinite(hi) else "(CI n/a)"
    stall = f" {m.status}" if m.status in ("floor", "diverging") else ""
    return f"{'two-term ' if model == 'two-term' else ''}{order:.2f} {ci}{stall}"


def deciding_family(c: ClaimResult) -> Evidence | None:
    """The family that decides the claim's verdict: the first that fails, else the first that is
    inconclusive, else the one nearest its threshold (lowest CI lower bound; C1: highest upper)."""
    head = c.variants[0] if c.variants else None
    if head is None or not head.evidence or not isinstance(c.spec.rule, FamilyRule):
        return None
    for verdict in ("fails", "inconclusive"):
        found = [e for e in head.evidence if e.verdict == verdict]
        if found:
            return found[0]
    low = isinstance(c.spec.rule, LosesAccuracy)
    return max(head.evidence, key=lambda e: e.primary.interval(e.threshold)[1]) if low else \
        min(head.evidence, key=lambda e: e.primary.interval(e.threshold)[0])


def evidence_line(c: ClaimResult) -> str:
    """The deciding evidence in one line: '12 families; neumann-2d by cn, two-term 1.95 [1.90, 2.00]'."""
    if not c.cases_run:
        return "not run in this study"
    head = c.variants[0]
    e = deciding_family(c)
    if e is None:  # C6: comparisons, not families
        return head.reason.split(";")[0]
    count = f"{len(head.evidence)} famil{'y' if len(head.evidence) == 1 else 'ies'}"
    role = {"fails": "fails on", "inconclusive": "undecided on", "holds": "closest"}[e.verdict]
    return f"{count}; {role} {e.case} {e.family.method} ({short_options(e.family)}), L∞ {interval_text(e)}"


@dataclass(frozen=True)
class Finding:
    text: str
    anchor: str


def findings(view: StudyView) -> list[Finding]:
    """The findings beside the verdicts, from the stored numbers: a dimension that changes a
    verdict, a group shown beside the deciding one with another verdict (raw Morris, explicit
    families), the families that leave a claim undecided, Eq. 5's floor under disorder, failures."""
    out = []
    for c in view.claims:
        a = claim_anchor(c.spec.id)
        if c.dimension_finding:
            out.append(Finding(c.dimension_finding + ".", a))
        beside = [(group_name(v.label), v.verdict, sum(e.verdict == v.verdict for e in v.evidence), len(v.evidence))
                  for v in c.variants[1:] if v.evidence and v.verdict != c.verdict]
        if beside:
            plural = {"holds": "hold", "fails": "fail", "inconclusive": "are undecided"}[c.verdict]
            out.append(Finding(f"{c.spec.id}, shown beside the deciding families (which {plural}): " + "; ".join(
                f"{name} {verdict} on {k} of {n}" for name, verdict, k, n in beside) + ".", a))
        unsure = [e for e in (c.variants[0].evidence if c.variants else ()) if e.verdict == "inconclusive"]
        if c.verdict == "inconclusive" and unsure and isinstance(c.spec.rule, FamilyRule):
            named = ", ".join(f"{e.case} {e.family.method} ({short_options(e.family)})" for e in unsure[:3])
            more = f" and {len(unsure) - 3} more" if len(unsure) > 3 else ""
            out.append(Finding(f"{c.spec.id} is undecided on {len(unsure)} of {len(c.variants[0].evidence)} families: "
                               f"{named}{more}.", a))
    jittered = [p for p in disorder_points(view.families) if p.laplacian == "eq5" and p.jitter > 0]
    floors = [p for p in jittered for f in p.families if f.fit.status == "floor"]
    if floors:
        total = sum(len(p.families) for p in jittered)
        jit = sorted({p.jitter for p in floors})
        out.append(Finding(f"Eq. 5 with jittered particles: {len(floors)} of {total} families reach an error floor"
                           + (f" (jitter {', '.join(f'{j:g}' for j in jit)})" if jit else "")
                           + " — disorder leaves an error that refinement does not remove.", "C6"
                           if any(c.spec.id == "C6" for c in view.claims) else "disorder"))
    if view.failures or view.data.missing:
        out.append(Finding(f"{len(view.failures)} run(s) failed or went non-finite and {len(view.data.missing)} "
                           "of the study's runs are missing from the store.", "failures"))
    return out


@dataclass(frozen=True)
class SummaryData:
    title: str
    provenance: tuple[str, str]
    rows: list[tuple[ClaimResult, str]]
    aside: dict[str, list[tuple[str, str]]]  # claim id -> (label, verdict) of groups shown beside
    figure: Picture | None
    findings: list[Finding]
    href: str


def _provenance(view: StudyView) -> tuple[str, str]:
    records = view.records
    status: dict[str, int] = defaultdict(int)
    for r in records:
        status[r["status"]] += 1
    m = view.data.manifest
    runs = len(m.get("runs", [])) if m else len(records)
    stamps = sorted(r.get("timestamp_utc") or "" for r in records)
    cases = len({r["case"] for r in records})
    methods = len({r["method"] for r in records})

    def values(key: str) -> str:
        found = sorted({str(r.get(key)) for r in records})
        return found[0] if len(found) == 1 else f"{len(found)} different"
    dirty = {r.get("git_dirty") for r in records}
    first = (f"{runs} runs of {cases} cases × {methods} methods ({', '.join(f'{k} {v}' for k, v in sorted(status.items()))}"
             + (f", {len(view.data.missing)} missing" if view.data.missing else "")
             + f"), stored {stamps[0][:16].replace('T', ' ')} … {stamps[-1][:16].replace('T', ' ')} UTC, "
             f"from the store {view.data.store.path}; no solver was run for this report.")
    second = (f"sphfdm {values('sphfdm_version')}, commit {values('git_commit')[:12]}"
              + (" with uncommitted changes" if True in dirty else "")
              + f", Python {values('python_version')}, NumPy {values('numpy_version')}, on {values('machine_node')}. "
              + RECONSTRUCTED + ".")
    return first, second


class SummarySection(Section):
    anchor, name = "summary", "Summary"

    def head(self, view: StudyView) -> str:
        return (f'<h1 id="{self.anchor}">SPH-FDM verification report — study “{escape(view.data.name)}”</h1>')

    def collect(self, view: StudyView) -> SummaryData:
        aside = {c.spec.id: [(group_name(v.label), v.verdict) for v in c.variants[1:] if v.evidence]
                 for c in view.claims}
        return SummaryData(view.data.name, _provenance(view), [(c, evidence_line(c)) for c in view.claims], aside,
                           order_summary_figure(summary_rows(view.claims)), findings(view), view.href)

    def render(self, d: SummaryData, book: StyleBook) -> list[str]:
        rows = []
        for c, line in d.rows:
            beside = "".join(f'<br><span class="note">{escape(label)}: {verdict_badge(v, c.spec.id, False)}</span>'
                             for label, v in d.aside[c.spec.id])
            rows.append([f'<a href="{escape(d.href)}#{claim_anchor(c.spec.id)}"><b>{escape(c.spec.id)}</b></a>',
                         escape(c.spec.statement), verdict_badge(c.verdict, c.spec.id, True) + beside, escape(line)])
        out = [f'<p class="provenance">{escape(d.provenance[0])}<br>{escape(d.provenance[1])}</p>',
               table(["claim", "statement", "verdict", "deciding evidence"], rows, cls="verdicts"),
               figure(d.figure, "fitted orders against the thresholds",
                      "Fitted L∞ order of every judged family with its deciding 95 % CI, one row per claim and family "
                      "group, against the claim's threshold (black bar): second order holds when the whole CI lies "
                      "right of the bar, C1 when it lies left. Filled circles hold, open squares are undecided, "
                      "crosses fail.")]
        if d.findings:
            out.append('<b>Findings</b><ul class="findings">' + "".join(
                f'<li>{escape(f.text)} <a href="{escape(d.href)}#{escape(f.anchor)}">→ {escape(f.anchor)}</a></li>'
                for f in d.findings) + "</ul>")
        return out


def summary_rows(claims: list[ClaimResult]) -> list[tuple[str, list[float], list[tuple[float, float, float, str]]]]:
    """(row label, its thresholds, [(order, CI low, CI high, verdict)]) per claim and family group
    (its families by dimension, 1D first), for ``order_summary_figure``: the L∞ metric's deciding
    interval of each family."""
    rows = []
    for c in claims:
        if not isinstance(c.spec.rule, FamilyRule):
            continue
        for v in c.variants:
            if not v.evidence:
                continue
            points = []
            for e in sorted(v.evidence, key=lambda e: e.family.dim):
                lo, hi, model = e.primary.interval(e.threshold)
                order = e.primary.two_term.order if model == "two-term" else e.primary.order
                points.append((order, lo, hi, e.verdict))
            dims = "/".join(f"{d}D" for d in sorted({e.family.dim for e in v.evidence}))
            group = "" if v.deciding else " " + group_name(v.label)
            rows.append((f"{c.spec.id}{group}, {dims} ({len(points)})",
                         sorted({float(e.threshold or SECOND_ORDER) for e in v.evidence}), points))
    return rows
