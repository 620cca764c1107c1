"""Point probes (--probe) from each method's own interpolant, and physical resolution (--dx)."""
import json
import math

import numpy as np
import pytest

from sphfdm import registry
from sphfdm.studies import cli
from sphfdm.studies.probes import probe

from registries import methods_of

METHODS = methods_of()


def run_json(capsys, *argv) -> dict:
    assert cli.main(["run", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("method", METHODS)
def test_every_method_answers_probes(capsys, method):
    """robin-1d at n = 41: every method answers probes between and on nodes; each is within 2e-3 of
    the exact T (measured 1e-5..1e-4), except the truncated-kernel sph, which does not converge at
    a Robin edge (C1): within 2e-2 (measured 1.1e-2 at x = 1)."""
    rec = run_json(capsys, "robin-1d", "--method", method, "--n", "41", "--probe", "0.5", "--probe", "0.3125",
                   "--probe", "1.0")
    assert [p["x"] for p in rec["probes"]] == [0.5, 0.3125, 1.0]
    for p in rec["probes"]:
        assert set(p) == {"x", "T", "T_exact"} and abs(p["T"] - p["T_exact"]) < (2e-2 if method == "sph" else 2e-3), p


def test_probe_on_a_node_is_the_node_value_and_the_probe_error_is_second_order(capsys):
    """sph-fdm on robin-2d: a probe on a lattice node returns that node's value; at the node
    (0.5, 0.5) the probe error falls at order 2 within 0.15 on the finest pair (measured 1.87, 1.94,
    1.97 over n = 17..129); between nodes, at (0.3, 0.7), linear interpolation adds an error that
    depends on where the point sits in its cell: it stays below 0.15 dx^2 (measured 0.078-0.12 dx^2)."""
    problem = registry.get_case("robin-2d")
    sol = registry.solve(problem, 17, "sph-fdm")
    node = int(np.flatnonzero(np.isclose(sol.x, 0.5) & np.isclose(sol.y, 0.25))[0])
    assert probe(problem, sol, [(0.5, 0.25)])[0].T == pytest.approx(sol.values[node], rel=0, abs=1e-15)
    on_node, between = [], []
    for n in (17, 33, 65, 129):
        a, b = run_json(capsys, "robin-2d", "--n", str(n), "--probe", "0.5,0.5", "--probe", "0.3,0.7")["probes"]
        assert (a["y"], b["y"]) == (0.5, 0.7)
        on_node.append(abs(a["T"] - a["T_exact"]))
        between.append(abs(b["T"] - b["T_exact"]) / (1 / (n - 1)) ** 2)
    assert abs(math.log(on_node[-2] / on_node[-1], 2) - 2) < 0.15, on_node
    assert max(between) < 0.15, between


def test_probe_right_of_a_contact_jump_reads_the_right_side(capsys):
    """contact-1d (jump 0.12 at x = 0.4): probes just right of the interface are within 5e-3 of the
    exact right-side solution for sph-fdm, fem-p1, fvm and exact (left-side values would be 0.1 off)."""
    for method in ("sph-fdm", "fem-p1", "fvm", "exact"):
        for p in run_json(capsys, "contact-1d", "--method", method, "--n", "21", "--probe", "0.41")["probes"]:
            assert abs(p["T"] - p["T_exact"]) < 5e-3, (method, p)


def test_dx_is_the_same_run_as_n(capsys):
    by_dx = run_json(capsys, "robin-1d", "--dx", "0.025")
    by_n = run_json(capsys, "robin-1d", "--n", "41")
    assert by_dx["n"] == 41 and by_dx["dx"] == by_n["dx"] and by_dx["linf"] == by_n["linf"]


@pytest.mark.parametrize("argv, needle", [
    (["robin-1d", "--n", "21", "--probe", "1.5"], "outside the domain"),
    (["robin-2d", "--n", "17", "--probe", "0.5"], "X,Y"),
    (["robin-1d", "--n", "21", "--probe", "a"], "--probe"),
    (["robin-1d", "--dx", "0.03"], "not a whole number"),
    (["robin-1d", "--dx", "-1"], "positive"),
    (["robin-1d", "--dx", "0.025", "--n", "41"], "not allowed with"),
])
def test_bad_probe_and_dx_exit_2(capsys, argv, needle):
    code = cli.main(["run", *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("sphfdm: error:") and needle in err[0], err
