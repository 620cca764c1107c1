"""Observed orders of convergence (docs/method.md).

* Pairwise order between levels k-1, k:  p_k = ln(e_{k-1}/e_k) / ln(dx_{k-1}/dx_k).
* Study order: least-squares slope of ln e against ln dx, e ≈ C dx^p, with a 95 % confidence
  interval p ± t_{0.975, n-2} · SE(p), SE(p) = sqrt(SSR / (n-2) / Σ (ln dx_i - mean)^2).
  With exactly two points the slope is the pairwise order and the CI is undefined (nan).
* Asymptotic range (``asymptotic_fit``), applied in this order to the finite, positive errors
  sorted coarse → fine (non-finite, missing or non-positive errors are excluded first):

  1. fine end — let T be the longest run of *trailing* pairwise orders below ``stall``
     (0.3): the error has stopped falling there. If the median of T is below ``-grow``
     (-0.1) the error grows under refinement → status "diverging"; otherwise → "floor",
     with floor value = the smallest error on the levels of T. The fit is over the levels up
     to and including the first level of T (all levels if T is every pair: the fit then shows
     the stalled slope), and step 2 is skipped.
  2. coarse end — while more than ``min_levels`` (3) levels remain, drop the coarsest level
     if its pairwise order differs from the median of the finer pairwise orders by more than
     ``tol`` (0.25).
  3. status: "floor"/"diverging" from step 1; else "insufficient" with fewer than 3 levels;
     else "asymptotic" if every remaining pairwise order is within ``tol`` of their median,
     otherwise "pre-asymptotic" (the orders have not settled on the levels available).

* Two-term fit (``fit_two_term``): e ≈ C dx^p (1 + D dx), the leading term and the next one of
  the error expansion (a second-order scheme whose boundary closure leaves an O(dx^3) term, as
  Eq. 7-8 do; cf. Eça & Hoekstra 2014, who fit such expansions when one power does not describe
  the data). Nonlinear least squares in (ln C, p, D) over every valid level, with the 95 % CI of
  p from the Jacobian, p ± t_{0.975, n-3} · SE(p). It needs 4 levels. The extra term is
  *warranted* when it explains the data significantly better than one power: the F statistic
  (SSR_1 - SSR_2) / (SSR_2 / (n - 3)) exceeds F_{0.95}(1, n - 3).
  Its range (``two_term_range``), the analogue of step 2: while more than 4 levels remain, drop
  the coarsest if the two-term fit of the finer levels misses its error by more than a factor
  2^tol (tol = 0.25, the same tolerance: a pairwise order off by 0.25 misses by that factor) or
  puts it beyond a sign change of the leading term (1 + D dx <= 0).

Everything accepts lists or arrays and is deterministic.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats

STATUSES = ("asymptotic", "pre-asymptotic", "floor", "diverging", "insufficient")


def pairwise_orders(dx: np.ndarray, errors: np.ndarray) -> np.ndarray:
    """p_k = ln(e_{k-1}/e_k) / ln(dx_{k-1}/dx_k) for consecutive levels (length len(dx) - 1)."""
    dx = np.asarray(dx, dtype=float)
    errors = np.asarray(errors, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return np.log(errors[:-1] / errors[1:]) / np.log(dx[:-1] / dx[1:])


@dataclass(frozen=True)
class OrderFit:
    """e ≈ constant · dx^order fitted over ``levels_used`` (indices into the input)."""

    order: float
    ci_low: float
    ci_high: float
    half_width: float
    constant: float
    levels_used: tuple[int, ...]
    n_points: int
    note: str = ""
    log_constant: float = np.nan   # ln(constant), finite where ``constant`` overflows (huge errors)

    def __str__(self) -> str:
        if np.isnan(self.half_width):
            return f"{self.order:.2f} (CI n/a: {self.n_points} points)"
        return f"{self.order:.2f} [{self.ci_low:.2f}, {self.ci_high:.2f}]"


def _as_float(values) -> np.ndarray:
    """Lists with None become nan; anything else through numpy."""
    return np.array([np.nan if v is None else v for v in values], dtype=float).ravel()


def _valid(dx: np.ndarray, errors: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.isfinite(dx) & (dx > 0) & np.isfinite(errors) & (errors > 0)


def fit_order(dx, errors, levels=None, confidence: float = 0.95) -> OrderFit:
    """Least-squares ln e = ln C + p ln dx over ``levels`` (default all); invalid points skipped.

    Raises ValueError when fewer than two valid points with distinct dx remain.
    """
    dx, errors = _as_float(dx), _as_float(errors)
    if dx.shape != errors.shape:
        raise ValueError(f"dx and errors differ in length ({dx.size} vs {errors.size})")
    idx = np.arange(dx.size) if levels is None else np.asarray(levels, dtype=int).ravel()
    idx = np.array([i for i in idx if _valid(dx[i:i + 1], errors[i:i + 1])[0]], dtype=int)
    if idx.size < 2 or np.unique(dx[idx]).size < 2:
        raise ValueError(f"need two valid levels with distinct dx to fit an order, got {idx.size}")
    x, y = np.log(dx[idx]), np.log(errors[idx])
    xm = x - x.mean()
    sxx = float(xm @ xm)
    slope = float(xm @ (y - y.mean()) / sxx)
    intercept = float(y.mean() - slope * x.mean())
    n = idx.size
    if n == 2:
        half, note = np.nan, "confidence interval undefined with 2 points (0 degrees of freedom)"
    else:
        ssr = float(np.sum((y - intercept - slope * x) ** 2))
        se = np.sqrt(ssr / (n - 2) / sxx)
        half, note = float(stats.t.ppf(0.5 + confidence / 2, n - 2) * se), ""
    with np.errstate(over="ignore"):
        constant = float(np.exp(intercept))
    return OrderFit(slope, slope - half, slope + half, half, constant, tuple(int(i) for i in idx), n, note, intercept)


@dataclass(frozen=True)
class AsymptoticFit:
    """Result of ``asymptotic_fit``; ``reason`` is meant to be shown verbatim in a report."""

    fit: OrderFit | None
    status: str
    reason: str
    levels_used: tuple[int, ...]
    dropped: tuple[int, ...]
    excluded: tuple[int, ...]
    floor: bool
    floor_value: float | None
    pairwise: np.ndarray = field(repr=False)  # between consecutive valid levels, coarse → fine
    expected: float | None = None

    @property
    def order(self) -> float:
        return self.fit.order if self.fit is not None else np.nan


def _why(dx: float, err: float) -> str:
    if not (np.isfinite(dx) and dx > 0):
        return f"dx {dx} not finite and positive"
    if np.isnan(err):
        return "error missing or nan"
    return f"error {err} not finite" if not np.isfinite(err) else f"error {err} not positive"


def _fmt_orders(p) -> str:
    return ", ".join(f"{v:.2f}" for v in p)


def asymptotic_fit(dx, errors, expected: float | None = None, labels=None, *, stall: float = 0.3,
                   grow: float = 0.1, tol: float = 0.25, min_levels: int = 3) -> AsymptoticFit:
    """Detect the asymptotic range (rules in the module docstring) and fit the order over it.

    ``labels`` (e.g. the level n values) name levels in ``reason``; default "dx=…". Indices in
    ``levels_used``/``dropped``/``excluded`` refer to the input order. ``expected`` only adds a
    comparison to ``reason``; it does not change which levels are used.
    """
    dx, errors = _as_float(dx), _as_float(errors)
    if dx.shape != errors.shape:
        raise ValueError(f"dx and errors differ in length ({dx.size} vs {errors.size})")
    names = [f"n={lab}" for lab in labels] if labels is not None else [f"dx={d:.3g}" for d in dx]
    notes: list[str] = []
    ok = _valid(dx, errors)
    excluded = tuple(int(i) for i in np.flatnonzero(~ok))
    if excluded:
        notes.append("excluded " + ", ".join(f"{names[i]} ({_why(dx[i], errors[i])})"
                                             for i in excluded))
    order = sorted(np.flatnonzero(ok), key=lambda i: (-dx[i], i))  # coarse -> fine, stable
    idx = np.array(order, dtype=int)
    if np.unique(dx[idx]).size < idx.size:
        raise ValueError(f"repeated dx among the levels: {dx[idx].tolist()}")
    p = pairwise_orders(dx[idx], errors[idx])

    def result(status, used, dropped=(), floor_value=None, fit="auto"):
        used = tuple(int(i) for i in used)
        if fit == "auto":
            fit = fit_order(dx, errors, used) if len(used) >= 2 else None
        if fit is not None and status not in ("floor", "diverging"):
            notes.append(f"order {fit} over {names[used[0]]}..{names[used[-1]]}")
        if expected is not None and fit is not None:
            notes.append(f"expected {expected:g}, fit deviates by {fit.order - expected:+.2f}")
        return AsymptoticFit(fit, status, "; ".join(notes), used, tuple(int(i) for i in dropped),
                             excluded, floor_value is not None, floor_value, p, expected)

    if idx.size < 2:
        notes.append(f"insufficient: {idx.size} valid level(s), need at least 2")
        return result("insufficient", idx, fit=None)

    # 1. fine end: trailing run of stalled pairs
    j = p.size
    while j > 0 and p[j - 1] < stall:
        j -= 1
    if j < p.size:
        tail = p[j:]
        floor_levels = idx[j:]
        used = idx if j == 0 else idx[: j + 1]
        if np.median(tail) < -grow:
            k = int(floor_levels[np.argmin(errors[floor_levels])])
            notes.append(f"error grows under refinement from {names[idx[j]]}: pairwise orders "
                         f"{_fmt_orders(tail)} (smallest error {errors[k]:.2e} at {names[k]})")
            status, floor_value = "diverging", None
        else:
            floor_value = float(np.min(errors[floor_levels]))
            notes.append(f"error floor at {floor_value:.2e}: pairwise orders {_fmt_orders(tail)}")
            status = "floor"
        fit = fit_order(dx, errors, used)
        notes.append(f"order {fit} over {names[used[0]]}..{names[used[-1]]}"
                     + (" (no falling range)" if j == 0 else " (before the floor)"))
        return result(status, used, floor_value=floor_value, fit=fit)

    # 2. coarse end: drop pre-asymptotic levels, keeping at least min_levels
    start, dropped = 0, []
    while idx.size - start > min_levels:
        ref = float(np.median(p[start + 1:]))
        if abs(p[start] - ref) <= tol:
            break
        notes.append(f"dropped {names[idx[start]]} (pairwise order {p[start]:.2f} vs "
                     f"{ref:.2f} on finer pairs)")
        dropped.append(idx[start])
        start += 1
    used, q = idx[start:], p[start:]

    # 3. status
    if used.size < 3:
        notes.append(f"insufficient: {used.size} levels, need 3 to check the asymptotic range")
        return result("insufficient", used, dropped)
    med = float(np.median(q))
    if np.all(np.abs(q - med) <= tol):
        return result("asymptotic", used, dropped)
    notes.append(f"pre-asymptotic: pairwise orders {_fmt_orders(q)} not within {tol:g} of "
                 f"their median {med:.2f}")
    return result("pre-asymptotic", used, dropped)


@dataclass(frozen=True)
class TwoTermFit:
    """e ≈ constant · dx^order · (1 + correction · dx) over ``levels_used`` (module docstring)."""

    order: float
    ci_low: float
    ci_high: float
    half_width: float
    constant: float
    correction: float          # D (1/m): the relative size of the next term is D dx
    levels_used: tuple[int, ...]
    f_statistic: float
    f_critical: float
    dropped: tuple[int, ...] = ()

    def predict(self, dx: float) -> float:
        """The fitted error at spacing ``dx`` (negative beyond a sign change of the model)."""
        return self.constant * dx ** self.order * (1.0 + self.correction * dx)

    @property
    def n_points(self) -> int:
        return len(self.levels_used)

    @property
    def warranted(self) -> bool:
        """The second term explains the errors significantly better than one power (F test, 5 %)."""
        return bool(self.f_statistic > self.f_critical)

    def __str__(self) -> str:
        return f"{self.order:.2f} [{self.ci_low:.2f}, {self.ci_high:.2f}] (two-term, D = {self.correction:.3g})"


TWO_TERM_STARTS = (0.0, -0.9, -0.5, -0.2, 0.2, 0.5, 1.0, 3.0)
"""Starting values of D dx_max for the nonlinear fit; the best valid optimum is kept."""


def fit_two_term(dx, errors, levels=None, confidence: float = 0.95) -> TwoTermFit | None:
    """The two-term fit over ``levels`` (default all valid levels); None with fewer than 4
    valid levels, or when no optimum keeps 1 + D dx > 0 at every level (the model's log)."""
    dx, errors = _as_float(dx), _as_float(errors)
    idx = np.arange(dx.size) if levels is None else np.asarray(levels, dtype=int).ravel()
    idx = np.array([i for i in idx if _valid(dx[i:i + 1], errors[i:i + 1])[0]], dtype=int)
    if idx.size < 4 or np.unique(dx[idx]).size < idx.size:
        return None
    h, x, y = dx[idx], np.log(dx[idx]), np.log(errors[idx])
    one = fit_order(dx, errors, idx)
    ssr_one = float(np.sum((y - one.log_constant - one.order * x) ** 2))

    def residual(theta):
        c, p, D = theta
        return c + p * x + np.log(np.maximum(1.0 + D * h, 1e-300)) - y

    def jacobian(theta):
        """d residual / d (c, p, D), exact: a 2-point difference cost 2.5x the solve's time."""
        one_plus = 1.0 + theta[2] * h
        return np.column_stack([np.ones_like(x), x, np.where(one_plus > 1e-300, h / np.maximum(one_plus, 1e-300), 0.0)])

    best = None
    for start in TWO_TERM_STARTS:
        res = optimize.least_squares(residual, [one.log_constant, one.order, start / h.max()], jac=jacobian,
                                     method="lm")
        if np.all(1.0 + res.x[2] * h > 0) and (best is None or res.cost < best.cost):
            best = res
    if best is None:
        return None
    dof = idx.size - 3
    ssr = float(np.sum(best.fun ** 2))
    try:
        cov = np.linalg.inv(best.jac.T @ best.jac) * ssr / dof
    except np.linalg.LinAlgError:
        return None
    half = float(stats.t.ppf(0.5 + confidence / 2, dof) * np.sqrt(max(cov[1, 1], 0.0)))
    c, p, D = (float(v) for v in best.x)
    f_stat = (ssr_one - ssr) / (ssr / dof) if ssr > 0 else float("inf")
    with np.errstate(over="ignore"):
        constant = float(np.exp(c))
    return TwoTermFit(p, p - half, p + half, half, constant, D, tuple(int(i) for i in idx),
                      float(f_stat), float(stats.f.ppf(confidence, 1, dof)))


def two_term_range(dx, errors, levels=None, tol: float = 0.25, min_levels: int = 4) -> TwoTermFit | None:
    """The two-term fit over ``levels`` (default all valid) after dropping the coarse levels it
    does not describe (module docstring); None where ``fit_two_term`` gives none."""
    dx, errors = _as_float(dx), _as_float(errors)
    idx = np.arange(dx.size) if levels is None else np.asarray(levels, dtype=int).ravel()
    idx = sorted((int(i) for i in idx if _valid(dx[i:i + 1], errors[i:i + 1])[0]), key=lambda i: (-dx[i], i))
    dropped: list[int] = []
    while len(idx) > min_levels:
        finer = fit_two_term(dx, errors, idx[1:])
        if finer is None:
            break
        predicted = finer.predict(dx[idx[0]])
        if predicted > 0 and abs(np.log2(errors[idx[0]] / predicted)) <= tol:
            break
        dropped.append(idx.pop(0))
    fit = fit_two_term(dx, errors, idx)
    if fit is None:
        return None
    return TwoTermFit(fit.order, fit.ci_low, fit.ci_high, fit.half_width, fit.constant, fit.correction,
                      fit.levels_used, fit.f_statistic, fit.f_critical, tuple(dropped))
