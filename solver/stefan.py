"""``sph-fdm`` with a moving phase boundary (front tracking), 1D (docs/method.md "Moving phase boundary").

Particles x_i = i dx, i = 0..N-1 on [0, L]; the walls i = 0 and N-1 are Dirichlet particles
(values evaluated at every step time). Solid for x < s(t), liquid for x > s(t), each with its
own (k, rho_c). The front is a first-type boundary T = T_m for both phases.

Near-front rule (theta = ``THETA`` = 0.5, the rule of docs/method.md). With delta_i = |x_i - s|:

* a particle with delta < theta dx is *slaved*: it is not integrated but set after every step
  from the quadratic through (s, T_m) and the next two integrated particles of its phase;
* the integrated particle next to the front, at distance d (theta dx <= d < (1 + theta) dx,
  i.e. delta or delta + dx when its neighbour is slaved), takes the Shortley-Weller stencil
      L_i = 2/(d + dx) [ (T_m - T_i)/d + (T_far - T_i)/dx ]
  (T_far the particle on its other side);
* every other particle whose support (radius 2h, h = kappa dx) crosses the front or a wall
  takes the 3-point FDM stencil; the rest take the Morris SPH Laplacian (raw or normalised,
  weights from ``solver.operators``) of its own phase (its support holds one phase only);
* a particle the front crosses changes phase (the classification is by x_i < s every step); it
  is slaved (delta < theta dx) until it rejoins the integrated set at delta >= theta dx.

Front: latent ds/dt = k_s dT_s/dx - k_l dT_l/dx at x = s, each derivative from the one-sided
quadratic through (s, T_m) and the two nearest integrated particles of that phase (distances
d and d + dx from the front; a slaved particle lies on that same quadratic). Forward Euler for
both T and s: T^{k+1} = T^k + dt alpha L(T^k; s^k), s^{k+1} = s^k + dt v(T^k, s^k).

Time step. The Shortley-Weller row has diagonal -2 alpha/(d dx) >= -2 alpha/(theta dx^2), so
every row stays non-negative (forward Euler monotone) for

    dt <= dt_max = min( theta dx^2 / (2 alpha_max),  1 / (alpha_max max_i sum_j w_ij) )

(the second term: the SPH rows; the regular FDM rows need dx^2/(2 alpha), weaker). At
theta = 0.5 the first term is alpha_max dt/dx^2 = 0.25 (twice that step is not monotone: the
front history oscillates at n = 161, docs/method.md). The time scheme's rule ``front-tracking``
(``core.schemes``) takes dt = dt_factor * dt_max with dt_factor (default 1) in (0, 1], shrunk so
that the steps land on t_end.

Energy balance (reported, not enforced). E = E_sensible + E_latent with
    E_sensible = int_0^s rho_c_s (T - T_m) dx + int_s^L rho_c_l (T - T_m) dx,
    E_latent   = latent (L - s),
each integral by the trapezoid rule over the particles of its phase plus the partial cell to the
front (where T = T_m). Exactly dE/dt = q_left + q_right (heat flows into the body at the walls,
``core.front``: the one-sided quadratic through the wall particle and the next two
particles, or the front when it is nearer than the second particle), integrated by the
trapezoid rule over the steps. ``energy_error`` = |dE_sensible + dE_latent - Q| / |Q|.

Initial state: ``problem.initial`` at the particles, the wall values at t_start, and the slaved
particles set by the rule above. Wall values: every step time (``core.front.WallValues``).
``dofs`` = N particles + the front position. Only forward Euler has a ``front-tracking`` rule (the
other schemes refuse it, saying why); ``theta`` is a keyword of ``solve_front_tracking`` only (not
a registered option).
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from ..core import defects
from ..core.band import band_mask as nodes_in_band
from ..core.band import band_radius
from ..core.front import check_front_problem, energy_error, front_result, initial_values, step_schedule
from ..core.lattice import Lattice, check_resolution
from ..core.problem import Problem, ProblemError
from ..core.schemes import scheme_for
from ..core.solution import EnergyBalance, Solution
from ._jit import jit
from .operators import morris_csr
from .options import ParticleOptions

DISCRETISATION = "front-tracking"
"""The time-step rule (``core.schemes``) of the front tracker."""

THETA = 0.5
"""Slaving threshold: particles with delta < THETA dx from the front are not integrated."""

CHUNK = 65536
"""Steps per call of the jitted kernel."""

_STATUS = {1: "the front came within (1 + theta) dx of the left wall (too few solid particles)",
           2: "the front came within (1 + theta) dx of the right wall (too few liquid particles)",
           3: "the solution became non-finite"}


# ---------------------------------------------------------------------------------------------
# jitted pieces (each has a numpy twin or a direct check in tests/test_stefan.py)
# ---------------------------------------------------------------------------------------------

@jit
def _locate(s, dx, N, theta):
    """(js, fs, fl): js the last solid particle (x_js < s), fs/fl the integrated particles next to
    the front on the solid/liquid side (js - 1 / js + 2 when js / js + 1 is slaved)."""
    js = int(math.floor(s / dx))
    if js * dx >= s:
        js -= 1
    js = min(max(js, -1), N - 1)
    fs = js
    if s - js * dx < theta * dx:
        fs = js - 1
    fl = js + 1
    if fl * dx - s < theta * dx:
        fl = js + 2
    return js, fs, fl


@jit
def _quadratic(d1, d2, u1, u2):
    """(b, c) of u(r) = b r + c r^2 through (d1, u1), (d2, u2); r = distance from the front."""
    den = d1 * d2 * (d2 - d1)
    return (u1 * d2 * d2 - u2 * d1 * d1) / den, (u2 * d1 - u1 * d2) / den


@jit
def _front_speed(T, s, dx, fs, fl, T_m, k_s, k_l, latent):
    """ds/dt = (k_s dT_s/dx - k_l dT_l/dx)/latent from the two one-sided quadratics."""
    d_s = s - fs * dx
    b_s, _ = _quadratic(d_s, d_s + dx, T[fs] - T_m, T[fs - 1] - T_m)
    d_l = fl * dx - s
    b_l, _ = _quadratic(d_l, d_l + dx, T[fl] - T_m, T[fl + 1] - T_m)
    # dT_s/dx = -b_s (r = s - x on the solid side), dT_l/dx = +b_l
    return (-k_s * b_s - k_l * b_l) / latent


@jit
def _set_slaved(T, s, dx, p, fs, fl, T_m):
    """T_p from the quadratic through (s, T_m) and the next two integrated particles of its phase."""
    if p * dx < s:
        a = min(fs, p - 1)
        d1 = s - a * dx
        b, c = _quadratic(d1, d1 + dx, T[a] - T_m, T[a - 1] - T_m)
        delta = s - p * dx
    else:
        a = max(fl, p + 1)
        d1 = a * dx - s
        b, c = _quadratic(d1, d1 + dx, T[a] - T_m, T[a + 1] - T_m)
        delta = p * dx - s
    T[p] = T_m + b * delta + c * delta * delta


@jit
def _d_wall(f0, f1, f2, h1, h2):
    """f'(0) of the quadratic through (0, f0), (h1, f1), (h2, f2)."""
    return (-f0 * (1.0 / h1 + 1.0 / h2) + f1 * h2 / (h1 * (h2 - h1)) - f2 * h1 / (h2 * (h2 - h1)))


