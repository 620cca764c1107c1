"""Run records (studies/records.py): one builder for `sphfdm run --json` and the store, with one
meaning per options key, and option values read through the methods' declared defaults."""
import json

from sphfdm.core.band import DEFAULT_KAPPA
from sphfdm.studies.cli import main
from sphfdm.studies.records import option_value
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import build_study
from sphfdm.studies.sweep import run_study
from helpers import QuietProgress

IDENTIFIERS = ("case", "case_text", "case_tags", "method", "n", "requested_options", "resolved_options")
RESULTS = ("dx", "dt", "steps", "dofs", "linf", "l2", "l2_rel", "band_linf", "linf_at", "status", "reason")


def test_run_json_and_the_store_record_of_one_run_agree(tmp_path, capsys):
    """"requested_options" is what was asked (a default-valued option is not asked for) and
    "resolved_options" what the method ran with, in both; "options" keeps its meaning in each
    (resolved in run --json, requested in the store); every other shared key holds the same value."""
    assert main(["run", "robin-1d", "--n", "21", "--kappa", "1.5", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    study = build_study("one", ["robin-1d"], ["sph-fdm"], [21], [], {"kappa": [1.5]})
    store = ResultStore(tmp_path)
    stored = store.get(run_study(study, store, progress=QuietProgress())[study.runs[0]])
    assert printed["requested_options"] == stored["requested_options"] == stored["options"] == {"kappa": 1.5}
    assert printed["options"] == printed["resolved_options"]
    resolved = {"kappa": 1.5, "normalize": True, "scheme": "explicit", "dt_factor": 0.5}
    assert printed["resolved_options"] == stored["resolved_options"]
    assert resolved.items() <= stored["resolved_options"].items()
    assert set(IDENTIFIERS + RESULTS) <= set(printed) & set(stored)
    assert {k: printed[k] for k in IDENTIFIERS + RESULTS} == {k: stored[k] for k in IDENTIFIERS + RESULTS}


def test_option_value_reads_the_declared_default():
    assert option_value("sph-fdm", {"kappa": 1.5}, "kappa", 9.0) == 1.5
    assert option_value("sph-fdm", {}, "kappa", 9.0) == DEFAULT_KAPPA  # sph-fdm's declared default
    assert option_value("sph-fdm", {}, "normalize") is True
    assert option_value("fem-p1", {}, "kappa", 9.0) == 9.0             # fem-p1 takes no kappa
    assert option_value("not-registered", {}, "kappa", 9.0) == 9.0
