"""Steady problems (``steady = true``): every method's steady solve against the exact solutions
of the builtin steady cases, steady against transient-to-steady, the records and the command
line, and the bad input that must be one line and exit 2 (docs/method.md, "Steady problems")."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from registries import steady_cases
from sphfdm.core import registry
from sphfdm.core.budget import MAX_STEPS_REFERENCE, check_budget, estimate_run, max_steps_for
from sphfdm.core.method import Method
from sphfdm.core.problem import Field, ProblemError
from sphfdm.references.cases.steady import STEADY_TOML
from sphfdm.studies import claims, cli, tables
from sphfdm.studies.norms import problem_norms
from sphfdm.studies.record_schema import record_problem


ORDERS = [
    # (method, dims, levels 1D, levels 2D, least L-inf order of the last two levels)
    ("sph-fdm", (1, 2), (65, 129, 257), (17, 33, 65), 1.8),
    ("fem-p1", (2,), None, (17, 33, 65), 1.9),  # 1D P1 nodes are exact (superconvergence): 2D only
    ("fem-p2", (1, 2), (11, 21, 41), (9, 17, 33), 2.7),
    ("fvm", (1, 2), (21, 41, 81), (17, 33, 65), 1.9),
]
"""The issue's thresholds (sph-fdm 1.8, P1 1.9, P2 2.7, fvm 1.9) on the L-inf error. Measured
last-pair orders: sph-fdm 1.94-2.65, Q1 2.00, P2/Q2 3.8-4.0, fvm 1.93-2.00 (docs/method.md);
steady-robin-1d needs n = 129, 257 for sph-fdm (1.53, 1.79 at 17-65: pre-asymptotic)."""


def _order(method: str, case: str, levels) -> float:
    problem = registry.load_case(case)
    errors = [problem_norms(problem, registry.get_method(method).solve(problem, n))["linf"] for n in levels]
    return float(np.log(errors[-2] / errors[-1]) / np.log((levels[-1] - 1) / (levels[-2] - 1)))


ORDER_RUNS = [(method, case, levels_1d if dim == 1 else levels_2d, least)
              for method, dims, levels_1d, levels_2d, least in ORDERS for dim in dims for case in steady_cases(dim)]


@pytest.mark.parametrize("method, case, levels, least", ORDER_RUNS, ids=[f"{m}-{c}" for m, c, _, _ in ORDER_RUNS])
def test_steady_order(method, case, levels, least):
    assert _order(method, case, levels) >= least


def test_every_builtin_method_solves_steady():
    """Registry-parametrised: every builtin method either has a steady strategy that gives a
    finite field with 0 steps and dt None, or says why not through ``supports``."""
    problem = registry.load_case("steady-mixed-2d")
    for name, method in registry.methods().items():
        if method.supports(problem) is not None:
            continue
        solution = method.solve(problem, 9)
        assert solution.steps == 0 and solution.dt is None and np.all(np.isfinite(solution.values)), name


TRANSIENT = {"sph-fdm": (17, None), "fem-p1": (17, 5.0), "fem-p2": (9, 0.5), "fvm": (17, 50.0)}
"""Level and backward-Euler dt factor of the transient-to-steady runs (BE is unconditionally
stable; the factors give 100-6400 steps)."""


@pytest.mark.parametrize("method", sorted(TRANSIENT))
def test_steady_equals_transient_to_steady(method):
    """steady-mixed-2d run transient with BE from T = 1 to t = 10 (the slowest mode, about
    alpha (pi/2)^2 = 4.9 1/s, has decayed by e^-49) reaches the steady answer to 1e-3 of the
    steady run's discretisation error (measured: 4e-14 to 3e-8 K against 2e-6 to 1e-3 K)."""
    problem = registry.load_case("steady-mixed-2d")
    n, factor = TRANSIENT[method]
    transient = dataclasses.replace(problem, steady=False, t_end=10.0, initial=Field.constant(1.0))
    m = registry.get_method(method)
    steady = m.solve(problem, n)
    late = m.solve(transient, n, {"scheme": "be", "dt_factor": factor})
    error = problem_norms(problem, steady)["linf"]
    assert np.max(np.abs(late.values - steady.values)) <= 1e-3 * error


