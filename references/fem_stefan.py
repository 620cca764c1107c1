"""``fem-p1`` with a phase change (1D solidification): enthalpy method, backward Euler, Picard.

Unknown: T at the P1 nodes x_i = i dx of [0, L] (scikit-fem ``MeshLine`` / ``ElementLineP1``),
Dirichlet walls (values g(t) at every step time; the far field T(L, t) of the Stefan cases is
the exact solution).

Enthalpy per unit volume (J/m^3), smoothed over the mushy interval [T_m - eps/2, T_m + eps/2]
with the linear liquid fraction f(T) = clip((T - T_m + eps/2)/eps, 0, 1):

    H(T) = ∫ rho_c(T) dT + latent f(T)
         = rho_c_s (T - T_m) + (rho_c_l - rho_c_s) F(T) + latent f(T),   F(T) = ∫_{-inf}^T f,
    rho_c(T) = rho_c_s + (rho_c_l - rho_c_s) f(T),    k(T) = k_s + (k_l - k_s) f(T),

so H = rho_c_s (T - T_m) (solid) and latent + rho_c_l (T - T_m) (liquid) outside the interval,
and H'(T) = rho_c(T) + latent f'(T) (f' = 1/eps inside). ``EnthalpyLaw`` has H, H', k and the
exact inverse T(H) (piecewise linear; a quadratic inside the interval when rho_c_s != rho_c_l).

Discretisation (W_i = ∫ phi_i, the lumped mass: the usual choice for monotone enthalpy schemes,
since a consistent mass couples a node's latent release to its neighbours' rows, which is known
to produce over- and undershoots next to the front; not measured here):

    R_i(T) = W_i (H(T_i) - H(T_i^n)) / dt + Σ_j K_ij(k(T)) T_j = 0     (free nodes i),

K(k) = Σ_e k_e K_e, K_e = (1/h_e) [[1, -1], [-1, 1]] the unit-k P1 element stiffness (the
assembly ``fem_assembly._diffusion`` gives, tested) and k_e = (k(T_a) + k(T_b))/2 the mean of
the element's nodal conductivities: one tridiagonal matrix, solved with
``scipy.linalg.solve_banded``.

Picard iteration on the enthalpy form (Swaminathan & Voller 1992 linearisation, the
enthalpy-consistent variant): from T^0 = T^n (walls at g(t^{n+1})),

    (diag(W H'(T^k))/dt + K(k(T^k))) δ = -R(T^k)             (free nodes),
    H^{k+1} = H(T^k) + H'(T^k) δ,    T^{k+1} = T(H^{k+1})      (the exact inverse),

i.e. the linearisation H(T^{k+1}) ≈ H(T^k) + H'(T^k)(T^{k+1} - T^k) is applied to H, and T is
recovered from H: a node that the linear step would carry across the mushy interval with the
sensible slope H' = rho_c is put back on the H(T) curve (inside the interval), which is what
keeps the iteration from stalling or oscillating as eps shrinks (plain apparent heat capacity
does not do this). The residual is always recomputed from H exactly, so a converged step
satisfies the discrete enthalpy balance. Stopping rule: max_i |R_i| dt / W_i <= ``TOL`` H_scale
(an enthalpy error per unit volume; H_scale = latent + max rho_c x max |T - T_m| over the initial
field and the wall values), at most ``MAX_ITER`` iterations, else a ProblemError (fail loudly).

Mushy width (option ``mushy``, K): default eps = ``MUSHY_FACTOR`` * dx * G, G = |T_m - g_left(t_start)| / L
(the mean wall-to-far-field gradient scale), i.e. eps ∝ dx, fixed for the run. See
``tests/test_fem_stefan.py`` for the measured orders at fixed eps and at eps ∝ dx.

Time step (``core.schemes``, rule ``reference-enthalpy``; backward Euler is first order in time
anyway):

    dt = C dx L / alpha_max,  C = 0.05 (option ``dt_factor``),

shrunk to land on t_end. With C = 0.05 the temporal part of the stefan-1d front error is ~10 %
at every level (against a C/4 rerun), T Linf unchanged. Only backward Euler is implemented: the
rule has no other scheme (ProblemError, the scheme says why).

Initial state: the nodal enthalpy is the *sharp* enthalpy of the initial field (solid for
x_i < s(t_start), liquid for x_i >= s(t_start)), and T_i = T(H_i); so the latent content is
exact at t_start, and nodes inside the mushy band of the front (and, in the one-phase case, the
liquid at T_m, which reads T_m + eps/2) are moved onto the smoothed curve. Wall nodes: g(t_start).

Front: s(t) = the first T_m crossing from the left wall by linear interpolation between nodes,
recorded every step (``Solution.front``, a ``FrontResult``: history subsampled to <= 2000 points
as the particle front solvers, ``error`` = |s(t_end) - s_exact(t_end)|, ``history_error`` the
max over all steps).

Energy balance. E(t) = Σ_i W_i H(T_i) (all nodes, walls included; latent part latent Σ W_i f_i);
the heat flow into the body at a wall node b is the consistent FE reaction, the residual of its
row at the converged step, q_b^{n+1} = W_b (H(T_b^{n+1}) - H(T_b^n))/dt + (K T^{n+1})_b (W/m^2),
and Q = Σ_n dt (q_left^{n+1} + q_right^{n+1}) (the backward-Euler quadrature of the step).
``Solution.energy.error`` = |ΔE - Q| / |Q|. K has zero row (and column) sums, so summing all rows gives
ΔE - Q = dt Σ_n Σ_{free i} R_i^n: the defect is the Picard residual left at the steps (the
discrete scheme is conservative), 1e-15 .. 5e-13 on the Stefan cases at n = 21 .. 321.
``energy.wall_inflow_exact(_left, _right)`` are the exact-solution wall inflows (analytic
gradient, trapezoid in t over the steps) when the exact solution has a ``grad``: the left-wall
inflow converges at about first order; in the one-phase case the far-field wall held at T_m
(the middle of the interval) draws latent heat from the liquid, an O(sqrt(eps)) artefact of the
centred interval (``tests/test_fem_stefan.py``).

``Solution.diagnostics``: ``front_volume`` = Σ W_i (1 - f_i) (the solid volume, an integral front
position), ``picard`` (max / mean / total iterations per step), ``liquid_fraction``, ``mushy``
(eps); ``Solution.interpolant`` is the P1 ``FemField``. ``options``: the options instance with
scheme, dt_factor and mushy resolved.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_banded
from skfem import LinearForm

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
from ..core.problem import Problem, ProblemError, lattice_spacing
from ..core.schemes import scheme_for
from ..core.solution import EnergyBalance, Solution
from .fem import FemField
from .fem_assembly import build_basis
from .options import EnthalpyReferenceOptions

MUSHY_FACTOR = 8.0
"""Default eps = MUSHY_FACTOR dx |T_m - T_wall(t_start)| / L (4 dx on both Stefan cases)."""
TOL = 1e-10
"""Picard stopping tolerance (relative enthalpy residual per unit volume)."""
MAX_ITER = 50
"""Picard iterations per step before the solve fails."""


def tridiagonal_stiffness(k_e: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(diagonal, off-diagonal) of K = Σ_e k_e/h_e [[1, -1], [-1, 1]] on a 1D P1 mesh."""
    g = k_e / h
    diag = np.zeros(len(g) + 1)
    diag[:-1] += g
    diag[1:] += g
    return diag, -g


