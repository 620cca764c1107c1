"""The error taken apart: spatial vs temporal (``sphfdm decompose``) and corner / edge / interior."""
import json

import numpy as np
import pytest

from sphfdm import registry
from sphfdm.studies import cli
from sphfdm.core.problem import ProblemError
from sphfdm.studies.decomposition import decompose, tiny_step_options
from sphfdm.studies.norms import problem_norms

SPH_FDM = registry.get_method("sph-fdm")


@pytest.fixture(scope="module")
def neumann():
    problem = registry.load_case("neumann-2d")
    return {n: decompose(SPH_FDM, problem, n, {}) for n in (17, 33, 65)}


def test_parts_add_up_and_regions_cover_the_domain(neumann):
    """e = e_s + e_t at the worst node (to rounding), and the largest region L∞ is the L∞."""
    for d in neumann.values():
        total, spatial, temporal = d.worst_signed
        assert total == pytest.approx(spatial + temporal, abs=1e-15)
        for part in (d.total, d.spatial, d.temporal):
            assert part["all"] == max(part["corner"], part["edge"], part["interior"])


def test_neumann_2d_time_error_is_large_and_of_the_opposite_sign(neumann):
    """The mechanism of docs/cases.md at n = 33 and 65: explicit Euler's temporal error is of the
    opposite sign to the spatial one at the worst node and at least half as large (measured 1.42
    and 0.73), and the spatial L∞ is the same over corner, edge and interior within 5 %
    (measured 4.2 % and 0.8 %): an eigenvalue error, not a corner defect."""
    for n in (33, 65):
        _, spatial, temporal = neumann[n].worst_signed
        assert np.sign(spatial) != np.sign(temporal) and abs(temporal) > 0.5 * abs(spatial)
        s = neumann[n].spatial
        assert max(s["corner"], s["edge"], s["interior"]) < 1.05 * min(s["corner"], s["edge"], s["interior"])


def test_robin_2d_time_error_is_small():
    """The comparison case: on robin-2d the temporal L∞ is below 0.3 of the spatial (measured 0.14)."""
    d = decompose(SPH_FDM, registry.load_case("robin-2d"), 33, {})
    assert d.temporal["all"] < 0.3 * d.spatial["all"]


def test_crank_nicolson_time_error_is_far_below_the_spatial_one():
    """CN at its default step on neumann-2d n = 33: temporal / spatial below 0.15 (measured 0.082)."""
    d = decompose(SPH_FDM, registry.load_case("neumann-2d"), 33, {"scheme": "cn"})
    assert d.temporal["all"] < 0.15 * d.spatial["all"]


def test_records_carry_region_norms_in_2d_only():
    problem = registry.load_case("mixed-2d")
    norms = problem_norms(problem, SPH_FDM.solve(problem, 17, {}))
    assert norms["linf"] == max(norms["corner_linf"], norms["edge_linf"], norms["interior_linf"])
    one = registry.load_case("robin-1d")
    assert "corner_linf" not in problem_norms(one, SPH_FDM.solve(one, 21, {}))


def test_cli_json_and_refusals(capsys):
    assert cli.main(["decompose", "robin-2d", "--levels", "9,17", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["n"] for r in rows] == [9, 17]
    assert {"total", "spatial", "temporal", "worst_node", "worst_signed", "dt_tiny"} <= set(rows[0])
    for argv in (["decompose", "stefan-1d", "--levels", "21"],
                 ["decompose", "robin-2d", "--levels", "17,x"], ["decompose", "robin-2d", "--levels", "2"],
                 ["decompose", "no-such-case", "--levels", "17"], ["decompose", "--case-file", "/no/such.toml",
                                                                   "--levels", "17"],
                 ["decompose", "robin-2d", "--levels", "17", "--method", "exact"]):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("sphfdm: error:") and err.count("\n") == 1


def test_a_case_without_an_exact_solution_is_measured_against_its_reference(monkeypatch, capsys):
    """composite-2d: decompose needs a reference (a ProblemError without one); the CLI passes the
    study's FEM P2 reference (here a stand-in T = 0, so the spatial L∞ is max |T_tiny|) and names it."""
    problem = registry.load_case("composite-2d")
    with pytest.raises(ProblemError, match="no exact solution"):
        decompose(SPH_FDM, problem, 9, {"scheme": "cn"})
    info = {"reference": "fem-p2", "reference_n": 9, "reference_error_estimate": 1e-9}
    monkeypatch.setattr(cli, "norm_reference", lambda p: (lambda x, y, t: 0.0 * x, info))
    assert cli.main(["decompose", "composite-2d", "--levels", "9", "--scheme", "cn", "--json"]) == 0
    row = json.loads(capsys.readouterr().out)[0]
    assert {k: row[k] for k in info} == info
    tiny = SPH_FDM.solve(problem, 9, tiny_step_options({"scheme": "cn"}))
    assert row["spatial"]["all"] == pytest.approx(np.max(np.abs(tiny.values)), rel=1e-12)
    assert cli.main(["decompose", "composite-2d", "--levels", "9", "--scheme", "cn"]) == 0
    assert "against the FEM P2 reference (n = 9, estimated error 1.00e-09 K)" in capsys.readouterr().out
