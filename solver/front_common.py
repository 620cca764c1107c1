"""Shared pieces of the two moving-front solvers (``solver.stefan``, ``solver.enthalpy``).

* input checks (1D, a ``PhaseChange``, Dirichlet walls, explicit scheme only);
* wall values T(0, t_k), T(L, t_k) at every step time t_k = t_start + k dt (``WallValues``);
* the second-order wall heat flow (SPEC Eq. 7-8 one-sided quadratic);
* front-history subsampling and the ``Solution.extra`` entries common to both solvers.

Wall heat flow (W/m^2, positive into the body; computed inside each solver's jitted step), from
the quadratic through the wall particle and the next two particles (spacing dx), second order:

    q_left  = -k_0 (-3 T_0 + 4 T_1 - T_2) / (2 dx)
    q_right =  k_N (3 T_N - 4 T_{N-1} + T_{N-2}) / (2 dx)

(the front tracker replaces the third point by the front (s, T_m) when the front is closer to
the wall than the second particle; see ``solver.stefan``). Its time integral is the trapezoid
rule over the step times.
"""
from __future__ import annotations

import numpy as np

from .problem import Dirichlet, Problem, ProblemError

HISTORY_POINTS = 2000
"""Front history is stored every ``ceil(steps / HISTORY_POINTS)`` steps, the last one included."""


def check_front_problem(problem: Problem, scheme: str, method: str) -> None:
    """Raise ProblemError unless ``problem`` is a 1D phase-change problem this solver handles."""
    if problem.phase_change is None:
        raise ProblemError(f"{method}: the problem has no phase_change")
    if problem.dim != 1:
        raise ProblemError(f"{method}: moving fronts are supported in 1D only")
    if problem.interface is not None:
        raise ProblemError(f"{method}: a fixed interface together with a moving front is not supported")
    if problem.source is not None:
        raise ProblemError(f"{method}: volumetric sources are not supported with a moving front")
    for edge in ("left", "right"):
        if not isinstance(problem.boundaries[edge], Dirichlet):
            raise ProblemError(f"{method}: the {edge} wall must be Dirichlet (got "
                               f"{problem.boundaries[edge].kind}); only first-type walls are implemented")
    if scheme != "explicit":
        raise ProblemError(f"{method}: only scheme='explicit' is implemented for moving fronts "
                           f"(got {scheme!r}); the front position makes the operator change every step")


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



def history_stride(steps: int) -> int:
    return max(1, -(-steps // HISTORY_POINTS))


def subsample(t: np.ndarray, s: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """Every ``stride``-th entry (the first included) and always the last one."""
    keep = np.zeros(len(t), dtype=bool)
    keep[::stride] = True
    keep[-1] = True
    return t[keep].copy(), s[keep].copy()


def front_error(problem: Problem, s_end: float) -> float | None:
    if problem.exact_front is None:
        return None
    return abs(float(s_end) - float(problem.exact_front(problem.t_end)))


def energy_error(delta_sensible: float, delta_latent: float, inflow: float) -> float:
    """|dE_sensible + dE_latent - Q| / |Q| (Q the time-integrated wall heat inflow)."""
    defect = delta_sensible + delta_latent - inflow
    return abs(defect) / abs(inflow) if inflow != 0.0 else abs(defect)


def step_times(t0: float, dt: float, k0: int, count: int) -> np.ndarray:
    """t_k = t0 + k dt for k = k0 .. k0 + count - 1 (no accumulated rounding)."""
    return t0 + dt * np.arange(k0, k0 + count, dtype=float)
