"""Step detection over a family's history: the first commit at which its order, finest error or
wall time changed (the rule is stated in docs/formats.md, "Step detection").

Like airspeed velocity, the history is read as constant segments separated by steps, and a step is
flagged at the first entry of the new segment; unlike it, no global piecewise fit is made (a CI
history is short and the orders carry their own CIs). Each metric keeps its own segment: the
entries since its last step. An entry is compared with the segment's median, and when it steps it
opens a new segment, so a drop is flagged once, at the commit where it appears, and not before:

* order: ``history_check.order_step`` against the segment's median order and median CI;
* finest error: ``history_check.error_step`` (relative tolerance ``rtol``); an entry whose finest
  level differs from the segment's starts a new segment without a flag;
* wall time: ``wall_ratio`` (the family's wall time / the calibration kernel of the same job) on a
  log scale; a step must leave the noise band seen over the segment, the larger of
  ``TIME_FLOOR`` and ``TIME_SIGMAS`` robust standard deviations (1.4826 x the median absolute
  deviation) once the segment has ``TIME_MIN_SEGMENT`` entries.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import median

from .history import Entry
from .history_check import ERROR_RTOL, error_step, order_step

TIME_FLOOR = 1.5
"""The smallest wall-time ratio change flagged (x1.5 slower or faster)."""
TIME_SIGMAS = 4.0
TIME_MIN_SEGMENT = 4


@dataclass(frozen=True)
class Step:
    """A change of ``metric`` ("order", "error", "time") at entry ``index`` (``name``: its commit
    or label), from the segment's ``before`` to ``after``; ``worse``: the change is a regression."""

    index: int
    name: str
    metric: str
    before: float | None
    after: float | None
    worse: bool
    detail: str

    def as_json(self) -> dict:
        return {"index": self.index, "commit": self.name, "metric": self.metric, "before": self.before,
                "after": self.after, "worse": self.worse, "detail": self.detail}


def _finite(v) -> bool:
    return v is not None and math.isfinite(v)


def time_band(log_ratios: list[float]) -> float:
    """The half-width (natural log) of the wall-time noise band of a segment (module doc)."""
    floor = math.log(TIME_FLOOR)
    if len(log_ratios) < TIME_MIN_SEGMENT:
        return floor
    mid = median(log_ratios)
    mad = median(abs(v - mid) for v in log_ratios)
    return max(floor, TIME_SIGMAS * 1.4826 * mad)


def _median(values: list) -> float | None:
    finite = [v for v in values if _finite(v)]
    return median(finite) if finite else None


def order_steps(entries: list[Entry]) -> list[Step]:
    steps, segment = [], []
    for i, e in enumerate(entries):
        if segment:
            ref = _median([s["order"] for s in segment])
            half = _median([s["order_half"] for s in segment])
            if order_step(ref, half, e["order"], e["order_half"]):
                worse = not _finite(e["order"]) or (_finite(ref) and e["order"] < ref)
                steps.append(Step(i, e.name, "order", ref, e["order"], worse,
                                  f"fitted order {_fmt(ref)} -> {_fmt(e['order'])} (CI ±{_fmt(half)} -> "
                                  f"±{_fmt(e['order_half'])})"))
                segment = []
        segment.append(e)
    return steps


def error_steps(entries: list[Entry], rtol: float = ERROR_RTOL) -> list[Step]:
    steps, segment = [], []
    for i, e in enumerate(entries):
        if segment and segment[-1]["finest_n"] != e["finest_n"]:
            segment = []
        if segment:
            ref = _median([s["finest_linf"] for s in segment])
            if error_step(ref, e["finest_linf"], rtol):
                worse = not _finite(e["finest_linf"]) or (_finite(ref) and e["finest_linf"] > ref)
                steps.append(Step(i, e.name, "error", ref, e["finest_linf"], worse,
                                  f"finest linf at n={e['finest_n']} {_fmt(ref, 'e')} -> {_fmt(e['finest_linf'], 'e')} "
                                  f"(tolerance {rtol:g} relative)"))
                segment = []
        segment.append(e)
    return steps


def time_steps(entries: list[Entry]) -> list[Step]:
    steps, segment = [], []
    for i, e in enumerate(entries):
        ratio = e["wall_ratio"]
        if not _finite(ratio) or ratio <= 0:
            continue
        if segment:
            logs = [math.log(r) for r in segment]
            ref, band = median(logs), time_band(logs)
            change = math.log(ratio) - ref
            if abs(change) > band:
                steps.append(Step(i, e.name, "time", math.exp(ref), ratio, change > 0,
                                  f"wall time / calibration {math.exp(ref):.4g} -> {ratio:.4g} "
                                  f"(x{math.exp(change):.3g}; noise band x{math.exp(band):.3g})"))
                segment = []
        segment.append(ratio)
    return steps


def detect(entries: list[Entry], rtol: float = ERROR_RTOL) -> list[Step]:
    """Every step of one family's history (oldest first), by entry."""
    return sorted(order_steps(entries) + error_steps(entries, rtol) + time_steps(entries),
                  key=lambda s: (s.index, s.metric))


def _fmt(value, kind: str = "f") -> str:
    if not _finite(value):
        return "n/a"
    return f"{value:.3e}" if kind == "e" else f"{value:.3f}"
