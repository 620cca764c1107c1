"""Studies: study files, the store-backed sweep (resume, failures, Dask), results and export."""
import json
import os
import signal
import subprocess
import sys
import time

import meshio
import numpy as np
import pytest

from sphfdm.core.problem import ProblemError
from sphfdm.studies import sweep
from sphfdm.studies.cli import main
from sphfdm.studies.manifest import read_manifest
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import StudyError, build_study, load_study_file, quick_suite
from sphfdm.studies.sweep import SchedulerError, check_budgets, read_cases, run_study, study_records
from helpers import QuietProgress, sine_slab_toml

NORMS = ("linf", "l2", "l2_rel", "band_linf")


def small_study(levels=(21, 41)):
    return build_study("small", ["robin-1d", "dirichlet-1d"], ["sph-fdm", "sph"], levels, [], {"kappa": [1.2, 1.5]})


def by_identity(records):
    return {(r["case"], r["method"], json.dumps(r["options"], sort_keys=True), r["n"]): r for r in records}


def test_study_file(tmp_path):
    case = tmp_path / "slab.toml"
    case.write_text(sine_slab_toml())
    study_file = tmp_path / "study.toml"
    study_file.write_text('''name = "mine"
cases = ["robin-1d", "slab.toml"]
methods = ["sph-fdm"]
levels = [21, 41]
[options]
kappa = [1.2, 1.5]
normalize = true
''')
    study = load_study_file(study_file)
    assert study.name == "mine" and len(study.runs) == 2 * 2 * 2
    # options equal to the method's defaults are dropped: one family per distinct run
    assert {r.options for r in study.runs} == {(), (("kappa", 1.5),)}
    assert sum(r.keep_field for r in study.runs) == 4  # the finest level of each family
    study_file.write_text('name = "x"\ncases = ["robin-1d"]\nmethods = ["sph-fdm"]\n')
    with pytest.raises(StudyError, match="no levels"):
        load_study_file(study_file)
    study_file.write_text('cases = ["robin-1d"]\nmethods = ["sph-fdm"]\nlevels = [21]\nlevel = 3\n')
    with pytest.raises(StudyError, match="level: unknown key"):
        load_study_file(study_file)


def test_failed_runs_are_recorded_and_the_study_goes_on(tmp_path):
    study = build_study("fails", ["robin-1d"], ["sph-fdm"], [4, 21], [])  # n = 4 is too small for the kernel
    store = ResultStore(tmp_path)
    keys = run_study(study, store, progress=QuietProgress())
    records = by_identity(study_records(study, store, keys))
    bad = records[("robin-1d", "sph-fdm", "{}", 4)]
    assert bad["status"] == "failed" and "n too small" in bad["reason"]
    assert records[("robin-1d", "sph-fdm", "{}", 21)]["status"] == "ok"


def test_rerun_skips_stored_runs_and_recomputes_a_corrupt_record(tmp_path):
    study = small_study()
    store = ResultStore(tmp_path)
    keys = run_study(study, store, progress=QuietProgress())
    first = {k: store.get(k)["timestamp_utc"] for k in keys.values()}
    victim = next(iter(keys.values()))
    (tmp_path / "records" / f"{victim}.json").write_text('{"truncated": ')
    run_study(study, store, progress=QuietProgress())
    again = {k: store.get(k)["timestamp_utc"] for k in keys.values()}
    assert again[victim] != first[victim]
    assert all(again[k] == first[k] for k in keys.values() if k != victim)


