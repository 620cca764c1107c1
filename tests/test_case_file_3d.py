"""3D case files (docs/formats.md): dim = 3, extent = [Lx, Ly, Lz], the six faces, expressions in
x, y, z, t; bad 3D input is one line and exit 2; z is refused below 3D.

Values are compared exactly (the same expression evaluated at the same points) unless stated.
"""
from __future__ import annotations

import re

import numpy as np
import pytest

from sphfdm.core.case_file import CaseFileError, load_case_file
from sphfdm.core.problem import FACES_3D, Dirichlet, Neumann, Robin
from sphfdm.studies import cli

CUBE = '''name = "cube"
dim = 3
extent = [1.0, 0.5, 2.0]
t_end = 0.1
[material]
k = 2.0
rho_c = 3.0
[boundary.left]
type = "dirichlet"
value = "1 + y*z*t"
[boundary.right]
type = "robin"
h = "2 + z"
T_inf = "0.5*z"
[boundary.bottom]
type = "neumann"
flux = 0
[boundary.top]
type = "neumann"
flux = "sin(x)*cos(z)"
[boundary.front]
type = "robin"
h = 1.5
T_inf = 0
[boundary.back]
type = "dirichlet"
value = 0
[initial]
T = "x*y + z**2"
[source]
q = "exp(-t)*z"
[exact]
T = "x*y + z**2 + 0*t"
'''

SQUARE = '''dim = 2
extent = [1.0, 1.0]
t_end = 0.1
[material]
k = 1
rho_c = 1
[boundary.left]
type = "dirichlet"
value = 0
[boundary.right]
type = "neumann"
flux = 0
[boundary.bottom]
type = "robin"
h = 1
T_inf = 0
[boundary.top]
type = "dirichlet"
value = 0
[initial]
T = "x*y"
'''


