"""The ``[domain]`` table of case files (core/domain_input.py, core/case_file.py).

Bad domains are one line and exit 2 through the CLI (the loader fails before any method is
asked, so ``--method exact`` needs no support for curved domains); a file without [domain], or
with shape = "box", gives the very Problem of before; curved and polygonal files load with their
segment names; ``[manufactured]`` derives the wall data with the wall's outward normal. The
Problems are checked directly: no solver runs here.
"""
import numpy as np
import pytest

from sphfdm.core.case_file import CaseFileError, load_case_text
from sphfdm.studies import cli

DISK = '''dim = 2
t_end = 0.1
[domain]
shape = "disk"
center = [0.0, 0.0]
radius = 1.0
[material]
k = 1.0
rho_c = 1.0
[boundary.outer]
type = "dirichlet"
value = 0
[initial]
T = "j0(2.404825557695773*hypot(x, y))"
'''

POLYGON = '''dim = 2
t_end = 0.1
[domain]
shape = "polygon"
vertices = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]
[material]
k = 1.0
rho_c = 1.0
[boundary.edge1]
type = "dirichlet"
value = 0
[boundary.edge2]
type = "neumann"
flux = "x*y"
[boundary.edge3]
type = "robin"
h = 2
T_inf = 0
[boundary.edge4]
type = "dirichlet"
value = "atan2(y - 1, x - 1)"
[boundary.edge5]
type = "dirichlet"
value = 0
[boundary.edge6]
type = "dirichlet"
value = 0
[initial]
T = "hypot(x - 1, y - 1)**(2/3)"
'''

ANNULUS = '''dim = 2
t_end = 0.1
[domain]
shape = "annulus"
center = [1.0, 2.0]
inner_radius = 0.5
outer_radius = 1.0
[material]
k = 1.0
rho_c = 1.0
[boundary.inner]
type = "dirichlet"
value = 1
[boundary.outer]
type = "robin"
h = 2.0
T_inf = 0
[initial]
T = "y0(hypot(x - 1, y - 2))"
'''

HOLE = '''dim = 2
extent = [1.0, 1.0]
t_end = 0.1
[domain]
shape = "box-with-hole"
center = [0.5, 0.5]
radius = 0.25
[material]
k = 1.0
rho_c = 1.0
[boundary.left]
type = "dirichlet"
value = 0
[boundary.right]
type = "dirichlet"
value = 0
[boundary.bottom]
type = "dirichlet"
value = 0
[boundary.top]
type = "dirichlet"
value = 0
[boundary.hole]
type = "neumann"
flux = 0
[initial]
T = "x*y"
'''

BOX = '''dim = 2
extent = [1.0, 0.5]
t_end = 0.05
[material]
k = 1.0
rho_c = 2.0
[boundary.left]
type = "dirichlet"
value = 0
[boundary.right]
type = "robin"
h = 2.0
T_inf = "0.1*y"
[boundary.bottom]
type = "neumann"
flux = "x"
[boundary.top]
type = "dirichlet"
value = 0
[initial]
T = "sin(pi*x)*cos(y)"
[exact]
T = "exp(-t)*sin(pi*x)*cos(y)"
'''


