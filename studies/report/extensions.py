"""The report's extensions section: the nonlinear cases (radiating walls, k(T), rho_c(T)).

They decide none of the paper's claims (the paper's method is linear), but a reader wants to
know whether second order survives the nonlinearity. So every family of a nonlinear case
(``Family.nonlinear``, from ``case_tags.nonlinear``) is judged by the rule of C2
(``claims.SecondOrder``: the L∞ and band L∞ fitted orders with their 95 % CIs, ≥ 1.8), with the
same fits the claims use, and shown in one figure and one table. docs/report.md describes it.
"""
from __future__ import annotations

from dataclasses import dataclass
from html import escape

from ..claims import SECOND_ORDER, Evidence, SecondOrder
from .anchors import case_anchor
from .figures import Picture, StyleBook, order_summary_figure
from .sections import Section, StudyView, case_order
from .summary import short_options
from .template import figure, table, verdict_badge

RULE = SecondOrder()
"""The rule the extensions are judged by: C2's (second order in L∞ and the band L∞)."""


@dataclass(frozen=True)
class ExtensionsData:
    evidence: list[Evidence]      # every family of a nonlinear case, in case order
    figure: Picture | None


def nonlinear_families(view: StudyView) -> list:
    """The families of nonlinear cases, in report case order, then by method and options."""
    fams = [f for f in view.families if f.nonlinear]
    rank = {c: i for i, c in enumerate(case_order({f.case for f in fams}))}
    return sorted(fams, key=lambda f: (rank[f.case], f.method, f.label))


def _interval(e: Evidence) -> tuple[float, float, float]:
    lo, hi, model = e.primary.interval(e.threshold)
    return (e.primary.two_term.order if model == "two-term" else e.primary.order), lo, hi


class ExtensionsSection(Section):
    anchor, name = "extensions", "Extensions — nonlinear problems"

    def shown(self, view: StudyView) -> bool:
        return any(f.nonlinear for f in view.families)

    def collect(self, view: StudyView) -> ExtensionsData:
        evidence = [RULE.judge(f) for f in nonlinear_families(view)]
        rows: dict[str, list] = {}
        for e in evidence:
            rows.setdefault(e.case, []).append((*_interval(e), e.verdict))
        picture = order_summary_figure([(f"{case} ({len(points)})", [SECOND_ORDER], points)
                                        for case, points in rows.items()])
        return ExtensionsData(evidence, picture)

    def render(self, d: ExtensionsData, book: StyleBook) -> list[str]:
        lead = ("<p>Cases beyond the paper's linear method: radiating walls (flux εσ(T⁴ − T∞⁴), T in K) and a "
                "conductivity or heat capacity that depends on T. They decide no claim; each family is judged by "
                "C2's rule (the L∞ and band L∞ fitted orders with their 95 % CIs against 1.8, the same fits as the "
                "claims), so that the table says whether second order survives the nonlinearity.</p>")
        rows = []
        for e in d.evidence:
            f = e.family
            order, lo, hi = _interval(e)
            rows.append([f'<a href="#{case_anchor(f.case)}">{escape(f.case)}</a>', escape(", ".join(f.nonlinear)),
                         "steady" if f.steady else "transient", escape(f.method), escape(short_options(f)),
                         escape(", ".join(str(int(n)) for n in f.n)),
                         f"{order:.2f} [{lo:.2f}, {hi:.2f}]", verdict_badge(e.verdict, "", False), escape(e.why)])
        return [lead,
                figure(d.figure, "fitted orders of the nonlinear cases",
                       "Fitted L∞ order of every family of each nonlinear case with its 95 % CI, against C2's threshold "
                       "1.8 (black bar). Filled circles hold, open squares are undecided, crosses fail.",
                       "no nonlinear family with a fit"),
                table(["case", "nonlinear", "", "method", "options", "levels", "p∞ [95 % CI]", "second order", "why"],
                      rows)]
