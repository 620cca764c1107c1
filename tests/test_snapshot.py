"""The quick and paper suites reproduce the store keys, step counts and error norms of main before
the restructuring into core/ (commit 1961ce0).

``tests/data/quick_snapshot.json`` and ``paper_snapshot.json`` hold, per run, the store key, the
steps and dt and every stored error norm written by 1961ce0 (``tests/data/make_snapshot.py``),
with the library versions they were made with. The restructuring moves code, not arithmetic, so:

* every run's identity is the same: its key without code identity (``make_key`` with ``code=None``,
  the key of before keys held ``code_deps``) is the snapshot's key, so old stores stay readable;
  and so are steps and dt. A study's key now also holds the code the run depends on
  (``code_identity``), so runs are matched by (case, method, options, n), not by key;
* each norm agrees to 1e-12 relative (rounding of reordered sums only), or to 1e-12 K absolute
  where the value is below that scale (``ATOL``: fvm's norms of 1e-7..1e-5 K move by up to 8e-7
  relative under FiPy's matrix factorised once, but by < 1e-12 K);
* except where the linear solver changed on purpose (issue 26): a 2D particle run with an
  implicit step or a steady solve of at least 10 000 unknowns agrees to ``SOLVER_RTOL`` = 1e-2
  relative, the solver's bound against the discretisation error (docs/solvers.md). In the paper
  suite these are neumann-2d and robin-2d with CN from n = 129 (moved by 4e-5..1.5e-3).

The suites only grow, with one exception made on purpose (``RETIRED``): composite-2d's explicit
sph-fdm run at n = 257 (55 s), whose evidence for C4 moved to a Crank-Nicolson family (issue 26,
docs/claims.md).

The quick suite runs whole. Of the paper suite, every key is checked without running, and the
cheapest runs (``PAPER_BUDGET_S`` seconds of snapshot wall time: 798 of its 1038 runs) are run
and compared; ``SPHFDM_SNAPSHOT=full`` runs all 1038 (about 8 minutes on 2 cores).

A library release can move the last digits (the snapshot of aef4a40 drifted by 1.5e-11 relative
in fem-p1 between scipy/scikit-fem releases): CI installs the versions of ``.ci/constraints.txt``,
and a failure names the versions the snapshot was made with.
"""
import json
import math
import os
from importlib import metadata
from pathlib import Path

import pytest

from helpers import QuietProgress
from sphfdm import load_case
from sphfdm.core.registry import get_method
from sphfdm.solver import linear_rule
from sphfdm.studies.store import ResultStore, make_key
from sphfdm.studies.suites import SUITES, Study
from sphfdm.studies.sweep import run_study

DATA = Path(__file__).parent / "data"
RTOL = 1e-12
ATOL = 1e-12
METRICS = ("steps", "dt", "linf", "l2", "l2_rel", "band_linf", "interface_linf", "front_error", "energy_error")
PAPER_BUDGET_S = 60.0


def _snapshot(name: str) -> dict:
    return json.loads((DATA / f"{name}_snapshot.json").read_text())


def _versions(snapshot: dict) -> str:
    now = {lib: metadata.version(lib) for lib in snapshot["libraries"]}
    changed = {lib: f"{v} (snapshot {snapshot['libraries'][lib]})" for lib, v in now.items()
               if v != snapshot["libraries"][lib]}
    return f"library versions differ from the snapshot's: {changed}" if changed else "same library versions"


def _run_key(run: dict) -> tuple:
    return run["case"], run["method"], tuple(sorted(run["options"].items())), run["n"]


RETIRED = {("composite-2d", "sph-fdm", (), 257)}
"""Snapshot runs the paper suite no longer has (module doc): the key test checks that each is
absent, and the snapshot comparison skips them."""


