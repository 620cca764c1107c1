"""The nonlinear cases (references/cases/nonlinear.py) and the nonlinear case input: every case
builds and its exact field satisfies its PDE and its walls, the radiating rod's quartic root is a
root, the manufactured k(T) source is right (against an independent numpy evaluation), and bad
input is one line and exit 2 (docs/cases.md, docs/manufactured.md, docs/formats.md)."""
from __future__ import annotations

import numpy as np
import pytest
from numpy.polynomial import polynomial

from sphfdm.core import registry
from sphfdm.core.case_file import load_case_file, manufactured_toml
from sphfdm.core.problem import SIGMA, Dirichlet, Neumann, Robin
from sphfdm.references.cases import nonlinear
from sphfdm.references.cases.nonlinear import NONLINEAR_TOML, ROD, ROD_KT, CombinedAmbient
from sphfdm.studies import cli

NAMES = [case.name for case in nonlinear.CASES]
STEP = 1e-3  # m: central differences on the 1 m domains
SAMPLES = np.linspace(0.05, 0.95, 7)
PDE_TOLERANCE = 1e-6
"""Residual of the PDE over its scale: the largest of its terms plus |k grad T| / (1 m), the size
of div(k grad T) on these 1 m domains (the radiating rods' terms are each 0). Central differences at STEP = 1e-3 m
have a truncation error ~STEP^2 |d^4 T| / 12 ~ 1e-7 of the terms for these fields (wavenumbers
up to 2.5 per m) and a rounding error ~eps T / STEP^2 ~ 1e-10 relative: measured <= 1.5e-7
(mms-kt-1d)."""
WALL_TOLERANCE = 1e-9
"""Residual of a wall condition over its flux scale (|k dT/dn| + |h T| + e sigma T^4 + 1 W/m^2):
dT/dn to fourth order, truncation ~STEP^4 |d^5 T| / 30 ~ 1e-11 relative, rounding ~eps T / STEP
~ 1e-13 K/m; measured <= 1.5e-10 (the 2D plates' Neumann edges)."""


def _points(problem):
    """Interior sample points (x, y) of the case."""
    if problem.dim == 1:
        return SAMPLES, np.zeros_like(SAMPLES)
    x, y = np.meshgrid(SAMPLES, SAMPLES)
    return x.ravel(), y.ravel()


def _gradient(T, x, y, t, dim):
    """(dT/dx, dT/dy) by fourth-order central differences (error ~STEP^4 |d^5 T| / 30)."""
    def d(dx, dy):
        return (8 * (T(x + dx, y + dy, t) - T(x - dx, y - dy, t))
                - (T(x + 2 * dx, y + 2 * dy, t) - T(x - 2 * dx, y - 2 * dy, t))) / (12 * STEP)
    return d(STEP, 0.0), d(0.0, STEP) if dim == 2 else np.zeros_like(np.asarray(x, dtype=float))


def _conduction(T, k, x, y, t, dim):
    """div(k(T) grad T) in flux form by central differences (k at the half points)."""
    total = 0.0
    for dx, dy in ((STEP, 0.0), (0.0, STEP))[:dim]:
        up = k(0.5 * (T(x + dx, y + dy, t) + T(x, y, t))) * (T(x + dx, y + dy, t) - T(x, y, t))
        down = k(0.5 * (T(x, y, t) + T(x - dx, y - dy, t))) * (T(x, y, t) - T(x - dx, y - dy, t))
        total = total + (up - down) / STEP ** 2
    return total


@pytest.mark.parametrize("name", NAMES)
def test_case_builds_as_an_extension(name):
    case = registry.cases()[name]
    problem = case.problem()
    assert problem.name == name and problem.nonlinear and problem.exact is not None
    assert case.claims == () and case.purpose
    assert all(v > 0 for v in problem.temperature_span())  # absolute temperatures


@pytest.mark.parametrize("name", NAMES)
def test_exact_field_satisfies_the_pde(name):
    """rho_c(T) dT/dt - div(k(T) grad T) - q = 0 at interior points, at t_start and t_end."""
    problem = registry.cases()[name].problem()
    m = problem.material
    for t in {problem.t_start, problem.t_end}:
        x, y = _points(problem)
        T = problem.exact
        storage = 0.0 if problem.steady else m.rho_c_of(T(x, y, t)) * (T(x, y, t + 1.0) - T(x, y, t - 1.0)) / 2.0
        conduction = _conduction(T, m.k_of, x, y, t, problem.dim)
        q = 0.0 if problem.source is None else problem.source(x, y, t)
        flux = np.hypot(*_gradient(T, x, y, t, problem.dim)) * m.k_of(T(x, y, t))
        scale = np.max(np.abs(conduction)) + np.max(np.abs(storage)) + np.max(flux) / 1.0
        assert np.max(np.abs(storage - conduction - q)) <= PDE_TOLERANCE * scale, t


