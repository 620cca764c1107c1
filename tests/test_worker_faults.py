"""A worker process that dies (kill -9, out of memory) costs one retry, not the study.

The pool workers are forked from the test process, so a replaced ``sweep.run_one`` is what they
run: here it kills its own worker (os._exit, as SIGKILL or the OOM killer would) on the run with
n = 41, once or every time.
"""
import os

import pytest

from helpers import QuietProgress
from sphfdm.studies import sweep
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import build_study

REAL_RUN_ONE = sweep.run_one


def _dying_run_one(marker_dir):
    def run_one(spec, case):
        if spec.n == 41:
            marker = os.path.join(marker_dir, "died")
            if os.environ.get("SPHFDM_TEST_ALWAYS_DIE") or not os.path.exists(marker):
                open(marker, "w").close()
                os._exit(9)
        return REAL_RUN_ONE(spec, case)
    run_one.__module__, run_one.__qualname__ = sweep.__name__, "run_one"
    return run_one


@pytest.fixture
def study():
    return build_study("faults", ["dirichlet-1d"], ["sph-fdm", "fem-p1"], [21, 41, 81], [])


def _records(store):
    return {(r["method"], r["n"]): r for r in store.records()}


def test_a_killed_worker_costs_one_retry(tmp_path, monkeypatch, study):
    monkeypatch.setattr(sweep, "run_one", _dying_run_one(str(tmp_path)))
    store = ResultStore(tmp_path / "store")
    sweep.run_study(study, store, "local", 2, progress=QuietProgress())
    records = _records(store)
    assert len(records) == 6 and all(r["status"] == "ok" for r in records.values())


def test_a_run_whose_worker_always_dies_is_recorded_failed(tmp_path, monkeypatch, study):
    monkeypatch.setenv("SPHFDM_TEST_ALWAYS_DIE", "1")
    monkeypatch.setattr(sweep, "run_one", _dying_run_one(str(tmp_path)))
    store = ResultStore(tmp_path / "store")
    sweep.run_study(study, store, "local", 2, progress=QuietProgress())
    records = _records(store)
    assert len(records) == 6
    for (method, n), rec in records.items():
        if n == 41:
            assert rec["status"] == "failed" and "worker process died 2 times" in rec["reason"]
        else:
            assert rec["status"] == "ok", (method, n, rec.get("reason"))
