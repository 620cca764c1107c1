"""The particle methods on the 3D box: kernel, neighbour lists, operators, the Eq. 7-8 closures
with the edge and corner rule (docs/method.md, "Three dimensions"), mirror ghosts, disorder, and
the measured orders of sph-fdm (and its baselines) on exact problems built here."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.sparse as sp
from sphfdm.core.lattice import Lattice
from sphfdm.core.problem import FACES_3D, Dirichlet, Field, Material, Neumann, Problem, ProblemError, Robin
from sphfdm.core.registry import get_method
from sphfdm.solver import disorder
from sphfdm.solver.affine import reduce_system
from sphfdm.solver.boundary import boundary_relations
from sphfdm.solver.ghosts import GhostValues, ghost_points
from sphfdm.solver.kernels import cubic_dw, cubic_laplacian, cubic_w, normalisation
from sphfdm.solver.neighbours import neighbour_lists
from sphfdm.solver.operators import fdm_rows, morris_rows

OUTWARD = {"left": (0, -1), "right": (0, 1), "bottom": (1, -1), "top": (1, 1), "front": (2, -1), "back": (2, 1)}
"""Face -> (axis, sign of the outward normal along it)."""


def cold_faces() -> dict:
    """T = 0 on every face."""
    return {f: Dirichlet(Field.constant(0.0)) for f in FACES_3D}


def at(fn):
    """A field function (x, y, t, z) of ``fn`` of the points (m, 3)."""
    return lambda x, y, t, z=None: fn(np.column_stack(np.broadcast_arrays(x, y, z)).astype(float))


# --- the kernel -----------------------------------------------------------------------------

def test_3d_normalisation_is_three_over_two_pi_h_cubed():
    for h in (0.1, 1.0, 2.5):
        assert normalisation(h, 3) == pytest.approx(3.0 / (2.0 * math.pi * h ** 3), rel=1e-15)


@pytest.mark.parametrize("h", [0.2, 1.0])
def test_kernel_integrates_to_one_in_3d(h):
    # Radial integral 4 pi int W r^2 dr by a fine trapezoid rule (error ~1e-9 on 40 000 cells);
    # the Laplacian's integral is 0 and its second moment 2d = 6 (int lap W |x|^2 = 2d int W).
    r = np.linspace(0, 2 * h, 40_001)
    shell = 4 * math.pi * r ** 2
    assert np.trapezoid(np.array([cubic_w(v, h, 3) for v in r]) * shell, r) == pytest.approx(1.0, abs=1e-7)
    lap = np.array([cubic_laplacian(v, h, 3) for v in r[1:]])
    assert np.trapezoid(lap * shell[1:], r[1:]) == pytest.approx(0.0, abs=1e-5 / h ** 2)
    assert np.trapezoid(lap * r[1:] ** 2 * shell[1:], r[1:]) == pytest.approx(6.0, rel=1e-6)


@pytest.mark.parametrize("kappa, tol", [(1.2, 2e-3), (1.5, 2e-3), (2.0, 1e-4), (3.0, 3e-5), (4.0, 1e-5)])
def test_lattice_sum_of_v_w_tends_to_one(kappa, tol):
    """sum_j V W_ij over the infinite 3D lattice (dx = 1, self included): measured 1 + 8.1e-4,
    1.8e-3, 7.9e-5, -2.1e-5, 7.6e-6 at kappa = 1.2, 1.5, 2, 3, 4; the bound is each value's."""
    m = math.ceil(2 * kappa)
    g = np.arange(-m, m + 1)
    r = np.sqrt(sum(c ** 2 for c in np.meshgrid(g, g, g))).ravel()
    total = sum(cubic_w(v, kappa, 3) for v in r)
    assert abs(total - 1.0) < tol


def test_kernel_derivative_matches_finite_difference_in_3d():
    h, eps = 0.9, 1e-6
    for r in np.linspace(0.05, 1.95, 39) * h:
        fd = (cubic_w(r + eps, h, 3) - cubic_w(r - eps, h, 3)) / (2 * eps)
        assert cubic_dw(r, h, 3) == pytest.approx(fd, rel=1e-6, abs=1e-9)


# --- neighbour lists --------------------------------------------------------------------------

