"""The quick suite reproduces its stored errors of before the Method/Case redesign.

``tests/data/quick_snapshot.json`` holds, per run of the quick suite, the store key and every
stored error norm written by commit aef4a40 (the last commit before the redesign). The redesign
moved code, not arithmetic, so each norm must agree to 1e-12 relative (rounding of reordered
sums only), fvm's to 1e-12 K absolute (``FVM_ATOL``); the store keys must be the same, so that old
stores stay valid.
"""
import json
import math
from pathlib import Path

import pytest

from helpers import QuietProgress
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import SUITES
from sphfdm.studies.sweep import run_study

SNAPSHOT = Path(__file__).parent / "data" / "quick_snapshot.json"
RTOL = 1e-12
FVM_ATOL = 1e-12
"""fvm now factorises FiPy's matrix once (issue 15): its values differ from the snapshot's by
<= 2.2e-13 relative (references.fvm, tests/test_reference_speed_equivalence.py), which moves its
small error norms (1e-7..1e-5 K) by up to 8e-7 relative but by < 1e-12 K absolute."""
METRICS = ("linf", "l2", "l2_rel", "band_linf", "interface_linf", "front_error", "energy_error")


@pytest.fixture(scope="module")
def quick_store(tmp_path_factory):
    store = ResultStore(tmp_path_factory.mktemp("quick") / "store")
    run_study(SUITES["quick"](), store, "local", 2, None, progress=QuietProgress())
    return store


def test_quick_suite_matches_the_snapshot(quick_store):
    expected = json.loads(SNAPSHOT.read_text())["runs"]
    records = {r["key"]: r for r in quick_store.records()}
    assert len(records) >= len(expected)  # the suite may grow; every snapshot run must still be in it
    for run in expected:
        rec = records.get(run["key"])
        assert rec is not None, f"no run with the key of {run['case']} {run['method']} n={run['n']}"
        assert rec["status"] == "ok", rec.get("reason")
        for metric in METRICS:
            if metric in run:
                atol = FVM_ATOL if run["method"] == "fvm" else 0.0
                assert math.isclose(rec[metric], run[metric], rel_tol=RTOL, abs_tol=atol), \
                    (run["case"], run["method"], run["options"], run["n"], metric, rec[metric], run[metric])
            else:
                assert rec.get(metric) is None, (run["case"], run["method"], metric)