WALLS = {"left": (0, 0.0, -1), "right": (0, 1.0, 1), "bottom": (1, 0.0, -1), "top": (1, 1.0, 1)}
"""edge -> (axis, coordinate, sign of the outward normal along the axis) on the 1 m box."""


@pytest.mark.parametrize("name", NAMES)
def test_exact_field_satisfies_the_walls(name):
    """Each wall's condition (core/problem.py's sign conventions) holds for the exact field."""
    problem = registry.cases()[name].problem()
    T, m = problem.exact, problem.material
    for t in {problem.t_start, problem.t_end}:
        for edge in problem.edges:
            axis, at, sign = WALLS[edge]
            along = SAMPLES if problem.dim == 2 else np.zeros(1)
            x, y = (np.full_like(along, at), along) if axis == 0 else (along, np.full_like(along, at))
            Tw = T(x, y, t)
            dTdn = sign * _gradient(T, x, y, t, problem.dim)[axis]
            cond = problem.boundaries[edge]
            k_flux = m.k_of(Tw) * dTdn
            if isinstance(cond, Dirichlet):
                residual, scale = Tw - cond.value(x, y, t), Tw
            elif isinstance(cond, Neumann):
                residual, scale = k_flux - cond.flux_in(x, y, t), np.abs(k_flux) + 1.0
            else:
                assert isinstance(cond, Robin)
                h, T_inf = cond.h(x, y, t), cond.T_inf(x, y, t)
                radiated = cond.emissivity * SIGMA * (Tw ** 4 - T_inf ** 4)
                residual = -k_flux - h * (Tw - T_inf) - radiated
                scale = np.abs(k_flux) + np.abs(h * Tw) + cond.emissivity * SIGMA * Tw ** 4 + 1.0
                assert np.all(T_inf > 0), (edge, t)
            assert np.max(np.abs(residual) / scale) <= WALL_TOLERANCE, (edge, t)


@pytest.mark.parametrize("rod", [ROD, ROD_KT], ids=["k", "k(T)"])
def test_radiating_end_is_the_root_of_its_quartic(rod):
    """g(T_L) = 0 to 1e-12 of its largest term, in (T_inf, T0); the conducted flux at the end
    equals the radiated one to 1e-12 (the analytic gradient); the gradient is the field's."""
    T_L = rod.end_temperature
    coefficients = rod.end_equation()
    terms = np.abs(coefficients * T_L ** np.arange(5))
    assert rod.T_inf < T_L < rod.T0
    assert abs(polynomial.polyval(T_L, coefficients)) <= 1e-12 * terms.max()
    conducted = -rod.k(T_L) * rod.grad(rod.length, 0.0, 0.0)[0]
    radiated = rod.emissivity * SIGMA * (T_L ** 4 - rod.T_inf ** 4)
    assert abs(conducted - radiated) <= 1e-12 * radiated
    assert abs(float(rod(rod.length, 0.0, 0.0)) - T_L) <= 1e-12 * T_L
    x = np.linspace(0.1, 0.9, 5)
    fd = (rod(x + STEP, 0 * x, 0.0) - rod(x - STEP, 0 * x, 0.0)) / (2 * STEP)
    assert np.allclose(rod.grad(x, 0 * x, 0.0)[0], fd, rtol=1e-6)  # central difference: ~1e-7 here


def test_radiating_rods_are_what_the_docs_say():
    """The printed values of docs/cases.md: T_L = 457.66 K (k = 11.4) and 474.73 K (k(T))."""
    assert round(ROD.end_temperature, 2) == 457.66 and round(ROD_KT.end_temperature, 2) == 474.73
    assert ROD.end_temperature < 0.8 * ROD.T0  # the radiation matters


def test_combined_ambient_solves_its_quartic():
    """mms-convection-radiation-2d: T_inf solves h T_inf + e sigma T_inf^4 = R to 1e-12 of R, with
    R > 0 on the wall over the run (so the root exists and is positive)."""
    problem = registry.cases()["mms-convection-radiation-2d"].problem()
    ambient = problem.boundaries["right"].T_inf.fn
    assert isinstance(ambient, CombinedAmbient)
    y = np.linspace(0.0, 1.0, 33)
    for t in np.linspace(problem.t_start, problem.t_end, 5):
        R = ambient.rhs(np.ones_like(y), y, t)
        s = ambient(np.ones_like(y), y, t)
        assert np.all(R > 0) and np.all(s > 0)
        assert np.max(np.abs(ambient.h * s + ambient.emissivity * SIGMA * s ** 4 - R) / R) <= 1e-12


