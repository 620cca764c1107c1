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


def _scattered_sets():
    """Node sets that are not a tensor lattice: a jittered lattice (general position), the
    lattice of a curved domain (many cocircular quadruples), and a lattice with a hole of one node."""
    rng = np.random.default_rng(7)
    g = np.linspace(0.0, 1.0, 41)
    lattice = np.array([(x, y) for x in g for y in g])
    jittered = lattice + rng.uniform(-0.3, 0.3, lattice.shape) / 40 * ((lattice > 0) & (lattice < 1)).all(axis=1)[:, None]
    disk = lattice[np.hypot(lattice[:, 0] - 0.5, lattice[:, 1] - 0.5) <= 0.45]
    holed = np.delete(lattice, 20 * 41 + 20, axis=0)
    return {"jittered": jittered, "disk lattice": disk, "lattice less one node": holed}


@pytest.mark.parametrize("name", list(_scattered_sets()))
def test_scattered_interpolant_is_the_whole_triangulations(name):
    """``_scattered_interpolant`` against ``LinearNDInterpolator`` over every node, at 300 random
    points inside the nodes' hull and at 50 nodes: within 4 ulp (1e-15 relative of max |T|: only
    the vertex order of a simplex may differ); at a node it is the node's value exactly, which the
    whole triangulation gives up to the same rounding. A piecewise-linear field
    that is not one plane shows a wrong simplex at once (its error is O(1) there)."""
    from scipy.interpolate import LinearNDInterpolator
    from scipy.spatial import Delaunay

    from sphfdm.studies.probes import _scattered_interpolant

    nodes = _scattered_sets()[name]
    rng = np.random.default_rng(3)
    values = rng.normal(size=len(nodes))
    whole = LinearNDInterpolator(nodes, values)
    hull = Delaunay(nodes)
    pts = rng.uniform(0.0, 1.0, (2000, 2))
    pts = pts[hull.find_simplex(pts) >= 0][:300]
    mine = _scattered_interpolant(nodes, values)
    assert np.allclose(mine(pts), whole(pts), rtol=0, atol=1e-15 * np.abs(values).max())
    chosen = rng.choice(len(nodes), 50, replace=False)
    assert np.array_equal(mine(nodes[chosen]), values[chosen])
    assert np.allclose(whole(nodes[chosen]), values[chosen], rtol=0, atol=1e-15 * np.abs(values).max())