def _write(tmp_path, text: str):
    path = tmp_path / "case.toml"
    path.write_text(text)
    return str(path)


STEADY_1D = STEADY_TOML["steady-robin-1d"]


@pytest.mark.parametrize("text, needle", [
    (STEADY_1D.replace("steady = true", "steady = true\nt_end = 1.0"), "t_end"),
    (STEADY_1D.replace('T = "1 + 0.5*cos(3*x) + x*x"', 'T = "1 + x*t"'), "depends on t"),
    (STEADY_1D.replace('type = "robin"\nh = 2.0', 'type = "neumann"'), "singular"),
    (STEADY_1D.replace("steady = true", 'steady = "yes"'), "steady"),
    ('dim = 1\nextent = [1.0]\nsteady = true\n[material]\nk = 1.0\nrho_c = 1.0\n[boundary.left]\n'
     'type = "dirichlet"\nvalue = "1 + t"\n[boundary.right]\ntype = "dirichlet"\nvalue = 0.0\n', "depends on t"),
    ('dim = 1\nextent = [1.0]\nsteady = true\n[material]\nk = 1.0\nrho_c = 1.0\n[boundary.left]\n'
     'type = "dirichlet"\nvalue = 1.0\n[boundary.right]\ntype = "dirichlet"\nvalue = 0.0\n[source]\n'
     'q = "sin(t)"\n', "depends on t"),
    ('dim = 1\nextent = [1.0]\nsteady = true\n[boundary.left]\ntype = "dirichlet"\nvalue = 0.0\n'
     '[boundary.right]\ntype = "dirichlet"\nvalue = 1.0\n[phase_change]\nT_m = 0.0\nlatent = 1.0\n'
     'front = 0.5\nsolid = { k = 1.0, rho_c = 1.0 }\nliquid = { k = 1.0, rho_c = 1.0 }\n', "phase"),
])
def test_bad_steady_input_is_one_line(tmp_path, capsys, text, needle):
    code = cli.main(["run", "--case-file", _write(tmp_path, text), "--method", "sph-fdm", "--n", "11"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1 and err.startswith("sphfdm: error:"), err
    assert needle in err and "Traceback" not in err


@pytest.mark.parametrize("flag", [["--scheme", "be"], ["--dt-factor", "0.5"]])
def test_time_options_refused_on_steady(capsys, flag):
    code = cli.main(["run", "steady-dirichlet-1d", "--method", "fem-p1", "--n", "11", *flag])
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1 and "is steady" in err, err


def test_pure_neumann_problem_refused():
    problem = registry.load_case("steady-dirichlet-1d")
    neumann = {e: registry.load_case("neumann-1d").boundaries[e] for e in problem.edges}
    with pytest.raises(ProblemError, match="singular"):
        dataclasses.replace(problem, boundaries=neumann, exact=None)


def test_steady_record_and_output(tmp_path, capsys):
    """A steady run: steps 0, dt null, case_tags.steady; stored by a study (schema-valid) and
    shown by ``sphfdm results``; ``sphfdm run`` says steady."""
    assert cli.main(["run", "steady-mixed-2d", "--method", "sph-fdm", "--n", "9", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["steps"] == 0 and record["dt"] is None and record["case_tags"]["steady"] is True
    study = tmp_path / "study.toml"
    study.write_text('name = "steady"\ncases = ["steady-robin-1d"]\nmethods = ["sph-fdm", "fem-p2"]\n'
                     'levels = [9, 17]\n')
    store = str(tmp_path / "store")
    assert cli.main(["study", "--study-file", str(study), "--store", store, "--workers", "1"]) == 0
    capsys.readouterr()
    assert cli.main(["results", "--store", store, "--format", "json"]) == 0
    stored = json.loads(capsys.readouterr().out)
    assert len(stored) == 4 and all(r["steps"] == 0 and r["dt"] is None for r in stored)
    files = list((tmp_path / "store" / "records").glob("*.json"))
    assert len(files) == 4 and all(record_problem(json.loads(f.read_text())) is None for f in files)
    records = [json.loads(f.read_text()) for f in files]
    steady_families = tables.families(records)
    assert [f.steady for f in steady_families] == [True, True]
    assert "steady" in tables.format_study(records)
    # a steady family has no time error: it decides spatial claims like a CN one, and an
    # inconclusive one is never told to add a Crank-Nicolson family
    unsure = [claims.Evidence(f, None, None, "inconclusive", "CI straddles") for f in steady_families]
    assert all(claims._second_order_in_time(f) for f in steady_families)
    assert "Crank-Nicolson" not in claims.settle_hint(unsure, spatial=True)
    assert cli.main(["run", "steady-mixed-2d", "--method", "fvm", "--n", "9"]) == 0
    assert "steady (one solve, no time steps)" in capsys.readouterr().out


def test_decompose_says_no_time_error(capsys):
    assert cli.main(["decompose", "steady-mixed-2d", "--method", "sph-fdm", "--levels", "9,17"]) == 0
    assert "no time error" in capsys.readouterr().out


def test_steady_estimate_has_no_steps():
    problem = registry.load_case("steady-mixed-2d")
    assert estimate_run(registry.get_method("fem-p1"), problem, 129, {}).steps == 0


def test_method_without_steady_strategy_says_so():
    fixed = registry.get_method("sph-fdm").fixed
    method = Method("transient-only", "test", registry.get_method("sph-fdm").options, fixed)
    assert "no steady strategy" in method.supports(registry.load_case("steady-dirichlet-1d"))


PLATE = ('dim = 2\nextent = [1.0, 1.0]\nt_end = 3.0\n[material]\nk = 1.0\nrho_c = 1.0\n[initial]\nT = 0.0\n'
         + "".join(f'[boundary.{e}]\ntype = "dirichlet"\nvalue = 1.0\n' for e in ("left", "right", "bottom", "top")))
"""Issue 23's runaway: a plate run transient to t_end = 3 s."""


def test_reference_step_limit(tmp_path, capsys):
    """fem-p1 with BE on the plate at n = 65: dt ~ dx^2 takes ~2.5e5 steps, refused up front
    with the estimate and the flag; sph-fdm keeps the 1e8 limit; --max-steps overrides."""
    case = _write(tmp_path, PLATE)
    problem = registry.load_case(case)
    fem = registry.get_method("fem-p1")
    est = estimate_run(fem, problem, 65, {"scheme": "be"})
    assert est.steps > MAX_STEPS_REFERENCE
    with pytest.raises(ProblemError, match="--max-steps"):
        check_budget(est, 1e15, max_steps_for(fem, None), "run")
    check_budget(est, 1e15, max_steps_for(fem, 1e9), "run")
    assert max_steps_for(registry.get_method("sph-fdm"), None) > est.steps
    code = cli.main(["run", "--case-file", case, "--method", "fem-p1", "--n", "65", "--scheme", "be"])
    err = capsys.readouterr().err
    assert code == 2 and "time steps" in err and "--max-steps" in err and len(err.splitlines()) == 1, err


STEADY_3D = STEADY_TOML["steady-mixed-2d"].replace("dim = 2\nextent = [1.0, 1.0]", "dim = 3\nextent = [1.0, 1.0, 1.0]") \
    .replace('T = "0.5 + cos(1.2*x + 0.8*y) + 0.3*x*x*y"', 'T = "0.5 + cos(1.2*x + 0.8*y + 0.6*z) + 0.3*x*x*y*z"') \
    + '[boundary.front]\ntype = "robin"\nh = "1 + 0.5*x"\n[boundary.back]\ntype = "dirichlet"\n'


@pytest.mark.parametrize("method", ["sph-fdm", "fvm"])
def test_steady_3d_krylov_order(tmp_path, method):
    """The 3D steady solve (BiCGSTAB for sph-fdm on the 3D lattice, CG for fvm from 16^3 cells):
    L-inf order >= 1.8 from n = 9 to 17 (measured 2.03 and 1.92; 2.02 for sph-fdm from 17 to 33)."""
    problem = registry.load_case(_write(tmp_path, STEADY_3D))
    m = registry.get_method(method)
    e9, e17 = (problem_norms(problem, m.solve(problem, n))["linf"] for n in (9, 17))
    assert np.log2(e9 / e17) >= 1.8