def _replace(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


BAD = {
    "unknown-shape": (_replace(DISK, 'shape = "disk"', 'shape = "ellipse"'), "domain.shape"),
    "shape-missing": (_replace(DISK, 'shape = "disk"\n', ''), "domain.shape"),
    "domain-not-table": (_replace(DISK, '[domain]\nshape = "disk"\ncenter = [0.0, 0.0]\nradius = 1.0\n',
                                  'domain = "disk"\n'), "domain"),
    "unknown-key": (_replace(DISK, "radius = 1.0", "radius = 1.0\ncolour = 1"), "domain.colour"),
    "key-of-another-shape": (_replace(DISK, "radius = 1.0", "radius = 1.0\ninner_radius = 0.5"),
                             "domain.inner_radius"),
    "box-with-disk-key": (_replace(BOX, "[material]", '[domain]\nshape = "box"\nradius = 1\n[material]'),
                          "domain.radius"),
    "radius-missing": (_replace(DISK, "radius = 1.0\n", ""), "domain.radius"),
    "radius-negative": (_replace(DISK, "radius = 1.0", "radius = -1.0"), "domain.radius"),
    "radius-string": (_replace(DISK, "radius = 1.0", 'radius = "1"'), "domain.radius"),
    "center-short": (_replace(DISK, "center = [0.0, 0.0]", "center = [0.0]"), "domain.center"),
    "center-nan": (_replace(DISK, "center = [0.0, 0.0]", "center = [nan, 0.0]"), "domain.center[0]"),
    "annulus-inverted": (_replace(ANNULUS, "inner_radius = 0.5", "inner_radius = 1.5"), "domain.inner_radius"),
    "polygon-clockwise": (_replace(POLYGON, "[[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]",
                                   "[[0, 2], [1, 2], [1, 1], [2, 1], [2, 0], [0, 0]]"), "domain.vertices"),
    "polygon-self-intersecting": (_replace(POLYGON, "[[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]",
                                           "[[0, 0], [2, 0], [0, 2], [2, 2], [1, 2], [0, 2.5]]"), "domain.vertices"),
    "polygon-two-vertices": (_replace(POLYGON, "[[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]",
                                      "[[0, 0], [2, 0]]"), "domain.vertices"),
    "polygon-vertex-not-point": (_replace(POLYGON, "[[0, 0], [2, 0],", "[[0, 0], 2,"), "domain.vertices[1]"),
    "hole-touches-box": (_replace(HOLE, "radius = 0.25", "radius = 0.5"), "domain.center"),
    "hole-leaves-box": (_replace(HOLE, "center = [0.5, 0.5]", "center = [0.9, 0.5]"), "domain.center"),
    "hole-without-extent": (_replace(HOLE, "extent = [1.0, 1.0]\n", ""), "extent"),
    "disk-dim-1": (_replace(DISK, "dim = 2", "dim = 1"), "dim"),
    "disk-dim-3": (_replace(DISK, "dim = 2", "dim = 3"), "dim"),
    "disk-wrong-extent": (_replace(DISK, "t_end = 0.1", "t_end = 0.1\nextent = [1.0, 1.0]"), "extent"),
    "missing-condition": (_replace(ANNULUS, '[boundary.inner]\ntype = "dirichlet"\nvalue = 1\n', ""),
                          "boundary.inner"),
    "unknown-segment": (_replace(DISK, "[boundary.outer]", "[boundary.left]\ntype = \"dirichlet\"\nvalue = 0\n"
                                                          "[boundary.outer]"), "boundary.left"),
    "polygon-missing-edge": (_replace(POLYGON, '[boundary.edge6]\ntype = "dirichlet"\nvalue = 0\n', ""),
                             "boundary.edge6"),
    "hole-missing": (_replace(HOLE, '[boundary.hole]\ntype = "neumann"\nflux = 0\n', ""), "boundary.hole"),
    "robin-h-zero-on-arc": (_replace(ANNULUS, "h = 2.0", "h = \"x - 1\""), "boundary.outer.h"),
    "non-finite-initial-inside": (_replace(DISK, 'T = "j0(2.404825557695773*hypot(x, y))"', 'T = "1/hypot(x, y)"'),
                                  "initial.T"),
}


@pytest.mark.parametrize("which", sorted(BAD))
def test_bad_domain_is_one_error_line_and_exit_2(which, tmp_path, capsys):
    text, key = BAD[which]
    path = tmp_path / f"{which}.toml"
    path.write_text(text)
    code = cli.main(["run", "--case-file", str(path), "--method", "exact", "--n", "17"])
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("sphfdm: error:"), err
    assert f"{path}: {key}:" in lines[0], lines[0]
    assert out == ""


def test_curved_dims_say_not_supported():
    for dim in (1, 3):
        with pytest.raises(CaseFileError, match="not supported"):
            load_case_text(_replace(DISK, "dim = 2", f"dim = {dim}"))


@pytest.mark.parametrize("text", [BOX, _replace(BOX, "[material]", '[domain]\nshape = "box"\n[material]')])
def test_no_domain_or_a_box_is_the_problem_of_before(text):
    """Without [domain] (the texts of before) or with shape = "box" the Problem is the box of
    ``extent``: the default Box domain, the same describe() (the store key) and the same fields."""
    before = load_case_text(BOX, "case.toml")
    problem = load_case_text(text, "case.toml")
    assert problem.describe() == before.describe()
    assert "domain=" not in problem.describe()
    assert problem.domain.fits_lattice and problem.domain.extent == (1.0, 0.5)
    assert problem.edges == ("left", "right", "bottom", "top")
    x, y = np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 0.5, 5))
    for edge in problem.edges:
        assert problem.boundaries[edge].kind == before.boundaries[edge].kind
    np.testing.assert_array_equal(problem.exact(x, y, 0.05), before.exact(x, y, 0.05))