def write(tmp_path, text: str, name: str = "case.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def change(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def test_a_3d_case_file_loads(tmp_path):
    p = load_case_file(write(tmp_path, CUBE))
    assert p.dim == 3 and p.extent == (1.0, 0.5, 2.0) and p.edges == FACES_3D
    kinds = {face: type(p.boundaries[face]) for face in FACES_3D}
    assert kinds == {"left": Dirichlet, "right": Robin, "bottom": Neumann, "top": Neumann, "front": Robin,
                     "back": Dirichlet}
    pts = np.array([[0.1, 0.2, 1.5], [0.9, 0.4, 0.3]])
    np.testing.assert_array_equal(p.initial.at(pts, 0.0), pts[:, 0] * pts[:, 1] + pts[:, 2] ** 2)
    np.testing.assert_array_equal(p.source.at(pts, 0.5), np.exp(-0.5) * pts[:, 2])
    np.testing.assert_array_equal(p.boundaries["right"].h.at(pts, 0.0), 2 + pts[:, 2])
    np.testing.assert_array_equal(p.exact(pts[:, 0], pts[:, 1], 0.1, z=pts[:, 2]), p.initial.at(pts, 0.0))


def test_a_3d_box_domain_table_is_the_same_case(tmp_path):
    plain = load_case_file(write(tmp_path, CUBE))
    boxed = load_case_file(write(tmp_path, CUBE + '[domain]\nshape = "box"\n', "boxed.toml"))
    assert boxed.describe() == plain.describe()


DISK_3D = change(CUBE, "[material]", '[domain]\nshape = "disk"\ncenter = [0.5, 0.5]\nradius = 0.5\n[material]')

BAD = {
    "extent-two": (change(CUBE, "extent = [1.0, 0.5, 2.0]", "extent = [1.0, 0.5]"), "extent", "list of 3"),
    "extent-four": (change(CUBE, "extent = [1.0, 0.5, 2.0]", "extent = [1.0, 0.5, 2.0, 1.0]"), "extent",
                    "list of 3"),
    "extent-negative": (change(CUBE, "extent = [1.0, 0.5, 2.0]", "extent = [1.0, 0.5, -2.0]"), "extent[2]",
                        "positive"),
    "dim-four": (change(CUBE, "dim = 3", "dim = 4"), "dim", "1, 2 or 3"),
    "face-missing": (change(CUBE, '[boundary.back]\ntype = "dirichlet"\nvalue = 0\n', ""), "boundary.back",
                     "missing table"),
    "face-unknown": (change(CUBE, "[boundary.back]", "[boundary.rear]"), "boundary.rear", "unknown key"),
    "face-of-2d": (change(SQUARE, "[initial]", '[boundary.front]\ntype = "dirichlet"\nvalue = 0\n[initial]'),
                   "boundary.front", "unknown key"),
    "curved-domain": (DISK_3D, "dim", "curved and polygonal domains are 2D"),
    "face-non-finite": (change(CUBE, 'value = "1 + y*z*t"', 'value = "1/(z - 1)"'), "boundary.left.value",
                        "z=1"),
    "inside-non-finite": (change(CUBE, 'T = "x*y + z**2"', 'T = "log(z - 0.25)"'), "initial.T", "z=0"),
    "robin-h-negative-on-face": (change(CUBE, 'h = "2 + z"', 'h = "1 - z"'), "boundary.right.h", "z=1"),
    "robin-h-in-time": (change(CUBE, "h = 1.5", 'h = "1.5 + t"'), "boundary.front", "must not depend on t"),
    "interface": (change(CUBE, "[material]\nk = 2.0\nrho_c = 3.0",
                         "materials = [ { k = 1.0, rho_c = 1.0 }, { k = 2.0, rho_c = 1.0 } ]\n[interface]\nx = 0.5"),
                  "materials", "not supported in 3D"),
    "target": (CUBE + "[[target]]\nx = 0.5\ny = 0.25\nT = 1.0\ntol = 0.1\n", "target", "not supported in 3D"),
    "z-in-2d-value": (change(SQUARE, "value = 0", 'value = "z"'), "boundary.left.value", "unknown name 'z'"),
    "z-in-2d-initial": (change(SQUARE, 'T = "x*y"', 'T = "x*y*z"'), "initial.T", "unknown name 'z'"),
    "z-in-2d-robin-h": (change(SQUARE, "h = 1", 'h = "1 + z"'), "boundary.bottom.h", "unknown name 'z'"),
    "z-in-2d-source": (SQUARE + '[source]\nq = "sin(z)"\n', "source.q", "unknown name 'z'"),
    "z-in-2d-exact": (SQUARE + '[exact]\nT = "x + z"\n', "exact.T", "unknown name 'z'"),
    "z-in-1d": (('dim = 1\nextent = [1.0]\nt_end = 0.1\n[material]\nk = 1\nrho_c = 1\n[boundary.left]\n'
                 'type = "dirichlet"\nvalue = 0\n[boundary.right]\ntype = "dirichlet"\nvalue = 0\n'
                 '[initial]\nT = "sin(pi*x) + z"\n'), "initial.T", "unknown name 'z' in a 1D case"),
}


@pytest.mark.parametrize("which", sorted(BAD))
def test_bad_input_is_one_line_and_exit_2(which, tmp_path, capsys):
    """``sphfdm run --case-file bad.toml``: one ``sphfdm: error:`` line naming the file, the key and
    the problem, exit 2, before any solve."""
    text, key, words = BAD[which]
    path = write(tmp_path, text, f"{which}.toml")
    with pytest.raises(CaseFileError) as err:
        load_case_file(path)
    assert f"{path}: {key}: " in str(err.value) and words in str(err.value), str(err.value)
    code = cli.main(["run", "--case-file", str(path), "--n", "5"])
    out, stderr = capsys.readouterr()
    lines = stderr.splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("sphfdm: error:"), stderr
    assert str(path) in lines[0] and key in lines[0] and out == ""


MANUFACTURED_CUBE = '''dim = 3
extent = [1.0, 1.0, 1.0]
t_end = 0.05
[material]
k = 1.0
rho_c = 1.0
[boundary.left]
type = "dirichlet"
[boundary.right]
type = "neumann"
[boundary.bottom]
type = "neumann"
[boundary.top]
type = "dirichlet"
[boundary.front]
type = "robin"
h = 2.0
[boundary.back]
type = "neumann"
[manufactured]
T = "1 + x*y*z + exp(-t)*cos(x - z)"
'''

BAD_MANUFACTURED = {
    "face-missing": (change(MANUFACTURED_CUBE, '[boundary.back]\ntype = "neumann"\n', ""), "boundary.back",
                     "missing table"),
    "face-data-given": (change(MANUFACTURED_CUBE, "h = 2.0", "h = 2.0\nT_inf = 0"), "boundary.front.T_inf",
                        "conflicts with [manufactured]"),
    "robin-h-vanishes-on-face": (change(MANUFACTURED_CUBE, "h = 2.0", 'h = "z - 0.5*x"\nallow_negative_h = true'),
                                 "boundary.front.h", "Robin h vanishes"),
    "non-finite-inside": (change(MANUFACTURED_CUBE, 'T = "1 + x*y*z + exp(-t)*cos(x - z)"', 'T = "sqrt(z - 0.5)"'),
                          "manufactured.T", "non-finite value"),
    "z-in-2d": (change(change(MANUFACTURED_CUBE, "dim = 3", "dim = 2"), "extent = [1.0, 1.0, 1.0]",
                       "extent = [1.0, 1.0]").replace('[boundary.front]\ntype = "robin"\nh = 2.0\n', "")
                .replace('[boundary.back]\ntype = "neumann"\n', ""), "manufactured.T", "unknown name 'z' in a 2D"),
    "z-in-2d-robin-h": (('dim = 2\nextent = [1.0, 1.0]\nt_end = 0.05\n[material]\nk = 1\nrho_c = 1\n'
                         '[boundary.left]\ntype = "robin"\nh = "1 + z"\n[boundary.right]\ntype = "neumann"\n'
                         '[boundary.bottom]\ntype = "neumann"\n[boundary.top]\ntype = "neumann"\n'
                         '[manufactured]\nT = "x*y"\n'), "boundary.left.h", "unknown name 'z'"),
}


@pytest.mark.parametrize("which", sorted(BAD_MANUFACTURED))
def test_bad_manufactured_input_is_one_line_and_exit_2(which, tmp_path, capsys):
    text, key, words = BAD_MANUFACTURED[which]
    path = write(tmp_path, text, f"{which}.toml")
    code = cli.main(["manufacture", str(path)])
    out, stderr = capsys.readouterr()
    lines = stderr.splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("sphfdm: error:"), stderr
    assert f"{path}: {key}: " in lines[0] and words in lines[0], lines[0]
    assert out == ""


def variables(line: str) -> set[str]:
    """The variables in the expression after the last " = " of a report line."""
    return set(re.findall(r"\b[xyzt]\b", line.split(" = ")[-1]))


def test_manufacture_in_3d_prints_every_face(tmp_path, capsys):
    path = write(tmp_path, MANUFACTURED_CUBE)
    assert cli.main(["manufacture", str(path)]) == 0
    out = capsys.readouterr().out
    assert "initial T(x, y, z, t_start = 0.0) = " in out
    for face, kind in (("left", "dirichlet"), ("right", "neumann"), ("bottom", "neumann"), ("top", "dirichlet"),
                       ("front", "robin"), ("back", "neumann")):
        assert f"boundary.{face:<6} {kind:<9} " in out, face
    # the face data are the field on its plane: the left face (x = 0) has no x, the back (z = 1) no z
    left = next(line for line in out.splitlines() if line.startswith("boundary.left"))
    back = next(line for line in out.splitlines() if line.startswith("boundary.back"))
    assert variables(left) == {"z", "t"} and variables(back) == {"x", "y", "t"}
