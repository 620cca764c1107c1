"""The paper's claims (docs/claims.md) as data, judged by rule objects on stored run families.

A claim is a ``ClaimSpec``: its id, statement, the method it is about and its rule; its cases are
the registered cases that name it (``Case.claims``). A rule is an object: ``SecondOrder`` and
``LosesAccuracy`` judge one family at a time (``judge(family)``), ``MoreRobust`` compares
families (``judge(families)``); each writes its own rule text. Verdicts come only from stored
numbers: each run family (``studies.tables.families``, one (case, method, options) over its
levels) carries the least-squares order of its errors over the
asymptotic range with a 95 % confidence interval and a status (asymptotic, pre-asymptotic,
floor, diverging, insufficient) from ``studies.orders.asymptotic_fit``. A rule turns those into
a verdict per family, and the families of a claim into the claim's verdict:

* **Second order** (``SecondOrder``, C2–C5, C7; threshold ``SECOND_ORDER`` = 1.8, i.e. second
  order within 0.2; on a case that declares a lower ``Case.expected_order`` p_e, a corner
  singularity, the threshold is p_e − 0.2, the same margin below the order theory predicts). For each family two metrics are fitted: the L∞ error and the boundary-band L∞ error (C5: the
  temperature L∞ and the front-position error |s − s_exact|).

  - *fails* if either metric is at an error floor or diverging, or either CI upper bound is
    below 1.8 (the order is below 1.8 with 95 % confidence);
  - *holds* if both CI lower bounds are ≥ 1.8;
  - *inconclusive* otherwise: the CI straddles 1.8, or it is undefined (two levels), or a metric
    has no stored errors (no exact solution).

* **Two-term fallback** (both rules): when a metric's one-power CI straddles the threshold (or is
  undefined) and the metric has not stalled, the two-term fit e = C dx^p (1 + D dx) over its
  range (``studies.orders.two_term_range``: every level, less the coarse ones the fit of the
  finer levels misses by more than 2^0.25; 4 levels or more) decides instead, if its second term
  is warranted (F test at 5 %); the same thresholds apply to its CI. One power cannot describe a
  family whose O(dx^3) boundary term is still visible (neumann-2d, composite-2d: docs/claims.md);
  fitting the next term of the expansion is how that is settled without levels no machine here
  can afford.

* **Loses accuracy** (``LosesAccuracy``, C1; threshold ``LOW_ORDER`` = 1.5), on the L∞ error:

  - *holds* if the status is floor or diverging, or the CI upper bound is below 1.5;
  - *fails* if the CI lower bound is ≥ 1.5 (the truncated kernel converges at ≥ 1.5 there);
  - *inconclusive* otherwise.

* **More robust** (``MoreRobust``, C6): the disorder rule of ``studies.disorder``.

* A claim's verdict over its families: *fails* if any family fails, else *inconclusive* if any
  is inconclusive or none was run, else *holds*. Claims about ``sph-fdm`` are decided by its
  normalised-interior families (the suite's default, every κ and time scheme); its raw Morris
  families (normalize=False, the paper-literal operator) get their own verdict by the same rule,
  shown beside the deciding one: that the raw operator stalls is a finding, not a footnote.
* **Time-accurate evidence** (C2–C5 are claims about the spatial discretisation): on a case
  where the study has a Crank–Nicolson family of the claim's method, an explicit or backward
  Euler family with otherwise the same options does not decide unless it fails; it is shown
  beside with its own verdict. Explicit Euler at dt ∝ dx² has a time error of the same order as
  the spatial error and, on neumann-2d, of the opposite sign and another shape, so the L∞ of the
  sum is erratic for several levels (docs/claims.md); CN at dt ∝ dx leaves a time error 12–1400x
  below the spatial one (``sphfdm decompose``, 2D cases, n = 33–129).
* Methods of installed plugins that ran on a claim's cases are judged by the same rule and shown
  beside the deciding families, without deciding the claim.
* Cases of a claim that were not run are listed; the verdict is over the cases that were run.
* Cases without an exact solution are measured against a FEM P2 reference whose Richardson
  error estimate is stored with each run; a family counts only if every run's L∞ error is at
  least ``REFERENCE_MARGIN`` (50) times that estimate, else a verdict of *holds* becomes
  *inconclusive* ("reference not accurate enough").
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..core import registry
from ..core.schemes import SCHEMES
from .disorder import disorder_points, is_lattice_eq5, more_robust_verdict
from .orders import AsymptoticFit, TwoTermFit, asymptotic_fit, two_term_range
from .tables import Family

SECOND_ORDER = 1.8
LOW_ORDER = 1.5
SECOND = 2.0
"""The order a threshold of the second-order rule falls short of by its margin (SECOND − SECOND_ORDER)."""
REFERENCE_MARGIN = 50.0
STALLED = ("floor", "diverging")

METRIC_NAMES = {"linf": "L∞", "band_linf": "band L∞", "front_error": "front |s − s_exact|"}


# ----------------------------------------------------------------------------------------------
# the numbers a rule reads


@dataclass(frozen=True)
class Metric:
    """One fitted error metric of a family."""

    key: str
    fit: AsymptoticFit
    two_term: TwoTermFit | None = None
    threshold: float = SECOND_ORDER  # of the claim's rule: decides which fit's CI is used

    @property
    def name(self) -> str:
        return METRIC_NAMES.get(self.key, self.key)

    @property
    def order(self) -> float:
        return self.fit.fit.order if self.fit.fit is not None else math.nan

    @property
    def ci(self) -> tuple[float, float]:
        f = self.fit.fit
        return (f.ci_low, f.ci_high) if f is not None else (math.nan, math.nan)

    @property
    def status(self) -> str:
        return self.fit.status

    def interval(self, threshold: float | None = None) -> tuple[float, float, str]:
        """(CI low, CI high, model) that decides against ``threshold`` (default the rule's): the
        one-power fit's ("power"), or the two-term fit's ("two-term") when the former straddles
        the threshold or is undefined, the metric has not stalled and the second term is warranted."""
        threshold = self.threshold if threshold is None else threshold
        lo, hi = self.ci
        straddles = not (np.isfinite(lo) and np.isfinite(hi)) or lo < threshold <= hi
        t = self.two_term
        if straddles and self.fit.fit is not None and self.status not in STALLED and t is not None and t.warranted:
            return t.ci_low, t.ci_high, "two-term"
        return lo, hi, "power"

    def text(self) -> str:
        """'2.07 [1.93, 2.20] asymptotic' or 'no fit', plus the two-term fit when it decides."""
        f = self.fit.fit
        if f is None:
            return f"no fit ({self.fit.status})"
        lo, hi = self.ci
        ci = f"[{lo:.2f}, {hi:.2f}]" if np.isfinite(f.half_width) else "(CI n/a, 2 levels)"
        extra = f"; {self.two_term}" if self.interval()[2] == "two-term" else ""
        return f"{f.order:.2f} {ci} {self.fit.status}{extra}"


def _values(family: Family, key: str) -> np.ndarray:
    if key == "linf":
        return family.linf
    if key == "band_linf":
        return family.band_linf
    return np.array([np.nan if r.get(key) is None else r[key] for r in family.records], dtype=float)


def metric_fit(family: Family, key: str) -> AsymptoticFit:
    """The asymptotic fit of one stored metric of ``family`` (the tables' fits for linf/band)."""
    if key == "linf":
        return family.fit
    if key == "band_linf":
        return family.band_fit
    if len(family.records) < 2:
        return AsymptoticFit(None, "insufficient", "fewer than two levels", (), (), (), False, None,
                             np.array([]))
    return asymptotic_fit(family.dx, _values(family, key), labels=list(family.n))


def metric(family: Family, key: str, threshold: float = SECOND_ORDER) -> Metric:
    """One metric of ``family``: its asymptotic fit and, unless it stalled, the two-term fit over
    every valid level (those the asymptotic fit used or dropped as pre-asymptotic)."""
    fit = metric_fit(family, key)
    levels = tuple(sorted(fit.levels_used + fit.dropped))
    two = None if fit.status in STALLED else _two_term(tuple(family.dx), tuple(_values(family, key)), levels)
    return Metric(key, fit, two, threshold)


@lru_cache(maxsize=4096)
def _two_term(dx: tuple, errors: tuple, levels: tuple) -> TwoTermFit | None:
    """``two_term_range`` memoised on the numbers: the claims, the claims JSON and the report's
    family tables all ask for the same fits (each a few nonlinear least-squares solves)."""
    return two_term_range(np.array(dx), np.array(errors), list(levels))


# ----------------------------------------------------------------------------------------------
# verdicts


@dataclass(frozen=True)
class Evidence:
    """One family's numbers and its verdict under the claim's rule; ``threshold`` the order it
    was judged against and ``expected_order`` its case's declared order (None: the rule's own)."""

    family: Family
    primary: Metric
    secondary: Metric
    verdict: str
    why: str
    threshold: float | None = None
    expected_order: float | None = None

    @property
    def case(self) -> str:
        return self.family.case

    @property
    def levels(self) -> str:
        return ", ".join(str(int(n)) for n in self.family.n)


@dataclass(frozen=True)
class VariantResult:
    """The verdict of one group of a claim's families (``deciding``: whether it is the claim's)."""

    label: str
    deciding: bool
    verdict: str
    reason: str
    evidence: tuple[Evidence, ...]


@dataclass(frozen=True)
class DimensionVerdict:
    """The claim's rule applied to its deciding families of one dimension only."""

    dim: int
    verdict: str
    reason: str
    families: int


@dataclass(frozen=True)
class ClaimResult:
    spec: ClaimSpec
    rule: str
    verdict: str
    reason: str
    variants: tuple[VariantResult, ...]
    cases_run: tuple[str, ...]
    cases_missing: tuple[str, ...]

    @property
    def evidence(self) -> tuple[Evidence, ...]:
        return tuple(e for v in self.variants for e in v.evidence)

    @property
    def by_dimension(self) -> tuple[DimensionVerdict, ...]:
        """The deciding variant's verdict per dimension of its families (1D, 2D, 3D), by the same
        combination as the claim's (``combine``): where they differ, the dimension changes the
        verdict, a finding the report states."""
        head = self.variants[0] if self.variants else None
        if head is None or not head.deciding or not isinstance(self.spec.rule, FamilyRule):
            return ()  # C6 compares families at equal jitter: not a per-family verdict
        dims = sorted({e.family.dim for e in head.evidence})
        out = []
        for d in dims:
            ev = tuple(e for e in head.evidence if e.family.dim == d)
            verdict, reason = combine(ev, f"{d}D {self.spec.method} families", self.spec.rule.spatial)
            out.append(DimensionVerdict(d, verdict, reason, len(ev)))
        return tuple(out)

    @property
    def dimension_finding(self) -> str | None:
        """One sentence when the verdict differs between dimensions, else None."""
        per = self.by_dimension
        if len({v.verdict for v in per}) < 2:
            return None
        return (f"{self.spec.id} {', '.join(f'{v.verdict} in {v.dim}D' for v in per)}: the dimension changes "
                "the verdict")


def _stall_text(m: Metric) -> str:
    if m.status == "floor":
        return f"{m.name} error floor at {m.fit.floor_value:.2e} K" if m.key != "front_error" else \
            f"{m.name} floor at {m.fit.floor_value:.2e} m"
    return f"{m.name} error grows under refinement"


def _label(model: str) -> str:
    return "two-term fit " if model == "two-term" else ""


def _two_term_note(m: Metric) -> str:
    """Why the two-term fit did not decide a straddling metric."""
    t = m.two_term
    if t is None or t.warranted:
        return ""
    return f" (two-term fit not warranted: F = {t.f_statistic:.3g} ≤ {t.f_critical:.3g})"


def _check_reference(family: Family, verdict: str, why: str) -> tuple[str, str]:
    """Downgrade 'holds' when a FEM reference is not REFERENCE_MARGIN x below a run's error."""
    estimates = [(r["n"], r.get("linf"), r.get("reference_error_estimate")) for r in family.records]
    used = [(n, e, est) for n, e, est in estimates if est is not None]
    if not used:
        return verdict, why
    short = [f"n={n}: error {e:.2e} < {REFERENCE_MARGIN:g} x estimate {est:.2e}"
             for n, e, est in used if e is not None and e < REFERENCE_MARGIN * est]
    if short:
        return ("inconclusive" if verdict == "holds" else verdict), why + "; reference not accurate enough (" + \
            "; ".join(short) + ")"
    worst = max(est for _, _, est in used)
    return verdict, why + f"; against the FEM P2 reference (estimated error ≤ {worst:.1e}, ≥ {REFERENCE_MARGIN:g}x below every run)"


def next_level_cost(family: Family) -> tuple[int, float] | None:
    """(the next level n' = 2(n - 1) + 1 after the finest, its estimated wall time in s): the
    finest run's time times the larger of the measured growth between its two finest levels and
    2^d x the growth of the step count (halving dx doubles the unknowns per axis and multiplies
    the steps as the scheme's dt rule does); None without stored times."""
    n, wall = family.n, family.wall_s
    if len(n) == 0 or not np.isfinite(wall[-1]) or wall[-1] <= 0:
        return None
    growth = 2.0 ** family.dim
    if len(n) > 1:
        steps = [family.records[-2].get("steps"), family.records[-1].get("steps")]
        if all(isinstance(s, int) and s > 0 for s in steps):
            growth *= steps[1] / steps[0]
        if np.isfinite(wall[-2]) and wall[-2] > 0:
            growth = max(growth, float(wall[-1] / wall[-2]))
    return 2 * (int(n[-1]) - 1) + 1, float(wall[-1]) * growth


def settle_hint(unsure: list[Evidence], spatial: bool = False) -> str:
    """What would settle an inconclusive verdict: one more level per undecided family, and its
    estimated cost in core-minutes (one core per run); for a spatial claim on fixed particles,
    also a Crank-Nicolson family (the time-accurate rule)."""
    steps = [(e, next_level_cost(e.family)) for e in unsure]
    known = [(e, c) for e, c in steps if c is not None]
    if not known:
        return ""
    total = sum(c[1] for _, c in known) / 60.0
    runs = ", ".join(f"{e.family.label} on {e.case} at n = {c[0]}" for e, c in known)
    hint = f" — to settle: add {runs} (estimated {total:.2g} core-minutes in all)"
    if spatial and any(not _second_order_in_time(e.family) and "scheme" in e.family.resolved
                       and not (e.family.records[-1].get("case_tags") or {}).get("phase_change") for e in unsure):
        hint += ("; for a spatial claim, a Crank-Nicolson family of the same case (scheme = cn) decides "
                 "instead of an explicit one that does not fail")
    return hint


def combine(evidence: tuple[Evidence, ...], what: str = "families", spatial: bool = False) -> tuple[str, str]:
    """(verdict, reason) of a set of families: any fails → fails; any inconclusive/none → inconclusive."""
    if not evidence:
        return "inconclusive", f"not run: no {what} in this study"
    bad = [e for e in evidence if e.verdict == "fails"]
    if bad:
        return "fails", f"fails on {len(bad)} of {len(evidence)}: " + "; ".join(
            f"{e.family.label} on {e.case} ({e.why})" for e in bad)
    unsure = [e for e in evidence if e.verdict == "inconclusive"]
    if unsure:
        return "inconclusive", f"inconclusive on {len(unsure)} of {len(evidence)}: " + "; ".join(
            f"{e.family.label} on {e.case} ({e.why})" for e in unsure) + settle_hint(unsure, spatial)
    if len(evidence) == 1:
        return "holds", f"holds on its one family ({evidence[0].family.label} on {evidence[0].case})"
    return "holds", f"holds on all {len(evidence)} {what}"


def _normalised(family: Family) -> bool:
    return bool(family.option("normalize"))


def _second_order_in_time(family: Family) -> bool:
    """Whether the family's time scheme is second order (its time error at dt ∝ dx is O(dx^2));
    a steady family has no time error, so it is as time-accurate as a family can be."""
    if family.steady:
        return True
    scheme = SCHEMES.get(family.option("scheme"))
    return scheme is not None and scheme.order >= 2


def _time_accurate(evidence: tuple[Evidence, ...]) -> tuple[tuple[Evidence, ...], tuple[Evidence, ...]]:
    """(deciding, shown beside): an explicit or BE family whose case has a CN family with
    otherwise the same requested options moves beside, unless it fails (module docstring)."""
    def rest(e: Evidence) -> tuple:
        return e.case, tuple(sorted((k, str(v)) for k, v in e.family.options.items() if k not in ("scheme", "dt_factor")))

    accurate = {rest(e) for e in evidence if _second_order_in_time(e.family)}
    beside = tuple(e for e in evidence
                   if not _second_order_in_time(e.family) and rest(e) in accurate and e.verdict != "fails")
    return tuple(e for e in evidence if e not in beside), beside


def _result(spec: ClaimSpec, variants: list[VariantResult], run: tuple[str, ...]) -> ClaimResult:
    """The claim's verdict: its first (deciding) variant's, with the cases not run named."""
    missing = tuple(c for c in spec.cases if c not in run)
    head = variants[0]
    reason = head.reason
    if missing and run:
        reason += f" — on {len(run)} of {len(spec.cases)} cases (not run: {', '.join(missing)})"
    elif not run:
        reason = f"not run: none of {', '.join(spec.cases)} with {spec.method} in this study"
    return ClaimResult(spec, spec.rule.text(spec), head.verdict, reason, tuple(variants), run, missing)


# ----------------------------------------------------------------------------------------------
# rules


class Rule:
    """How a claim is decided from a study's families: ``evaluate`` gives the claim's result,
    ``short`` one line of the rule for the summary table, ``text`` the rule written out."""

    def evaluate(self, spec: ClaimSpec, fams: list[Family]) -> ClaimResult:
        raise NotImplementedError

    def short(self, spec: ClaimSpec) -> str:
        raise NotImplementedError

    def text(self, spec: ClaimSpec) -> str:
        raise NotImplementedError


class FamilyRule(Rule):
    """A rule that judges one family at a time on its L∞ and one ``secondary`` metric (both fitted
    against ``threshold``), then the claim over the families of its method on its lattice cases
    with the Morris interior (module docstring). ``split_normalize``: the raw Morris families
    (normalize=False) get their own, not deciding, verdict; ``spatial``: a claim about the spatial
    discretisation, decided by the time-accurate families."""

    threshold: float
    secondary: str
    split_normalize = False
    spatial = False

    def decide(self, primary: Metric, secondary: Metric, threshold: float | None = None) -> tuple[str, str]:
        """(verdict, why) from one family's two metrics, against ``threshold`` (default the rule's)."""
        raise NotImplementedError

    def expected_order(self, family: Family) -> float | None:
        """The order the rule holds ``family`` to instead of its own, or None (the rule's own)."""
        return None

    def threshold_for(self, family: Family) -> float:
        return self.threshold

    def judge(self, family: Family) -> Evidence:
        """One family's metrics and verdict (a FEM reference too coarse turns 'holds' inconclusive);
        against a declared order, the reason says so first."""
        threshold, expected = self.threshold_for(family), self.expected_order(family)
        primary = metric(family, "linf", threshold)
        secondary = metric(family, self.secondary, threshold)
        verdict, why = _check_reference(family, *self.decide(primary, secondary, threshold))
        if expected is not None:
            measured = ", ".join(f"{m.name} {m.text()}" for m in (primary, secondary))
            why = (f"expected {expected:.2f} (declared by the case: corner singularity), threshold {threshold:.2f}; "
                   f"measured {measured}: {why}")
        return Evidence(family, primary, secondary, verdict, why, threshold, expected)

    def _groups(self, mine: list[Family]) -> list[tuple[str, bool, list[Family]]]:
        if not self.split_normalize:
            return [("all families", True, mine)]
        return [("normalised interior (default)", True, [f for f in mine if _normalised(f)]),
                ("raw Morris, normalize=False (paper-literal)", False, [f for f in mine if not _normalised(f)])]

    def evaluate(self, spec: ClaimSpec, fams: list[Family]) -> ClaimResult:
        fams = [f for f in fams if is_lattice_eq5(f)]
        mine = [f for f in fams if f.method == spec.method and f.case in spec.cases]
        run = tuple(c for c in spec.cases if any(f.case == c for f in mine))
        what = f"{spec.method} families"
        variants = []
        for label, deciding, group in self._groups(mine):
            ev = tuple(self.judge(f) for f in group)
            ev, beside = _time_accurate(ev) if deciding and self.spatial else (ev, ())
            verdict, reason = combine(ev, what, self.spatial)
            if not deciding and not ev:
                continue  # no raw families: nothing to show
            variants.append(VariantResult(label, deciding, verdict, reason, ev))
            if beside:
                verdict, reason = combine(beside, what, self.spatial)
                schemes = ", ".join(sorted({str(e.family.option("scheme")) for e in beside}))
                variants.append(VariantResult(f"{schemes} families "
                                              "where the case has a Crank-Nicolson family (not deciding unless "
                                              "they fail)", False, verdict, reason, beside))
        for method in sorted({f.method for f in fams if f.case in spec.cases and f.method in registry.methods()
                              and not registry.is_builtin(f.method)}):
            ev = tuple(self.judge(f) for f in fams if f.method == method and f.case in spec.cases)
            verdict, reason = combine(ev, f"{method} families", self.spatial)
            variants.append(VariantResult(f"plugin method {method} (same rule, not deciding)", False, verdict,
                                          reason, ev))
        return _result(spec, variants, run)


def declared_order(case: str) -> float | None:
    """The L∞ order the registered case ``case`` declares (``Case.expected_order``: below 2 at a
    corner singularity), or None (second order, or a case not registered)."""
    found = registry.cases().get(case)
    return None if found is None else found.expected_order


@dataclass(frozen=True)
class SecondOrder(FamilyRule):
    """Second order in the L∞ and the ``secondary`` metric (C2–C5, C7): both CI lower bounds ≥ 1.8;
    on a case that declares a lower expected order p_e (a corner singularity), ≥ p_e − 0.2."""

    secondary: str = "band_linf"
    threshold: float = SECOND_ORDER
    split_normalize = True
    spatial = True

    def expected_order(self, family: Family) -> float | None:
        return declared_order(family.case)

    def threshold_for(self, family: Family) -> float:
        """The rule's threshold, or the case's declared order less the same margin (2 − 1.8)."""
        expected = self.expected_order(family)
        return self.threshold if expected is None else expected - (SECOND - self.threshold)

    def _declared(self, spec: ClaimSpec) -> dict[str, float]:
        """The cases of ``spec`` that declare an expected order, with it."""
        return {c: p for c in spec.cases if (p := declared_order(c)) is not None}

    def decide(self, primary: Metric, secondary: Metric, threshold: float | None = None) -> tuple[str, str]:
        threshold = self.threshold if threshold is None else threshold
        metrics = (primary, secondary)
        fails = [_stall_text(m) for m in metrics if m.status in STALLED]
        for m in metrics:
            lo, hi, model = m.interval(threshold)
            if m.status not in STALLED and np.isfinite(hi) and hi < threshold:
                fails.append(f"{m.name} {_label(model)}CI upper bound {hi:.3f} < {threshold:.3g}")
        if fails:
            return "fails", "; ".join(fails)
        unsure = []
        for m in metrics:
            lo, hi, model = m.interval(threshold)
            if m.fit.fit is None:
                unsure.append(f"{m.name}: no fit ({m.fit.reason or m.status})")
            elif not np.isfinite(lo):
                unsure.append(f"{m.name} CI undefined ({m.fit.fit.n_points} levels){_two_term_note(m)}")
            elif lo < threshold:
                unsure.append(f"{m.name} {_label(model)}CI [{lo:.3f}, {hi:.3f}] straddles {threshold:.3g}"
                              + ("" if model == "two-term" else _two_term_note(m)))
        if unsure:
            return "inconclusive", "; ".join(unsure)
        return "holds", "; ".join(f"{m.name} {_label(model)}CI lower bound {lo:.3f} ≥ {threshold:.3g}"
                                  for m in metrics for lo, _, model in [m.interval(threshold)])

    def short(self, spec: ClaimSpec) -> str:
        declared = self._declared(spec)
        lower = "" if not declared else " (declared order − " + f"{SECOND - self.threshold:g} on " + \
            ", ".join(f"{c}: {p - SECOND + self.threshold:.2f}" for c, p in declared.items()) + ")"
        return (f"every {spec.method} family: CI lower ≥ {self.threshold:g}{lower} for the L∞ and the "
                f"{METRIC_NAMES[self.secondary]} orders")

    def text(self, spec: ClaimSpec) -> str:
        cases = ", ".join(spec.cases)
        second = METRIC_NAMES[self.secondary]
        split = (" Decided by the normalised-interior families (every κ and scheme); the raw Morris "
                 "families (normalize=False) get their own verdict by the same rule.") if self.split_normalize else ""
        return (f"On every {spec.method} family on {cases}: holds if the 95 % CI lower bounds of the fitted "
                f"L∞ order and of the fitted {second} order are both ≥ {self.threshold:g}; fails if either "
                f"metric is at an error floor or diverging, or either CI upper bound is < {self.threshold:g}; "
                "otherwise inconclusive (CI straddles the threshold or is undefined with two levels, or no "
                "errors stored). The claim fails if any family fails, is inconclusive if any family is "
                f"or none was run, else holds.{split}{self._declared_text(spec)}")

    def _declared_text(self, spec: ClaimSpec) -> str:
        declared = self._declared(spec)
        if not declared:
            return ""
        margin = SECOND - self.threshold
        cases = ", ".join(f"{c} (expected {p:.2f}, threshold {p - margin:.2f})" for c, p in declared.items())
        return (f" A case whose solution theory limits to a lower L∞ order (a corner singularity) declares it, and "
                f"its families are judged by the same rule against that order less the same margin {margin:g} "
                f"instead of {self.threshold:g}: {cases}. Reaching it holds; falling below it fails.")


@dataclass(frozen=True)
class LosesAccuracy(FamilyRule):
    """Accuracy lost at the boundary (C1), on the L∞ error: its CI upper bound < 1.5, or it
    stalls; the band L∞ is shown beside."""

    threshold: float = LOW_ORDER
    secondary = "band_linf"

    def decide(self, primary: Metric, secondary: Metric, threshold: float | None = None) -> tuple[str, str]:
        threshold = self.threshold if threshold is None else threshold
        if primary.status in STALLED:
            return "holds", _stall_text(primary)
        if primary.fit.fit is None:
            return "inconclusive", f"{primary.name}: no fit ({primary.fit.reason or primary.status})"
        lo, hi, model = primary.interval(threshold)
        name = f"{primary.name} {_label(model)}"
        if np.isfinite(hi) and hi < threshold:
            return "holds", f"{name}CI upper bound {hi:.3f} < {threshold:.3g}"
        if np.isfinite(lo) and lo >= threshold:
            return "fails", f"{name}CI lower bound {lo:.3f} ≥ {threshold:.3g}: accuracy not lost"
        if not np.isfinite(lo):
            return "inconclusive", f"{name}CI undefined ({primary.fit.fit.n_points} levels){_two_term_note(primary)}"
        return "inconclusive", f"{name}CI [{lo:.3f}, {hi:.3f}] straddles {threshold:.3g}" + \
            ("" if model == "two-term" else _two_term_note(primary))

    def short(self, spec: ClaimSpec) -> str:
        return f"every {spec.method} family: L∞ order CI upper < {self.threshold:g}, or error floor / diverging"

    def text(self, spec: ClaimSpec) -> str:
        return (f"On every {spec.method} family on the fixed-boundary cases ({', '.join(spec.cases)}): holds if "
                f"the fitted L∞ order's 95 % CI upper bound is < {self.threshold:g} or its status is floor or "
                f"diverging; fails if the CI lower bound is ≥ {self.threshold:g}; otherwise inconclusive. "
                "The claim fails if any family fails, is inconclusive if any family is, else holds.")


OUTCOME_VERDICT = {"eq5 more robust": "holds", "eq5 less robust": "fails"}
"""The verdict of one disorder comparison (``studies.disorder.Comparison.outcome``); else inconclusive."""


@dataclass(frozen=True)
class MoreRobust(Rule):
    """Eq. 5 less sensitive to particle disorder than Eq. 4 (C6), by ``studies.disorder``."""

    def judge(self, families: list[Family]) -> VariantResult:
        """The verdict over the jittered families of the claim's method on its cases: one
        Evidence per compared family (eq5 and eq4, every seed)."""
        verdict, reason, comps = more_robust_verdict(disorder_points(families))
        evidence = tuple(Evidence(f, Metric("linf", metric_fit(f, "linf")),
                                  Metric("band_linf", metric_fit(f, "band_linf")),
                                  OUTCOME_VERDICT.get(c.outcome, "inconclusive"), c.text())
                         for c in comps for point in (c.eq5, c.eq4) for f in point.families)
        return VariantResult("eq5 against eq4 at every jitter > 0 (seeds grouped)", True, verdict, reason, evidence)

    def evaluate(self, spec: ClaimSpec, fams: list[Family]) -> ClaimResult:
        variant = self.judge([f for f in fams if f.method == spec.method and f.case in spec.cases])
        run = tuple(sorted({e.case for e in variant.evidence}))
        missing = tuple(c for c in spec.cases if c not in run)
        return ClaimResult(spec, self.text(spec), variant.verdict, variant.reason, (variant,), run, missing)

    def short(self, spec: ClaimSpec) -> str:
        return "at every jitter > 0: eq5's finest-level L∞ errors (all seeds) below eq4's"

    def text(self, spec: ClaimSpec) -> str:
        return (f"On {', '.join(spec.cases)}, {spec.method} with jittered interior particles: at every (case, κ, "
                "jitter > 0) run with both Laplacians at the same finest level, Eq. 5 is more robust when its worst "
                "finest-level L∞ error over the seeds is below Eq. 4's best, less robust when Eq. 4's worst is below "
                "Eq. 5's best, undecided when the seed ranges overlap. Holds if Eq. 5 is more robust at every such point; fails "
                "if it is less robust at one; otherwise inconclusive.")


# ----------------------------------------------------------------------------------------------
# the claims


@dataclass(frozen=True)
class ClaimSpec:
    """A claim: what it states, the method it is about and the rule that decides it, on the
    registered cases that name it (``Case.claims``)."""

    id: str
    statement: str
    method: str
    rule: Rule

    @property
    def cases(self) -> tuple[str, ...]:
        return tuple(name for name, case in registry.cases().items() if self.id in case.claims)

    def evaluate(self, fams: list[Family]) -> ClaimResult:
        return self.rule.evaluate(self, fams)


CLAIMS: tuple[ClaimSpec, ...] = (
    ClaimSpec("C1", "SPH with a kernel truncated at the boundary loses accuracy there "
              "(zero- or first-order).", "sph", LosesAccuracy()),
    ClaimSpec("C2", "SPH in the interior + FDM in the boundary band is second order in the whole "
              "domain, band included, for first-type (Dirichlet) boundaries.", "sph-fdm", SecondOrder()),
    ClaimSpec("C3", "Second- and third-type (Neumann, Robin) boundaries turned into first-type ones "
              "by the local quadratic (Eq. 7–8) keep second order.", "sph-fdm", SecondOrder()),
    ClaimSpec("C4", "The same treatment handles a discontinuous interface inside the domain "
              "(second order, interface band included).", "sph-fdm", SecondOrder()),
    ClaimSpec("C5", "The same treatment handles solidification with a moving phase-change boundary "
              "(second order in temperature and front position).", "sph-fdm", SecondOrder("front_error")),
    ClaimSpec("C6", "The interior Laplacian of Eq. 5 is less sensitive to particle disorder than the kernel's "
              "second derivative (Eq. 4), the paper's reason for using it.", "sph-fdm", MoreRobust()),
    ClaimSpec("C7", "The SPH-FDM boundary keeps second order on curved walls, with Dirichlet, Neumann and Robin "
              "conditions.", "sph-fdm", SecondOrder()),
)


def evaluate_claims(fams: list[Family], specs: tuple[ClaimSpec, ...] = CLAIMS) -> list[ClaimResult]:
    """Every claim's verdict from the families of one study (no solver is run)."""
    return [spec.evaluate(fams) for spec in specs]
