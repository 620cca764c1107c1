"""sphfdm claims: the claims table from the store alone, as text or JSON; a stored change flips it."""
import json

import pytest

from helpers import QuietProgress
from sphfdm.studies import cli
from sphfdm.studies.claims import CLAIMS
from sphfdm.studies.manifest import write_manifest
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import build_study
from sphfdm.studies.sweep import run_study


@pytest.fixture(scope="module")
def store_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("claims") / "store"
    study = build_study("c2", ["dirichlet-1d"], ["sph-fdm"], [21, 41, 81, 161], [])
    store = ResultStore(path)
    write_manifest(store, study, run_study(study, store, progress=QuietProgress()))
    return path


def claims_json(capsys, store) -> dict:
    assert cli.main(["claims", "--store", str(store), "--json"]) == 0
    return {c["claim"]: c for c in json.loads(capsys.readouterr().out)}


def test_claims_json_keys_and_verdict(store_dir, capsys):
    """C2 holds on dirichlet-1d (measured L∞ order 2.07, CI [1.93, 2.20] over n = 21..161)."""
    claims = claims_json(capsys, store_dir)
    assert set(claims) == {c.id for c in CLAIMS}
    c2 = claims["C2"]
    assert c2["verdict"] == "holds" and c2["rule"]
    (ev,) = [e for e in c2["evidence"] if e["used"]]
    assert {"case", "method", "options", "levels", "fitted_order", "ci_low", "ci_high", "used"} <= set(ev)
    assert ev["case"] == "dirichlet-1d" and ev["levels"] == [21, 41, 81, 161] and ev["ci_low"] >= 1.8
    assert claims["C4"]["verdict"] == "inconclusive" and not claims["C4"]["evidence"]  # nothing run


def test_a_stored_change_flips_the_claim(store_dir, tmp_path, capsys):
    """Multiplying the finest-level errors by 50 (order ~ 2 - log2(50) < 0 on the last pair) makes C2 fail."""
    copy = ResultStore(tmp_path / "copy")
    records = ResultStore(store_dir).records()
    finest = max(r["n"] for r in records)
    for r in records:
        copy.put(dict(r, linf=r["linf"] * 50, band_linf=r["band_linf"] * 50) if r["n"] == finest else r)
    assert claims_json(capsys, tmp_path / "copy")["C2"]["verdict"] == "fails"


def test_missing_store_is_exit_2(tmp_path, capsys):
    assert cli.main(["claims", "--store", str(tmp_path / "none")]) == 2
    assert capsys.readouterr().err.startswith("sphfdm: error:")


def test_an_inconclusive_claim_says_what_would_settle_it(tmp_path, capsys):
    """Two levels give no CI: C2 is inconclusive, and its reason names the next level (n = 81 after
    21, 41) with a cost estimate in core-minutes, and (a spatial claim on an explicit family) that
    a Crank-Nicolson family would decide instead."""
    study = build_study("c2-short", ["dirichlet-1d"], ["sph-fdm"], [21, 41], [])
    store = ResultStore(tmp_path / "store")
    write_manifest(store, study, run_study(study, store, progress=QuietProgress()))
    c2 = claims_json(capsys, tmp_path / "store")["C2"]
    assert c2["verdict"] == "inconclusive"
    assert "to settle: add sph-fdm on dirichlet-1d at n = 81 (estimated" in c2["reason"]
    assert "core-minutes" in c2["reason"] and "(scheme = cn) decides" in c2["reason"]
