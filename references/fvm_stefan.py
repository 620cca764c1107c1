"""``fvm`` with a phase change (1D solidification): enthalpy method, backward Euler, Picard.

Grid: the cells of ``references.fvm`` (FiPy ``Grid1D``, size dx = 1/(n - 1), centres x_P =
(P + 1/2) dx on [0, L]); Dirichlet walls on the two boundary faces, values g(t) at every step
time (``core.front.WallValues``: the far field T(L, t) of the Stefan cases is the exact
solution, evaluated once for the array of step times).

Enthalpy per unit volume (J/m^3), the latent heat spread over the mushy interval
[T_m - eps/2, T_m + eps/2] by the linear liquid fraction f(T) = clip((T - T_m + eps/2)/eps, 0, 1):

    H(T) = int rho_c(T) dT + latent f(T) = rho_c_s (T - T_m) + (rho_c_l - rho_c_s) F(T) + latent f(T),
    F(T) = int_{-inf}^T f,  rho_c(T) = rho_c_s + (rho_c_l - rho_c_s) f,  k(T) = k_s + (k_l - k_s) f,

H'(T) = rho_c(T) + latent/eps inside the closed interval. ``EnthalpyLaw`` has H, H', k and the
exact inverse T(H) (piecewise linear; a quadratic inside when rho_c_s != rho_c_l).

Discretisation (finite volumes, backward Euler), per cell P of volume V = dx:

    R_P(T) = V (H(T_P) - H(T_P^n))/dt - sum_f k_f w_f (T_Q - T_P) - sum_b k_b w_b (g_b - T_P) = 0,

f the two faces of P (neighbour Q), w_f = A_f/d_PQ = 1/dx and, on a wall face b, w_b = A_b/d_Pb =
2/dx (the Dirichlet face of FiPy: face value g, distance dx/2); k_f = 2 k_P k_Q/(k_P + k_Q), the
harmonic face value (``harmonicFaceValue``) of the cell conductivities k(T_P), and k_b = k(T_P).

FiPy and scipy. The spatial operator is FiPy's: ``FiPyOperator`` assembles FiPy's
``DiffusionTerm`` once, with a unit face coefficient and the walls constrained, and reads the
geometric face weights w_f, w_b off that matrix (off-diagonals and diagonal remainders). Every
Picard iteration then rebuilds the operator for the current face coefficients k_f as
sum_f k_f w_f (face stencils) and solves the tridiagonal system with ``scipy.linalg.solve_banded``
(FiPy's own ``eq.solve`` costs ~10-20 ms per call here, ~100 times a whole Picard
iteration of this solver, 0.15 ms at n = 81). That this equals FiPy's
assembly of ``DiffusionTerm(k.harmonicFaceValue)`` for a non-uniform k is tested.

Picard iteration on the enthalpy form (the enthalpy-consistent linearisation of Voller &
Swaminathan): from T^0 = T^n,

    V (H(T^k) + H'(T^k) (T~ - T^k) - H^n)/dt = sum fluxes(T~; k(T^k))       (linear, tridiagonal)
    H^{k+1} = H(T^k) + H'(T^k) (T~ - T^k),   T^{k+1} = T(H^{k+1})          (exact inverse),

so a cell the linear step would carry across the mushy interval with the sensible slope is put
back on the H(T) curve (plain apparent heat capacity, T^{k+1} = T~, oscillates or stalls as eps
shrinks: tested, keyword ``update="temperature"``). The residual R(T^{k+1}) is recomputed from H
exactly with k(T^{k+1}); stopping rule max_P |R_P| dt/V <= ``TOL`` H_scale (an enthalpy error per
unit volume; H_scale = latent + max rho_c x max |T - T_m| over the initial field and the wall
values), at most ``MAX_ITER`` iterations per step, else ``PicardError`` (fails loudly).

Mushy width (option ``mushy``, K): default eps = ``MUSHY_CELLS`` dx |T_m - g_left(t_start)| / L
(eps proportional to dx; 0.5 dx K/m on the Stefan cases), fixed for the run.

Time step (``core.schemes``, rule ``reference-enthalpy``): dt = C dx L / alpha_max, C = 0.05
(option ``dt_factor``), shrunk to land on t_end; backward Euler is first order in time, so with dt
proportional to dx the temporal error scales like the (first-order) enthalpy error. Only backward
Euler: the rule has no other scheme (ProblemError, the scheme says why).

Initial state: the sharp enthalpy of the initial field, cell-averaged in its latent part: H_P =
rho_c (T0(x_P) - T_m) with rho_c of the phase at x_P, plus latent x (the liquid length fraction
of the cell, clip((x_P + dx/2 - s(t_start))/dx, 0, 1)), and T_P = T(H_P). So the total latent
content is exact at t_start (sampling the sharp H at the centres instead misplaces up to
latent dx/2: measured, it doubles the early front error, max over t 1.8e-2 vs 1.2e-2 at n = 21).

Front: the first T_m crossing from the cold wall, by linear interpolation between the wall
value (x = 0), the cell centres and the far wall value (x = L), recorded every step
(``Solution.front``: history subsampled to <= 2000 points as the particle front solvers,
``error`` = |s(t_end) - s_exact(t_end)|, ``history_error`` the max over all steps).

Energy balance: E = sum_P V H(T_P) (latent part latent sum V f); heat flow into the body at a
wall, from the face gradient the scheme uses (two-point, face value g at distance dx/2),

    q_left = k(T_0) (g_left - T_0)/(dx/2),   q_right = k(T_{N-1}) (g_right - T_{N-1})/(dx/2),

at the converged state of every step, Q = sum_n dt (q_left^{n+1} + q_right^{n+1}) (the
backward-Euler quadrature of the step). ``energy_error`` = |Delta E - Q| / |Q|. Interior face
fluxes cancel pairwise, so Delta E - Q = sum_n dt sum_P R_P: the defect measures the Picard
residual left (the scheme is conservative), ~1e-11 (tests). ``energy["wall_inflow_exact"]``: the
exact solution's wall inflow (analytic gradient, trapezoid over the steps), to judge the flux.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from fipy import CellVariable, DiffusionTerm, FaceVariable
from fipy.solvers.scipy import LinearLUSolver
from scipy.linalg import solve_banded

from ..core.band import band_mask as nodes_in_band
from ..core.front import (
    ENTHALPY_DISCRETISATION,
    check_front_problem,
    crossing,
    energy_error,
    enthalpy_setup,
    exact_wall_inflow,
    front_result,
    initial_values,
    picard_failure,
    picard_tolerance,
    step_schedule,
)
from ..core.problem import Problem, ProblemError
from ..core.schemes import scheme_for
from ..core.solution import EnergyBalance, Solution
from .fvm import make_mesh
from .options import EnthalpyReferenceOptions

MUSHY_CELLS = 2.0
"""Default eps = MUSHY_CELLS dx |T_m - T_wall| / L."""
TOL = 1e-10
"""Picard stopping tolerance (enthalpy residual per unit volume, relative to H_scale)."""
MAX_ITER = 50
"""Picard iterations per step before the solve fails."""


class FiPyOperator:
    """FiPy's 1D diffusion operator with Dirichlet walls, assembled once (module doc).

    ``w`` (N - 1,) the interior face weights A_f/d_PQ, ``w_left``/``w_right`` the wall face
    weights A_b/d_Pb, all read off FiPy's matrix of ``DiffusionTerm(coeff=1)`` with the two
    wall faces constrained."""

    def __init__(self, mesh):
        self.mesh = mesh
        N = mesh.numberOfCells
        if N < 3:
            raise ProblemError(f"fvm enthalpy needs at least 3 cells, got {N}")
        T = CellVariable(mesh=mesh, value=0.0)
        walls = mesh.facesLeft | mesh.facesRight
        T.constrain(FaceVariable(mesh=mesh, value=1.0), where=walls)
        eq = DiffusionTerm(coeff=FaceVariable(mesh=mesh, value=1.0))
        eq.cacheMatrix()
        eq.cacheRHSvector()
        eq.sweep(var=T, solver=LinearLUSolver(tolerance=1e-12, iterations=10))
        M = eq.matrix.matrix.tocsr()  # scipy sparse (FiPy's scipy backend)
        rhs = np.asarray(eq.RHSvector, dtype=float)
        self.w = np.asarray(M.diagonal(1), dtype=float).copy()
        if (not np.allclose(M.diagonal(-1), self.w, rtol=1e-14, atol=0) or np.any(self.w <= 0)
                or M.nnz > 3 * N - 2):
            raise AssertionError("FiPy's unit diffusion matrix is expected tridiagonal, symmetric, "
                                 "with positive off-diagonals")
        diag = np.asarray(M.diagonal(0), dtype=float)
        self.w_left = -(diag[0] + self.w[0])
        self.w_right = -(diag[-1] + self.w[-1])
        if not (np.isclose(-rhs[0], self.w_left, rtol=1e-12) and np.isclose(-rhs[-1], self.w_right, rtol=1e-12)):
            raise AssertionError("FiPy's Dirichlet RHS is expected to be -w_b g")
        self.N = N

    @staticmethod
    def face_k(k_cells: np.ndarray) -> np.ndarray:
        """Harmonic face values of the cell conductivities at the interior faces (uniform cells)."""
        return 2.0 * k_cells[:-1] * k_cells[1:] / (k_cells[:-1] + k_cells[1:])

    def banded(self, k_cells: np.ndarray, diag_extra: np.ndarray) -> np.ndarray:
        """(3, N) banded form of  diag(diag_extra) + A(k),  A = -(FiPy diffusion matrix)."""
        g = self.face_k(k_cells) * self.w
        ab = np.zeros((3, self.N))
        ab[0, 1:] = -g
        ab[2, :-1] = -g
        d = diag_extra.copy()
        d[:-1] += g
        d[1:] += g
        d[0] += k_cells[0] * self.w_left
        d[-1] += k_cells[-1] * self.w_right
        ab[1] = d
        return ab

    def wall_flows(self, T: np.ndarray, k_cells: np.ndarray, g_left: float, g_right: float) -> tuple[float, float]:
        """Heat flows into the body through the wall faces (W/m^2 per unit area in 1D)."""
        return (k_cells[0] * self.w_left * (g_left - T[0]), k_cells[-1] * self.w_right * (g_right - T[-1]))

    def flux_sum(self, T: np.ndarray, k_cells: np.ndarray, g_left: float, g_right: float) -> np.ndarray:
        """sum over the faces of P of the heat flow into P (interior + wall faces)."""
        flow = self.face_k(k_cells) * self.w * (T[1:] - T[:-1])  # from P to P + 1 is -flow
        out = np.zeros(self.N)
        out[:-1] += flow
        out[1:] -= flow
        q_l, q_r = self.wall_flows(T, k_cells, g_left, g_right)
        out[0] += q_l
        out[-1] += q_r
        return out


def initial_enthalpy(x: np.ndarray, T0: np.ndarray, dx: float, pc) -> np.ndarray:
    """Sensible part rho_c (T0 - T_m) of the phase at the centre, latent part latent x the
    liquid length fraction of the cell, clip((x_P + dx/2 - s0)/dx, 0, 1) (module doc)."""
    phase_rc = np.where(x < pc.front, pc.solid.rho_c, pc.liquid.rho_c)
    liquid = np.clip((x + 0.5 * dx - pc.front) / dx, 0.0, 1.0)
    return phase_rc * (T0 - pc.T_m) + pc.latent * liquid


def solve_fvm_stefan(problem: Problem, n: int, options: EnthalpyReferenceOptions = EnthalpyReferenceOptions(),
                     *, update: str = "enthalpy") -> Solution:
    """The enthalpy FVM solution (module doc) on cells of size dx = 1/(n - 1) with the scheme, dt
    factor and mushy width of ``options`` (the Solution carries them resolved).

    ``update`` (keyword only, not a registered option): "enthalpy" (the method) or
    "temperature", the plain apparent-heat-capacity step T^{k+1} = T~ with the same matrix and
    the same exact residual, kept to show in the tests why it is not used."""
    start = time.perf_counter()
    check_front_problem(problem, "fvm enthalpy", subject="phase change")
    scheme = scheme_for(options.scheme, ENTHALPY_DISCRETISATION)
    pc = problem.phase_change
    mesh, dx = make_mesh(problem, n)
    law, time_step = enthalpy_setup(problem, dx, "fvm enthalpy", update=update, mushy=options.mushy,
                                    mushy_factor=MUSHY_CELLS, scheme=scheme, dt_factor=options.dt_factor)
    eps, dt, steps, C = law.eps, time_step.dt, time_step.steps, time_step.factor
    op = FiPyOperator(mesh)
    N = op.N
    x = np.asarray(mesh.cellCenters.value)[0].copy()
    V = np.asarray(mesh.cellVolumes, dtype=float)
    length = problem.extent[0]
    times, walls, g_left, g_right = step_schedule(problem, dt, steps)

    T0 = initial_values(problem, x)
    H = initial_enthalpy(x, T0, dx, pc)
    T = law.temperature(H)
    tol = picard_tolerance(problem, TOL, T0, g_left, g_right)
    E0 = float(np.sum(V * law.enthalpy(T)))
    L0 = float(np.sum(V * pc.latent * law.fraction(T)))
    wall_x = np.concatenate([[0.0], x, [length]])

    s_hist = np.empty(steps + 1)
    s_hist[0] = crossing(wall_x, np.concatenate([[g_left[0]], T, [g_right[0]]]), pc.T_m)
    iterations = np.zeros(steps, dtype=np.int64)
    Q_left = Q_right = 0.0
    for step in range(steps):
        gl, gr = g_left[step + 1], g_right[step + 1]
        Hn = law.enthalpy(T)
        Tk = T
        for it in range(1, MAX_ITER + 1):
            k = law.conductivity(Tk)
            Hk = law.enthalpy(Tk)
            Hp = law.capacity(Tk)
            a = V * Hp / dt
            rhs = a * Tk - V * (Hk - Hn) / dt
            rhs[0] += k[0] * op.w_left * gl
            rhs[-1] += k[-1] * op.w_right * gr
            T_lin = solve_banded((1, 1), op.banded(k, a), rhs, check_finite=False)
            if update == "enthalpy":
                Tk = law.temperature(Hk + Hp * (T_lin - Tk))
            else:
                Tk = T_lin
            k_new = law.conductivity(Tk)
            R = V * (law.enthalpy(Tk) - Hn) / dt - op.flux_sum(Tk, k_new, gl, gr)
            res = float(np.max(np.abs(R) * dt / V))
            if not math.isfinite(res):
                break
            if res <= tol:
                break
        else:
            it = MAX_ITER + 1
        if not (math.isfinite(res) and res <= tol):
            raise picard_failure("fvm", step + 1, times[step + 1], dx, eps, res, tol, MAX_ITER)
        iterations[step] = it
        T = Tk
        q_l, q_r = op.wall_flows(T, k_new, gl, gr)
        Q_left += dt * q_l
        Q_right += dt * q_r
        s_hist[step + 1] = crossing(wall_x, np.concatenate([[gl], T, [gr]]), pc.T_m)

    E1 = float(np.sum(V * law.enthalpy(T)))
    L1 = float(np.sum(V * pc.latent * law.fraction(T)))
    s = float(s_hist[-1])
    Q = Q_left + Q_right
    exact_Q = exact_wall_inflow(problem, times, pc.solid.k, pc.liquid.k) or (None, None)
    d_sens, d_lat = (E1 - L1) - (E0 - L0), L1 - L0
    energy = EnergyBalance(sensible_change=d_sens, latent_change=d_lat, wall_inflow_left=Q_left,
                           wall_inflow_right=Q_right, error=energy_error(d_sens, d_lat, Q),
                           wall_inflow_exact_left=exact_Q[0], wall_inflow_exact_right=exact_Q[1],
                           definition="E = sum V_i H(T_i); wall inflow = time sum of the second-order "
                                      "wall heat flows")
    band = nodes_in_band(x[:, None], (length,), dx, lines=(s,))
    values = np.array(T, dtype=float)
    diagnostics = {"mushy": eps, "update": update,
                   "picard": {"max": int(iterations.max()), "mean": float(iterations.mean()),
                              "total": int(iterations.sum()), "tol": TOL, "max_iter": MAX_ITER},
                   "enthalpy_rule": f"BE enthalpy, Picard (H-consistent), eps = {eps:.4g} K, "
                                    f"dt = {C} dx L/alpha_max, FiPy operator (assembled once) + solve_banded"}
    return Solution(method="fvm", case=problem.name, n=n, nodes=x[:, None].copy(), values=values,
                    t=problem.t_end, dx=dx, dt=dt, steps=steps, dofs=N, wall_s=time.perf_counter() - start,
                    options=dataclasses.replace(options, scheme=scheme.name, dt_factor=C, mushy=eps),
                    band=band, volumes=V.copy(), energy=energy, diagnostics=diagnostics,
                    front=front_result(problem, times, s_hist, steps, (walls[0].mode, walls[1].mode),
                                       with_history_error=True),
                    interpolant=_interpolator(wall_x, np.concatenate([[g_left[-1]], values, [g_right[-1]]])))


def _interpolator(xs: np.ndarray, Ts: np.ndarray):
    """Piecewise-linear T at t_end through the wall values and the cell centres."""
    def interpolate(points) -> np.ndarray:
        pts = np.asarray(points, dtype=float).reshape(-1)
        if np.any(pts < -1e-9 * xs[-1]) or np.any(pts > xs[-1] * (1 + 1e-9)):
            raise ProblemError("fvm interpolate: points outside the domain")
        return np.interp(pts, xs, Ts)
    return interpolate
