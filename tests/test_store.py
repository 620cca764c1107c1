"""Results store: round trip, keys, corruption, concurrency, provenance (studies/store.py)."""
import json
import math
import multiprocessing
import os
from pathlib import Path

import numpy as np
import pytest

from sphfdm.studies.store import ResultStore

CASE_TEXT = "name=demo;extent=[1.0];k=1.0;rho_c=1.0;t=[0.0,0.1];T0=sin(pi*x)"


def record(n=21, method="sph-fdm", options=None, **changes):
    dx = 1.0 / (n - 1)
    rec = {"case": "demo", "case_text": CASE_TEXT, "method": method, "n": n,
           "options": {"kappa": 1.2, "normalize": True} if options is None else options,
           "dx": dx, "dt": 0.1 * dx ** 2, "steps": 100, "dofs": n, "wall_s": 0.01,
           "linf": 3 * dx ** 2, "l2": 2 * dx ** 2, "l2_rel": 1e-3, "band_linf": None,
           "status": "ok"}
    rec.update(changes)
    return rec


@pytest.fixture
def store(tmp_path):
    return ResultStore(tmp_path / "results")


def test_round_trip_preserves_everything(store):
    opts = {"kappa": 1.2, "normalize": False, "scheme": "cn", "nested": {"a": [1, 2.5]}}
    rec = record(options=opts, front_error=np.float64(1.5e-4), energy_error=float("nan"),
                 band_linf=float("inf"), l2_rel=None, steps=np.int64(7))
    key = store.put(rec)
    assert key == store.key_for(CASE_TEXT, "sph-fdm", opts, 21)
    got = store.get(key)
    assert got["options"] == opts
    assert got["steps"] == 7 and isinstance(got["steps"], int)
    assert got["front_error"] == 1.5e-4
    assert math.isnan(got["energy_error"]) and got["band_linf"] == math.inf
    assert got["l2_rel"] is None
    assert got["status"] == "non-finite" and "band_linf" in got["reason"]
    # the file is strict JSON (no NaN/Infinity tokens)
    text = (store.records_dir / f"{key}.json").read_text()
    json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard token {c}"))
    assert [r["key"] for r in store.records()] == [key]


def test_empty_store(store):
    assert store.records() == [] and store.scan() == []


def test_key_stable_and_sensitive(store):
    base = store.key_for(CASE_TEXT, "sph-fdm", {"kappa": 1.2, "normalize": True}, 21)
    assert base == store.key_for(CASE_TEXT, "sph-fdm", {"normalize": True, "kappa": 1.2}, 21)
    assert base == ResultStore(store.path).key_for(CASE_TEXT, "sph-fdm",
                                                   {"kappa": 1.2, "normalize": True}, np.int64(21))
    assert len(base) >= 16 and int(base, 16) >= 0
    variants = [(CASE_TEXT + ";q=1", "sph-fdm", {"kappa": 1.2, "normalize": True}, 21),
                (CASE_TEXT, "sph", {"kappa": 1.2, "normalize": True}, 21),
                (CASE_TEXT, "sph-fdm", {"kappa": 1.3, "normalize": True}, 21),
                (CASE_TEXT, "sph-fdm", {"kappa": 1.2, "normalize": False}, 21),
                (CASE_TEXT, "sph-fdm", {"kappa": 1.2}, 21),
                (CASE_TEXT, "sph-fdm", {"kappa": 1.2, "normalize": True}, 41)]
    keys = {store.key_for(*v) for v in variants}
    assert base not in keys and len(keys) == len(variants)


def test_key_includes_package_version(store):
    other = ResultStore(store.path)
    other.version = "0.0.0-other"
    assert other.key_for(CASE_TEXT, "sph", {}, 21) != store.key_for(CASE_TEXT, "sph", {}, 21)


def test_put_validates(store):
    with pytest.raises(ValueError, match="case_text"):
        store.put({k: v for k, v in record().items() if k != "case_text"})
    with pytest.raises(ValueError, match="linf"):
        store.put({k: v for k, v in record().items() if k != "linf"})
    with pytest.raises(ValueError, match="status"):
        store.put(record(status="fine"))
    with pytest.raises(ValueError, match="does not match"):
        store.put(record(key="0" * 24))
    assert store.records() == []


