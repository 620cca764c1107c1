"""A stored record is trusted only after it is validated whole (studies/record_schema.py): each
edit of issue 27's list makes the record corrupt (reported once, recomputed by the next study),
or, where the edited value is valid, its readers cope; never a traceback in ``results``,
``claims``, ``report``, ``gate`` or ``study``."""
from __future__ import annotations

import io
import json
import shutil
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
from helpers import QuietProgress
from sphfdm.studies import cli
from sphfdm.studies.manifest import read_manifest, write_manifest
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import StudyError, build_study
from sphfdm.studies.sweep import run_study
from sphfdm.studies.tables import families, format_study

STUDY = build_study("valid", ["dirichlet-1d"], ["sph-fdm"], [11, 21, 41], [])
TARGET = {"x": 0.5, "t": 0.1, "T_target": 0.37, "tol": 0.01, "rel_tol": None, "source": "test", "T": 0.372,
          "error": 0.002, "within": True}


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> Path:
    """A real store of three levels of dirichlet-1d (solved once for the module) and its manifest."""
    store = ResultStore(tmp_path_factory.mktemp("clean") / "store")
    keys = run_study(STUDY, store, progress=QuietProgress())
    write_manifest(store, STUDY, keys)
    return store.path


def _copy(clean: Path, tmp_path: Path) -> ResultStore:
    shutil.copytree(clean, tmp_path / "store")
    return ResultStore(tmp_path / "store")


def _edit(store: ResultStore, n: int, change) -> Path:
    """Apply ``change`` to the stored JSON of level ``n`` (as a user's editor would)."""
    path = next(p for p in store.records_dir.glob("*.json") if json.loads(p.read_text())["n"] == n)
    data = json.loads(path.read_text())
    text = change(data)
    path.write_text(text if isinstance(text, str) else json.dumps(data))
    return path


def _main(*argv) -> tuple[int, str]:
    err = io.StringIO()
    with redirect_stderr(err), redirect_stdout(io.StringIO()):
        code = cli.main([str(a) for a in argv])
    assert "Traceback" not in err.getvalue(), err.getvalue()
    return code, err.getvalue()


EDITS = {
    "resolved_options is a string": lambda r: r.update(resolved_options="garbage"),
    "targets are numbers": lambda r: r.update(targets=[1, 2]),
    "a target without tolerance": lambda r: r.update(targets=[{**TARGET, "tol": None}]),
    "reference_error_estimate is a string": lambda r: r.update(reference_error_estimate="y"),
    "case_tags.dim 2 on a 1D case": lambda r: r["case_tags"].update(dim=2),
    "dx of another level": lambda r: r.update(dx=0.05),
    "a negative norm": lambda r: r.update(linf=-1.0),
    "linf_at with two coordinates": lambda r: r.update(linf_at=[0.5, 0.5]),
    "nested 50 deep": lambda r: r.update(options={"kappa": json.loads("[" * 50 + "]" * 50)}),
    "nested 100 000 deep": lambda r: "[" * 100_000 + "]" * 100_000,
}


@pytest.mark.parametrize("edit", sorted(EDITS))
def test_an_edited_record_is_corrupt_reported_once_and_recomputed(edit, clean, tmp_path):
    store = _copy(clean, tmp_path)
    path = _edit(store, 41, EDITS[edit])
    problems = store.scan()
    assert [Path(p.path).name for p in problems] == [path.name] and problems[0].recomputed, problems
    assert "ignored; the next study that has its run recomputes it" in str(problems[0])
    for argv in (["results"], ["results", "--format", "json"], ["claims"], ["gate"]):
        code, err = _main(*argv, "--store", store.path)
        assert code in (0, 1, 2) and err.count(path.name) == 1, (argv, err)
    study = tmp_path / "s.toml"
    study.write_text('name = "valid"\ncases = ["dirichlet-1d"]\nmethods = ["sph-fdm"]\nlevels = [11, 21, 41]\n')
    code, err = _main("study", "--study-file", study, "--store", store.path, "--workers", "1")
    assert code == 0 and store.scan() == [] and len(store.records()) == 3, err


def test_the_report_reads_a_store_of_every_corrupt_kind(clean, tmp_path):
    """One store with three corrupt levels: the report is built from what remains."""
    store = _copy(clean, tmp_path)
    for n, edit in ((11, "targets are numbers"), (21, "case_tags.dim 2 on a 1D case"), (41, "nested 50 deep")):
        _edit(store, n, EDITS[edit])
    code, err = _main("report", "--store", store.path, "--out", tmp_path / "r", "--format", "html", "--study", "all")
    assert code == 2 and "no valid records" in err  # every record is corrupt: one line, exit 2
    shutil.rmtree(store.path)
    store = _copy(clean, tmp_path)
    _edit(store, 41, EDITS["a target without tolerance"])
    code, err = _main("report", "--store", store.path, "--out", tmp_path / "r", "--format", "html", "--study", "all")
    assert code == 0 and len(err.strip().splitlines()) == 1 and "exactly one tolerance" in err, err


def test_a_huge_valid_error_is_reported_not_overflowed(clean, tmp_path):
    """linf = 1e308 K is a valid (diverged) value: the one-power fit's constant overflows to inf,
    and the two-term fit started from ln(inf) (an error from scipy); it starts from ln C now."""
    store = _copy(clean, tmp_path)
    _edit(store, 21, lambda r: r.update(linf=1e308, band_linf=1e308))
    assert store.scan() == []
    assert "dirichlet-1d" in format_study(store.records())
    for argv in (["claims"], ["gate"], ["report", "--out", tmp_path / "r", "--format", "html"]):
        code, err = _main(*argv, "--store", store.path)
        assert code in (0, 1), (argv, err)


def test_a_family_holds_each_level_once(clean, tmp_path):
    """Two valid records of one level (two case definitions that share a name have two keys) were
    two levels with the same dx, and the family fit raised 'repeated dx': the family keeps the
    latest."""
    store = _copy(clean, tmp_path)
    rec = next(r for r in store.records() if r["n"] == 21)
    store.put({**{k: v for k, v in rec.items() if k not in ("key", "timestamp_utc")},
               "case_text": rec["case_text"] + ";variant=1", "linf": 1.0})
    fams = families(store.records())
    assert len(store.records()) == 4 and [list(f.n) for f in fams] == [[11, 21, 41]]
    assert fams[0].linf[1] == 1.0  # the latest of the two records of n = 21


@pytest.mark.parametrize("change, field", [(lambda m: m["runs"][0].update(key=["a"]), "runs.0.key"),
                                           (lambda m: m.update(notes=5), "notes"),
                                           (lambda m: m.update(runs={"a": 1}), "runs")])
def test_a_manifest_is_read_whole_or_refused_in_one_line(change, field, clean, tmp_path):
    store = _copy(clean, tmp_path)
    path = store.path / "studies" / "valid.json"
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))
    with pytest.raises(StudyError, match=field.replace(".", r"\.")):
        read_manifest(store, "valid")
    for argv in (["claims", "--study", "valid"], ["report", "--study", "valid", "--out", tmp_path / "r"]):
        code, err = _main(*argv, "--store", store.path)
        assert code == 2 and len(err.strip().splitlines()) == 1 and "valid.json" in err, err
