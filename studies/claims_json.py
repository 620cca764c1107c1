"""The claims table as data: ``sphfdm claims --json`` and the report's ``<study>.claims.json``.

A JSON array with one object per claim: ``claim`` (its id, e.g. C1), ``statement``, ``verdict`` (holds,
fails, inconclusive), ``rule`` (the rule's full text), ``reason``, ``cases_run``,
``cases_missing`` and ``evidence``: one object per run family with ``case``, ``method``,
``options`` (as requested), ``levels``, ``fitted_order``, ``ci_low``, ``ci_high`` (of the L∞
order; null where there is no fit), ``status``, ``used`` (whether the family decides the verdict:
the raw Morris families of sph-fdm are shown but do not decide), ``variant``, ``verdict``, ``why``,
and the second metric as ``secondary`` {``metric``, ``fitted_order``, ``ci_low``, ``ci_high``,
``status``}. Each metric object also has ``decided_by`` ("power": the one-power fit above, or
"two-term": the two-term fit e = C dx^p (1 + D dx), see docs/claims.md) and ``two_term``
(null, or {``order``, ``ci_low``, ``ci_high``, ``D``, ``f_statistic``, ``f_critical``,
``warranted``}); the evidence object repeats the L∞ ones as ``decided_by`` and ``two_term``, and
has ``threshold`` (the order the family was judged against: 1.8 for second order, the case's
declared order less 0.2 on a case with a corner singularity, 1.5 for C1; null for C6) and
``expected_order`` (the case's declared order, or null).
"""
from __future__ import annotations

import math

from .claims import CLAIMS, ClaimResult, ClaimSpec, Metric, evaluate_claims
from .tables import families


def _number(value: float) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


def _two_term(m: Metric) -> dict | None:
    t = m.two_term
    if t is None:
        return None
    return {"order": _number(t.order), "ci_low": _number(t.ci_low), "ci_high": _number(t.ci_high),
            "D": _number(t.correction), "f_statistic": _number(t.f_statistic), "f_critical": _number(t.f_critical),
            "warranted": t.warranted}


def _metric(m: Metric) -> dict:
    lo, hi = m.ci
    return {"metric": m.key, "fitted_order": _number(m.order), "ci_low": _number(lo), "ci_high": _number(hi),
            "status": m.status, "decided_by": m.interval()[2], "two_term": _two_term(m)}


def claim_objects(results: list[ClaimResult]) -> list[dict]:
    out = []
    for result in results:
        evidence = []
        for variant in result.variants:
            for e in variant.evidence:
                primary = _metric(e.primary)
                evidence.append({"case": e.case, "method": e.family.method, "options": dict(e.family.options),
                                 "levels": [int(n) for n in e.family.n],
                                 "fitted_order": primary["fitted_order"], "ci_low": primary["ci_low"],
                                 "ci_high": primary["ci_high"], "status": primary["status"],
                                 "used": variant.deciding, "variant": variant.label, "verdict": e.verdict,
                                 "decided_by": primary["decided_by"], "two_term": primary["two_term"],
                                 "why": e.why, "secondary": _metric(e.secondary),
                                 "threshold": _number(e.threshold), "expected_order": _number(e.expected_order)})
        out.append({"claim": result.spec.id, "statement": result.spec.statement, "verdict": result.verdict,
                    "rule": result.rule, "reason": result.reason,
                    "cases_run": list(result.cases_run), "cases_missing": list(result.cases_missing),
                    "by_dimension": [{"dim": v.dim, "verdict": v.verdict, "reason": v.reason, "families": v.families}
                                     for v in result.by_dimension],
                    "evidence": evidence})
    return out


def study_claims(data, claims: tuple[ClaimSpec, ...] = CLAIMS) -> list[dict]:
    """The claims of a study loaded by ``studies.report.load_study`` (as the report computes them)."""
    return claim_objects(evaluate_claims(families(data.records), claims))
