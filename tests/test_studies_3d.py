"""A 3D case through the studies: a study file with ``levels_3d`` runs sph-fdm and fem-p1 on
dirichlet-3d into a store, whose records carry the 3D region norms (corner, edge, face, interior)
and a 3D monitor point; the report draws the three mid-plane error maps; ``sphfdm export`` writes
the lattice field as hexahedra; ``sphfdm run --probe X,Y,Z`` reads T at a point. Small levels
(n = 9, 17): these are plumbing tests, the orders are tested in tests/test_particles_3d.py and
tests/test_fem_3d.py."""
import json

import meshio
import numpy as np
import pytest

from helpers import QuietProgress
from sphfdm.studies import cli
from sphfdm.studies.manifest import write_manifest
from sphfdm.studies.report import build_report
from sphfdm.studies.store import ResultStore
from sphfdm.core import registry
from sphfdm.studies.suites import build_study, load_study_file, paper_suite, quick_suite
from sphfdm.studies.sweep import run_study


@pytest.fixture(scope="module")
def store3d(tmp_path_factory):
    root = tmp_path_factory.mktemp("three-d")
    (root / "study.toml").write_text('name = "cube"\ncases = ["dirichlet-3d"]\nmethods = ["sph-fdm", "fem-p1"]\n'
                                     'levels_3d = [9, 17]\n')
    study = load_study_file(root / "study.toml")
    store = ResultStore(root / "store")
    keys = run_study(study, store, progress=QuietProgress())
    write_manifest(store, study, keys)
    return root, store


def test_a_3d_case_needs_3d_levels():
    """The named suites' builders give a 3D case no levels unless asked: it is left out."""
    with pytest.raises(Exception, match="no runs"):
        build_study("t", ["dirichlet-3d"], ["sph-fdm"], [21], [17])


def test_records_carry_the_3d_regions_and_monitor(store3d):
    _, store = store3d
    records = store.records()
    assert len(records) == 4 and all(r["status"] == "ok" for r in records)
    for r in records:
        assert r["case_tags"]["dim"] == 3 and len(r["linf_at"]) == 3 and len(r["monitor"]["point"]) == 3
        regions = [r[f"{k}_linf"] for k in ("corner", "edge", "face", "interior")]
        assert all(v is not None for v in regions)
        assert max(regions) == pytest.approx(r["linf"])  # the regions split the nodes


def test_the_report_draws_the_three_mid_planes(store3d):
    root, store = store3d
    (html,) = [p for p in build_report(store.path, root / "out", formats=("html",)) if p.suffix == ".html"]
    text = html.read_text("utf-8")
    for plane in ("z", "y", "x"):
        assert f"error maps on dirichlet-3d, {plane} mid-plane" in text


def test_export_writes_hexahedra(store3d, capsys):
    root, store = store3d
    out = root / "cube.vtu"
    assert cli.main(["export", "--store", str(store.path), "--case", "dirichlet-3d", "--method", "sph-fdm",
                     "--level", "17", "--out", str(out)]) == 0
    mesh = meshio.read(out)
    assert [c.type for c in mesh.cells] == ["hexahedron"] and len(mesh.cells[0].data) == 16 ** 3
    assert np.ptp(mesh.points, axis=0) == pytest.approx([1.0, 1.0, 1.0])


def test_run_probes_a_3d_point(capsys):
    assert cli.main(["run", "dirichlet-3d", "--method", "exact", "--n", "9", "--probe", "0.5,0.5,0.5", "--json"]) == 0
    (point,) = json.loads(capsys.readouterr().out)["probes"]
    assert point["z"] == 0.5 and point["T"] == pytest.approx(point["T_exact"])


def test_a_2d_probe_on_a_3d_case_is_one_line(capsys):
    assert cli.main(["run", "dirichlet-3d", "--method", "exact", "--n", "9", "--probe", "0.5,0.5"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("sphfdm: error:") and "X,Y,Z" in err and "\n" not in err


@pytest.fixture(scope="module")
def paper_runs():
    return paper_suite().runs


@pytest.mark.parametrize("case", [name for name, c in registry.cases().items()
                                  if c.origin == "builtin" and c.tags.dim == 3])
def test_the_paper_suite_decides_each_3d_case_at_65_or_finer(case, paper_runs):
    """Issue 22: every builtin 3D case is in the paper suite, with a Crank-Nicolson sph-fdm family
    to n >= 65 for C2/C3 and an sph family for C1, and the quick suite keeps one 3D family."""
    runs = [r for r in paper_runs if r.case == case]
    claims = registry.cases()[case].claims
    cn = [r.n for r in runs if r.method == "sph-fdm" and dict(r.options).get("scheme") == "cn"]
    if {"C2", "C3"} & set(claims):
        assert max(cn) >= 65 and len(cn) >= 4
    if "C1" in claims:
        assert any(r.method == "sph" for r in runs)


def test_the_quick_suite_keeps_a_3d_family():
    assert any(registry.cases()[r.case].tags.dim == 3 for r in quick_suite().runs)