@dataclass
class PicardStats:
    iterations: list

    def summary(self) -> dict:
        its = np.asarray(self.iterations)
        return {"max": int(its.max()), "mean": float(its.mean()), "total": int(its.sum()),
                "tol": TOL, "max_iter": MAX_ITER}


def solve_fem_stefan(problem: Problem, n: int, options: EnthalpyReferenceOptions = EnthalpyReferenceOptions(),
                     *, update: str = "enthalpy") -> Solution:
    """The enthalpy FEM P1 solution (module doc) at dx = 1/(n - 1) with the scheme, dt factor and
    mushy width of ``options`` (the Solution carries them resolved).

    ``update`` (keyword only, not a registered option): "enthalpy" (the method) or
    "temperature", the plain apparent-heat-capacity Picard step T^{k+1} = T^k + δ with the same
    matrix and the same exact residual, kept to show in the tests why it is not used."""
    start = time.perf_counter()
    check_front_problem(problem, "fem-p1 enthalpy", subject="phase change")
    scheme = scheme_for(options.scheme, ENTHALPY_DISCRETISATION)
    pc = problem.phase_change
    dx = lattice_spacing(problem, n)
    law, time_step = enthalpy_setup(problem, dx, "fem-p1 enthalpy", update=update, mushy=options.mushy,
                                    mushy_factor=MUSHY_FACTOR, scheme=scheme, dt_factor=options.dt_factor)
    eps, dt, steps, C = law.eps, time_step.dt, time_step.steps, time_step.factor

    basis = build_basis(problem, n, 1)
    x = basis.doflocs[0]
    order = np.argsort(x, kind="stable")
    if not np.array_equal(order, np.arange(len(x))):
        raise AssertionError("P1 dofs of MeshLine are expected in x order")
    N = len(x)
    h = np.diff(x)
    W = LinearForm(lambda v, w: v).assemble(basis)

    length = problem.extent[0]
    times, walls, gl, gr = step_schedule(problem, dt, steps)

    T0 = initial_values(problem, x)
    H_sharp = np.where(x < pc.front, pc.solid.rho_c * (T0 - pc.T_m),
                       pc.latent + pc.liquid.rho_c * (T0 - pc.T_m))
    T = law.temperature(H_sharp)
    T[0], T[-1] = gl[0], gr[0]
    tol = picard_tolerance(problem, TOL, T0, gl, gr)

    H = law.enthalpy(T)
    E0, latent0 = float(W @ H), pc.latent * float(W @ law.fraction(T))
    s_hist = np.empty(steps + 1)
    s_hist[0] = crossing(x, T, pc.T_m)
    Q = np.zeros(2)
    stats = PicardStats([])
    ab = np.zeros((3, N - 2))
    for m in range(1, steps + 1):
        H_old = H
        T = T.copy()
        T[0], T[-1] = gl[m], gr[m]
        for it in range(MAX_ITER + 1):
            H = law.enthalpy(T)
            k_nodes = law.conductivity(T)
            diag, off = tridiagonal_stiffness(0.5 * (k_nodes[1:] + k_nodes[:-1]), h)
            KT = diag * T
            KT[:-1] += off * T[1:]
            KT[1:] += off * T[:-1]
            R = W * (H - H_old) / dt + KT
            worst = float(np.max(np.abs(R[1:-1]) * dt / W[1:-1]))
            if worst <= tol:
                break
            if it == MAX_ITER:
                raise picard_failure("fem-p1", m, times[m], dx, eps, worst, tol, MAX_ITER)
            cap = law.capacity(T)
            ab[1] = W[1:-1] * cap[1:-1] / dt + diag[1:-1]
            ab[0, 1:] = off[1:-1]
            ab[2, :-1] = off[1:-1]
            delta = solve_banded((1, 1), ab, -R[1:-1])
            if update == "enthalpy":
                T[1:-1] = law.temperature(H[1:-1] + cap[1:-1] * delta)
            else:
                T[1:-1] += delta
        stats.iterations.append(it)
        Q += dt * R[[0, -1]]
        s_hist[m] = crossing(x, T, pc.T_m)
    if not np.all(np.isfinite(T)):
        raise ProblemError(f"fem-p1 enthalpy: the solution became non-finite (dx = {dx:.4g})")

    E1, latent1 = float(W @ H), pc.latent * float(W @ law.fraction(T))
    inflow = float(Q.sum())
    d_lat = latent1 - latent0
    d_sens = (E1 - latent1) - (E0 - latent0)
    exact_inflow = exact_wall_inflow(problem, times, pc.solid.k, pc.liquid.k) or (None, None)
    energy = EnergyBalance(sensible_change=d_sens, latent_change=d_lat, wall_inflow_left=float(Q[0]),
                           wall_inflow_right=float(Q[1]), error=energy_error(d_sens, d_lat, inflow),
                           wall_inflow_exact_left=exact_inflow[0], wall_inflow_exact_right=exact_inflow[1],
                           definition="E = sum W_i H(T_i) (lumped); wall inflow = time sum of the FE reactions "
                                      "(residual of the Dirichlet rows); energy_error = |dE - Q| / |Q|")
    s = float(s_hist[-1])
    band = nodes_in_band(x[:, None], (length,), dx, lines=(s,) if math.isfinite(s) else ())
    diagnostics = {"front_volume": float(W @ (1.0 - law.fraction(T))), "mushy": eps,
                   "picard": stats.summary(), "liquid_fraction": law.fraction(T),
                   "rule": f"enthalpy P1, lumped mass, BE, Picard (Swaminathan-Voller, T from H); "
                           f"dt = {C} dx L/alpha_max; eps = {eps:.4g}"}
    options = dataclasses.replace(options, scheme=scheme.name, dt_factor=C, mushy=eps)
    return Solution(method="fem-p1", case=problem.name, n=n, nodes=x[:, None].copy(), values=T.copy(),
                    t=problem.t_end, dx=dx, dt=dt, steps=steps, dofs=N, wall_s=time.perf_counter() - start,
                    options=options, band=band, volumes=np.asarray(W, dtype=float), energy=energy,
                    front=front_result(problem, times, s_hist, steps, (walls[0].mode, walls[1].mode),
                                       with_history_error=True),
                    interpolant=FemField(basis, T.copy()), diagnostics=diagnostics)
