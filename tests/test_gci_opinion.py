"""GCI as a reference-free second opinion for cases without an exact solution.

A 1D slab without [exact] is measured against the FEM P2 reference; sph-fdm's own three finest
levels give Celik's apparent order, which must agree with the reference-based fitted order (both
~2: measured p = 2.0 and 2.0). A stored change of the monitor values makes the report say they
disagree."""
import pytest

from helpers import QuietProgress, sine_slab_toml
from sphfdm.studies.gci_opinion import gci_opinion
from sphfdm.studies.manifest import write_manifest
from sphfdm.studies.report import build_report
from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import build_study
from sphfdm.studies.sweep import run_study
from sphfdm.studies.tables import families


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("gci")
    text = sine_slab_toml("slab-no-exact")
    case = root / "slab.toml"
    case.write_text(text[: text.index("[exact]")])
    study = build_study("gci", [str(case)], ["sph-fdm"], [21, 41, 81, 161], [])
    s = ResultStore(root / "store")
    write_manifest(s, study, run_study(study, s, progress=QuietProgress()))
    return s


def test_gci_agrees_with_the_reference_order(store, tmp_path):
    (family,) = families(store.records())
    opinion = gci_opinion(family)
    assert opinion.levels == (41, 81, 161) and opinion.point == (0.25,)
    assert abs(opinion.result.p - 2) < 0.15 and opinion.agrees
    html = build_report(store.path, tmp_path, ("html",))[0].read_text()
    assert "GCI (reference-free)" in html and "agrees with" in html


def test_a_stored_change_shows_the_disagreement(store, tmp_path):
    copy = ResultStore(tmp_path / "copy")
    for r in store.records():
        monitor = dict(r["monitor"], T=r["monitor"]["T"] + (1e-4 if r["n"] == 81 else 0.0))
        copy.put(dict(r, monitor=monitor))
    (family,) = families(copy.records())
    assert gci_opinion(family).agrees is False
    html = build_report(copy.path, tmp_path / "out", ("html",), study="all")[0].read_text()
    assert "DISAGREES with" in html
