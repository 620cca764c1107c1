"""Published targets: [[target]] in case files, the builtin NAFEMS T3 benchmark, stored target
values, the report's table and the gate's target check."""
import json

import pytest

from helpers import QuietProgress
from sphfdm.references.cases.nafems import t3_exact
from sphfdm.studies import cli
from sphfdm.studies.manifest import write_manifest
from sphfdm.studies.report import build_report
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import build_study
from sphfdm.studies.sweep import run_study

BAR = """name = "bar"
dim = 1
extent = [0.1]
t_end = 32.0
[material]
k = 35.0
rho_c = 3171600.0
[boundary.left]
type = "dirichlet"
value = 0
[boundary.right]
type = "dirichlet"
value = "100*sin(pi*t/40)"
[initial]
T = 0
[[target]]
x = 0.08
T = 36.60
TOL
source = "NAFEMS T3"
"""


def test_the_exact_series_reproduces_the_published_target():
    """2000 terms: T(0.08 m, 32 s) = 36.6031 °C, within the published value's last digit (36.60)."""
    assert abs(float(t3_exact(0.08, 0.0, 32.0)) - 36.60) < 0.005
    assert float(t3_exact(0.1, 0.0, 32.0)) == pytest.approx(100 * __import__("math").sin(32 * 3.141592653589793 / 40))


def test_case_file_targets_are_reported_by_run(tmp_path, capsys):
    """sph-fdm at dx = 0.00125 m: 36.60396 °C, within 0.1 % of 36.60 (0.0366 K)."""
    path = tmp_path / "bar.toml"
    path.write_text(BAR.replace("TOL", 'tol = "0.1%"'))
    assert cli.main(["run", "--case-file", str(path), "--dx", "0.00125", "--json"]) == 0
    (target,) = json.loads(capsys.readouterr().out)["targets"]
    assert target["T_target"] == 36.6 and target["rel_tol"] == 0.001 and target["within"]
    assert abs(target["T"] - 36.60396) < 1e-4


@pytest.mark.parametrize("tol, needle", [('tol = "abc"', "target[0].tol"), ("tol = -1", "target[0].tol"),
                                          ("tol = 0.1\ncolour = 1", "target[0].colour"),
                                          ("tol = 0.1\ny = 0.5", "target[0].y"),
                                          ("tol = 0.1\nt = 10.0", "targets are evaluated at t_end"),
                                          ("", "target[0].tol: missing")])
def test_malformed_targets_exit_2(tmp_path, capsys, tol, needle):
    path = tmp_path / "bar.toml"
    path.write_text(BAR.replace("TOL", tol))
    assert cli.main(["run", "--case-file", str(path), "--n", "801"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


@pytest.fixture(scope="module")
def t3_store(tmp_path_factory):
    root = tmp_path_factory.mktemp("t3")
    study = build_study("t3", ["nafems-t3"], ["sph-fdm", "fem-p1"], [201, 401, 801], [])
    store = ResultStore(root / "store")
    write_manifest(store, study, run_study(study, store, progress=QuietProgress()))
    return store


def test_targets_in_the_store_the_report_and_the_gate(t3_store, tmp_path, capsys):
    """At dx = 0.00125 m sph-fdm is within the target's ±0.005 K (36.6040) and fem-p1 is not (36.6099)."""
    finest = {r["method"]: r["targets"][0] for r in t3_store.records() if r["n"] == 801}
    assert finest["sph-fdm"]["within"] and not finest["fem-p1"]["within"]
    html = build_report(t3_store.path, tmp_path, ("html",))[0].read_text()
    assert "Published targets" in html and "NAFEMS T3" in html
    gates = tmp_path / "gates.toml"
    gates.write_text('[[gate]]\ncase = "nafems-t3"\nmethod = "sph-fdm"\ntargets = true\n')
    assert cli.main(["gate", "--store", str(t3_store.path), "--gates", str(gates)]) == 0
    gates.write_text(gates.read_text().replace("sph-fdm", "fem-p1"))
    assert cli.main(["gate", "--store", str(t3_store.path), "--gates", str(gates)]) == 1
    assert "target x=0.08,t=32" in capsys.readouterr().out


def test_a_case_without_targets_fails_a_target_gate(t3_store, tmp_path, capsys):
    study = build_study("plain", ["dirichlet-1d"], ["sph-fdm"], [21, 41, 81], [])
    store = ResultStore(tmp_path / "s")
    run_study(study, store, progress=QuietProgress())
    gates = tmp_path / "gates.toml"
    gates.write_text('[[gate]]\ncase = "dirichlet-1d"\nmethod = "sph-fdm"\ntargets = true\n')
    assert cli.main(["gate", "--store", str(tmp_path / "s"), "--gates", str(gates)]) == 1
    assert "has no targets" in capsys.readouterr().out
