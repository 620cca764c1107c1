"""Shared pieces of the moving-front solvers (``solver.stefan``, ``solver.enthalpy``) and of the
enthalpy references (``references.fem_stefan``, ``references.fvm_stefan``).

* input checks (1D, a ``PhaseChange``, Dirichlet walls: ``check_front_problem``; the time scheme
  is checked by its own rule, ``core.schemes``), the initial field (``initial_values``);
* the step times and the wall values T(0, t_k), T(L, t_k) at every step time
  t_k = t_start + k dt (``step_schedule``, ``WallValues``);
* the default mushy width ``default_mushy`` and the smoothed enthalpy law of the references
  (``EnthalpyLaw``), the T_m crossing of a nodal field (``crossing``);
* the second-order wall heat flow (the one-sided quadratic of the paper's Eq. 7-8 closures,
  docs/method.md), the exact-solution wall inflows (``exact_wall_inflow``), the energy error;
* front-history subsampling and errors, and the ``FrontResult`` every front solver returns.

Wall heat flow (W/m^2, positive into the body; computed inside each solver's jitted step), from
the quadratic through the wall particle and the next two particles (spacing dx), second order:

    q_left  = -k_0 (-3 T_0 + 4 T_1 - T_2) / (2 dx)
    q_right =  k_N (3 T_N - 4 T_{N-1} + T_{N-2}) / (2 dx)

(the front tracker replaces the third point by the front (s, T_m) when the front is closer to
the wall than the second particle; see ``solver.stefan``). Its time integral is the trapezoid
rule over the step times.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .problem import Dirichlet, Problem, ProblemError
from .problem import initial_values as problem_initial_values
from .schemes import Step, TimeScheme
from .solution import FrontResult

ENTHALPY_DISCRETISATION = "reference-enthalpy"
"""The time-step rule (``core.schemes``) of the enthalpy references."""


class PicardError(ProblemError):
    """A Picard iteration of an enthalpy time step did not reach its tolerance."""


def picard_failure(method: str, step: int, t: float, dx: float, eps: float, residual: float, tol: float,
                   iterations: int) -> PicardError:
    """The one error of every enthalpy solver whose Picard iteration fails at time step ``step``
    (1-based; ``t`` its end time, ``eps`` the mushy width in K)."""
    return PicardError(f"{method} enthalpy: Picard did not converge in {iterations} iterations at step {step} "
                       f"(t = {t:.6g}, dx = {dx:.4g}, eps = {eps:.3g}): residual {residual:.3g} > {tol:.3g}")


HISTORY_POINTS = 2000
"""Front history is stored every ``ceil(steps / HISTORY_POINTS)`` steps, the last one included."""


def check_front_problem(problem: Problem, method: str, *, subject: str = "moving front") -> None:
    """Raise ProblemError unless ``problem`` is a 1D phase-change problem with Dirichlet walls.

    ``method`` starts every message (e.g. "sph-fdm", "fvm enthalpy"), ``subject`` names the
    physics in them ("moving front", "phase change")."""
    if problem.phase_change is None:
        raise ProblemError(f"{method}: the problem has no phase_change")
    if problem.dim != 1:
        raise ProblemError(f"{method}: a {subject} is supported in 1D only")
    if problem.interface is not None:
        raise ProblemError(f"{method}: a fixed interface together with a {subject} is not supported")
    if problem.source is not None:
        raise ProblemError(f"{method}: volumetric sources are not supported with a {subject}")
    for edge in ("left", "right"):
        if not isinstance(problem.boundaries[edge], Dirichlet):
            raise ProblemError(f"{method}: the {edge} wall must be Dirichlet (got "
                               f"{problem.boundaries[edge].kind}); only first-type walls are implemented")


def initial_values(problem: Problem, x: np.ndarray) -> np.ndarray:
    """The initial field at the 1D points ``x`` at t_start; ProblemError if a value is not finite."""
    return problem_initial_values(problem, np.asarray(x, dtype=float)[:, None])


def default_mushy(problem: Problem, factor: float, dx: float | None = None) -> float:
    """Default mushy width eps (K) from the wall-to-melting gap G = |T_m - g_left(t_start)|.

    ``dx`` None: eps = factor G (a fixed fraction of the gap); else eps = factor dx G / L, i.e.
    ``factor`` cells of the mean wall-to-far-field gradient G / L (eps proportional to dx)."""
    wall = WallValues(problem, "left").at_steps(np.array([problem.t_start]))[0]
    if dx is None:
        return factor * abs(problem.phase_change.T_m - wall)
    return factor * dx * abs(problem.phase_change.T_m - wall) / problem.extent[0]


class WallValues:
    """Dirichlet values g(t_k) of one wall at every step time t_k = t_start + k dt (t_steps = t_end).

    How the values are obtained (``mode``, reported in ``Solution.extra``):

    * ``"constant"``: a constant-in-time field, evaluated once;
    * ``"vectorised"``: the field is called once with the array of all step times; accepted when
      it returns one finite value per time that matches scalar calls at three probe times;
    * ``"scalar"``: one call per step time (a field that does not accept an array t).
    """

    def __init__(self, problem: Problem, edge: str):
        self.field = problem.boundaries[edge].value
        self.x = 0.0 if edge == "left" else float(problem.extent[0])
        self.mode = ""

    def _scalar(self, t: float) -> float:
        value = float(self.field(np.array([self.x]), np.zeros(1), float(t))[0])
        if not np.isfinite(value):
            raise ProblemError(f"the wall value at x = {self.x} is not finite at t = {t}")
        return value

    def _scalars(self, times: np.ndarray) -> np.ndarray:
        return np.array([self._scalar(t) for t in times])

    def at_steps(self, times: np.ndarray) -> np.ndarray:
        """g at every entry of ``times`` (the step times t_0 .. t_steps, uniform)."""
        times = np.asarray(times, dtype=float)
        if not self.field.time_dependent:
            self.mode = "constant"
            return np.full(times.shape, self._scalar(times[0]))
        values = self._vectorised(times)
        if values is not None:
            self.mode = "vectorised"
            return values
        self.mode = "scalar"
        return self._scalars(times)

    def _vectorised(self, times: np.ndarray) -> np.ndarray | None:
        m = times.size
        try:
            values = np.asarray(self.field(np.full(m, self.x), np.zeros(m), times), dtype=float)
        except Exception:  # a field written for scalar t
            return None
        probe = (0, m // 2, m - 1)
        if values.shape != (m,) or not np.all(np.isfinite(values)):
            return None
        if all(np.isclose(values[p], self._scalar(times[p]), rtol=1e-13, atol=1e-14) for p in probe):
            return values
        return None



def enthalpy_setup(problem: Problem, dx: float, method: str, *, scheme: TimeScheme, update: str,
                   mushy: float | None, mushy_factor: float, dt_factor: float | None) -> tuple[EnthalpyLaw, Step]:
    """(law, step) of an enthalpy reference (``references.fem_stefan``/``fvm_stefan``) at spacing
    ``dx``, after checking its options (ProblemError, messages start with ``method``):

    * ``update`` "enthalpy" or "temperature" (the Picard update, see the references);
    * the mushy width eps = ``mushy`` (K, > 0), or ``default_mushy(problem, mushy_factor, dx)``;
    * the step of ``scheme``'s ``reference-enthalpy`` rule with factor ``dt_factor`` (None: the
      rule's), dt <= C dx L / alpha_max (L the length, alpha_max the larger phase diffusivity)."""
    if update not in ("enthalpy", "temperature"):
        raise ProblemError(f"update must be 'enthalpy' or 'temperature', got {update!r}")
    pc = problem.phase_change
    eps = float(default_mushy(problem, mushy_factor, dx) if mushy is None else mushy)
    if not (math.isfinite(eps) and eps > 0.0):
        raise ProblemError(f"{method}: the mushy width must be > 0 (K), got {mushy!r}")
    law = EnthalpyLaw(pc.T_m, eps, pc.latent, pc.solid.rho_c, pc.liquid.rho_c, pc.solid.k, pc.liquid.k)
    step = scheme.step(ENTHALPY_DISCRETISATION, dt_factor, span=problem.t_end - problem.t_start, dx=dx,
                       length=problem.extent[0], alpha_max=max(pc.solid.alpha, pc.liquid.alpha))
    return law, step


