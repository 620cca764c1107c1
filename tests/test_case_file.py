"""User TOML cases (docs/formats.md): a valid file becomes a Problem; bad ones give one clear line."""
import numpy as np
import pytest

from sphfdm.core.case_file import CaseFileError, load_case_file
from sphfdm.core.problem import Dirichlet, Neumann, Robin

VALID = '''
name = "slab-robin"
dim = 1
extent = [2.0]
t_end = 0.2
t_start = 0.0
[material]
k = 2.5
rho_c = 0.8
[boundary.left]
type = "robin"
h = 4.625
T_inf = 0.3
[boundary.right]
type = "dirichlet"
value = "0.3 + 0*t"
[initial]
T = "0.3 + cos(1.1*x)"
[source]
q = "0"
'''


def write(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_valid_case(tmp_path):
    p = load_case_file(write(tmp_path, VALID))
    assert p.name == "slab-robin" and p.extent == (2.0,) and p.material.k == 2.5
    assert isinstance(p.boundaries["left"], Robin) and isinstance(p.boundaries["right"], Dirichlet)
    np.testing.assert_allclose(p.initial(np.array([0.0, 1.0]), 0.0, 0.0), 0.3 + np.cos([0.0, 1.1]))
    assert p.exact is None and p.source is not None
    assert "cos(1.1*x)" in p.describe()


def test_two_d_case_with_exact(tmp_path):
    text = '''dim = 2
extent = [1.0, 0.5]
t_end = 0.1
[material]
k = 1
rho_c = 1
[boundary.left]
type = "neumann"
flux = 0
[boundary.right]
type = "neumann"
flux = "0"
[boundary.bottom]
type = "dirichlet"
value = 1
[boundary.top]
type = "dirichlet"
value = 1
[initial]
T = 1
[exact]
T = "1 + 0*x*y*t"
'''
    p = load_case_file(write(tmp_path, text))
    assert p.dim == 2 and isinstance(p.boundaries["left"], Neumann)
    assert p.exact(np.array([0.3]), np.array([0.2]), 0.05)[0] == 1.0


@pytest.mark.parametrize("change, key, words", [
    (("k = 2.5", "k = -1"), "material.k", "positive"),
    (("rho_c = 0.8", "rho_c = 0"), "material.rho_c", "positive"),
    (('type = "robin"', 'type = "convective"'), "boundary.left.type", "unknown boundary type"),
    (('T = "0.3 + cos(1.1*x)"', 'T = "0.3 + cosh(x) + foo"'), "initial.T", "unknown name 'foo'"),
    (('T = "0.3 + cos(1.1*x)"', 'T = "log(x - 0.5)"'), "initial.T", "non-finite"),
    (('T = "0.3 + cos(1.1*x)"', 'T = "(1 +"'), "initial.T", "unexpected end"),
    (("h = 4.625", 'h = "4 + t"'), "boundary.left", "must not depend on t"),
    (("extent = [2.0]", "extent = [2.0, 1.0]"), "extent", "list of 1"),
    (("t_end = 0.2", "t_end = -1.0"), "t_end", "greater than t_start"),
    (("dim = 1", "dim = 4"), "dim", "1, 2 or 3"),
    (('T = "0.3 + cos(1.1*x)"', 'T = "0.3 + cos(1.1*z)"'), "initial.T", "unknown name 'z' in a 1D case"),
    (("T_inf = 0.3", 'T_inf = "z"'), "boundary.left.T_inf", "unknown name 'z'"),
    (('[boundary.right]', '[boundary.top]'), "boundary.top", "unknown key"),
    (("h = 4.625", "h = 4.625\nvalue = 1"), "boundary.left.value", "not a key of a robin"),
    (("t_start = 0.0", "t_start = 0.0\nmaterials = []"), "materials", "exactly one"),
])
def test_errors_name_file_key_and_problem(tmp_path, change, key, words):
    path = write(tmp_path, VALID.replace(*change))
    with pytest.raises(CaseFileError) as err:
        load_case_file(path)
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg and key in msg and words in msg, msg


def test_invalid_toml_and_missing_file(tmp_path):
    with pytest.raises(CaseFileError, match="invalid TOML"):
        load_case_file(write(tmp_path, "dim = = 1"))
    with pytest.raises(CaseFileError, match="no such case file"):
        load_case_file(tmp_path / "missing.toml")