# Independent numpy versions of the manufactured fields and laws of NONLINEAR_TOML (typed again).
INDEPENDENT = {
    "mms-kt-1d": (lambda x, y, t: 450 + 120 * np.exp(-t / 8000) * np.sin(2.5 * x + 0.4) + 75 * x * (1 + t / 20000),
                  lambda T: 14.9 * (1 + 1.1e-3 * (T - 300)), lambda T: 3.8e6 * (1 + 2e-4 * (T - 300))),
    "mms-kt-2d": (lambda x, y, t: (450 + 100 * np.exp(-t / 8000) * np.cos(2 * x + 1.2 * y)
                                   + 100 * x * y * (1 + t / 20000)),
                  lambda T: 14.9 * (1 + 1.1e-3 * (T - 300)), lambda T: 3.8e6 + 0 * T),
    "steady-kt-radiation-2d": (lambda x, y, t: 600 - 80 * x + 10 * np.cos(x + 1.5 * y) + 10 * x * x * y,
                               lambda T: 11.4 * (1 + 1.5e-3 * (T - 300)), None),
}


@pytest.mark.parametrize("name", sorted(INDEPENDENT))
def test_manufactured_law_source_against_numpy(name):
    """The derived q = rho_c(T) dT/dt - div(k(T) grad T) equals a numpy finite-difference evaluation
    of the hand-typed field and laws (PDE_TOLERANCE of the largest term)."""
    problem = registry.cases()[name].problem()
    T, k, rho_c = INDEPENDENT[name]
    for t in {problem.t_start, problem.t_end}:
        x, y = _points(problem)
        storage = 0.0 if rho_c is None else rho_c(T(x, y, t)) * (T(x, y, t + 1.0) - T(x, y, t - 1.0)) / 2.0
        conduction = _conduction(T, k, x, y, t, problem.dim)
        scale = np.max(np.abs(conduction)) + np.max(np.abs(storage))
        assert np.max(np.abs(problem.source(x, y, t) - (storage - conduction))) <= PDE_TOLERANCE * scale


def test_law_terms_matter():
    """The k(T) terms are not negligible in these cases: dropping k'(T) |grad T|^2 (taking
    k(T) lap T) changes q by more than 1 % of its scale, so the check above can fail."""
    problem = registry.cases()["mms-kt-2d"].problem()
    T, k, _ = INDEPENDENT["mms-kt-2d"]
    x, y = _points(problem)
    lap = sum((T(x + dx, y + dy, 0.0) - 2 * T(x, y, 0.0) + T(x - dx, y - dy, 0.0)) / STEP ** 2
              for dx, dy in ((STEP, 0.0), (0.0, STEP)))
    full = _conduction(T, k, x, y, 0.0, 2)
    assert np.max(np.abs(full - k(T(x, y, 0.0)) * lap)) > 0.01 * np.max(np.abs(full))