def brute(points, radius):
    diff = points[:, None, :] - points[None, :, :]
    d2 = np.sum(diff * diff, axis=-1)
    np.fill_diagonal(d2, np.inf)
    return [np.flatnonzero(row < radius * radius) for row in d2]


def cube(m, extent=(1.0, 1.0, 1.0)):
    """The 3D lattice of ``m`` nodes per unit length on ``extent`` (x fastest)."""
    return Lattice.for_problem(Problem("lattice", extent, Material(1.0, 1.0), cold_faces(), Field.constant(0.0), 1.0),
                               m)


@pytest.mark.parametrize("seed", [0, 1])
def test_neighbours_of_random_3d_points_match_brute_force(seed):
    pts = np.random.default_rng(seed).uniform(0, 1, (600, 3))
    indptr, indices = neighbour_lists(pts, 0.21)
    for i, expected in enumerate(brute(pts, 0.21)):
        np.testing.assert_array_equal(indices[indptr[i]:indptr[i + 1]], expected)


@pytest.mark.parametrize("kappa", [1.0, 1.2, 1.5])
def test_neighbours_on_the_3d_lattice_match_brute_force(kappa):
    # pairs at r == 2h exactly (2 kappa an integer): the strict '<' agrees with the brute force
    lat = cube(9)
    indptr, indices = neighbour_lists(lat.nodes, 2 * kappa * lat.dx)
    for i, expected in enumerate(brute(lat.nodes, 2 * kappa * lat.dx)):
        np.testing.assert_array_equal(indices[indptr[i]:indptr[i + 1]], expected)


def test_an_interior_particle_has_56_neighbours_at_kappa_1_2():
    """The integer vectors with |m| < 2.4: 6 + 12 + 8 + 6 + 24 = 56, a 57-point stencil with the
    particle itself (21 in 2D)."""
    lat = cube(17)
    indptr, _ = neighbour_lists(lat.nodes, 2.4 * lat.dx)
    counts = np.diff(indptr)
    deep = lat.wall_distance() > 2.4 * lat.dx
    assert set(counts[deep]) == {56} and counts.max() == 56


# --- the operators ----------------------------------------------------------------------------