def test_polygon_and_annulus_load_with_their_segment_names():
    poly = load_case_text(POLYGON, "poly.toml")
    assert poly.edges == tuple(f"edge{k}" for k in range(1, 7))
    assert poly.extent == (2.0, 2.0) and poly.dim == 2
    assert [poly.boundaries[e].kind for e in poly.edges] == ["dirichlet", "neumann", "robin", "dirichlet",
                                                             "dirichlet", "dirichlet"]
    assert "domain=polygon(" in poly.describe()
    ring = load_case_text(ANNULUS, "ring.toml")
    assert ring.edges == ("inner", "outer")
    assert ring.extent == (2.0, 2.0)
    assert ring.domain.center == (1.0, 2.0)
    hole = load_case_text(HOLE, "hole.toml")
    assert hole.edges == ("left", "right", "bottom", "top", "hole") and hole.extent == (1.0, 1.0)
    disk = load_case_text(_replace(DISK, "t_end = 0.1", "t_end = 0.1\nextent = [2.0, 2.0]"))
    assert disk.describe() == load_case_text(DISK).describe()  # the bounding-box extent may be given


MANUFACTURED_DISK = '''dim = 2
t_end = 0.1
[domain]
shape = "disk"
center = [0.5, -0.25]
radius = 0.75
[material]
k = 2.0
rho_c = 1.0
[boundary.outer]
type = "neumann"
[manufactured]
T = "(x - 0.5)**2 + (y + 0.25)**2 + exp(-t)*x"
'''


