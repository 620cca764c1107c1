"""Tests of references.fvm (FiPy cell-centred finite volumes).

Tolerances used below, and why:
  * spatial L2 order 2 +- 0.15 for every consecutive pair of levels (issue requirement; measured
    1.994-2.001 on all eight builtin cases and the two manufactured problems);
  * default-dt pollution: temporal / spatial L2 error < 0.25 on dirichlet-2d, the worst
    builtin case (measured 0.098 at C = 0.05; C = 0.1 gives 0.39 and fails);
  * temporal order BE 1 +- 0.1, CN 2 +- 0.1 (issue requirement), errors against a CN run with
    32x more steps on the same grid, whose own temporal error (1/1024 of the coarsest CN one)
    biases the finest CN order by < 0.02 (measured BE 0.986, 0.993; CN 2.006, 2.018);
  * CN with moving Dirichlet data: L-inf < 3e-4 at n = 81 (measured 4.4e-5), ten times below the
    ~3e-3 stall reported for CN without constraints on T.old (measured here without them:
    first order, L-inf 1.0e-2 on this problem and 7.7e-3 on dirichlet-1d at n = 81);
  * interpolation at the SPH lattice nodes: L-inf order >= 1.85 (issue requirement; measured
    1.957-2.004), and reproducing a cell value at its centre to 1e-12 relative (rounding only);
    Dirichlet corners take the Dirichlet value to 1e-12 (the closure alone is O(dx^2) off);
  * closures exact on quadratics to 1e-12 (rounding of O(1) data).
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest

from sphfdm.references import fvm
from sphfdm import registry
from sphfdm.core.lattice import Lattice
from sphfdm.core.problem import (Dirichlet, Field, Interface, Material, Neumann, Problem, ProblemError,
                            Robin, lattice_spacing)
from sphfdm.studies import cli
from sphfdm.core.registry import get_case
from sphfdm.core.schemes import get_scheme
from sphfdm.references.options import EnthalpyReferenceOptions
from sphfdm.studies.norms import error_norms
from sphfdm.studies.orders import pairwise_orders

from registries import eigen_cases

LEVELS = {1: (21, 41, 81), 2: (17, 33, 65)}
CASES = tuple(eigen_cases(dim=1) + eigen_cases(dim=2))  # 3D: tests/test_fvm_3d.py


def manufactured_1d() -> Problem:
    """T = 1 + sin(2x + 3t), k = 2, rho_c = 3: moving Dirichlet value at x = 0, Robin with a
    moving T_inf at x = 1 and the source q = rho_c T_t - k T_xx, all as expressions."""
    return Problem(
        name="manufactured-1d", extent=(1.0,), material=Material(k=2.0, rho_c=3.0),
        boundaries={"left": Dirichlet(Field.expression("1 + sin(3*t)")),
                    "right": Robin(Field.constant(1.5),
                                   Field.expression("1 + sin(2 + 3*t) + 8/3*cos(2 + 3*t)"))},
        initial=Field.expression("1 + sin(2*x)"), t_end=0.2,
        source=Field.expression("9*cos(2*x + 3*t) + 8*sin(2*x + 3*t)"),
        exact=lambda x, y, t: 1.0 + np.sin(2.0 * x + 3.0 * t))


def manufactured_2d() -> Problem:
    """T = 1 + sin(x + 2y - 2t), k = 0.5, rho_c = 2, t from 0.1: Dirichlet left and top, a
    time-dependent influx at the bottom, Robin right, source q = -4 cos + 2.5 sin (Field.function)."""
    k, h = 0.5, 2.0

    def phase(x, y, t):
        return x + 2.0 * y - 2.0 * t

    def T(x, y, t):
        return 1.0 + np.sin(phase(x, y, t))

    def fn(f, text):
        return Field.function(f, f"manufactured-2d:{text}")

    def T_inf(x, y, t):  # -k T_x = h (T - T_inf) at x = 1
        return T(x, y, t) + k * np.cos(phase(x, y, t)) / h

    return Problem(
        name="manufactured-2d", extent=(1.0, 1.0), material=Material(k=k, rho_c=2.0),
        boundaries={"left": Dirichlet(fn(T, "T")), "top": Dirichlet(fn(T, "T")),
                    "bottom": Neumann(fn(lambda x, y, t: -k * 2.0 * np.cos(phase(x, y, t)), "q_in")),
                    "right": Robin(Field.constant(h), fn(T_inf, "T_inf"))},
        initial=fn(T, "T0"), t_start=0.1, t_end=0.3,
        source=fn(lambda x, y, t: -4.0 * np.cos(phase(x, y, t)) + 2.5 * np.sin(phase(x, y, t)), "q"),
        exact=T)


MANUFACTURED = {"manufactured-1d": manufactured_1d, "manufactured-2d": manufactured_2d}


@lru_cache(maxsize=None)
def problem(name: str) -> Problem:
    return MANUFACTURED[name]() if name in MANUFACTURED else get_case(name)


@lru_cache(maxsize=None)
def solve(name: str, n: int, **options):
    return registry.solve(problem(name), n, "fvm", **options)


def l2_orders(name: str) -> np.ndarray:
    levels = LEVELS[problem(name).dim]
    sols = [solve(name, n) for n in levels]
    errors = [error_norms(s, problem(name).exact)["l2"] for s in sols]
    return pairwise_orders([s.dx for s in sols], errors)


def factor_for_steps(prob: Problem, n: int, scheme: str, steps: int) -> float:
    """dt_factor C giving exactly ``steps`` steps (cn: dt = C dx L/alpha, be: C dx^2/alpha)."""
    dx = lattice_spacing(prob, n)
    unit = get_scheme(scheme).rule("fvm").target(1.0, dx, max(prob.extent), prob.material.alpha, None)
    return (prob.t_end - prob.t_start) / (steps * unit)


@pytest.mark.parametrize("name", CASES + tuple(MANUFACTURED))
def test_spatial_order_is_two(name):
    orders = l2_orders(name)
    assert np.all(np.abs(orders - 2.0) <= 0.15), f"{name}: L2 orders {orders}"


def test_default_cn_step_does_not_pollute_the_spatial_error():
    p, n = problem("dirichlet-2d"), 17  # the measured ratio is the same at n = 17, 33, 65
    default = solve("dirichlet-2d", n)
    fine = registry.solve(p, n, "fvm", dt_factor=get_scheme("cn").rule("fvm").factor / 8)
    temporal = np.sqrt(np.sum(default.volumes * (default.values - fine.values) ** 2))
    spatial = error_norms(fine, p.exact)["l2"]
    assert temporal < 0.25 * spatial, (temporal, spatial)


def test_cn_with_moving_dirichlet_data_does_not_stall():
    sol = solve("manufactured-1d", 81)
    assert error_norms(sol, problem("manufactured-1d").exact)["linf"] < 3e-4


@pytest.mark.parametrize("scheme, expected", [("be", 1.0), ("cn", 2.0)])
def test_temporal_order(scheme, expected):
    name, n, steps = "manufactured-1d", 21, (10, 20, 40)
    p = problem(name)
    ref = solve(name, n, dt_factor=factor_for_steps(p, n, "cn", 32 * steps[0]))
    errors, dts = [], []
    for m in steps:
        sol = solve(name, n, scheme=scheme, dt_factor=factor_for_steps(p, n, scheme, m))
        assert sol.steps == m and math.isclose(sol.dt * m, p.t_end - p.t_start)
        errors.append(np.sqrt(np.sum(sol.volumes * (sol.values - ref.values) ** 2)))
        dts.append(sol.dt)
    orders = pairwise_orders(dts, errors)
    assert np.all(np.abs(orders - expected) <= 0.1), f"{scheme}: temporal orders {orders}"


@pytest.mark.parametrize("name", ["neumann-1d", "robin-1d", "robin-dirichlet-1d",
                                  "neumann-2d", "robin-2d", "mixed-2d", "manufactured-2d"])
def test_interpolation_at_lattice_nodes_is_second_order(name):
    p = problem(name)
    all_err, wall_err, dxs = [], [], []
    for n in LEVELS[p.dim]:
        sol = solve(name, n)
        lattice = Lattice.for_problem(p, n)
        y = lattice.nodes[:, 1] if p.dim == 2 else np.zeros(lattice.size)
        err = np.abs(sol.interpolant(lattice.nodes) - p.exact(lattice.nodes[:, 0], y, p.t_end))
        all_err.append(err.max())
        wall_err.append(err[lattice.on_boundary()].max())
        dxs.append(sol.dx)
    for label, errors in (("all nodes", all_err), ("boundary nodes", wall_err)):
        orders = pairwise_orders(dxs, errors)
        assert np.all(orders >= 1.85), f"{name} {label}: L-inf orders {orders}"


@pytest.mark.parametrize("name", ["robin-1d", "mixed-2d"])
def test_interpolation_reproduces_cell_values_at_centres(name):
    sol = solve(name, LEVELS[problem(name).dim][0])
    scale = np.max(np.abs(sol.values))
    assert np.allclose(sol.interpolant(sol.nodes), sol.values, rtol=0, atol=1e-12 * scale)
    corner = sol.interpolant(sol.nodes[:1])
    assert corner.shape == (1,) and abs(corner[0] - sol.values[0]) <= 1e-12 * scale


def test_interpolation_takes_dirichlet_values_at_dirichlet_corners():
    # manufactured-2d: the Dirichlet left edge meets the Neumann bottom at (0, 0), where the
    # bottom closure alone would give a value O(dx^2) off, and the Dirichlet top at (0, 1)
    p = problem("manufactured-2d")
    corners = np.array([[0.0, 0.0], [0.0, 1.0]])
    value = solve("manufactured-2d", 17).interpolant(corners)
    assert np.allclose(value, p.exact(corners[:, 0], corners[:, 1], p.t_end), rtol=0, atol=1e-12)


def test_interpolation_rejects_points_outside_the_domain():
    with pytest.raises(ProblemError, match="outside"):
        solve("robin-1d", 21).interpolant(np.array([[1.01]]))


def test_closures_are_exact_on_quadratics():
    a, b, c, dx, k, h, x = 0.7, -1.3, 2.1, 0.1, 2.5, 4.0, np.array([0.0])
    T1, T2 = (a + b * s + c * s * s for s in (dx / 2, 3 * dx / 2))  # s inward, T'(0) = b
    neumann = Neumann(Field.constant(-k * b))  # k dT/dn_out = -k dT/ds
    robin = Robin(Field.constant(h), Field.constant(a - k * b / h))  # -k dT/dn = k b = h (a - T_inf)
    for cond in (neumann, robin):
        value = fvm.boundary_value(cond, np.array([T1]), np.array([T2]), np.array([k]), x, x, 0.0, dx)
        assert abs(value[0] - a) <= 1e-12, cond


def test_solution_layout():
    p, n = problem("mixed-2d"), 17
    sol = solve("mixed-2d", n)
    dx = 1.0 / (n - 1)
    centres = (np.arange(n - 1) + 0.5) * dx
    assert sol.dofs == (n - 1) ** 2 == len(sol.values) == len(sol.nodes)
    assert np.allclose(sol.nodes[: n - 1, 0], centres) and np.allclose(sol.nodes[:: n - 1, 1], centres)
    assert math.isclose(sol.volumes.sum(), 1.0) and np.allclose(sol.volumes, dx * dx)
    wall = Lattice.for_problem(p, n).wall_distance(sol.nodes)
    assert np.array_equal(sol.band, wall < 2.4 * dx)
    assert sol.band.sum() == (n - 1) ** 2 - (n - 1 - 4) ** 2  # two cell rings (0.5, 1.5 dx)
    assert sol.method_options == EnthalpyReferenceOptions(scheme="cn", dt_factor=get_scheme("cn").rule("fvm").factor)
    assert math.isclose(sol.dt * sol.steps, p.t_end - p.t_start) and sol.t == p.t_end


@pytest.mark.parametrize("options, match", [({"scheme": "explicit"}, "scheme"),
                                            ({"dt_factor": -1.0}, "option .dt_factor.: -1.0 is outside"),
                                            ({"kappa": 1.2}, "no option")])
def test_bad_options_are_clear_errors(options, match):
    with pytest.raises(ProblemError, match=match):
        registry.solve(problem("robin-1d"), 21, "fvm", **options)


def test_an_interface_is_not_ignored():
    """The interface cases are tested in tests/test_fvm_interface.py; here only that the second
    material takes effect (k = 10 on the right changes the field by O(1))."""
    base = problem("dirichlet-1d")
    two = replace(base, interface=Interface(x=0.5, right=Material(k=10.0, rho_c=1.0)))
    a, b = (registry.solve(p, 21, "fvm").values for p in (base, two))
    assert np.max(np.abs(a - b)) > 0.1


def test_mushy_without_a_phase_change_is_a_clear_error():
    with pytest.raises(ProblemError, match="mushy.*phase-change"):
        registry.solve(problem("robin-1d"), 21, "fvm", mushy=0.1)


def test_too_coarse_grid_is_a_clear_error():
    with pytest.raises(ProblemError, match="at least 2 cells"):
        registry.solve(problem("robin-1d"), 2, "fvm")


def test_unconverged_lu_refinement_fails_loudly(monkeypatch):
    monkeypatch.setattr(fvm, "LU_ITERATIONS", 1)  # one sweep cannot confirm the tolerance
    with pytest.raises(fvm.FVMSolveError, match="did not reach"):
        registry.solve(problem("robin-1d"), 5, "fvm")


def _run_json(capsys, method: str) -> dict:
    assert cli.main(["run", "robin-1d", "--method", method, "--n", "21", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_cli_json_has_the_keys_of_sph_fdm(capsys):
    record = _run_json(capsys, "fvm")
    assert set(record) == set(_run_json(capsys, "sph-fdm"))
    assert record["method"] == "fvm" and record["dofs"] == 20 and record["status"] == "ok"


def test_cli_save_writes_cell_centres(tmp_path, capsys):
    out = tmp_path / "fvm.csv"
    assert cli.main(["run", "robin-1d", "--method", "fvm", "--n", "21", "--save", str(out)]) == 0
    with open(out, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert np.allclose([float(r["x"]) for r in rows], (np.arange(20) + 0.5) / 20)
