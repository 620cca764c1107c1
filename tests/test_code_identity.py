"""Code identity in the store key: a study on an old store recomputes exactly the runs whose code
changed, and nothing when only the report changed; a store written before keys held code stays
readable, its records "code unknown" and recomputed when a study needs them.

The edits are made in a temporary copy of the package, imported from there (a folder of links laid
out as pyproject's ``package-dir`` says, on ``PYTHONPATH``), so the installed package is untouched.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import QuietProgress, copy_sources
from sphfdm.studies.code_identity import family_code, groups_for, run_code
from sphfdm.studies.manifest import write_manifest
from sphfdm.studies.report import build_report
from sphfdm.studies.history_check import _layout
from sphfdm.studies.store import ResultStore, make_key
from sphfdm.studies.suites import RunSpec, Study
from sphfdm.studies.sweep import run_study

STUDY = """name = "ident"
cases = ["dirichlet-1d"]
methods = ["sph-fdm", "fem-p1"]
levels = [11, 21]
"""


def _study(lay: Path, study: Path, store: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(lay)}
    code = "import sys; from sphfdm.studies.cli import main; sys.exit(main(sys.argv[1:]))"
    subprocess.run([sys.executable, "-c", code, "study", "--study-file", str(study), "--store", str(store),
                    "--workers", "1"], env=env, check=True, capture_output=True, cwd=lay)


def _keys(store: Path) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for path in (store / "records").glob("*.json"):
        rec = json.loads(path.read_text())
        out.setdefault(rec["method"], set()).add(rec["key"])
    return out


@pytest.fixture
def copy(tmp_path):
    tree = tmp_path / "tree"
    tree.mkdir()
    copy_sources(tree)
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    return tree, _layout(tree, tmp_path / "lay"), study, tmp_path / "store"


def test_a_solver_edit_recomputes_the_particle_runs_only_and_a_report_edit_nothing(copy):
    tree, lay, study, store = copy
    _study(lay, study, store)
    first = _keys(store)
    assert {m: len(k) for m, k in first.items()} == {"sph-fdm": 2, "fem-p1": 2}
    with open(tree / "solver" / "sph.py", "a") as fh:
        fh.write("# an edit\n")
    _study(lay, study, store)
    second = _keys(store)
    assert second["fem-p1"] == first["fem-p1"]           # not recomputed
    assert len(second["sph-fdm"] - first["sph-fdm"]) == 2  # both levels recomputed, old records kept
    assert first["sph-fdm"] < second["sph-fdm"]
    with open(tree / "studies" / "report" / "template.py", "a") as fh:
        fh.write("# an edit\n")
    with open(tree / "studies" / "cli.py", "a") as fh:
        fh.write("# an edit\n")
    _study(lay, study, store)
    assert _keys(store) == second


def test_the_dependency_rule_by_method_kind():
    assert groups_for("sph-fdm", True) == ("cases", "core", "run", "solver")
    assert groups_for("sph-fdm", False) == ("cases", "core", "references", "run", "solver")
    assert groups_for("fem-p1", True) == groups_for("fem-p1", False) == ("cases", "core", "references", "run")
    assert groups_for("exact", True) == ("cases", "core", "references", "run")
    assert groups_for("no-such-plugin", True) == ("all",)
    assert run_code("sph-fdm", True).digest != run_code("fem-p1", True).digest


def test_an_old_store_is_read_and_its_runs_recomputed(tmp_path):
    store = ResultStore(tmp_path / "store")
    spec = RunSpec("dirichlet-1d", "exact", (), 11)
    run_study(Study("s", (spec,)), store, progress=QuietProgress())
    new = store.records()[0]
    legacy = {k: v for k, v in new.items() if k not in ("code_deps", "code_groups", "code_id", "key")}
    legacy["key"] = make_key(legacy["case_text"], "exact", {}, 11, store.version)
    (store.records_dir / f"{new['key']}.json").unlink()
    assert store.put(legacy) == legacy["key"]
    assert [r["key"] for r in store.records()] == [legacy["key"]]  # readable, code unknown
    assert family_code(store.records())["code_deps"] == "unknown"
    keys = run_study(Study("s", (spec,)), store, progress=QuietProgress())
    assert keys[spec] == new["key"]
    assert {r["key"] for r in store.records()} == {legacy["key"], new["key"]}  # nothing deleted
    rec = store.get(new["key"])
    assert rec["code_deps"] == run_code("exact", True).digest and rec["code_groups"]
    assert family_code([rec])["text"].startswith(f"code {rec['code_id']} (deps {rec['code_deps']})")


def test_results_show_the_code_identity_and_commit_of_every_family(tmp_path, capsys):
    from sphfdm.studies.cli import main

    store = ResultStore(tmp_path / "store")
    run_study(Study("s", (RunSpec("dirichlet-1d", "exact", (), 11),)), store, progress=QuietProgress())
    rec = store.records()[0]
    capsys.readouterr()
    assert main(["results", "--store", str(store.path)]) == 0
    out = capsys.readouterr().out
    assert "dirichlet-1d/exact" in out and f"code {rec['code_id']} (deps {rec['code_deps']})" in out
    assert main(["results", "--store", str(store.path), "--format", "json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["code_deps"] == rec["code_deps"] and "git_commit" in row and "git_dirty" in row
    write_manifest(store, Study("s", (RunSpec("dirichlet-1d", "exact", (), 11),)),
                   {RunSpec("dirichlet-1d", "exact", (), 11): rec["key"]})
    html = build_report(store.path, tmp_path / "report", ["html"], "s")[0]
    assert f"code {rec['code_id']} (deps {rec['code_deps']}), commit " in html.read_text("utf-8")