def test_resume_after_kill_gives_the_uninterrupted_table(tmp_path):
    """A study killed with SIGKILL mid-run, then re-run: finished runs are kept, the rest done."""
    study_file = tmp_path / "study.toml"
    study_file.write_text('name = "killme"\ncases = ["robin-2d", "mixed-2d"]\nmethods = ["sph-fdm", "sph"]\n'
                          'levels = [17, 33, 65]\n[options]\nkappa = [1.2, 1.5]\n')
    store_dir = tmp_path / "store"
    cmd = [sys.executable, "-m", "sphfdm", "study", "--study-file", str(study_file), "--store", str(store_dir)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    records_dir = store_dir / "records"
    deadline = time.time() + 120
    while time.time() < deadline and (not records_dir.exists() or len(list(records_dir.glob("*.json"))) < 3):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = {p.name: p.stat().st_mtime_ns for p in records_dir.glob("*.json")}
    total = len(load_study_file(study_file).runs)
    assert 3 <= len(done_before) < total, "the kill should land mid-study"
    assert subprocess.run(cmd, capture_output=True).returncode == 0
    store = ResultStore(store_dir)
    assert store.scan() == []
    for name, mtime in done_before.items():
        assert (records_dir / name).stat().st_mtime_ns == mtime  # not recomputed
    study = load_study_file(study_file)
    resumed = by_identity(store.get(run["key"]) for run in read_manifest(store, "killme")["runs"])
    fresh_store = ResultStore(tmp_path / "fresh")
    fresh = by_identity(study_records(study, fresh_store, run_study(study, fresh_store, progress=QuietProgress())))
    assert resumed.keys() == fresh.keys() and len(resumed) == total
    for ident, rec in fresh.items():
        for norm in NORMS:
            assert resumed[ident][norm] == rec[norm]  # deterministic: bitwise equal


def test_dask_local_cluster_gives_the_same_stored_errors(tmp_path):
    study = small_study()
    local_store, dask_store = ResultStore(tmp_path / "local"), ResultStore(tmp_path / "dask")
    local = by_identity(study_records(study, local_store, run_study(study, local_store, progress=QuietProgress())))
    keys = run_study(study, dask_store, executor="dask", workers=2, progress=QuietProgress())
    distributed = by_identity(study_records(study, dask_store, keys))
    assert local.keys() == distributed.keys()
    for ident, rec in local.items():
        assert all(distributed[ident][k] == rec[k] for k in NORMS)


def test_results_json_and_export(tmp_path, capsys):
    store = tmp_path / "store"
    study_file = tmp_path / "s.toml"
    study_file.write_text('cases = ["robin-1d", "robin-2d"]\nmethods = ["sph-fdm"]\nlevels_1d = [21, 41]\n'
                          'levels_2d = [9, 17]\n')
    assert main(["study", "--study-file", str(study_file), "--store", str(store)]) == 0
    capsys.readouterr()
    assert main(["results", "--store", str(store), "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 4
    for row in rows:
        assert {"case", "method", "n", "options", "dx", "dt", "linf", "l2", "band_linf", "wall_s", "status"} <= set(row)
        assert isinstance(row["options"], dict)
    for fmt in ("vtu", "xdmf"):
        out = tmp_path / f"f.{fmt}"
        assert main(["export", "--store", str(store), "--case", "robin-2d", "--method", "sph-fdm",
                     "--level", "17", "--format", fmt, "--out", str(out)]) == 0
        mesh = meshio.read(out)
        assert len(mesh.points) == 17 * 17 and mesh.cells[0].type == "quad"
        np.testing.assert_allclose(mesh.point_data["error"], mesh.point_data["T"] - mesh.point_data["T_exact"])
    assert main(["export", "--store", str(store), "--case", "robin-2d", "--method", "sph-fdm",
                 "--level", "9"]) == 2  # fields are kept for the finest level only


def test_quick_suite_is_defined_over_the_fixed_boundary_cases():
    study = quick_suite()
    cases = {r.case for r in study.runs}
    assert {"dirichlet-1d", "neumann-1d", "robin-1d", "robin-dirichlet-1d", "robin-2d", "mixed-2d"} <= cases


class _EditAfterFirstRun:
    """A progress sink that rewrites the case file once the first run is stored, as a user
    editing it while the study runs would."""

    def __init__(self, path, text):
        self.path, self.text, self.edited = path, text, False

    def update(self, label, status):
        if not self.edited:
            self.path.write_text(self.text)
            self.edited = True


@pytest.mark.parametrize("workers", [1, 2])
def test_a_case_file_edited_while_its_study_runs_changes_nothing(tmp_path, workers):
    """The study runs the case as read at its start: every run is stored under the key of that
    text (before, the runs after the edit read the new file and the study aborted with "record
    key ... does not match its identifiers")."""
    case = tmp_path / "slab.toml"
    case.write_text(sine_slab_toml())
    study = build_study("edited", [str(case)], ["sph-fdm"], [21, 41, 81], [])
    store = ResultStore(tmp_path / "store")
    edit = _EditAfterFirstRun(case, sine_slab_toml().replace("t_end = 0.05", "t_end = 0.07"))
    keys = run_study(study, store, workers=workers, progress=edit)
    assert edit.edited
    records = study_records(study, store, keys)
    assert len(records) == 3 and all(r["status"] == "ok" and "t=[0.0,0.05]" in r["case_text"] for r in records)
    assert store.scan() == []


def test_the_fem_reference_of_a_case_without_an_exact_solution_is_budgeted():
    """composite-2d has no exact solution: its runs are measured against fem-p2 up to n = 129,
    about 1 100 steps, while sph-fdm at n = 9 takes about 260."""
    study = build_study("ref", ["composite-2d"], ["sph-fdm"], [], [9])
    cases = read_cases(study)
    check_budgets(study, cases, 1e12, 2000)
    with pytest.raises(ProblemError, match=r"the FEM P2 reference of composite-2d \(fem-p2 n=129\).*--max-steps"):
        check_budgets(study, cases, 1e12, 500)


def test_a_bad_dask_scheduler_is_one_line_and_costs_no_work(tmp_path, capsys):
    study = build_study("dask", ["robin-1d"], ["sph-fdm"], [21], [])
    store = ResultStore(tmp_path / "store")
    with pytest.raises(SchedulerError, match="cannot use the Dask scheduler 'garbage'.*ValueError"):
        run_study(study, store, executor="dask", scheduler="garbage", progress=QuietProgress())
    assert list(store.records()) == []
    study_file = tmp_path / "s.toml"
    study_file.write_text('cases = ["robin-1d"]\nmethods = ["sph-fdm"]\nlevels = [21]\n')
    capsys.readouterr()
    assert main(["study", "--study-file", str(study_file), "--store", str(tmp_path / "s2"), "--executor", "dask",
                 "--scheduler", "garbage"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("sphfdm: error: --scheduler: cannot use the Dask scheduler 'garbage'")
    assert not any("Traceback" in line for line in err)


UNREACHABLE = """
import socket, sys, threading, time
from sphfdm.studies import sweep
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import build_study
sweep.SCHEDULER_TIMEOUT = 2.0
listener = socket.create_server(("127.0.0.1", 0))
port = listener.getsockname()[1]
held = []  # the accepted connections, kept open and silent (dask alone would wait for good)
if sys.argv[1] == "refused":
    listener.close()
else:
    threading.Thread(target=lambda: held.extend(listener.accept() for _ in iter(int, 1)), daemon=True).start()
start = time.monotonic()
try:
    sweep.run_study(build_study("dask", ["robin-1d"], ["sph-fdm"], [21], []), ResultStore(sys.argv[2]),
                    executor="dask", scheduler=f"tcp://127.0.0.1:{port}")
except sweep.SchedulerError as err:
    print(f"{time.monotonic() - start:.3f} {port} {err}")
    sys.exit(0)
sys.exit(1)
"""


@pytest.mark.parametrize("answer", ["nothing", "refused"])
def test_an_unreachable_dask_scheduler_is_refused_within_the_timeout(tmp_path, answer):
    """A listener that never answers (a wrong service; dask's own timeout does not bound its
    handshake) and a closed port: each refused within SCHEDULER_TIMEOUT (here 2 s). In a
    subprocess: the connecting thread left behind must not share a process with later Dask tests
    (it held up a LocalCluster's start in the same process)."""
    proc = subprocess.run([sys.executable, "-c", UNREACHABLE, answer, str(tmp_path / "store")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    seconds, port, message = proc.stdout.strip().split(" ", 2)
    assert f"tcp://127.0.0.1:{port}" in message and "waited at most 2 s" in message
    assert float(seconds) < 8


def test_no_more_workers_than_runs_to_do(tmp_path, monkeypatch):
    """The pool and the Dask LocalCluster start at most ``workers`` processes, and no more than
    there are pending runs (the CLI caps ``workers`` at the CPU count)."""
    started = []
    real_client = sweep._dask_client

    def counting_client(scheduler, workers):
        context = real_client(scheduler, workers)
        client = context.__enter__()
        started.append(len(client.scheduler_info()["workers"]))
        return _Entered(context, client)

    monkeypatch.setattr(sweep, "_dask_client", counting_client)
    study = build_study("cap", ["robin-1d"], ["sph-fdm"], [21, 41], [])
    run_study(study, ResultStore(tmp_path / "dask"), executor="dask", workers=8, progress=QuietProgress())
    assert started == [2]
    pools = []
    real_pool = sweep.ProcessPoolExecutor
    monkeypatch.setattr(sweep, "ProcessPoolExecutor", lambda max_workers, **kw: pools.append(max_workers) or
                        real_pool(max_workers=max_workers, **kw))
    run_study(study, ResultStore(tmp_path / "pool"), workers=8, progress=QuietProgress())
    assert pools == [2]


class _Entered:
    """An entered context manager, handed back as one (for wrapping ``sweep._dask_client``)."""

    def __init__(self, context, value):
        self.context, self.value = context, value

    def __enter__(self):
        return self.value

    def __exit__(self, *exc):
        return self.context.__exit__(*exc)


def test_pool_workers_record_the_defects_they_ran_with(tmp_path, monkeypatch):
    """The record's ``defects`` is read in the worker process that ran it (core.defects reads the
    same environment), so a study run with defects is marked in every record."""
    monkeypatch.setenv("SPHFDM_DEFECTS", "robin-sign")
    study = build_study("defects", ["robin-1d"], ["sph-fdm"], [21, 41], [])
    store = ResultStore(tmp_path / "store")
    records = study_records(study, store, run_study(study, store, workers=2, progress=QuietProgress()))
    assert [r["defects"] for r in records] == ["robin-sign", "robin-sign"]


def test_a_process_reads_a_case_reference_once(monkeypatch):
    """A worker runs every level of a case: its FEM reference is read (or solved) once per
    process and case definition, and kept for at most ``REFERENCES_KEPT`` cases."""
    import dataclasses
    from types import SimpleNamespace
    from sphfdm.core.registry import get_case
    from sphfdm.references import reference

    asked = []

    def fake(problem, error, best_effort):
        asked.append(problem.name)
        return SimpleNamespace(as_callable=lambda: (lambda x, y, t: 0.0 * x), n=9, error_estimate=1e-9)

    monkeypatch.setattr(reference, "reference_solution", fake)
    monkeypatch.setattr(sweep, "_references", {})
    blind = [dataclasses.replace(get_case(name), exact=None) for name in ("robin-1d", "neumann-1d")]
    for problem in blind + blind:
        assert sweep.norm_reference(problem)[1] == {"reference": "fem-p2", "reference_n": 9, "reference_error_estimate": 1e-9}
    assert asked == ["robin-1d", "neumann-1d"]
    assert sweep.norm_reference(get_case("robin-1d")) == (None, {})
    more = [dataclasses.replace(get_case("robin-1d"), exact=None, name=f"robin-{k}", t_end=0.1 + k / 100)
            for k in range(sweep.REFERENCES_KEPT)]
    for problem in more:
        sweep.norm_reference(problem)
    assert len(sweep._references) == sweep.REFERENCES_KEPT


def test_the_first_run_of_a_kernel_family_or_a_reference_goes_alone(monkeypatch):
    """Two workers would both compile a family's kernels (or both solve a case's FEM reference)
    when its first two runs start together: the second waits for the first to finish, and the
    next runs of other families go first; the order is otherwise the queue's. A finished run is
    written after the runs it lets start are submitted (no worker waits for the store's writes)."""
    import threading
    from concurrent.futures import Future

    study = build_study("s", ["robin-1d", "composite-2d"], ["sph-fdm"], [21, 41], [9, 17])
    cases = read_cases(study)
    robin = [s for s in study.runs if s.case == "robin-1d"]
    composite = [s for s in study.runs if s.case == "composite-2d"]
    events, lock = [], threading.Lock()

    class Pool:
        def submit(self, fn, spec, case):
            future = Future()
            with lock:
                events.append(("start", spec))

            def finish():
                with lock:
                    events.append(("finish", spec))
                future.set_result(None)
            threading.Timer(0.05, finish).start()
            return future

    def write(outputs, *args):
        with lock:
            events.extend(("write", spec) for spec, _ in outputs)

    monkeypatch.setattr(sweep, "_write_outputs", write)
    assert sweep._drain_pool(Pool(), robin + composite, {}, None, None, 2, cases) == ([], [])
    assert sweep.first_alone(robin[0], cases) == sweep.first_alone(robin[1], cases)
    assert ("reference", "composite-2d") in sweep.first_alone(composite[0], cases)
    starts = [spec for kind, spec in events if kind == "start"]
    assert starts[:2] == [robin[0], composite[0]]  # robin n = 41 waits while robin n = 21 compiles
    for first, second in (robin, composite):
        assert events.index(("start", second)) > events.index(("finish", first))
    assert sorted(starts, key=(robin + composite).index) == robin + composite
    assert events.index(("finish", robin[0])) < events.index(("start", robin[1])) < events.index(("write", robin[0]))
    written = [spec for kind, spec in events if kind == "write"]
    assert sorted(written, key=(robin + composite).index) == robin + composite


def test_a_run_has_one_blas_thread_and_the_thread_pools_are_found_once(monkeypatch):
    """Finding the thread pools reads /proc/self/maps (2-4 ms): a process finds them again only
    after an import, and every run still has one BLAS thread, restored after it."""
    from threadpoolctl import threadpool_info

    def threads():
        return [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]

    inside = []
    monkeypatch.setattr(sweep, "_run_one", lambda spec, case: inside.append(threads()))
    before = threads()
    sweep.run_one(None, None)
    found = sweep._thread_pools.cache_info().misses
    sweep.run_one(None, None)
    assert sweep._thread_pools.cache_info().misses == found
    assert inside == [[1] * len(before)] * 2 and threads() == before