def test_manufactured_on_a_disk_gives_the_radial_flux():
    """T = r^2 + e^{-t} x about the centre: k dT/dn = k (2 r + e^{-t} n_x) with the radial n, i.e.
    k (2 R + e^{-t} (x - cx)/R) on the rim (to rounding)."""
    problem = load_case_text(MANUFACTURED_DISK)
    points = problem.domain.sample("outer", 0.01)
    x, y = points[:, 0], points[:, 1]
    for t in (0.0, 0.1):
        expected = 2.0 * (2 * 0.75 + np.exp(-t) * (x - 0.5) / 0.75)
        np.testing.assert_allclose(problem.boundaries["outer"].flux_in(x, y, t), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(problem.source(x, y, 0.0), -np.exp(-0.0) * x - 2.0 * 4.0, atol=1e-12)


def test_manufactured_robin_on_the_inner_rim_uses_the_inward_radial_normal():
    """The inner rim's outward normal (out of the annulus) points to the centre: for T = r^2,
    dT/dn = -2 a, so T_inf = T + (k/h) dT/dn = a^2 - 2 a k/h there."""
    text = _replace(_replace(ANNULUS, '[boundary.inner]\ntype = "dirichlet"\nvalue = 1\n',
                             '[boundary.inner]\ntype = "robin"\nh = 4.0\n'),
                    '[initial]\nT = "y0(hypot(x - 1, y - 2))"\n', '[manufactured]\nT = "(x - 1)**2 + (y - 2)**2"\n')
    text = text.replace("h = 2.0\nT_inf = 0\n", "h = 2.0\n")
    problem = load_case_text(text)
    points = problem.domain.sample("inner", 0.01)
    T_inf = problem.boundaries["inner"].T_inf(points[:, 0], points[:, 1], 0.0)
    np.testing.assert_allclose(T_inf, 0.25 - 2 * 0.5 * 1.0 / 4.0, atol=1e-12)
    points = problem.domain.sample("outer", 0.01)
    T_inf = problem.boundaries["outer"].T_inf(points[:, 0], points[:, 1], 0.0)
    np.testing.assert_allclose(T_inf, 1.0 + 2 * 1.0 * 1.0 / 2.0, atol=1e-12)


def test_manufactured_on_a_polygon_uses_each_edge_normal():
    """A triangle with a slanted edge (1, 0) -> (0, 1), outward normal (1, 1)/sqrt 2: for
    T = 3 x + 5 y, k dT/dn = k (3 + 5)/sqrt 2 there, -3 k on the edge x = 0 and -5 k on y = 0."""
    text = '''dim = 2
t_end = 0.1
[domain]
shape = "polygon"
vertices = [[0, 0], [1, 0], [0, 1]]
[material]
k = 1.5
rho_c = 1.0
[boundary.edge1]
type = "neumann"
[boundary.edge2]
type = "neumann"
[boundary.edge3]
type = "neumann"
[manufactured]
T = "3*x + 5*y"
'''
    problem = load_case_text(text)
    for edge, expected in (("edge1", -5 * 1.5), ("edge2", 8 * 1.5 / np.sqrt(2)), ("edge3", -3 * 1.5)):
        points = problem.domain.sample(edge, 0.05)
        np.testing.assert_allclose(problem.boundaries[edge].flux_in(points[:, 0], points[:, 1], 0.0), expected,
                                   rtol=1e-14, atol=1e-14)


def test_manufactured_box_texts_unchanged_with_a_box_domain():
    """[domain] shape = "box" derives the same texts as no [domain] (the edge-line path)."""
    text = '''dim = 2
extent = [1.0, 1.0]
t_end = 0.05
[material]
k = 2.0
rho_c = 2.0
[boundary.left]
type = "robin"
h = 2.0
[boundary.right]
type = "robin"
h = "1 + 0.5*y"
[boundary.bottom]
type = "neumann"
[boundary.top]
type = "dirichlet"
[manufactured]
T = "0.5 + exp(-t)*cos(1.2*x + 0.8*y) + 0.3*x*x*y*(1 + t)"
'''
    boxed = _replace(text, "[material]", '[domain]\nshape = "box"\n[material]')
    assert load_case_text(boxed, "a.toml").describe() == load_case_text(text, "a.toml").describe()
    assert "right=robin(h=1 + 0.5*y,T_inf=" in load_case_text(text, "a.toml").describe()


def test_manufactured_toml_of_a_curved_case_keeps_its_domain(tmp_path):
    """``sphfdm manufacture --toml`` writes the [domain] table: the hand-written file loads to the
    same problem (the builtin hole case's text)."""
    from sphfdm.core.case_file import load_case_file, manufactured_toml
    from sphfdm.references.cases.curved import HOLE_TOML

    made = tmp_path / "hole.toml"
    made.write_text('name = "hole"\n' + HOLE_TOML)
    hand = tmp_path / "hand.toml"
    hand.write_text(manufactured_toml(made))
    assert "[domain]" in hand.read_text()
    derived, written = load_case_file(made), load_case_file(hand)
    assert written.describe() == derived.describe().replace("manufactured case", "user case")
    assert written.edges == ("left", "right", "bottom", "top", "hole")
