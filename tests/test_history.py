"""The history of run families across commits: files, step detection, show, gate --history.

Synthetic histories are written line by line in the format of ``studies.history`` (``_line``): a
planted order drop must be flagged at its commit and not before; wall times with pure noise
(log-normal, 8 % standard deviation, seeded) must not be flagged, a doubling must.
"""
import json
from pathlib import Path

import numpy as np
import pytest

from helpers import QuietProgress
from sphfdm.studies import history
from sphfdm.studies.calibration import calibrate
from sphfdm.studies.cli import main
from sphfdm.studies.manifest import write_manifest
from sphfdm.studies.history_steps import detect
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import RunSpec, Study
from sphfdm.studies.sweep import run_study


def _line(i: int, order=2.0, half=0.05, linf=1e-4, wall=1.0, calibration=0.1, node="ci", case="robin-1d") -> dict:
    return {"sphfdm_history": history.FORMAT, "commit": f"{i:040x}", "label": f"{i:040x}", "dirty": False,
            "commit_time": f"2026-01-{i + 1:02d}T00:00:00+00:00", "timestamp_utc": f"2026-01-{i + 1:02d}T00:00:00+00:00",
            "case": case, "method": "sph-fdm", "options": {}, "dim": 1, "levels": [21, 41, 81],
            "order": order, "order_ci": [order - half, order + half], "order_half": half, "band_order": order,
            "finest_n": 81, "finest_linf": linf, "finest_band_linf": linf, "wall_s": wall,
            "calibration": {"kernel": "k", "seconds": calibration}, "wall_ratio": wall / calibration,
            "claims": {}, "machine": {"node": node}, "code_id": "0" * 16, "code_deps": "1" * 16}


def _write(folder: Path, lines: list[dict]) -> Path:
    for line in lines:
        history.write_entries(folder, line["label"], [line])
    return folder


def _steps(folder: Path):
    (entries,) = history.by_family(history.read_history(folder)).values()
    return entries, detect(entries)


def test_a_planted_order_drop_is_flagged_at_its_commit_and_not_before(tmp_path):
    rng = np.random.default_rng(1)
    lines = [_line(i, order=2.0 + 0.01 * rng.standard_normal(), linf=1e-4) for i in range(6)]
    lines += [_line(i, order=1.2, linf=1e-4) for i in range(6, 10)]
    entries, steps = _steps(_write(tmp_path / "H", lines))
    order = [s for s in steps if s.metric == "order"]
    assert [(s.index, s.worse) for s in order] == [(6, True)]
    assert order[0].name == lines[6]["label"]
    assert not [s for s in steps if s.metric != "order"]


def test_an_error_step_beyond_the_relative_tolerance_is_flagged(tmp_path):
    lines = [_line(i, linf=1e-4 * (1 + 1e-4 * i)) for i in range(4)] + [_line(4, linf=1.5e-4)]
    _, steps = _steps(_write(tmp_path / "H", lines))
    assert [(s.metric, s.index, s.worse) for s in steps] == [("error", 4, True)]


def test_pure_noise_in_wall_time_is_not_flagged_and_a_doubling_is(tmp_path):
    rng = np.random.default_rng(7)
    noise = np.exp(0.08 * rng.standard_normal(40))
    lines = [_line(i, wall=float(w), calibration=float(c))
             for i, (w, c) in enumerate(zip(noise * 3.0, 0.1 * np.exp(0.03 * rng.standard_normal(40))))]
    _, steps = _steps(_write(tmp_path / "H", lines))
    assert steps == []
    slow = lines[:20] + [_line(i, wall=6.0 * float(noise[i]), calibration=0.1) for i in range(20, 25)]
    _, steps = _steps(_write(tmp_path / "H2", slow))
    assert [(s.metric, s.index, s.worse) for s in steps] == [("time", 20, True)]


def test_a_faster_machine_moves_the_calibration_too_and_is_not_a_step(tmp_path):
    lines = [_line(i, wall=3.0, calibration=0.1) for i in range(5)] + [_line(5, wall=1.0, calibration=0.1 / 3)]
    _, steps = _steps(_write(tmp_path / "H", lines))
    assert steps == []


def test_recording_the_same_commit_twice_replaces_its_entry(tmp_path):
    folder = tmp_path / "H"
    history.write_entries(folder, "abc", [_line(0, order=2.0)])
    history.write_entries(folder, "abc", [_line(0, order=1.5)])
    (entry,) = history.read_history(folder)
    assert entry["order"] == 1.5
    assert sorted(p.name for p in folder.iterdir()) == ["abc.jsonl"]  # no temporary file left


def test_appending_is_atomic(tmp_path, monkeypatch):
    folder = tmp_path / "H"
    history.write_entries(folder, "abc", [_line(0, order=2.0)])

    def broken(path, write):  # the write fails half way: the old file stays whole
        from sphfdm.core import files

        def half(fh):
            fh.write(b'{"sphfdm_history": 1, "comm')
            raise OSError(28, "No space left on device")
        return files.atomic_write(path, half)

    monkeypatch.setattr(history, "atomic_write", broken)
    with pytest.raises(Exception, match="No space left"):
        history.write_entries(folder, "abc", [_line(0, order=1.0)])
    (entry,) = history.read_history(folder)
    assert entry["order"] == 2.0
    assert sorted(p.name for p in folder.iterdir()) == ["abc.jsonl"]


