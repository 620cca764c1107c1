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

from sphfdm.studies.cli import main
from sphfdm.studies.manifest import read_manifest
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import StudyError, build_study, load_study_file, quick_suite
from sphfdm.studies.sweep import run_study, study_records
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
