"""Claim C6 (Eq. 5 less sensitive to disorder than Eq. 4) from stored runs, and C1-C5 untouched
by disordered runs."""
import json

import pytest

from helpers import QuietProgress
from sphfdm.studies import cli
from sphfdm.studies.claims import CLAIMS, VariantResult
from sphfdm.studies.manifest import write_manifest
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import build_study
from sphfdm.studies.sweep import run_study
from sphfdm.studies.tables import families


def claims(capsys, store) -> dict:
    assert cli.main(["claims", "--store", str(store), "--json"]) == 0
    return {c["claim"]: c for c in json.loads(capsys.readouterr().out)}


@pytest.fixture(scope="module")
def store_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("c6") / "store"
    grid = {"jitter": [0.2], "laplacian": ["eq5", "eq4"], "seed": [0, 1]}
    study = build_study("c6", ["robin-2d"], ["sph-fdm"], [], [17, 33], grid)
    lattice = build_study("c6", ["robin-2d"], ["sph-fdm"], [], [17, 33, 65], {})
    from sphfdm.studies.suites import Study
    both = Study("c6", study.runs + lattice.runs)
    store = ResultStore(path)
    write_manifest(store, both, run_study(both, store, progress=QuietProgress()))
    return path


def test_c6_is_decided_from_the_seed_ranges(store_dir, capsys):
    """robin-2d, jitter 0.2, n = 33: every eq5 seed's error is below every eq4 seed's (measured
    6.7e-3..7.5e-3 against 4.1e3..9.2e5: Eq. 4 blows up), so C6 holds; its evidence lists all four families."""
    c6 = claims(capsys, store_dir)["C6"]
    assert c6["verdict"] == "holds", c6["reason"]
    assert {(e["options"].get("laplacian", "eq5"), e["options"].get("seed", 0)) for e in c6["evidence"]} == {
        ("eq5", 0), ("eq5", 1), ("eq4", 0), ("eq4", 1)}


def test_disordered_runs_do_not_enter_c1_to_c5(store_dir, capsys):
    c3 = claims(capsys, store_dir)["C3"]
    assert all("jitter" not in e["options"] and "laplacian" not in e["options"] for e in c3["evidence"])
    assert {e["case"] for e in c3["evidence"] if e["used"]} == {"robin-2d"}


def test_c6_flips_when_eq4_is_better(store_dir, tmp_path, capsys):
    copy = ResultStore(tmp_path / "copy")
    for r in ResultStore(store_dir).records():
        eq4 = r["options"].get("laplacian") == "eq4"
        copy.put(dict(r, linf=r["linf"] * (1e-9 if eq4 else 1.0)))  # eq4 (blown up, ~1e3-1e6) below eq5
    assert claims(capsys, tmp_path / "copy")["C6"]["verdict"] == "fails"


def test_more_robust_judges_the_jittered_families(store_dir):
    """The rule object alone, on the stored families: one verdict over the seeds, one piece of
    evidence per jittered family (the lattice families are not compared)."""
    c6 = next(c for c in CLAIMS if c.id == "C6")
    fams = families(ResultStore(store_dir).records())
    variant = c6.rule.judge(fams)
    assert isinstance(variant, VariantResult) and variant.deciding and variant.verdict == "holds"
    assert len(variant.evidence) == 4 and {e.verdict for e in variant.evidence} == {"holds"}
    assert all(e.family.options.get("jitter") == 0.2 for e in variant.evidence)
