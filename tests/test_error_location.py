"""Where each method loses accuracy: the node of the largest error is stored with every run and
shown per level in the report's 2D family tables."""
import numpy as np

from helpers import QuietProgress
from sphfdm import registry
from sphfdm.studies.manifest import write_manifest
from sphfdm.studies.norms import problem_norms
from sphfdm.studies.report import build_report
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import build_study
from sphfdm.studies.sweep import run_study


def test_linf_at_is_the_node_of_the_largest_error():
    problem = registry.get_case("mixed-2d")
    sol = registry.solve(problem, 17, "sph-fdm")
    norms = problem_norms(problem, sol)
    err = np.abs(sol.values - problem.exact(sol.x, sol.y, sol.t))
    assert norms["linf_at"] == [float(v) for v in sol.nodes[np.argmax(err)]]
    assert norms["linf"] == err.max()


def test_report_shows_the_location_per_level(tmp_path):
    study = build_study("where", ["mixed-2d"], ["sph-fdm", "fem-p1"], [], [9, 17])
    store = ResultStore(tmp_path / "store")
    write_manifest(store, study, run_study(study, store, progress=QuietProgress()))
    html = build_report(store.path, tmp_path / "out", ("html",))[0].read_text()
    assert html.count("largest error at (x, y)") == 2
    for r in store.records():
        x, y = r["linf_at"]
        assert f"({x:.4g}, {y:.4g})" in html