SOLVER_RTOL = 1e-2
"""The runs whose linear solver changed on purpose (issue 26: the 2D particle steps and steady
solves from ``linear_rule.KRYLOV_FROM_2D`` unknowns, BiCGSTAB + ILU or MMD-ordered SuperLU): their
solver error is at most 1e-2 of the discretisation error (docs/solvers.md, measured <= 2.4e-3 on
the paper's runs), so an error norm moves by at most 1e-2 of itself."""


def _rtol(run: dict) -> float:
    """``SOLVER_RTOL`` for a run of a 2D particle method with an implicit or steady solve of at
    least ``KRYLOV_FROM_2D`` unknowns, else ``RTOL``."""
    problem = load_case(run["case"])
    implicit = problem.steady or run["options"].get("scheme") in ("be", "cn")
    particle = get_method(run["method"]).kind == "particle"
    large = run["n"] ** 2 >= min(linear_rule.KRYLOV_FROM_2D, linear_rule.STEADY_KRYLOV_FROM_2D)
    return SOLVER_RTOL if particle and problem.dim == 2 and implicit and large else RTOL


def _compare(expected: list[dict], store: ResultStore, snapshot: dict) -> None:
    records = {_run_key(r): r for r in store.records()}
    for run in expected:
        rec = records.get(_run_key(run))
        assert rec is not None, f"no run with the key of {_run_key(run)}"
        assert rec["status"] == "ok", rec.get("reason")
        rtol = _rtol(run)
        for metric in METRICS:
            if metric in run:
                assert math.isclose(rec[metric], run[metric], rel_tol=rtol, abs_tol=ATOL), \
                    (_run_key(run), metric, rec[metric], run[metric], _versions(snapshot))
            else:
                assert rec.get(metric) is None, (_run_key(run), metric)


def _specs(suite: str) -> dict[tuple, object]:
    """Run key (case, method, options, n) -> RunSpec of the suite as it is now."""
    return {(s.case, s.method, tuple(sorted(s.options)), s.n): s for s in SUITES[suite]().runs}


def test_quick_suite_matches_the_snapshot(tmp_path):
    snapshot = _snapshot("quick")
    store = ResultStore(tmp_path / "store")
    run_study(SUITES["quick"](), store, "local", 2, None, progress=QuietProgress())
    assert len(store.records()) >= len(snapshot["runs"])  # the suite may grow; every snapshot run stays
    _compare(snapshot["runs"], store, snapshot)


@pytest.mark.parametrize("suite", ["quick", "paper"])
def test_every_store_key_of_the_suite_is_unchanged(tmp_path, suite):
    snapshot = _snapshot(suite)
    specs = _specs(suite)
    store = ResultStore(tmp_path / "empty")
    texts = {case: load_case(case).describe() for case in {s.case for s in specs.values()}}
    for run in snapshot["runs"]:
        spec = specs.get(_run_key(run))
        if _run_key(run) in RETIRED:
            assert spec is None, f"{_run_key(run)} is retired but still in the {suite} suite"
            continue
        assert spec is not None, f"{_run_key(run)} is no longer in the {suite} suite"
        legacy = make_key(texts[spec.case], spec.method, spec.options_dict, spec.n, store.version)
        assert legacy == run["key"], _run_key(run)


def test_paper_suite_matches_the_snapshot(tmp_path):
    snapshot = _snapshot("paper")
    runs = sorted((r for r in snapshot["runs"] if _run_key(r) not in RETIRED), key=lambda r: r["wall_s"])
    if os.environ.get("SPHFDM_SNAPSHOT") != "full":
        cumulative, chosen = 0.0, []
        for run in runs:
            cumulative += run["wall_s"]
            if cumulative > PAPER_BUDGET_S:
                break
            chosen.append(run)
        runs = chosen
    specs = _specs("paper")
    store = ResultStore(tmp_path / "store")
    run_study(Study("paper", tuple(specs[_run_key(r)] for r in runs)), store, "local", 2, None,
              progress=QuietProgress())
    _compare(runs, store, snapshot)
