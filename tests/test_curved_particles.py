"""The particle methods on curved and polygonal domains (solver.curved, core.cut_lattice).

* The wall relations (Eq. 7-8 along the normal, probes by the least-squares quadratic) and the
  Shortley-Weller band rows are exact on quadratic fields, for Dirichlet, Neumann and Robin walls
  on every shape: tolerance 1e-8 (rounding of the pseudo-inverse and of 1/theta^2 terms).
* The cut-cell volumes sum to the domain's area to O(dx^2): within 0.01 dx^2 (the arcs are
  polygons of edge dx/32, whose area error is ~1e-3 dx^2).
* sph-fdm on a disk (the Bessel mode J0(j01 r) e^(-j01^2 t), k = rho_c = 1) is second order in
  L-infinity, band included, for each condition type: order >= 1.8 (the issue's bar) over
  n = 17 -> 33 -> 65 with CN (measured 1.97-2.11).
"""
import numpy as np
import pytest
from scipy.special import j0, j1, jn_zeros

from sphfdm.core.cut_lattice import CutLattice
from sphfdm.core.domain import Annulus, BoxWithHole, Disk, Polygon
from sphfdm.core.errors import ProblemError
from sphfdm.core.problem import Dirichlet, Field, Material, Neumann, Problem, Robin
from sphfdm.core.registry import get_method
from sphfdm.solver.curved import shortley_weller_arms, shortley_weller_rows, wall_relations

SHAPES = {
    "disk": Disk((0.1, -0.05), 1.0),
    "annulus": Annulus((0.0, 0.0), 0.5, 1.0),
    "box-with-hole": BoxWithHole((2.0, 1.0), (1.0, 0.5), 0.25),
    "polygon": Polygon([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]),
}
K, H = 2.0, 3.0


def quadratic(x, y, t=0.0):
    return 1 + 0.3 * x - 0.2 * y + 0.5 * x * x - 0.4 * x * y + 0.25 * y * y


def quadratic_grad(x, y):
    return 0.3 + x - 0.4 * y, -0.2 - 0.4 * x + 0.5 * y


def conditions(domain, T, grad, kinds):
    """Conditions from the field T on every segment, the flux with that segment's own normal."""
    out = {}
    for j, name in enumerate(domain.names):
        seg = domain.segment(name)

        def flux(x, y, t, seg=seg):
            pts = np.column_stack([np.ravel(x), np.ravel(y)])
            n = seg.normal(seg.foot(pts))
            gx, gy = grad(x, y, t)
            return K * (gx * n[:, 0].reshape(np.shape(x)) + gy * n[:, 1].reshape(np.shape(x)))

        kind = kinds[j % len(kinds)]
        if kind == "dirichlet":
            out[name] = Dirichlet(Field.function(T, f"T-{name}"))
        elif kind == "neumann":
            out[name] = Neumann(Field.function(flux, f"q-{name}"))
        else:
            out[name] = Robin(Field.constant(H), Field.function(lambda x, y, t, f=flux: T(x, y, t) + f(x, y, t) / H,
                                                                f"Tinf-{name}"))
    return out


def problem_on(domain, T, grad, kinds, t_end=0.1, exact=None, initial=None):
    x0, y0, x1, y1 = domain.bounds
    return Problem("curved-test", (x1 - x0, y1 - y0), Material(K, 1.0), conditions(domain, T, grad, kinds),
                   initial or Field.function(lambda x, y, t: T(x, y, 0.0), "T0", False), t_end=t_end,
                   exact=exact, domain=domain)


@pytest.mark.parametrize("kind", ["dirichlet", "neumann", "robin"])
@pytest.mark.parametrize("shape", SHAPES)
def test_wall_points_and_band_rows_exact_on_quadratics(shape, kind):
    domain = SHAPES[shape]
    problem = problem_on(domain, quadratic, lambda x, y, t: quadratic_grad(x, y), [kind])
    cut = CutLattice.for_domain(domain, 1 / 32)
    arms = shortley_weller_arms(cut)
    relations = wall_relations(problem, cut.nodes, arms.points, cut.dx, cut.size, "quadratic")
    T_nodes = quadratic(*cut.nodes.T)
    got = np.array([relations[cut.size + k].value(T_nodes, 0.0) for k in range(len(arms.points))])
    np.testing.assert_allclose(got, quadratic(*arms.points.points.T), atol=1e-8)
    rows, cols, vals = shortley_weller_rows(arms, np.arange(cut.size), 1.0)
    T_ext = np.concatenate([T_nodes, quadratic(*arms.points.points.T)])
    lap = np.bincount(rows, vals * T_ext[cols], minlength=cut.size)
    np.testing.assert_allclose(lap, 2 * (0.5 + 0.25), atol=1e-8)


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("n", [17, 33])
def test_volumes_sum_to_the_area(shape, n):
    cut = CutLattice.for_domain(SHAPES[shape], 1 / (n - 1))
    v = cut.volumes
    assert np.all(v > 0)
    assert abs(v.sum() - SHAPES[shape].area) < 0.01 * cut.dx ** 2


J01 = jn_zeros(0, 1)[0]


def bessel(x, y, t):
    return j0(J01 * np.hypot(x, y)) * np.exp(-J01 ** 2 * t * K)


def bessel_grad(x, y, t):
    r = np.hypot(x, y)
    dr = -J01 * j1(J01 * r) * np.exp(-J01 ** 2 * t * K)
    return dr * x / np.where(r > 0, r, 1), dr * y / np.where(r > 0, r, 1)


@pytest.mark.parametrize("options", [{}, {"jitter": 0.2, "laplacian": "fatehi"}], ids=["lattice", "jitter-fatehi"])
@pytest.mark.parametrize("kind", ["dirichlet", "neumann", "robin"])
def test_sph_fdm_second_order_on_a_disk(kind, options):
    problem = problem_on(Disk((0.0, 0.0), 1.0), bessel, bessel_grad, [kind], t_end=0.05, exact=bessel)
    errors = []
    for n in (17, 33, 65):
        s = get_method("sph-fdm").solve(problem, n, {"scheme": "cn", **options})
        e = np.abs(s.values - bessel(s.x, s.y, s.t))
        errors.append((e.max(), e[s.band].max()))
    linf, band = np.log2(np.array(errors[-2]) / np.array(errors[-1]))
    assert linf >= 1.8 and band >= 1.8, (kind, errors)


def test_sph_ghost_refuses_curved_walls():
    problem = problem_on(SHAPES["disk"], quadratic, lambda x, y, t: quadratic_grad(x, y), ["dirichlet"])
    reason = get_method("sph-ghost").supports(problem)
    assert reason is not None and "straight walls" in reason
    assert get_method("sph-fdm").supports(problem) is None


def test_a_domain_too_narrow_for_the_closures_is_one_line():
    problem = problem_on(SHAPES["box-with-hole"], quadratic, lambda x, y, t: quadratic_grad(x, y), ["dirichlet"])
    with pytest.raises(ProblemError, match="n too small for the domain") as err:
        get_method("sph-fdm").solve(problem, 9)
    assert "\n" not in str(err.value)