@jit
def _wall_flows(T, s, dx, js, T_m, k_s, k_l):
    """(q_left, q_right) into the body: quadratic through the wall particle, the next particle and
    the second particle or the front (whichever is nearer)."""
    N = T.size
    L = (N - 1) * dx
    if js >= 2:
        g = _d_wall(T[0], T[1], T[2], dx, 2.0 * dx)
    else:
        g = _d_wall(T[0], T[1], T_m, dx, s)
    q_left = -k_s * g
    if js + 1 <= N - 3:
        g = _d_wall(T[N - 1], T[N - 2], T[N - 3], dx, 2.0 * dx)
    else:
        g = _d_wall(T[N - 1], T[N - 2], T_m, dx, L - s)
    q_right = -k_l * g  # g = d/dr with r = L - x, so dT/dx = -g
    return q_left, q_right


@jit
def _steps(T, s, dt, wl, wr, dx, band, theta, T_m, latent, k_s, k_l, a_s, a_l,
           indptr, indices, w, s_hist, acc):
    """``wl.size`` forward-Euler steps of (T, s); wl/wr the wall values at the new time levels.

    ``acc`` = [Q_left, Q_right, q_left(t_k), q_right(t_k)] is updated in place. Returns
    (T, s, status, steps_done)."""
    N = T.size
    L = (N - 1) * dx
    cur = T.copy()
    nxt = T.copy()
    wall_band = band - 1e-9 * dx
    for k in range(wl.size):
        js, fs, fl = _locate(s, dx, N, theta)
        if fs < 1:
            return cur, s, 1, k
        if fl > N - 2:
            return cur, s, 2, k
        v = _front_speed(cur, s, dx, fs, fl, T_m, k_s, k_l, latent)
        d_s = s - fs * dx
        d_l = fl * dx - s
        for i in range(1, N - 1):
            if fs < i < fl:
                nxt[i] = cur[i]
                continue
            x = i * dx
            Ti = cur[i]
            if i == fs:
                lap = 2.0 / (d_s + dx) * ((T_m - Ti) / d_s + (cur[i - 1] - Ti) / dx)
            elif i == fl:
                lap = 2.0 / (d_l + dx) * ((T_m - Ti) / d_l + (cur[i + 1] - Ti) / dx)
            elif x < wall_band or L - x < wall_band or abs(x - s) < band:
                lap = (cur[i - 1] - 2.0 * Ti + cur[i + 1]) / (dx * dx)
            else:
                lap = 0.0
                for q in range(indptr[i], indptr[i + 1]):
                    lap += w[q] * (cur[indices[q]] - Ti)
            nxt[i] = Ti + dt * (a_s if i <= fs else a_l) * lap
        nxt[0] = wl[k]
        nxt[N - 1] = wr[k]
        s_old_lo, s_old_hi = fs, fl
        s = s + dt * v
        js, fs, fl = _locate(s, dx, N, theta)
        if fs < 1:
            return cur, s, 1, k
        if fl > N - 2:
            return cur, s, 2, k
        lo = min(fs, s_old_lo)
        hi = max(fl, s_old_hi)
        for p in range(lo + 1, hi):
            _set_slaved(nxt, s, dx, p, fs, fl, T_m)
        q_left, q_right = _wall_flows(nxt, s, dx, js, T_m, k_s, k_l)
        acc[0] += 0.5 * dt * (acc[2] + q_left)
        acc[1] += 0.5 * dt * (acc[3] + q_right)
        acc[2] = q_left
        acc[3] = q_right
        s_hist[k] = s
        if not (math.isfinite(s) and math.isfinite(nxt[fs]) and math.isfinite(nxt[fl])):
            return nxt, s, 3, k + 1
        cur, nxt = nxt, cur
    return cur, s, 0, wl.size