def test_corrupt_records_are_reported_and_not_counted(store, capsys):
    keys = [store.put(record(n)) for n in (21, 41, 81, 161)]
    paths = [store.records_dir / f"{k}.json" for k in keys]
    text = paths[0].read_text()
    paths[0].write_text(text[: len(text) // 2])                      # truncated
    paths[1].write_bytes(b"\x00\xffgarbage{")                          # garbage
    rec = json.loads(paths[2].read_text())
    rec["method"] = "sph"                                              # identifiers changed
    paths[2].write_text(json.dumps(rec))
    rec = json.loads(paths[3].read_text())
    del rec["timestamp_utc"]                                           # partial record
    paths[3].write_text(json.dumps(rec))
    good = store.put(record(321))
    (store.records_dir / ("f" * 24 + ".json")).write_text(json.dumps(store.get(good)))  # wrong file

    assert all(store.get(k) is None for k in keys) and store.get(good) is not None
    kinds = sorted(p.kind for p in store.scan())
    assert kinds == ["bad-json", "bad-json", "key-mismatch", "key-mismatch", "missing-keys"]
    assert [r["key"] for r in store.records()] == [good]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sphfdm: warning: 5 file(s)")
    store.put(record(21))  # recomputing repairs it
    assert store.get(keys[0]) is not None


def test_stale_temp_files_are_reported(store):
    tmp = store.records_dir / ".abc.json.123.tmp"
    tmp.write_text("{")
    assert store.scan() == []  # could be a write in progress
    os.utime(tmp, (0, 0))
    assert [p.kind for p in store.scan()] == ["stale-temp"]


def _writer(path, worker, rounds):
    store = ResultStore(path)
    for r in range(rounds):
        for n in range(3, 23):  # the same 20 keys in both processes
            store.put(record(n, wall_s=float(worker * 1000 + r)))


def test_concurrent_writers_do_not_corrupt(store):
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(str(store.path), w, 5)) for w in (1, 2)]
    for p in procs:
        p.start()
    seen = []  # a reader during the writes must never see a partial record
    while any(p.is_alive() for p in procs):
        seen += store.scan()
    for p in procs:
        p.join(60)
    assert seen == []
    assert [p.exitcode for p in procs] == [0, 0]
    assert store.scan() == []
    recs = store.records()
    written = {float(w * 1000 + r) for w in (1, 2) for r in range(5)}
    assert len(recs) == 20 and all(r["wall_s"] in written for r in recs)
    assert all(store.get(store.key_for(CASE_TEXT, "sph-fdm", {"kappa": 1.2, "normalize": True}, n)) is not None
               for n in range(3, 23))
    assert not list(store.records_dir.glob(".*.tmp"))


def test_provenance_fields(store):
    got = store.get(store.put(record()))
    for k in ("sphfdm_version", "git_commit", "git_dirty", "numpy_version", "numba_version",
              "scikit_fem_version", "fipy_version", "python_version", "machine_node",
              "machine_arch", "machine_processor", "timestamp_utc"):
        assert k in got
    assert got["sphfdm_version"] == store.version and got["numpy_version"] == np.__version__
    assert got["timestamp_utc"].endswith("+00:00")
    assert got["git_commit"] is None or len(got["git_commit"]) == 40


def test_field_round_trip(store):
    key = store.put(record())
    nodes = np.linspace(0, 1, 21)[:, None]
    vals = np.sin(np.pi * nodes[:, 0])
    store.save_field(key, nodes, vals, exact=vals + 1e-3, extra={"band": vals > 0.5})
    got = store.load_field(key)
    np.testing.assert_array_equal(got["nodes"], nodes)
    np.testing.assert_array_equal(got["values"], vals)
    np.testing.assert_array_equal(got["exact"], vals + 1e-3)
    np.testing.assert_array_equal(got["extra"]["band"], vals > 0.5)
    store.save_field(key, nodes, vals)
    assert store.load_field(key)["exact"] is None
    assert store.load_field("0" * 24) is None
    with pytest.raises(ValueError):
        store.save_field("../evil", nodes, vals)


def _cli(*argv) -> tuple[int, str]:
    """cli.main on argv: (exit code, stderr), with no traceback allowed."""
    import io
    from contextlib import redirect_stderr, redirect_stdout

    from sphfdm.studies import cli

    err = io.StringIO()
    with redirect_stderr(err), redirect_stdout(io.StringIO()):
        code = cli.main([str(a) for a in argv])
    assert "Traceback" not in err.getvalue(), err.getvalue()
    return code, err.getvalue()


ONE_RUN = 'name = "one"\ncases = ["dirichlet-1d"]\nmethods = ["sph-fdm"]\nlevels = [11]\n'