def _write(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_manufacture_report_prints_the_laws(tmp_path, capsys):
    path = _write(tmp_path, NONLINEAR_TOML["steady-kt-radiation-2d"])
    assert cli.main(["manufacture", path]) == 0
    out = capsys.readouterr().out
    assert "k(T) = 11.4*(1 + 1.5e-3*(T - 300))" in out
    assert "q = rho_c(T) dT/dt - div(k(T) grad T) = " in out
    assert "radiation emissivity = 0.85, T_inf = (T^4 + k dT/dn / (emissivity sigma))^(1/4) = " in out


def test_manufactured_toml_of_a_law_case_loads_to_the_same_data(tmp_path):
    """The hand-written equivalent of mms-kt-1d (laws as strings) gives the same source and walls."""
    source = _write(tmp_path, NONLINEAR_TOML["mms-kt-1d"])
    hand = load_case_file(_write(tmp_path, manufactured_toml(source), "hand.toml"))
    made = load_case_file(source)
    x = np.linspace(0.0, 1.0, 11)
    assert hand.material.k.text == made.material.k.text and hand.material.rho_c.text == made.material.rho_c.text
    for t in (0.0, 8000.0):
        assert np.array_equal(hand.source(x, 0 * x, t), made.source(x, 0 * x, t))
        flux_hand, flux_made = (p.boundaries["right"].flux_in(x, 0 * x, t) for p in (hand, made))
        assert np.array_equal(flux_hand, flux_made)


def test_steady_exact_run_through_the_cli(capsys):
    """A steady nonlinear case runs with the exact method (``exact`` declares nonlinear)."""
    assert cli.main(["run", "radiation-rod-kt-1d", "--method", "exact", "--n", "9"]) == 0
    assert "steady" in capsys.readouterr().out


PLATE = '''dim = 1
extent = [1.0]
t_end = 100.0
[material]
k = {k}
rho_c = 3.8e6
[boundary.left]
type = "dirichlet"
value = 600.0
[boundary.right]
{right}
[initial]
T = 500.0
'''
RADIATION = 'type = "radiation"\nemissivity = {e}\nT_inf = {T_inf}'
MANUFACTURED = '''dim = 1
extent = [1.0]
t_end = 100.0
{materials}
[boundary.left]
type = "dirichlet"
[boundary.right]
{right}
[manufactured]
T = "500 - 50*x"
'''
INTERFACE = '''materials = [ { k = "15*(1 + 1e-3*(T - 300))", rho_c = 3.8e6 }, { k = 15.0, rho_c = 3.8e6 } ]
[interface]
x = 0.5'''
BAD = {
    "emissivity 0": (PLATE.format(k=15.0, right=RADIATION.format(e=0.0, T_inf=300.0)),
                     "boundary.right.emissivity: must be a positive finite number"),
    "emissivity 1.5": (PLATE.format(k=15.0, right=RADIATION.format(e=1.5, T_inf=300.0)),
                       "boundary.right.emissivity: must be in (0, 1]"),
    "robin emissivity 1.5": (PLATE.format(k=15.0, right='type = "robin"\nh = 10.0\nT_inf = 300.0\nemissivity = 1.5'),
                             "boundary.right.emissivity: must be in (0, 1]"),
    "k(T) in x": (PLATE.format(k='"15*(1 + 1e-3*(T - 300)) + x"', right='type = "neumann"\nflux = 0.0'),
                  "material.k: material k: 'x' (at column 27) is not a variable here: use only T"),
    "negative T_inf": (PLATE.format(k=15.0, right=RADIATION.format(e=0.8, T_inf=-10.0)),
                       "boundary right radiates, so temperatures are absolute (K): T_inf is -10"),
    "steady with t_end": (PLATE.format(k='"15*(1 + 1e-3*(T - 300))"', right=RADIATION.format(e=0.8, T_inf=300.0))
                          .replace("t_end = 100.0", "steady = true\nt_end = 100.0"),
                          "t_end: a steady case has no t_end"),
    "manufactured robin radiating": (MANUFACTURED.format(materials="[material]\nk = 15.0\nrho_c = 3.8e6",
                                                         right='type = "robin"\nh = 10.0\nemissivity = 0.8'),
                                     "boundary.right.emissivity: a manufactured Robin wall that radiates is not "
                                     "derived: its T_inf is the root of the quartic"),
    "manufactured radiation T_inf^4 < 0": (MANUFACTURED.format(materials="[material]\nk = 1000.0\nrho_c = 3.8e6",
                                                               right='type = "radiation"\nemissivity = 0.8'),
                                           "manufactured (derived boundary.right.T_inf): non-finite value"),
    "manufactured k(T) not positive": (MANUFACTURED.format(materials='[material]\nk = "15*(1 - 6e-3*(T - 300))"\n'
                                                                     'rho_c = 3.8e6',
                                                           right='type = "neumann"'),
                                       "material: material k(T) = -3 at T = 500 K (the manufactured T at t = 0): "
                                       "it must be positive"),
    "manufactured law with an interface": (MANUFACTURED.format(materials=INTERFACE, right='type = "neumann"')
                                           .replace('T = "500 - 50*x"', 'T_left = "500"\nT_right = "500"'),
                                           "materials: a temperature-dependent material is supported with one "
                                           "medium only"),
}


@pytest.mark.parametrize("which", sorted(BAD))
def test_bad_nonlinear_input_is_one_line_and_exit_2(tmp_path, capsys, which):
    text, needle = BAD[which]
    path = _write(tmp_path, text)
    command = ["manufacture", path] if "manufactured" in which else ["run", "--case-file", path, "--method",
                                                                      "exact", "--n", "9"]
    code = cli.main(command)
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("sphfdm: error: ") and err.count("\n") == 1, err
    assert needle in err, err


def test_manufactured_edge_normals_are_the_lattice_s():
    """core.manufactured writes its box normals out (it imports no other core module, since
    core.problem imports it): they are the opposite of the lattice's inward normals."""
    from sphfdm.core.lattice import INWARD
    from sphfdm.core.manufactured import EDGE_AXIS

    assert EDGE_AXIS == {edge: (axis, -inward) for edge, (axis, inward) in INWARD.items()}