# ---------------------------------------------------------------------------------------------
# set-up, energy, public solver
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class FrontSetup:
    """Everything the stepping kernel needs, independent of dt."""

    problem: Problem
    lattice: Lattice
    kappa: float
    normalize: bool
    theta: float
    indptr: np.ndarray
    indices: np.ndarray
    weights: np.ndarray
    alpha_max: float
    dt_max: float

    @property
    def dx(self) -> float:
        return self.lattice.dx

    @property
    def x(self) -> np.ndarray:
        return self.lattice.nodes[:, 0]


def setup(problem: Problem, n: int, kappa: float = 1.2, normalize: bool = True,
          theta: float = THETA) -> FrontSetup:
    lattice = Lattice.for_problem(problem, n)
    check_resolution(lattice, kappa)
    if not (0.0 < theta < 1.0):
        raise ProblemError(f"theta must be in (0, 1), got {theta!r}")
    N = lattice.size
    indptr, i, j, w = morris_csr(lattice, kappa * lattice.dx, normalize)
    pc = problem.phase_change
    alpha_max = max(pc.solid.alpha, pc.liquid.alpha)
    sph_rate = float(np.max(np.bincount(i, w, minlength=N)))
    dt_max = min(theta * lattice.dx ** 2 / (2.0 * alpha_max), 1.0 / (alpha_max * sph_rate))
    return FrontSetup(problem, lattice, kappa, normalize, theta, indptr, j.astype(np.int64),
                      w.astype(float), alpha_max, dt_max)


def sensible_heat(T: np.ndarray, s: float, dx: float, T_m: float, rc_s: float, rc_l: float) -> float:
    """Trapezoid rule for int rho_c (T - T_m) dx over each phase up to the front (T = T_m there)."""
    N = len(T)
    js = int(math.floor(s / dx))
    if js * dx >= s:
        js -= 1
    u = np.asarray(T, dtype=float) - T_m
    solid = dx * (u[:js + 1].sum() - 0.5 * (u[0] + u[js])) + 0.5 * (s - js * dx) * u[js]
    jl = js + 1
    liquid = 0.5 * (jl * dx - s) * u[jl] + dx * (u[jl:].sum() - 0.5 * (u[jl] + u[N - 1]))
    return float(rc_s * solid + rc_l * liquid)


def initial_state(st: FrontSetup, left: float, right: float) -> tuple[np.ndarray, float]:
    """Initial field at the particles, the wall values at t_start and the slaved particles set."""
    problem = st.problem
    x = st.x
    T = initial_values(problem, x)
    T[0], T[-1] = left, right
    s = float(problem.phase_change.front)
    js, fs, fl = _locate(s, st.dx, len(T), st.theta)
    _check_status(1 if fs < 1 else 2 if fl > len(T) - 2 else 0, s, problem.t_start, st)
    for p in range(fs + 1, fl):
        _set_slaved(T, s, st.dx, p, fs, fl, problem.phase_change.T_m)
    return T, s


def _check_status(status: int, s: float, t: float, st: FrontSetup) -> None:
    if status:
        raise ProblemError(f"sph-fdm front tracking at dx = {st.dx:.4g}, t = {t:.6g}, "
                           f"s = {s:.6g}: {_STATUS[status]}")


