"""The regression gate: passes on a clean store, fails on moved numbers, catches injected defects."""
import json
import xml.etree.ElementTree as ET

import pytest

from sphfdm.core import defects
from sphfdm.studies.cli import main
from sphfdm.studies.gate import DEFAULT_GATES, check_gates, load_baseline, load_gates, make_baseline
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import Study, quick_suite
from sphfdm.studies.sweep import run_study


def gated_study():
    """The runs of the quick suite that the committed gates check."""
    gates = {g.identity() for g in load_gates()}
    runs = tuple(r for r in quick_suite().runs if (r.case, r.method, json.dumps(r.options_dict, sort_keys=True)) in gates)
    return Study("gated", runs)


class Quiet:
    def update(self, label, status):
        pass


@pytest.fixture(scope="module")
def clean_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("gate") / "store"
    run_study(gated_study(), ResultStore(path), progress=Quiet())
    return path


@pytest.fixture
def baseline_file(clean_store, tmp_path):
    path = tmp_path / "baseline.json"
    assert main(["gate", "--store", str(clean_store), "--baseline", str(path), "--update-baseline"]) == 0
    return path


def test_every_gate_has_its_family_in_the_quick_suite():
    quick = {(r.case, r.method, json.dumps(r.options_dict, sort_keys=True)) for r in quick_suite().runs}
    assert all(g.identity() in quick for g in load_gates(DEFAULT_GATES))


def test_committed_baseline_covers_every_gate():
    baseline = load_baseline(DEFAULT_GATES.parent / "gate_baseline.json")
    assert baseline is not None, "commit studies/gate_baseline.json (sphfdm gate --update-baseline)"
    ids = {(e["case"], e["method"], json.dumps(e["options"], sort_keys=True)) for e in baseline["entries"]}
    assert {g.identity() for g in load_gates() if "max_error_ratio" in g.bounds} <= ids
    assert "provenance" in baseline


def test_clean_store_passes_with_json_and_junit(clean_store, baseline_file, tmp_path, capsys):
    out_json, out_xml = tmp_path / "gate.json", tmp_path / "gate.xml"
    code = main(["gate", "--store", str(clean_store), "--baseline", str(baseline_file),
                 "--json", str(out_json), "--junit", str(out_xml)])
    text = capsys.readouterr().out
    assert code == 0, text
    data = json.loads(out_json.read_text())
    assert data["passed"] and len(data["checks"]) > 10
    suite = ET.parse(out_xml).getroot()
    assert suite.get("failures") == "0" and int(suite.get("tests")) == len(data["checks"])


def test_a_doubled_error_constant_and_a_missing_run_fail_with_what_moved(clean_store, baseline_file, tmp_path,
                                                                        capsys):
    """Doubling the error constant of one family (same order) trips only its error-ratio check."""
    store = ResultStore(clean_store)
    family = [r for r in store.records() if r["case"] == "robin-1d" and r["method"] == "sph-fdm" and r["options"] == {}]
    copy_dir = tmp_path / "copy"
    copy = ResultStore(copy_dir)
    for r in store.records():
        copy.put(dict(r, linf=r["linf"] * 2.0) if r in family else r)
    checks = check_gates(load_gates(), copy_dir, load_baseline(baseline_file))
    failed = [c for c in checks if not c.passed]
    assert [(c.gate, c.check) for c in failed] == [("robin-1d/sph-fdm", "error ratio")]
    assert failed[0].measured == pytest.approx(2.0) and checks[0] is failed[0]  # failures first
    finest = max(family, key=lambda r: r["n"])
    (copy_dir / "records" / f"{finest['key']}.json").unlink()
    for r in copy.records():
        if r["case"] == "mixed-2d":
            (copy_dir / "records" / f"{r['key']}.json").unlink()
    code = main(["gate", "--store", str(copy_dir), "--baseline", str(baseline_file)])
    out = capsys.readouterr().out
    assert code == 1 and "missing run family" in out


