"""The geometry of core.domain: inside tests, signed distances, nearest wall points, outward normals,
segment names, rays and boundary rings for every shape, polygon vertices and concave corners
included. Exact values by construction (tolerance 1e-12: rounding only)."""
import math

import numpy as np
import pytest

from sphfdm.core.domain import SHAPES, Annulus, Box, BoxWithHole, Disk, Polygon
from sphfdm.core.errors import ProblemError

LSHAPE = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]

DOMAINS = {
    "box": Box((2.0, 1.0)),
    "disk": Disk((0.5, -0.25), 1.0),
    "annulus": Annulus((0.0, 0.0), 0.5, 1.0),
    "box-with-hole": BoxWithHole((2.0, 1.0), (1.0, 0.5), 0.25),
    "polygon": Polygon(LSHAPE),
}


def test_every_shape_is_covered():
    assert set(DOMAINS) == set(SHAPES)
    assert all(d.shape == name for name, d in DOMAINS.items())


def test_segment_names():
    assert DOMAINS["box"].names == ("left", "right", "bottom", "top")
    assert DOMAINS["disk"].names == ("outer",)
    assert DOMAINS["annulus"].names == ("inner", "outer")
    assert DOMAINS["box-with-hole"].names == ("left", "right", "bottom", "top", "hole")
    assert DOMAINS["polygon"].names == tuple(f"edge{k}" for k in range(1, 7))


@pytest.mark.parametrize("name", SHAPES)
def test_signed_distance_matches_nearest_point(name):
    """|sd| is the distance to the nearest wall point, negative exactly inside, and the nearest
    point lies on the boundary (sd = 0 there)."""
    d = DOMAINS[name]
    rng = np.random.default_rng(1)
    x0, y0, x1, y1 = d.bounds
    pts = rng.uniform([x0 - 0.3, y0 - 0.3], [x1 + 0.3, y1 + 0.3], size=(400, 2))
    sd = d.signed_distance(pts)
    _, feet = d.nearest(pts)
    np.testing.assert_allclose(np.abs(sd), np.hypot(*(pts - feet).T), atol=1e-12)
    np.testing.assert_allclose(d.signed_distance(feet), 0.0, atol=1e-12)
    assert np.array_equal(d.inside(pts), sd < 0)


@pytest.mark.parametrize("name", SHAPES)
def test_normals_are_unit_and_outward(name):
    """A small step along the outward normal from a wall sample leaves the domain, a step against
    it enters (away from corners, where the normal jumps)."""
    d = DOMAINS[name]
    for k, seg_name in enumerate(d.names):
        pts = d.sample(seg_name, 0.05)
        seg = np.full(len(pts), k)
        n = d.normal(pts, seg)
        np.testing.assert_allclose(np.hypot(*n.T), 1.0, atol=1e-12)
        foot = d.segment(seg_name).foot(pts)
        others = [np.hypot(*(pts - s.foot(pts)).T) for j, s in enumerate(d.segments) if j != k]
        away = np.min(others, axis=0) > 0.02 if others else np.ones(len(pts), bool)
        eps = 1e-3
        assert np.all(d.signed_distance(foot[away] + eps * n[away]) > 0), seg_name
        assert np.all(d.signed_distance(foot[away] - eps * n[away]) < 0), seg_name


def test_radial_normals_on_arcs():
    disk, ring, hole = DOMAINS["disk"], DOMAINS["annulus"], DOMAINS["box-with-hole"]
    np.testing.assert_allclose(disk.normal([[0.5 + 0.6, -0.25]]), [[1.0, 0.0]])
    np.testing.assert_allclose(ring.normal([[0.0, 0.55]]), [[0.0, -1.0]])   # the inner rim: towards the centre
    np.testing.assert_allclose(ring.normal([[0.0, 0.95]]), [[0.0, 1.0]])
    np.testing.assert_allclose(hole.normal([[1.3, 0.5]]), [[-1.0, 0.0]])


def test_polygon_vertices_and_concave_corner():
    """The L-shape: the re-entrant corner (1, 1) is on two edges; points in the missing quadrant
    are outside; the nearest wall point of an inside point beside the corner is the corner itself."""
    L = DOMAINS["polygon"]
    assert L.area == 3.0
    for v in LSHAPE:
        assert abs(L.signed_distance([v])[0]) < 1e-15
    assert L.signed_distance([[1.5, 1.5]])[0] == pytest.approx(0.5)
    assert L.signed_distance([[0.9, 0.9]])[0] == pytest.approx(-math.hypot(0.1, 0.1))  # nearest: the corner
    _, foot = L.nearest([[0.9, 0.9]])
    np.testing.assert_allclose(foot, [[1.0, 1.0]], atol=1e-15)
    _, foot = L.nearest([[1.2, 1.1]])   # in the missing quadrant: the nearer edge
    np.testing.assert_allclose(foot, [[1.2, 1.0]], atol=1e-15)
    np.testing.assert_allclose(L.normal([[1.5, 0.95]]), [[0.0, 1.0]])    # edge3, (2,1) -> (1,1)
    np.testing.assert_allclose(L.normal([[0.95, 1.5]]), [[1.0, 0.0]])    # edge4, (1,1) -> (1,2)


def test_rays_leave_at_the_wall():
    d, ring, L = DOMAINS["disk"], DOMAINS["annulus"], DOMAINS["polygon"]
    dist, seg = d.ray_exit([[0.5, -0.25]], [[0.0, 1.0]])
    assert dist[0] == pytest.approx(1.0) and seg[0] == 0
    dist, seg = ring.ray_exit([[0.75, 0.0]], [[-1.0, 0.0]])
    assert dist[0] == pytest.approx(0.25) and ring.names[seg[0]] == "inner"
    dist, seg = L.ray_exit([[1.5, 0.5]], [[0.0, 1.0]])
    assert dist[0] == pytest.approx(0.5) and L.names[seg[0]] == "edge3"


@pytest.mark.parametrize("name", SHAPES)
def test_rings_close_the_boundary(name):
    """The rings' polygon has the domain's area up to the chords of the arcs (O(spacing^2))."""
    d = DOMAINS[name]
    rings = d.rings(0.01)
    area = 0.0
    for ring in rings:
        p, q = ring.points, np.roll(ring.points, -1, axis=0)
        area += 0.5 * np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1])
        np.testing.assert_allclose(d.signed_distance(ring.points), 0.0, atol=1e-12)
    assert abs(area - d.area) < 1e-3 * d.area


@pytest.mark.parametrize("make, message", [
    (lambda: Polygon([[0, 0], [0, 1], [1, 0]]), "counter-clockwise"),
    (lambda: Polygon([[0, 0], [1, 1], [1, 0], [0, 1]]), "self-intersecting"),
    (lambda: Polygon([[0, 0], [1, 0]]), "at least 3"),
    (lambda: Polygon([[0, 0], [1, 0], [1, 0], [0, 1]]), "repeats a vertex"),
    (lambda: Annulus((0, 0), 1.0, 0.5), "inner_radius < outer_radius"),
    (lambda: Disk((0, 0), -1.0), "positive"),
    (lambda: BoxWithHole((2.0, 1.0), (1.0, 0.5), 0.5), "touches"),
    (lambda: BoxWithHole((2.0, 1.0), (1.9, 0.5), 0.2), "touches"),
])
def test_bad_domains_are_one_line_errors(make, message):
    with pytest.raises(ProblemError, match=message) as err:
        make()
    assert "\n" not in str(err.value)
