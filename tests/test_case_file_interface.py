"""User TOML cases with two materials and an interface, or a phase change (docs/formats.md)."""
import numpy as np
import pytest

from sphfdm import registry
from sphfdm.core.case_file import CaseFileError, load_case_file
from sphfdm.core.problem import Interface, PhaseChange

BASE = '''
name = "two-layer"
dim = 1
extent = [1.0]
t_end = 0.05
MATERIALS
[boundary.left]
type = "dirichlet"
value = 0
[boundary.right]
type = "dirichlet"
value = 1
[initial]
T = "x"
'''
TWO = '''materials = [ { k = 1.0, rho_c = 1.0 }, { k = 10.0, rho_c = 2.0 } ]
[interface]
x = 0.5
h_c = 2.0'''
ONE = '''[material]
k = 1.0
rho_c = 1.0'''
PHASE = '''[phase_change]
T_m = 0.0
latent = 2.0
front = 0.112
solid = { k = 2.0, rho_c = 1.0 }
liquid = { k = 1.0, rho_c = 1.5 }'''


def write(tmp_path, materials):
    path = tmp_path / "case.toml"
    path.write_text(BASE.replace("MATERIALS", materials))
    return path


def test_two_materials_and_interface(tmp_path):
    p = load_case_file(write(tmp_path, TWO))
    assert p.material.k == 1.0 and p.material.rho_c == 1.0
    assert p.interface == Interface(0.5, p.interface.right, 2.0)
    assert p.interface.right.k == 10.0 and p.interface.right.rho_c == 2.0
    assert "interface=" in p.describe()
    perfect = load_case_file(write(tmp_path, TWO.replace("h_c = 2.0", "")))
    assert perfect.interface.h_c is None
    sol = registry.solve(perfect, 21, "sph-fdm")  # the file case runs with the interface
    assert np.all(np.isfinite(sol.values)) and sol.interface is not None


def test_phase_change(tmp_path):
    p = load_case_file(write(tmp_path, PHASE))
    assert isinstance(p.phase_change, PhaseChange)
    pc = p.phase_change
    assert (pc.T_m, pc.latent, pc.front) == (0.0, 2.0, 0.112)
    assert pc.solid.k == 2.0 and pc.liquid.rho_c == 1.5 and p.material == pc.solid


@pytest.mark.parametrize("materials, key, words", [
    (TWO + "\n" + ONE, "materials", "exactly one"),
    ("", "material", "exactly one of [material] or materials"),
    (TWO.replace("x = 0.5", "x = 1.5"), "interface.x", "outside the domain"),
    (TWO.replace("x = 0.5", "x = 1.0"), "interface.x", "outside the domain"),
    (TWO.replace("h_c = 2.0", "h_c = 0.0"), "interface.h_c", "positive"),
    (TWO.replace("h_c = 2.0", "h_c = -1"), "interface.h_c", "positive"),
    (TWO.replace("k = 10.0", "k = -10.0"), "materials[1].k", "positive"),
    (TWO.replace("rho_c = 1.0", "rho_c = 0"), "materials[0].rho_c", "positive"),
    (TWO.replace("{ k = 10.0, rho_c = 2.0 }", "{ k = 10.0 }"), "materials[1].rho_c", "missing"),
    (TWO.replace(", { k = 10.0, rho_c = 2.0 }", ""), "materials", "list of two tables"),
    (TWO.replace("rho_c = 2.0 }", "rho_c = 2.0, c = 1 }"), "materials[1].c", "unknown key"),
    (TWO.split("[interface]")[0], "interface", "missing table"),
    (TWO.replace("h_c = 2.0", "h = 2.0"), "interface.h", "unknown key"),
    (ONE + "\n[interface]\nx = 0.5", "interface", "needs materials"),
    (PHASE.replace("latent = 2.0", "latent = 0"), "phase_change.latent", "positive"),
    (PHASE.replace("front = 0.112", "front = 1.2"), "phase_change.front", "outside the domain"),
    (PHASE.replace("solid = { k = 2.0, rho_c = 1.0 }", "solid = { k = 0, rho_c = 1.0 }"),
     "phase_change.solid.k", "positive"),
    (PHASE.replace("T_m = 0.0", "T_m = 0.0\nT_x = 1"), "phase_change.T_x", "unknown key"),
    (PHASE + "\n" + ONE, "material", "contradicts [phase_change]"),
])
def test_errors_name_file_key_and_problem(tmp_path, materials, key, words):
    path = write(tmp_path, materials)
    with pytest.raises(CaseFileError) as err:
        load_case_file(path)
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg and f": {key}:" in msg and words in msg, msg