def test_bad_usage_exits_2(tmp_path, baseline_file):
    assert main(["gate", "--store", str(tmp_path / "nowhere"), "--baseline", str(baseline_file)]) == 2
    bad = tmp_path / "gates.toml"
    bad.write_text("[[gate]]\ncase = 'robin-1d'\n")
    assert main(["gate", "--store", str(tmp_path), "--gates", str(bad)]) == 2


def test_self_test_catches_every_injected_defect(baseline_file, capsys):
    assert main(["gate", "--self-test", "--baseline", str(baseline_file)]) == 0
    out = capsys.readouterr().out
    for defect in defects.KNOWN:
        assert f"{defect}" in out
    assert "catches every injected defect" in out


def test_baseline_records_provenance(clean_store):
    baseline = make_baseline(load_gates(), clean_store)
    assert baseline["provenance"]["numpy_version"] and len(baseline["entries"]) == len(load_gates())


def test_markdown_summary_lists_failures_first(clean_store, baseline_file, tmp_path, capsys):
    """--format markdown: a verdict line, the failed checks in their own table before the passed ones."""
    assert main(["gate", "--store", str(clean_store), "--baseline", str(baseline_file), "--format", "markdown"]) == 0
    clean = capsys.readouterr().out
    assert "all checks hold" in clean and "### Failed" not in clean and "| robin-1d/sph-fdm |" in clean
    copy_dir = tmp_path / "copy"
    copy = ResultStore(copy_dir)
    for r in ResultStore(clean_store).records():
        moved = r["case"] == "robin-1d" and r["method"] == "sph-fdm" and r["options"] == {}
        copy.put(dict(r, linf=r["linf"] * 2.0) if moved else r)
    assert main(["gate", "--store", str(copy_dir), "--baseline", str(baseline_file), "--format", "markdown"]) == 1
    text = capsys.readouterr().out
    assert "1 of" in text and "checks failed" in text
    failed, passed = text.index("### Failed"), text.index("Passed checks")
    assert failed < text.index("| robin-1d/sph-fdm | error ratio") < passed


@pytest.fixture(scope="module")
def exact_store(tmp_path_factory):
    """dirichlet-1d with `exact` (no error: linf 0.0) and sph-fdm at n = 11, 21, 41."""
    from sphfdm.studies.suites import RunSpec

    path = tmp_path_factory.mktemp("exact") / "store"
    runs = tuple(RunSpec("dirichlet-1d", m, (), n) for m in ("exact", "sph-fdm") for n in (11, 21, 41))
    run_study(Study("exact", runs), ResultStore(path), progress=Quiet())
    return path


def test_the_gate_accepts_every_baseline_it_writes(exact_store, tmp_path, capsys):
    """A gate on `method = "exact"` stored linf 0.0, which load_baseline refuses (it divides the
    error ratio): every later gate exited 2. Now that family gets no entry, and the gate reads
    the baseline it wrote (exit 1 here only because exact has no order to fit)."""
    gates = tmp_path / "gates.toml"
    gates.write_text('[[gate]]\ncase = "dirichlet-1d"\nmethod = "exact"\nmax_order = 5\n'
                     '[[gate]]\ncase = "dirichlet-1d"\nmethod = "sph-fdm"\nmin_order = 1.5\nmax_error_ratio = 1.1\n')
    baseline = tmp_path / "baseline.json"
    args = ["gate", "--store", str(exact_store), "--gates", str(gates), "--baseline", str(baseline)]
    assert main([*args, "--update-baseline"]) == 0
    assert [e["method"] for e in load_baseline(baseline)["entries"]] == ["sph-fdm"]
    assert main(args) == 1
    assert "error ratio" in capsys.readouterr().out


def test_a_ratio_gate_on_a_family_without_error_is_refused_and_nothing_written(exact_store, tmp_path, capsys):
    gates = tmp_path / "gates.toml"
    gates.write_text('[[gate]]\ncase = "dirichlet-1d"\nmethod = "exact"\nmax_error_ratio = 1.1\n')
    baseline = tmp_path / "baseline.json"
    code = main(["gate", "--store", str(exact_store), "--gates", str(gates), "--baseline", str(baseline),
                 "--update-baseline"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "remove max_error_ratio" in err[0] and not baseline.exists()
