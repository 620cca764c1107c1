"""The coefficients of ``fvm``'s nonlinear problems, re-set before every FiPy sweep.

FiPy's way with a nonlinear equation is to sweep: assemble the linear system with the
coefficients of the current iterate, solve, repeat until the residual of the iterate is small.
``references.fvm`` does that per time step (steady: once), with these coefficients:

* k(T): the cell values k(T_P) of a CellVariable whose ``harmonicFaceValue`` is the face
  diffusion coefficient (Picard: the coefficient of the last iterate); on Neumann faces the
  gradient constraint q_in / k_f is re-set with it.
* rho_c(T): the ``TransientTerm`` coefficient rho_c(W), W = theta T + (1 - theta) T^m (the
  FEM's rule, ``references.fem_nonlinear``).
* a radiating wall, flux out h (T_b - T_inf) + emissivity sigma (T_b^4 - T_inf^4): the wall
  temperature T_b of each face is solved from the face balance with its cell, s (T_P - T_b) =
  flux out, s = k_f / d (d = dx/2 the cell centre's distance to the face), by
  ``wall_temperature``; the flux is linearised there, h_eff = h + 4 emissivity sigma T_b^3 and
  g_eff = h T_inf + emissivity sigma (3 T_b^4 + T_inf^4), so that flux out = h_eff T_b - g_eff,
  and FiPy's Robin recipe (``fvm.robin_coefficient``) takes (h_eff, g_eff). The recipe's flux
  k_f h_eff (g_eff/h_eff - T_P) / (k_f + d h_eff) then equals the nonlinear flux at the current
  T_P and has its derivative in T_P: on the wall the sweep is Newton's method.

Stopping rule (``Sweeps``): the relative residual of the iterate, |L T - b|_2 / |b|_2 with L, b
FiPy's system at that iterate's coefficients (what FiPy's ``sweep`` returns, relative), at most
``SWEEP_TOL`` (10x FiPy's LU tolerance, so that the 3D CG solves meet it too); then one more
solve is taken, with at least one LU correction (``CachedLU.step(refine=True)``: FiPy's rule
alone keeps an iterate that already meets 1e-10, which left 5e-8 K on the radiating rod; with it
1.5e-12 K), and its result is the answer; at most ``SWEEP_MAX`` sweeps (else ``SweepError``).

Start: a time step's first sweep starts from the extrapolation of the last steps' fields
(``SWEEP_START_ORDER``), whose residual is smaller than T^m's, so one sweep fewer is often
enough (mms-kt-1d n = 81: 192 -> 134 sweeps for 64 steps; mms-radiation-2d n = 33: 72 -> 53 for
26; mms-kt-2d n = 17: 56 -> 43 for 14), each answer within 1.7e-7 of its discretisation error of
the one from T^m (both meet the same rule).
"""
from __future__ import annotations

import numpy as np

from ..core.linear_solve import SolveError
from ..core.problem import ProblemError

SWEEP_TOL = 1e-9
"""Relative residual of the swept iterate (module doc)."""
SWEEP_MAX = 60
"""Sweeps per solve (measured: 4-9 steady, 2-7 per time step)."""
SWEEP_START_ORDER = 2
"""A time step's sweeps start from the polynomial through the last SWEEP_START_ORDER + 1 steps'
fields (``core.linear_solve.extrapolate``: 3T^m - 3T^{m-1} + T^{m-2}; lower orders on the first
steps), not from T^m (module doc)."""
WALL_NEWTON = 50


class SweepError(SolveError):
    """The sweeps did not reach ``SWEEP_TOL`` (a failed run, with the residual history)."""


def wall_temperature(s, A, h, c, T_inf) -> np.ndarray:
    """T_b solving s (A - T_b) = h (T_b - T_inf) + c (T_b^4 - T_inf^4) elementwise (s > 0 the
    conductance to the value A, c = emissivity sigma): Newton's method from max(A, T_inf), where
    the left-hand side minus the right is <= 0, on a convex increasing function, so the iterates
    decrease monotonically to the root. A ProblemError if the root is not positive."""
    s, A, h, c, T_inf = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (s, A, h, c, T_inf)))
    target = s * A + h * T_inf + c * T_inf ** 4
    T = np.maximum(A, T_inf)
    for _ in range(WALL_NEWTON):
        f = (s + h) * T + c * T ** 4 - target
        step = f / (s + h + 4.0 * c * T ** 3)
        T = T - step
        if np.all(np.abs(step) <= 1e-14 * np.abs(T)):
            break
    if np.any(T <= 0):
        raise ProblemError(f"a radiating wall's temperature is {float(np.min(T)):.6g} K: temperatures there are "
                           "absolute (K) and must stay positive")
    return T


class Sweeps:
    """The sweep count and the residual history of every solve of a run."""

    def __init__(self):
        self.counts: list[int] = []
        self.first: list[float] = []

    def run(self, sweep, where: str) -> None:
        """Call ``sweep() -> relative residual of the iterate it solved from`` until the rule of the
        module doc holds."""
        history = []
        for count in range(1, SWEEP_MAX + 1):
            residual = sweep()
            history.append(residual)
            if not np.isfinite(residual):
                break
            if residual <= SWEEP_TOL:
                self.counts.append(count)
                if not self.first:
                    self.first = history
                return
        raise SweepError(f"fvm sweeps did not converge ({where}): relative residuals "
                         + ", ".join(f"{r:.2e}" for r in history[-6:]))

    def summary(self) -> dict:
        return {"sweep_solves": len(self.counts), "sweeps": int(sum(self.counts)),
                "sweeps_max": int(max(self.counts, default=0)), "sweep_tol": SWEEP_TOL,
                "sweep_residuals": self.first}