@pytest.mark.parametrize("name, text, message", [
    ("a.jsonl", "{not json\n", "line 1: not JSON"),
    ("a.jsonl", '{"some": "other tool"}\n', "not a sphfdm history line"),
    ("a.jsonl", "[1, 2]\n", "not a history line"),
    ("a.jsonl", json.dumps({**_line(0), "order": "two"}) + "\n", "order: must be float"),
    ("a.jsonl", json.dumps({k: v for k, v in _line(0).items() if k != "machine"}) + "\n", "machine: missing"),
    ("notes.txt", "hello\n", "not a history file"),
])
def test_a_corrupt_or_foreign_history_file_is_one_line_and_exit_2(tmp_path, capsys, name, text, message):
    folder = _write(tmp_path / "H", [_line(0)])
    (folder / name).write_text(text)
    assert main(["history", "show", "--history", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sphfdm: error: ") and message in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("argv, message", [
    (["history", "show", "--history", "MISSING"], "no such directory"),
    (["history", "show", "--history", "H", "--format", "xml"], "invalid choice"),
    (["history", "show", "--history", "H", "--rtol", "2"], "relative tolerance"),
    (["history", "show", "--history", "H", "--case", "nope"], "no entries for nope/"),
    (["history", "record", "--store", "S", "--history", "H", "--label", "../x"], "must be a plain name"),
    (["history", "bisect", "--good", "a", "--bad", "b", "--case", "c", "--method", "m"], "is not in a git repository"),
])
def test_bad_flags_are_one_line_and_exit_2(tmp_path, capsys, monkeypatch, argv, message):
    _write(tmp_path / "H", [_line(0)])
    store = ResultStore(tmp_path / "S")
    run_study(Study("s", (RunSpec("dirichlet-1d", "exact", (), 11),)), store, progress=QuietProgress())
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("sphfdm: error: ") and message in err and len(err.strip().splitlines()) == 1, err


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("hist") / "store"
    runs = tuple(RunSpec("robin-1d", "fem-p1", (), n) for n in (11, 21, 41))
    study = Study("small", runs)
    keys = run_study(study, ResultStore(path), progress=QuietProgress())
    write_manifest(ResultStore(path), study, keys, calibrate())  # as `sphfdm study` does: one calibration
    return path


def test_record_show_and_the_html_page(store, tmp_path, capsys):
    folder = tmp_path / "H"
    assert main(["history", "record", "--store", str(store), "--history", str(folder), "--label", "one"]) == 0
    assert main(["history", "record", "--store", str(store), "--history", str(folder), "--label", "two"]) == 0
    (entry, _) = history.read_history(folder)
    assert entry["case"] == "robin-1d" and entry["finest_n"] == 41 and entry["order"] == pytest.approx(2.0, abs=0.05)
    assert entry["code_deps"] != "unknown" and entry["wall_ratio"] > 0
    capsys.readouterr()
    for fmt in ("table", "csv", "json", "markdown"):
        assert main(["history", "show", "--history", str(folder), "--format", fmt]) == 0
    out = capsys.readouterr().out
    assert "robin-1d / fem-p1" in out and "No step at the last recorded commit" in out
    page = tmp_path / "trend.html"
    assert main(["history", "show", "--history", str(folder), "--format", "html", "--out", str(page)]) == 0
    text = page.read_text()
    assert text.count("<svg") == 1 and "<script" not in text and "http" not in text.split("<svg", 1)[0]


def test_gate_checks_against_the_last_entry(store, tmp_path, capsys):
    gates = tmp_path / "gates.toml"
    gates.write_text('[[gate]]\ncase = "robin-1d"\nmethod = "fem-p1"\nmin_order = 1.8\n')
    base = tmp_path / "base.json"
    assert main(["gate", "--store", str(store), "--gates", str(gates), "--baseline", str(base), "--update-baseline"]) == 0
    (rec,) = [r for r in ResultStore(store).records() if r["n"] == 41]
    good = {**_line(0, order=2.0, half=0.01, linf=rec["linf"], case="robin-1d"), "method": "fem-p1", "finest_n": 41,
            "machine": {"node": history.machine()["node"]}}
    folder = _write(tmp_path / "H", [good])
    capsys.readouterr()
    assert main(["gate", "--store", str(store), "--gates", str(gates), "--baseline", str(base),
                 "--history", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "hist order" in out and "hist error" in out
    worse = {**good, "commit": "f" * 40, "label": "f" * 40, "commit_time": "2026-02-01T00:00:00+00:00",
             "finest_linf": rec["linf"] / 2, "order": 3.0}
    _write(folder, [worse])
    assert main(["gate", "--store", str(store), "--gates", str(gates), "--baseline", str(base),
                 "--history", str(folder)]) == 1
    out = capsys.readouterr().out
    assert "FAIL   robin-1d/fem-p1" in out and "hist error" in out and "hist order" in out