def quadratic_field(p):
    """T = a + b.x + x^T C x with a full symmetric C (cross terms): lap T = 2 tr C = 2.6."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    return 0.3 + 0.7 * x - 0.4 * y + 0.2 * z - 1.1 * x ** 2 + 0.9 * y ** 2 + 1.5 * z ** 2 \
        - 0.5 * x * y + 0.8 * y * z + 0.6 * x * z


LAP_QUADRATIC = 2 * (-1.1 + 0.9 + 1.5)


def _apply(lat_points, rows, h, volume, **kw):
    r, c, v = morris_rows(lat_points, rows, h, volume, np.ones(len(lat_points)), **kw)
    L = sp.csr_matrix((v, (r, c)), shape=(len(lat_points),) * 2)
    return (L @ quadratic_field(lat_points))[rows]


@pytest.mark.parametrize("laplacian", ["eq5", "eq4", "fatehi"])
def test_3d_laplacians_are_exact_on_quadratics_on_the_lattice(laplacian):
    # normalised eq5/eq4 and fatehi: exact on quadratics at rows whose support is whole (rounding ~1e-12)
    lat = cube(13)
    h = 1.2 * lat.dx
    rows = np.flatnonzero(lat.wall_distance() > 2 * h)
    L = _apply(lat.nodes, rows, h, lat.volume, normalize=True, laplacian=laplacian)
    assert np.max(np.abs(L - LAP_QUADRATIC)) < 1e-9


def test_raw_morris_has_the_3d_lattice_moment_error():
    """Raw eq5 at kappa = 1.2: L(quadratic) = M lap T with the 3D lattice moment M = 0.98169."""
    lat = cube(13)
    rows = np.flatnonzero(lat.wall_distance() > 2.4 * lat.dx)
    L = _apply(lat.nodes, rows, 1.2 * lat.dx, lat.volume, normalize=False)
    np.testing.assert_allclose(L / LAP_QUADRATIC, 0.9816885670799693, rtol=1e-9)


def test_fatehi_is_exact_on_quadratics_on_a_jittered_3d_set():
    lat = cube(13)
    rng = np.random.Generator(np.random.PCG64(5))
    pts = lat.nodes + rng.uniform(-0.3 * lat.dx, 0.3 * lat.dx, lat.nodes.shape)
    rows = np.flatnonzero(lat.wall_distance() > 2.4 * lat.dx + lat.dx)
    L = _apply(pts, rows, 1.2 * lat.dx, lat.volume, normalize=True, laplacian="fatehi")
    assert np.max(np.abs(L - LAP_QUADRATIC)) < 1e-8  # rounding of the per-particle 6x6 solves


def test_fdm_rows_are_the_7_point_stencil():
    lat = cube(9, (1.0, 0.75, 0.5))
    rows = np.flatnonzero(lat.wall_distance() > 0.5 * lat.dx)
    r, c, v = fdm_rows(lat, rows, np.ones(lat.size))
    assert len(r) == 7 * len(rows)
    L = sp.csr_matrix((v, (r, c)), shape=(lat.size, lat.size)) @ quadratic_field(lat.nodes)
    assert np.max(np.abs(L[rows] - LAP_QUADRATIC)) < 1e-9
    # the neighbours are one spacing away along one axis each
    dist = np.linalg.norm(lat.nodes[c] - lat.nodes[r], axis=1)
    assert np.all((dist == 0) | (np.abs(dist - lat.dx) < 1e-12))


# --- closures: the edge and corner rule -------------------------------------------------------

K, H_MEAN = 2.5, 4.0
_t = at(quadratic_field)


def _grad(x, y, z):
    return (0.7 - 2.2 * x - 0.5 * y + 0.6 * z, -0.4 + 1.8 * y - 0.5 * x + 0.8 * z,
            0.2 + 3.0 * z + 0.8 * y + 0.6 * x)


def _dn(face, x, y, z):
    axis, sign = OUTWARD[face]
    return sign * _grad(x, y, z)[axis]


def _h(x, y, t, z=None):
    """A Robin coefficient varying over the face (so that its point, z included, matters)."""
    return H_MEAN + x - 0.5 * y + 0.7 * z


def quadratic_condition(kind, face):
    """Data that make the quadratic satisfy the condition exactly on ``face``."""
    if kind == "D":
        return Dirichlet(Field.function(_t, "T"))
    if kind == "N":  # k dT/dn = q_in
        return Neumann(Field.function(lambda x, y, t, z=None: K * _dn(face, x, y, z), "q"))
    # -k dT/dn = h (T - T_inf)  =>  T_inf = T + k/h dT/dn
    return Robin(Field.function(_h, "h", time_dependent=False),
                 Field.function(lambda x, y, t, z=None: _t(x, y, t, z) + K / _h(x, y, t, z) * _dn(face, x, y, z), "r"))


def quadratic_problem(kinds: str) -> Problem:
    """Conditions ``kinds`` (D/N/R per face in FACES_3D order) on the box [1, 0.75, 0.5]."""
    return Problem("closure-3d", (1.0, 0.75, 0.5), Material(K, 1.0),
                   {f: quadratic_condition(k, f) for f, k in zip(FACES_3D, kinds)}, Field.constant(0.0), 1.0)


CLOSURE_CASES = ["DDDDDD", "NNNNNN", "RRRRRR", "DNRNRD", "NRDRND", "RDNDRN", "DRNRDN", "NNRRDD",
                 "RRNNDD", "DDNNRR", "NRNRNR"]
"""Face kinds (left right bottom top front back); ``test_closure_cases_cover_every_kind`` checks
that they give every kind of edge and corners with 0, 1, 2 and 3 Dirichlet faces."""

PAIRS = {frozenset(p) for p in itertools.combinations_with_replacement("DNR", 2)}


def _edges_and_corners(kinds: str):
    faces = dict(zip(FACES_3D, kinds))
    pairs = [(faces[a], faces[b]) for a, b in itertools.combinations(FACES_3D, 2) if OUTWARD[a][0] != OUTWARD[b][0]]
    corners = [(faces[x], faces[y], faces[z]) for x in ("left", "right") for y in ("bottom", "top")
               for z in ("front", "back")]
    return pairs, corners


def test_closure_cases_cover_every_kind():
    edges, dirichlet_corners = set(), set()
    for kinds in CLOSURE_CASES:
        pairs, corners = _edges_and_corners(kinds)
        edges |= {frozenset(p) for p in pairs}
        dirichlet_corners |= {c.count("D") for c in corners}
    assert edges == PAIRS  # D-D, D-N, D-R, N-N, N-R, R-R
    assert dirichlet_corners == {0, 1, 2, 3}


@pytest.mark.parametrize("kinds", CLOSURE_CASES)
def test_quadratic_closures_exact_on_every_3d_face_edge_and_corner(kinds):
    """Each relation reproduces the quadratic at its particle from exact neighbour values (to
    1e-10: rounding of O(1) data), reads only particles on fewer faces (the DAG of the rule),
    and the reduced system reproduces it too (the relations folded in, a cycle would raise)."""
    prob = quadratic_problem(kinds)
    lat = Lattice.for_problem(prob, 9)
    rel = boundary_relations(prob, lat)
    T = quadratic_field(lat.nodes)
    ijk = np.array(lat.ijk(np.arange(lat.size)))
    on = sum(((ijk[a] == 0) | (ijk[a] == lat.shape[a] - 1)).astype(int) for a in range(3))
    assert sorted(rel) == sorted(np.flatnonzero(on > 0).tolist())  # every boundary particle is closed
    for node, r in rel.items():
        assert abs(r.value(T, 0.0) - T[node]) < 1e-10, (node, on[node])
        assert all(on[j] < on[node] for j in r.coeffs), node
    free = np.flatnonzero(on == 0)
    system = reduce_system(lat.size, free, rel, sp.csr_matrix((len(free), lat.size)))
    got = system.full_field(T[free], 0.0, lat.size)
    assert np.max(np.abs(got - T)) < 1e-10


def test_closures_read_the_datum_where_dirichlet_wins():
    """An edge N-D and a corner N-N-D take the Dirichlet datum (no neighbour at all)."""
    prob = quadratic_problem("DNNNNN")
    lat = Lattice.for_problem(prob, 9)
    rel = boundary_relations(prob, lat)
    edge, corner = lat.index(0, 0, 2), lat.index(0, 0, 0)
    assert rel[edge].coeffs == {} and rel[corner].coeffs == {}
    assert len(boundary_relations(prob, lat, dirichlet_only=True)) == lat.shape[1] * lat.shape[2]


# --- mirror ghosts ------------------------------------------------------------------------------

def test_3d_ghosts_reflect_linear_fields_across_faces_edges_and_corners():
    def linear(p):
        return 0.2 + 0.6 * p[:, 0] - 0.3 * p[:, 1] + 0.45 * p[:, 2]

    grad = (0.6, -0.3, 0.45)

    def cond(kind, face):
        axis, sign = OUTWARD[face]
        dn = sign * grad[axis]
        if kind == "D":
            return Dirichlet(Field.function(at(linear), "T"))
        if kind == "N":
            return Neumann(Field.constant(K * dn))
        return Robin(Field.function(_h, "h", time_dependent=False),
                     Field.function(lambda x, y, t, z=None: at(linear)(x, y, t, z) + K / _h(x, y, t, z) * dn, "r"))

    prob = Problem("ghost-3d", (1.0, 0.75, 0.5), Material(K, 1.0),
                   {f: cond(k, f) for f, k in zip(FACES_3D, "NRDNRD")}, Field.constant(0.0), 1.0)
    lat = Lattice.for_problem(prob, 9)
    pts = ghost_points(lat, 2.4 * lat.dx)
    values = GhostValues(prob, lat)
    T = linear(lat.nodes)
    for p in pts:
        assert values.value(p).value(T, 0.0) == pytest.approx(linear(p[None, :])[0], abs=1e-12)
    # two layers per face, three lines per edge ((1,1), (1,2), (2,1)), one point per corner
    mx, my, mz = lat.shape
    assert len(pts) == 4 * (mx * my + my * mz + mz * mx) + 12 * (mx + my + mz) + 8


# --- exact 3D problems and orders ---------------------------------------------------------------

def sine_problem() -> Problem:
    """T = sin(pi x) sin(pi y) sin(pi z) exp(-3 pi^2 alpha t) on the unit cube, T = 0 on every face."""
    def exact(x, y, t, z=None):
        return np.sin(np.pi * x) * np.sin(np.pi * y) * np.sin(np.pi * z) * np.exp(-3 * np.pi ** 2 * t)

    return Problem("sine-3d", (1.0, 1.0, 1.0), Material(1.0, 1.0), cold_faces(),
                   Field.function(lambda x, y, t, z=None: exact(x, y, 0.0, z), "sine0", time_dependent=False),
                   t_end=0.02, exact=exact)


MODE_K, MODE_RHO_C, MODE_H = 2.0, 4.0, 3.0
WAVE = np.array([1.1, 0.8, 1.3]) * np.pi / 2
PHASE = np.array([0.3, -0.2, 0.5])


def _mode(x, y, t, z=None):
    decay = MODE_K / MODE_RHO_C * np.sum(WAVE ** 2)
    return np.cos(WAVE[0] * x + PHASE[0]) * np.cos(WAVE[1] * y + PHASE[1]) * np.cos(WAVE[2] * z + PHASE[2]) \
        * np.exp(-decay * t)


def _mode_dn(face, x, y, t, z):
    """dT/dn of the mode on ``face`` (outward normal)."""
    axis, sign = OUTWARD[face]
    arg = [WAVE[a] * c + PHASE[a] for a, c in enumerate((x, y, z))]
    return sign * -WAVE[axis] * np.tan(arg[axis]) * _mode(x, y, t, z)


def mode_condition(kind, face):
    """Time-dependent data of the mode on ``face``: its value, k dT/dn or T + k/h dT/dn."""
    if kind == "D":
        return Dirichlet(Field.function(_mode, "mode"))
    if kind == "N":
        return Neumann(Field.function(lambda x, y, t, z=None: MODE_K * _mode_dn(face, x, y, t, z), "flux"))
    return Robin(Field.constant(MODE_H), Field.function(
        lambda x, y, t, z=None: _mode(x, y, t, z) + MODE_K / MODE_H * _mode_dn(face, x, y, t, z), "ambient"))


def mode_problem(kinds: str) -> Problem:
    """A product of shifted cosines (no face of it a node line) with data of ``kinds`` per face."""
    return Problem(f"mode-3d-{kinds}", (1.0, 1.0, 1.0), Material(MODE_K, MODE_RHO_C),
                   {f: mode_condition(k, f) for f, k in zip(FACES_3D, kinds)},
                   Field.function(lambda x, y, t, z=None: _mode(x, y, 0.0, z), "mode0", time_dependent=False),
                   t_end=0.1, exact=_mode)


def linf(problem, method, n, **options):
    sol = get_method(method).solve(problem, n, options)
    p = sol.nodes
    return float(np.max(np.abs(sol.values - problem.exact(p[:, 0], p[:, 1], sol.t, p[:, 2]))))


def finest_order(problem, method, levels, **options):
    e = [linf(problem, method, n, **options) for n in levels]
    return math.log(e[-2] / e[-1]) / math.log((levels[-1] - 1) / (levels[-2] - 1)), e


# Measured finest-pair L-inf orders (n = 17 -> 33, explicit; 17 -> 25, CN): sine 1.98 / 1.98,
# D N R N R D 2.07 / 2.07, all Robin 2.20, all Neumann 2.21. CN runs to n = 25 only: its sparse LU
# at n = 33 fills in to ~2100 entries per row and takes ~50 s (the iterative solvers come later).
@pytest.mark.parametrize("name, problem", [("sine", sine_problem()), ("DNRNRD", mode_problem("DNRNRD")),
                                           ("RRRRRR", mode_problem("RRRRRR"))])
def test_sph_fdm_explicit_is_second_order_in_3d(name, problem):
    p, e = finest_order(problem, "sph-fdm", (9, 17, 33))
    assert p >= 1.8, (name, e)


@pytest.mark.parametrize("name, problem", [("sine", sine_problem()), ("DNRNRD", mode_problem("DNRNRD"))])
def test_sph_fdm_crank_nicolson_is_second_order_in_3d(name, problem):
    p, e = finest_order(problem, "sph-fdm", (9, 17, 25), scheme="cn")
    assert p >= 1.8, (name, e)


def test_backward_euler_runs_in_3d_and_is_first_order_in_time():
    """BE with dt ~ dx: the time error dominates, order ~1 (measured 1.01 over 9 -> 17)."""
    p, e = finest_order(sine_problem(), "sph-fdm", (9, 17), scheme="be")
    assert 0.8 < p < 1.3, e


def test_baselines_in_3d():
    """cspm converges at second order (measured 2.25, 17 -> 33); the raw sph and sph-ghost
    operators stall as in 2D (0.34, 0.19); normalised, sph-ghost converges (2.01)."""
    prob = mode_problem("DNRNRD")
    assert finest_order(prob, "cspm", (17, 33))[0] >= 1.8
    assert finest_order(prob, "sph-ghost", (17, 33), normalize=True)[0] >= 1.8
    for method in ("sph", "sph-ghost"):
        p, e = finest_order(prob, method, (17, 33))
        assert p < 1.0 and e[-1] > 1e-3, (method, e)


def test_jitter_and_the_consistent_laplacian_in_3d():
    """Jitter moves only particles beyond the fixed region, reproducibly; the consistent Laplacian
    keeps the lattice error (measured +1.7 % at n = 17), Eq. 5 does not (x7)."""
    prob = sine_problem()
    lat = Lattice.for_problem(prob, 17)
    moved = disorder.disordered(prob, lat, 1.2, True, 0.2, 3)
    keep = disorder.fixed_nodes(prob, lat, 1.2, True)
    shift = np.abs(moved.nodes - lat.nodes).max(axis=1)
    assert np.all(shift[keep] == 0) and np.all(shift[~keep] > 0) and (~keep).sum() > 100
    assert np.max(shift) <= 0.2 * lat.dx
    np.testing.assert_array_equal(moved.nodes, disorder.disordered(prob, lat, 1.2, True, 0.2, 3).nodes)
    lattice_error = linf(prob, "sph-fdm", 17)
    assert linf(prob, "sph-fdm", 17, jitter=0.2, seed=3, laplacian="fatehi") < 1.05 * lattice_error
    assert linf(prob, "sph-fdm", 17, jitter=0.2, seed=3) > 3 * lattice_error


def test_each_axis_must_hold_the_kernel_support():
    prob = Problem("thin", (1.0, 1.0, 0.25), Material(1.0, 1.0), cold_faces(), Field.constant(0.0), 0.01)
    with pytest.raises(ProblemError, match="an axis has 5 particles"):
        get_method("sph-fdm").solve(prob, 17)


@pytest.mark.parametrize("case", ["dirichlet-3d", "mixed-3d", "mms-3d"])
def test_the_krylov_step_matches_the_direct_solve(case):
    """3D theta-scheme steps are solved by BiCGSTAB (``solver.stepping``, relative residual
    1e-10 per step); at n = 17 with CN its result equals the LU's to within 1 % of the
    discretisation error (measured: 4e-9, 1.4e-7 and 2.1e-6 of it on the three cases)."""
    from particle_helpers import build_system
    from sphfdm.core.problem import initial_values
    from sphfdm.core.registry import load_case
    from sphfdm.core.schemes import scheme_for
    from sphfdm.solver.stepping import integrate
    from sphfdm.solver.variants import VARIANTS

    problem = load_case(case)
    lattice = Lattice.for_problem(problem, 17)
    system = build_system(problem, lattice, VARIANTS["sph-fdm"], 1.2, True)
    scheme = scheme_for("cn", "particle")
    T0 = initial_values(problem, lattice.nodes)[system.free]
    steps = 16
    dt = (problem.t_end - problem.t_start) / steps
    runs = {krylov: integrate(system.A, system.forcing, system.forcing_time_dependent, T0, problem.t_start, dt,
                              steps, scheme, krylov=krylov) for krylov in (False, True)}
    exact = problem.exact(*lattice.nodes[system.free].T[:2], problem.t_end, z=lattice.nodes[system.free, 2])
    discretisation = np.max(np.abs(runs[False] - exact))
    assert np.max(np.abs(runs[True] - runs[False])) <= 0.01 * discretisation