def picard_tolerance(problem: Problem, rel_tol: float, *fields: np.ndarray) -> float:
    """rel_tol H_scale, H_scale = latent + max rho_c x max |T - T_m| over ``fields`` (the initial
    field and the wall values): the Picard stopping tolerance on an enthalpy per unit volume."""
    pc = problem.phase_change
    spread = max(np.max(np.abs(f - pc.T_m)) for f in fields)
    return rel_tol * (pc.latent + max(pc.solid.rho_c, pc.liquid.rho_c) * spread)


def step_schedule(problem: Problem, dt: float,
                  steps: int) -> tuple[np.ndarray, tuple[WallValues, WallValues], np.ndarray, np.ndarray]:
    """(times, walls, g_left, g_right): the step times t_0 .. t_steps (the last one set to t_end),
    the two ``WallValues`` (their ``mode`` for ``Solution.extra``) and their values at ``times``."""
    times = step_times(problem.t_start, dt, 0, steps + 1)
    times[-1] = problem.t_end
    walls = (WallValues(problem, "left"), WallValues(problem, "right"))
    g_left, g_right = (w.at_steps(times) for w in walls)
    return times, walls, g_left, g_right


def history_stride(steps: int) -> int:
    return max(1, -(-steps // HISTORY_POINTS))


def subsample(t: np.ndarray, s: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Every ``stride``-th entry (the first included) and always the last one."""
    keep = np.zeros(len(t), dtype=bool)
    keep[::stride] = True
    keep[-1] = True
    return t[keep].copy(), s[keep].copy()


def front_result(problem: Problem, times: np.ndarray, s_hist: np.ndarray, steps: int,
                 wall_modes: tuple[str, str], *, with_history_error: bool = False) -> FrontResult:
    """The ``FrontResult`` of a front history (one position per step time): subsampled history,
    final position, its error against the exact front (inf if the front was lost), and with
    ``with_history_error`` the largest error over every step."""
    s = float(s_hist[-1])
    t_sub, s_sub = subsample(times, s_hist, history_stride(steps))
    return FrontResult(times=t_sub, positions=s_sub, position=s,
                       error=front_error(problem, s) if math.isfinite(s) else math.inf,
                       history_error=front_history_error(problem, times, s_hist) if with_history_error else None,
                       wall_modes=dict(zip(("left", "right"), wall_modes)))


def front_error(problem: Problem, s_end: float) -> float | None:
    if problem.exact_front is None:
        return None
    return abs(float(s_end) - float(problem.exact_front(problem.t_end)))


def front_history_error(problem: Problem, times: np.ndarray, s: np.ndarray) -> float | None:
    """max over every step of |s(t_k) - s_exact(t_k)| (None without an exact front); the exact
    front is called once with ``times`` when it accepts an array, else once per time."""
    if problem.exact_front is None:
        return None
    try:
        exact = np.asarray(problem.exact_front(times), dtype=float)
        if exact.shape != times.shape:
            raise TypeError
    except (TypeError, ValueError):
        exact = np.array([problem.exact_front(float(t)) for t in times])
    return float(np.max(np.abs(s - exact)))


def crossing(x: np.ndarray, T: np.ndarray, T_m: float) -> float:
    """First T_m crossing from x[0] by linear interpolation between the nodes ``x`` (x[0] when
    T[0] >= T_m already, NaN when there is none)."""
    above = np.flatnonzero(T >= T_m)
    if len(above) == 0:
        return math.nan
    i = above[0]
    if i == 0:
        return float(x[0])
    if T[i] == T[i - 1]:
        return float(0.5 * (x[i] + x[i - 1]))
    return float(x[i - 1] + (T_m - T[i - 1]) / (T[i] - T[i - 1]) * (x[i] - x[i - 1]))


def exact_wall_inflow(problem: Problem, times: np.ndarray, k_left: float,
                      k_right: float) -> tuple[float, float] | None:
    """(Q_left, Q_right) = (∫ q_left dt, ∫ q_right dt) of the exact solution: the heat flows into
    the body from the analytic gradient at the walls (conductivities ``k_left``, ``k_right``),
    trapezoid rule over ``times``; None when the exact solution has no ``grad``."""
    grad = getattr(problem.exact, "grad", None)
    if grad is None:
        return None
    L = problem.extent[0]
    q = np.array([(-k_left * float(np.asarray(grad(0.0, 0.0, t)[0])), k_right * float(np.asarray(grad(L, 0.0, t)[0])))
                  for t in times])
    w = np.diff(times)
    return tuple(float(np.sum(0.5 * (q[1:, j] + q[:-1, j]) * w)) for j in (0, 1))


def energy_error(delta_sensible: float, delta_latent: float, inflow: float) -> float:
    """|dE_sensible + dE_latent - Q| / |Q| (Q the time-integrated wall heat inflow)."""
    defect = delta_sensible + delta_latent - inflow
    return abs(defect) / abs(inflow) if inflow != 0.0 else abs(defect)


def step_times(t0: float, dt: float, k0: int, count: int) -> np.ndarray:
    """t_k = t0 + k dt for k = k0 .. k0 + count - 1 (no accumulated rounding)."""
    return t0 + dt * np.arange(k0, k0 + count, dtype=float)


@dataclass(frozen=True)
class EnthalpyLaw:
    """Smoothed enthalpy law of the enthalpy references (``references.fem_stefan``,
    ``references.fvm_stefan``; see their module docs): the volumetric enthalpy H(T) (J/m^3, 0 for
    solid at T_m), H'(T), the liquid fraction f(T) = clip((T - T_m + eps/2)/eps, 0, 1), k(T) and
    the exact inverse T(H), for a mushy interval of width eps > 0 around T_m."""

    T_m: float
    eps: float
    latent: float
    rc_s: float
    rc_l: float
    k_s: float
    k_l: float

    def fraction(self, T: np.ndarray) -> np.ndarray:
        return np.clip((np.asarray(T, dtype=float) - self.T_m + 0.5 * self.eps) / self.eps, 0.0, 1.0)

    def enthalpy(self, T: np.ndarray) -> np.ndarray:
        T = np.asarray(T, dtype=float)
        z = np.clip(T - self.T_m + 0.5 * self.eps, 0.0, self.eps)  # z = eps f
        F = np.where(T - self.T_m > 0.5 * self.eps, T - self.T_m, z * z / (2.0 * self.eps))
        return self.rc_s * (T - self.T_m) + (self.rc_l - self.rc_s) * F + self.latent * z / self.eps

    def capacity(self, T: np.ndarray) -> np.ndarray:
        """H'(T); inside the closed interval [T_m - eps/2, T_m + eps/2] the latent slope counts."""
        T = np.asarray(T, dtype=float)
        f = self.fraction(T)
        inside = np.abs(T - self.T_m) <= 0.5 * self.eps
        return self.rc_s + (self.rc_l - self.rc_s) * f + np.where(inside, self.latent / self.eps, 0.0)

    def conductivity(self, T: np.ndarray) -> np.ndarray:
        return self.k_s + (self.k_l - self.k_s) * self.fraction(T)

    def temperature(self, H: np.ndarray) -> np.ndarray:
        """The inverse of ``enthalpy`` (H is strictly increasing)."""
        H = np.asarray(H, dtype=float)
        eps, half = self.eps, 0.5 * self.eps
        H_a = -self.rc_s * half
        H_b = self.latent + self.rc_l * half
        solid = self.T_m + H / self.rc_s
        liquid = self.T_m + (H - self.latent) / self.rc_l
        # inside: z = eps f solves ((rc_l - rc_s)/(2 eps)) z^2 + (rc_s + latent/eps) z = H - H_a, z in [0, eps]
        a = (self.rc_l - self.rc_s) / (2.0 * eps)
        b = self.rc_s + self.latent / eps
        c = np.clip(H - H_a, 0.0, None)
        z = 2.0 * c / (b + np.sqrt(np.maximum(b * b + 4.0 * a * c, 0.0)))
        return np.where(H <= H_a, solid, np.where(H >= H_b, liquid, self.T_m - half + z))
