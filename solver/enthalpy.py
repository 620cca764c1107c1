"""``sph`` with a phase change: the enthalpy-form SPH baseline (1D), no front tracking.

Volumetric enthalpy H (J/m^3, zero for solid at T_m) is integrated at every particle; the phase
and the temperature follow from H through a mushy interval of width eps around T_m:

    H_a = -rho_c_s eps/2,   H_b = latent + rho_c_l eps/2
    H <= H_a:        T = T_m + H/rho_c_s,                    f = 0   (solid)
    H_a < H < H_b:   f = (H - H_a)/(H_b - H_a),  T = T_m - eps/2 + eps f   (mushy)
    H >= H_b:        T = T_m + (H - latent)/rho_c_l,         f = 1   (liquid)

i.e. T(H) is piecewise linear with the latent heat (and the sensible heat of the interval)
spread over [T_m - eps/2, T_m + eps/2]; f is the liquid fraction, k = k_s + f (k_l - k_s).
Default eps = ``MUSHY_FRACTION`` |T_m - T_wall| = 0.05 |T_m - T(0, t_start)| (option ``mushy``).
H is initialised from the *sharp* enthalpy of the initial state (rho_c_s (T - T_m) for
x < s(t_start), latent + rho_c_l (T - T_m) beyond), so the latent content is exact at t_start.
(For the one-phase case the liquid at T = T_m then reads T = T_m + ~eps/2 through the map.)

Conduction (Morris / Cleary-Monaghan form, raw by default, kernel truncated at the walls):

    dH_i/dt = sum_j w_ij k_ij (T_j - T_i),   k_ij = 2 k_i k_j / (k_i + k_j),

w_ij the Morris weights of ``solver.operators`` over the particles that exist (no ghosts);
``normalize`` divides by the (truncated) second moment M_i. The wall particles hold the
Dirichlet T. Forward Euler; since dT/dH <= 1/rho_c_min the update is monotone for
dt <= dt_max = rho_c_min / (k_max max_i sum_j w_ij); the time scheme's rule ``particle-enthalpy``
(``core.schemes``) takes dt = dt_factor dt_max, dt_factor in (0, 1], default 0.5 (the convention
of the static ``sph``).

Front position: the first T_m crossing from the cold wall, by linear interpolation between the
two particles around it.

Energy (same definitions as ``solver.stefan``): E = sum_i V_i H_i (trapezoid volumes, wall
particles at H(T_wall) through the map), E_latent = latent sum_i V_i f_i, E_sensible = E -
E_latent; Q = time integral (trapezoid) of the second-order wall heat flows of
``core.front``; ``energy_error`` = |dE - Q| / |Q|. With raw weights the pairwise sum
is antisymmetric, so the interior enthalpy changes exactly by the heat exchanged with the wall
particles: ``energy["discrete_defect"]`` (relative) is rounding-level, a check of the scheme.

Only forward Euler has a ``particle-enthalpy`` rule (the other schemes refuse it, saying why).
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ..core.band import band_mask as nodes_in_band
from ..core.front import check_front_problem, default_mushy, energy_error, front_result, initial_values, step_schedule
from ..core.lattice import Lattice, check_resolution
from ..core.problem import Problem, ProblemError
from ..core.schemes import scheme_for
from ..core.solution import EnergyBalance, Solution
from ._jit import jit
from .operators import morris_csr
from .options import EnthalpyParticleOptions

DISCRETISATION = "particle-enthalpy"
"""The time-step rule (``core.schemes``) of the enthalpy-form SPH."""

MUSHY_FRACTION = 0.05
"""Default mushy width eps as a fraction of |T_m - T(0, t_start)|."""

CHUNK = 65536


@jit
def _state(H, T_m, eps, latent, rc_s, rc_l, k_s, k_l):
    """(T, f, k) of one particle from its enthalpy H (module doc)."""
    H_a = -rc_s * 0.5 * eps
    H_b = latent + rc_l * 0.5 * eps
    if H <= H_a:
        return T_m + H / rc_s, 0.0, k_s
    if H >= H_b:
        return T_m + (H - latent) / rc_l, 1.0, k_l
    f = (H - H_a) / (H_b - H_a)
    return T_m - 0.5 * eps + eps * f, f, k_s + f * (k_l - k_s)


@jit
def _enthalpy_of(T, T_m, eps, latent, rc_s, rc_l):
    """Inverse map H(T) (used for the wall particles)."""
    if T <= T_m - 0.5 * eps:
        return rc_s * (T - T_m)
    if T >= T_m + 0.5 * eps:
        return latent + rc_l * (T - T_m)
    H_a = -rc_s * 0.5 * eps
    H_b = latent + rc_l * 0.5 * eps
    return H_a + (H_b - H_a) * (T - (T_m - 0.5 * eps)) / eps


@jit
def _crossing(T, T_m, dx):
    """First T_m crossing from x = 0 by linear interpolation (NaN when there is none)."""
    for i in range(1, T.size):
        if T[i] >= T_m:
            if T[i] == T[i - 1]:
                return (i - 0.5) * dx
            return (i - 1 + (T_m - T[i - 1]) / (T[i] - T[i - 1])) * dx
    return np.nan


@jit
def _fill(H, T, f, k, T_m, eps, latent, rc_s, rc_l, k_s, k_l, g_left, g_right):
    N = H.size
    for i in range(1, N - 1):
        T[i], f[i], k[i] = _state(H[i], T_m, eps, latent, rc_s, rc_l, k_s, k_l)
    H[0] = _enthalpy_of(g_left, T_m, eps, latent, rc_s, rc_l)
    _, f[0], k[0] = _state(H[0], T_m, eps, latent, rc_s, rc_l, k_s, k_l)
    T[0] = g_left
    H[N - 1] = _enthalpy_of(g_right, T_m, eps, latent, rc_s, rc_l)
    _, f[N - 1], k[N - 1] = _state(H[N - 1], T_m, eps, latent, rc_s, rc_l, k_s, k_l)
    T[N - 1] = g_right


@jit
def _wall_flows(T, k, dx):
    N = T.size
    q_left = -k[0] * (-3.0 * T[0] + 4.0 * T[1] - T[2]) / (2.0 * dx)
    q_right = k[N - 1] * (3.0 * T[N - 1] - 4.0 * T[N - 2] + T[N - 3]) / (2.0 * dx)
    return q_left, q_right


@jit
def _steps(H, T, f, k, dt, gl, gr, dx, T_m, eps, latent, rc_s, rc_l, k_s, k_l,
           indptr, indices, w, s_hist, acc):
    """``gl.size`` forward-Euler steps of H; gl/gr the wall T at the new time levels.
    ``acc`` = [Q_left, Q_right, q_left(t_k), q_right(t_k), Q_discrete] is updated in place."""
    N = H.size
    dH = np.zeros(N)
    for step in range(gl.size):
        exchanged = 0.0
        for i in range(1, N - 1):
            acc_i = 0.0
            for q in range(indptr[i], indptr[i + 1]):
                j = indices[q]
                kij = 2.0 * k[i] * k[j] / (k[i] + k[j])
                term = w[q] * kij * (T[j] - T[i])
                acc_i += term
                if j == 0 or j == N - 1:
                    exchanged += dx * term
            dH[i] = acc_i
        acc[4] += dt * exchanged
        for i in range(1, N - 1):
            H[i] += dt * dH[i]
        _fill(H, T, f, k, T_m, eps, latent, rc_s, rc_l, k_s, k_l, gl[step], gr[step])
        q_left, q_right = _wall_flows(T, k, dx)
        acc[0] += 0.5 * dt * (acc[2] + q_left)
        acc[1] += 0.5 * dt * (acc[3] + q_right)
        acc[2] = q_left
        acc[3] = q_right
        s_hist[step] = _crossing(T, T_m, dx)
        if not math.isfinite(H[N // 2]):
            return 1
    return 0


def solve_enthalpy(problem: Problem, n: int,
                   options: EnthalpyParticleOptions = EnthalpyParticleOptions()) -> Solution:
    """Enthalpy-form SPH (module doc) at resolution dx = 1/(n - 1) with ``options``' kappa,
    normalize, scheme, dt factor and mushy width (the Solution carries them resolved)."""
    start = time.perf_counter()
    check_front_problem(problem, "sph")
    scheme = scheme_for(options.scheme, DISCRETISATION)
    kappa, normalize, mushy = options.kappa, options.normalize, options.mushy
    pc = problem.phase_change
    eps = default_mushy(problem, MUSHY_FRACTION) if mushy is None else float(mushy)
    if not (math.isfinite(eps) and eps >= 0.0):
        raise ProblemError(f"mushy interval width must be >= 0, got {mushy!r}")
    lattice = Lattice.for_problem(problem, n)
    check_resolution(lattice, kappa)
    dx, N = lattice.dx, lattice.size
    x = lattice.nodes[:, 0]
    indptr, i, j, w = morris_csr(lattice, kappa * dx, normalize)
    k_max = max(pc.solid.k, pc.liquid.k)
    rc_min = min(pc.solid.rho_c, pc.liquid.rho_c)
    dt_max = rc_min / (k_max * float(np.max(np.bincount(i, w, minlength=N))))
    step = scheme.step(DISCRETISATION, options.dt_factor, span=problem.t_end - problem.t_start, dx=dx,
                       length=problem.extent[0], alpha_max=max(pc.solid.alpha, pc.liquid.alpha),
                       stable=lambda: dt_max)
    dt, steps = step.dt, step.steps

    t_hist, walls, gl, gr = step_schedule(problem, dt, steps)
    T0 = initial_values(problem, x)
    H = np.where(x < pc.front, pc.solid.rho_c * (T0 - pc.T_m), pc.latent + pc.liquid.rho_c * (T0 - pc.T_m))
    T, f, k = np.empty(N), np.empty(N), np.empty(N)
    args = (pc.T_m, eps, pc.latent, pc.solid.rho_c, pc.liquid.rho_c, pc.solid.k, pc.liquid.k)
    _fill(H, T, f, k, *args, gl[0], gr[0])
    V = lattice.volumes
    E0, latent0, H_int0 = float(V @ H), pc.latent * float(V @ f), dx * float(H[1:-1].sum())
    s_hist = np.empty(steps + 1)
    s_hist[0] = _crossing(T, pc.T_m, dx)
    q0 = _wall_flows(T, k, dx)
    acc = np.array([0.0, 0.0, q0[0], q0[1], 0.0])
    done = 0
    while done < steps:
        m = min(CHUNK, steps - done)
        status = _steps(H, T, f, k, dt, gl[done + 1:done + 1 + m], gr[done + 1:done + 1 + m], dx, *args,
                        indptr, j.astype(np.int64), w.astype(float), s_hist[done + 1:done + 1 + m], acc)
        if status:
            raise ProblemError(f"sph enthalpy: the solution became non-finite (dx = {dx:.4g})")
        done += m
    E1, latent1 = float(V @ H), pc.latent * float(V @ f)
    H_int1 = dx * float(H[1:-1].sum())
    inflow = float(acc[0] + acc[1])
    d_sens, d_lat = (E1 - latent1) - (E0 - latent0), latent1 - latent0
    s = float(s_hist[-1])
    energy = EnergyBalance(sensible_change=d_sens, latent_change=d_lat, wall_inflow_left=float(acc[0]),
                           wall_inflow_right=float(acc[1]), error=energy_error(d_sens, d_lat, inflow),
                           definition="E = sum V_i H_i; wall inflow = time integral of the second-order "
                                      "wall heat flows")
    band = nodes_in_band(lattice.nodes, lattice.extent, dx, kappa, (s,) if math.isfinite(s) else ())
    diagnostics = {"mushy": eps, "dt_max": dt_max, "liquid_fraction": f.copy(),
                   "discrete_inflow": float(acc[4]),
                   "discrete_defect": abs(H_int1 - H_int0 - acc[4]) / max(abs(acc[4]), 1e-300)}
    return Solution(method="sph", case=problem.name, n=n, nodes=lattice.nodes, values=T.copy(),
                    t=problem.t_end, dx=dx, dt=dt, steps=steps, dofs=N, wall_s=time.perf_counter() - start,
                    options=dataclasses.replace(options, dt_factor=step.factor, mushy=eps), band=band, volumes=V,
                    energy=energy, diagnostics=diagnostics,
                    front=front_result(problem, t_hist, s_hist, steps, (walls[0].mode, walls[1].mode)))