@pytest.mark.parametrize("where", ["/", "/proc", "home", "records-file", "fields-file", "a-file", "too-long", "empty"])
def test_a_store_location_that_holds_no_store_is_refused(where, tmp_path, monkeypatch):
    """`study --store /` wrote records/, fields/ and studies/ into /. A store must be an absent or
    empty directory, or hold a store (its marker, or records/ for stores older than the marker);
    a part of it that is a file, a name over the OS limit and an empty path are one line, exit 2,
    and nothing is written."""
    (tmp_path / "s.toml").write_text(ONE_RUN)
    home = tmp_path / "home"
    home.mkdir()
    (home / "notes.txt").write_text("mine")
    for part in ("records", "fields"):
        (tmp_path / f"{part}-file").mkdir()
        (tmp_path / f"{part}-file" / part).write_text("x")
    (tmp_path / "a-file").write_text("x")
    store = {"/": "/", "/proc": "/proc", "home": home, "too-long": tmp_path / ("x" * 300),
             "empty": ""}.get(where, tmp_path / where)
    listing = Path(store) if where not in ("empty", "too-long") else tmp_path
    before = sorted(os.listdir(listing)) if listing.is_dir() else None
    code, err = _cli("study", "--study-file", tmp_path / "s.toml", "--store", store)
    assert code == 2 and len(err.strip().splitlines()) == 1 and err.startswith("sphfdm: error:"), err
    assert (sorted(os.listdir(listing)) if listing.is_dir() else None) == before


def test_an_empty_store_variable_is_not_the_current_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SPHFDM_STORE", "")
    for argv in (["results"], ["study", "--study-file", "s.toml"]):
        code, err = _cli(*argv)
        assert code == 2 and "SPHFDM_STORE set but empty" in err, err
    assert list(tmp_path.iterdir()) == []


def test_a_new_store_gets_its_marker_and_old_stores_still_open(tmp_path):
    new = ResultStore(tmp_path / "new")
    assert (new.path / "sphfdm-store.json").is_file() and new.records_dir.is_dir()
    empty = tmp_path / "empty"
    empty.mkdir()
    ResultStore(empty)
    assert (empty / "sphfdm-store.json").is_file()
    old = tmp_path / "old"
    (old / "records").mkdir(parents=True)
    (old / "README").write_text("a store written before the marker")
    key = ResultStore(old).put(record())
    assert ResultStore(old).get(key) is not None and not (old / "sphfdm-store.json").exists()


def test_stray_files_are_named_and_ignored_not_recomputed(store, capsys):
    """Files in records/ that are no record file were taken for corrupt records ("the run will be
    recomputed") and printed as raw StoreProblem(...) objects."""
    store.put(record())
    (store.records_dir / "notes.txt").write_text("my notes")
    (store.records_dir / "backup.json").write_text("{}")
    problems = store.scan()
    assert sorted(p.kind for p in problems) == ["stray", "stray"]
    assert not any(p.recomputed for p in problems)
    for p in problems:
        assert "is not a record file" in str(p) and str(p).endswith(": ignored") and "StoreProblem" not in str(p)
    assert len(store.records()) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "recomputes" not in err[0] and "records/notes.txt is not a record file" in err[0]


def test_a_text_saved_as_a_field_is_not_a_field_file(store, capsys):
    key = store.put(record())
    store.fields_dir.mkdir(exist_ok=True)
    (store.fields_dir / f"{key}.npz").write_text("x,T\n0,1\n")
    assert store.load_field(key) is None
    err = capsys.readouterr().err
    assert "not a field file" in err and "pickle" not in err and len(err.strip().splitlines()) == 1


def test_the_defect_set_is_part_of_the_key_only_when_injected(store, monkeypatch):
    """A run made with SPHFDM_DEFECTS could be taken for a clean run (the same key): a clean rerun
    skipped it and the gate refused the store for good. The defects are now hashed into the key;
    a clean run's key is what it always was."""
    from sphfdm.studies.store import make_key

    clean = store.key_for(CASE_TEXT, "sph-fdm", {}, 21)
    assert clean == make_key(CASE_TEXT, "sph-fdm", {}, 21, store.version) == make_key(
        CASE_TEXT, "sph-fdm", {}, 21, store.version, defects=None)
    monkeypatch.setenv("SPHFDM_DEFECTS", "robin-sign,no-fdm-band")
    poisoned = store.key_for(CASE_TEXT, "sph-fdm", {}, 21)
    assert poisoned != clean
    key = store.put(record(options={}, defects="no-fdm-band, robin-sign"))
    assert key == poisoned and store.get(key) is not None
    monkeypatch.delenv("SPHFDM_DEFECTS")
    assert store.get(clean) is None  # a clean study does not find it, and runs its own
    rec = json.loads((store.records_dir / f"{poisoned}.json").read_text())
    rec["defects"] = None  # claiming to be clean does not make it so: its key says otherwise
    (store.records_dir / f"{poisoned}.json").write_text(json.dumps(rec))
    assert [p.kind for p in store.scan()] == ["key-mismatch"]