@dataclass(frozen=True, eq=False)
class Run:
    """Raw result of ``integrate``: final and initial state, histories, wall heat inflows."""

    T: np.ndarray
    s: float
    T0: np.ndarray
    s0: float
    t_hist: np.ndarray
    s_hist: np.ndarray
    Q_left: float
    Q_right: float
    wall_modes: tuple[str, str]


def integrate(st: FrontSetup, dt: float, steps: int) -> Run:
    """Advance from t_start by ``steps`` steps of ``dt`` (no stability check: see the module doc)."""
    problem, pc = st.problem, st.problem.phase_change
    t_hist, walls, g_left, g_right = step_schedule(problem, dt, steps)
    T, s = initial_state(st, g_left[0], g_right[0])
    T0, s0 = T.copy(), s
    js = _locate(s, st.dx, len(T), st.theta)[0]
    q_left, q_right = _wall_flows(T, s, st.dx, js, pc.T_m, pc.solid.k, pc.liquid.k)
    acc = np.array([0.0, 0.0, q_left, q_right])
    s_hist = np.empty(steps + 1)
    s_hist[0] = s
    band = band_radius(st.dx, st.kappa)
    done = 0
    while done < steps:
        m = min(CHUNK, steps - done)
        T, s, status, k = _steps(T, s, dt, g_left[done + 1:done + 1 + m], g_right[done + 1:done + 1 + m],
                                 st.dx, band, st.theta,
                                 pc.T_m, pc.latent / (1.1 if defects.active("stefan-speed") else 1.0),
                                 pc.solid.k, pc.liquid.k, pc.solid.alpha, pc.liquid.alpha,
                                 st.indptr, st.indices, st.weights, s_hist[done + 1:done + 1 + m], acc)
        _check_status(status, s, problem.t_start + (done + k) * dt, st)
        done += m
    return Run(T, s, T0, s0, t_hist, s_hist, float(acc[0]), float(acc[1]), (walls[0].mode, walls[1].mode))


def solve_front_tracking(problem: Problem, n: int, options: ParticleOptions = ParticleOptions(), *,
                         theta: float = THETA) -> Solution:
    """sph-fdm front tracking (module doc) at resolution dx = 1/(n - 1) with ``options``' kappa,
    normalize, scheme and dt factor (the Solution carries them, the dt factor the one used)."""
    start = time.perf_counter()
    check_front_problem(problem, "sph-fdm")
    scheme = scheme_for(options.scheme, DISCRETISATION)
    st = setup(problem, n, options.kappa, options.normalize, theta)
    step = scheme.step(DISCRETISATION, options.dt_factor, span=problem.t_end - problem.t_start, dx=st.dx,
                       length=problem.extent[0], alpha_max=st.alpha_max, stable=lambda: st.dt_max)
    dt, steps, C = step.dt, step.steps, step.factor
    run = integrate(st, dt, steps)
    T, s, T0, s0, Q_left, Q_right = run.T, run.s, run.T0, run.s0, run.Q_left, run.Q_right
    pc = problem.phase_change
    dx = st.dx
    E0 = sensible_heat(T0, s0, dx, pc.T_m, pc.solid.rho_c, pc.liquid.rho_c)
    E1 = sensible_heat(T, s, dx, pc.T_m, pc.solid.rho_c, pc.liquid.rho_c)
    d_latent = -pc.latent * (s - s0)
    energy = EnergyBalance(sensible_change=E1 - E0, latent_change=d_latent, wall_inflow_left=Q_left,
                           wall_inflow_right=Q_right, error=energy_error(E1 - E0, d_latent, Q_left + Q_right),
                           definition="sensible heat by the trapezoid rule on each phase; wall inflow = "
                                      "time integral of the second-order wall heat flows")
    band = nodes_in_band(st.lattice.nodes, st.lattice.extent, dx, st.kappa, (s,))
    diagnostics = {"theta": st.theta, "dt_max": st.dt_max,
                   "near_front_rule": f"slave delta < {st.theta} dx; Shortley-Weller next; "
                                      f"dt = {C} * min(theta dx^2/(2 alpha_max), 1/(alpha_max sum w))"}
    return Solution(method="sph-fdm", case=problem.name, n=n, nodes=st.lattice.nodes, values=T,
                    t=problem.t_end, dx=dx, dt=dt, steps=steps, dofs=st.lattice.size + 1,
                    wall_s=time.perf_counter() - start, options=dataclasses.replace(options, dt_factor=C), band=band,
                    volumes=st.lattice.volumes, energy=energy, diagnostics=diagnostics,
                    front=front_result(problem, run.t_hist, run.s_hist, steps, run.wall_modes))
