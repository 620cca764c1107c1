"""Disordered particles (options jitter, seed) and the interior Laplacian option of every particle
method: reproducibility, jitter = 0 is the lattice bit for bit, band particles stay, bad values."""
from pathlib import Path

import numpy as np
import pytest

from sphfdm import registry
from sphfdm.solver import disorder
from sphfdm.core.lattice import Lattice
from sphfdm.core.problem import ProblemError
from sphfdm.solver.variants import VARIANTS
from sphfdm.studies.cli import main
from sphfdm.studies.suites import load_study_file

from registries import methods_of

PARTICLE_METHODS = methods_of("particle")
ROOT = Path(__file__).resolve().parents[1]


def solve(method, case="robin-2d", n=33, **options):
    return registry.get_method(method).solve(registry.load_case(case), n, options)


def test_same_seed_same_particles_and_results_bit_for_bit():
    a = solve("sph-fdm", jitter=0.2, seed=5)
    b = solve("sph-fdm", jitter=0.2, seed=5)
    c = solve("sph-fdm", jitter=0.2, seed=6)
    np.testing.assert_array_equal(a.nodes, b.nodes)
    np.testing.assert_array_equal(a.values, b.values)
    assert a.dt == b.dt and a.steps == b.steps
    assert not np.array_equal(a.nodes, c.nodes) and not np.array_equal(a.values, c.values)
    assert a.options["jitter"] == 0.2 and a.options["seed"] == 5


@pytest.mark.parametrize("method", PARTICLE_METHODS)
def test_zero_jitter_is_the_lattice_bit_for_bit(method):
    plain = solve(method, n=17)
    for options in ({"jitter": 0.0}, {"jitter": 0.0, "seed": 11}, {"laplacian": "eq5"}):
        same = solve(method, n=17, **options)
        np.testing.assert_array_equal(same.values, plain.values)
        np.testing.assert_array_equal(same.nodes, plain.nodes)
        assert same.dt == plain.dt and same.options == {**plain.options, **options}
    assert plain.options["jitter"] == 0.0 and plain.options["laplacian"] == "eq5"


@pytest.mark.parametrize("method", PARTICLE_METHODS)
@pytest.mark.parametrize("kappa", [0.8, 1.2, 2.0])
def test_band_particles_stay_and_the_others_move_within_the_jitter(method, kappa):
    E = 0.3
    problem = registry.load_case("mixed-2d")
    sol = solve(method, case="mixed-2d", n=33, kappa=kappa, jitter=E, seed=2)
    grid = Lattice.for_problem(problem, 33)
    offset = sol.nodes - grid.nodes
    moved = np.any(offset != 0.0, axis=1)
    fixed = disorder.fixed_nodes(problem, grid, kappa, VARIANTS[method].band_fdm)
    assert not np.any(moved[sol.band]) and np.all(fixed[sol.band])  # the 2h band stays
    assert not np.any(moved[fixed]) and np.all(moved[~fixed])
    assert np.max(np.abs(offset)) <= E * grid.dx
    assert np.max(np.abs(offset)) > 0.9 * E * grid.dx
    assert np.isfinite(sol.values).all()


def test_sph_fdm_keeps_the_cells_its_stencils_and_closures_read():
    """sph-fdm: one spacing beyond the 2h band (its FDM stencils); every method: the closure
    particles at s <= 2 dx even when 2h < 2 dx."""
    problem = registry.load_case("robin-1d")
    grid = Lattice.for_problem(problem, 41)
    wall = grid.wall_distance()
    for kappa in (0.8, 1.2, 2.0):
        fdm = disorder.fixed_nodes(problem, grid, kappa, True)
        assert np.array_equal(fdm, wall < 2 * kappa * grid.dx + grid.dx - 1e-9 * grid.dx)
        base = disorder.fixed_nodes(problem, grid, kappa, False)
        assert np.array_equal(base, wall < max(2 * kappa, 2.5) * grid.dx - 1e-9 * grid.dx)


def test_interface_band_stays_on_the_lattice():
    problem = registry.load_case("composite-1d")
    sol = solve("sph-fdm", case="composite-1d", n=41, jitter=0.3, seed=1)
    grid = Lattice.for_problem(problem, 41)
    moved = sol.nodes[:, 0] != grid.nodes[:, 0]
    assert not np.any(moved[sol.interface.band]) and np.any(moved)
    assert np.isfinite(sol.values).all()


@pytest.mark.parametrize("method", PARTICLE_METHODS)
@pytest.mark.parametrize("laplacian", ["eq5", "eq4", "fatehi"])
def test_every_particle_method_takes_every_laplacian(method, laplacian):
    sol = solve(method, n=17, jitter=0.1, seed=1, laplacian=laplacian)
    assert np.isfinite(sol.values).all()
    assert sol.options.get("laplacian", "eq5") == laplacian


def test_consistent_laplacian_recovers_second_order_on_disorder():
    """robin-2d, sph-fdm, E = 0.2: the consistent interior keeps the lattice's error level, the
    Morris interior does not."""
    lat = {n: solve("sph-fdm", n=n) for n in (17, 33)}
    fat = {n: solve("sph-fdm", n=n, jitter=0.2, laplacian="fatehi") for n in (17, 33)}
    eq5 = solve("sph-fdm", n=33, jitter=0.2)
    problem = registry.load_case("robin-2d")

    def linf(s):
        return np.max(np.abs(s.values - problem.exact(s.x, s.y, s.t)))

    assert linf(fat[33]) < 1.2 * linf(lat[33])
    assert np.log2(linf(fat[17]) / linf(fat[33])) > 1.8
    assert linf(eq5) > 10 * linf(fat[33])


@pytest.mark.parametrize("options", [{"jitter": 0.1}, {"laplacian": "eq4"}, {"laplacian": "fatehi"}])
@pytest.mark.parametrize("method", methods_of("particle", moving_front=True))
def test_moving_fronts_refuse_disorder_and_other_laplacians(method, options):
    with pytest.raises(ProblemError, match="moving-front"):
        solve(method, case="stefan-1d", n=41, **options)


@pytest.mark.parametrize("value", [-0.1, 0.5, 0.7, float("nan")])
def test_bad_jitter_is_a_problem_error(value):
    with pytest.raises(ProblemError, match="jitter"):
        registry.get_method("sph-fdm").make_options({"jitter": value})


@pytest.mark.parametrize("argv", [
    ["--jitter", "-0.1"], ["--jitter", "0.5"], ["--seed", "1.5"], ["--seed", "-1"], ["--laplacian", "eq6"],
    ["--method", "fem-p1", "--jitter", "0.1"], ["--method", "fvm", "--laplacian", "eq4"],
    ["--method", "exact", "--seed", "2"],
])
def test_bad_values_exit_2_with_one_line(argv, capsys):
    args = ["run", "robin-2d", "--n", "17"] + (argv if "--method" in argv else ["--method", "sph-fdm"] + argv)
    try:
        code = main(args)
    except SystemExit as exit_:
        code = exit_.code
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("sphfdm: error:") and "\n" not in err


def test_study_file_describes_the_full_grid():
    study = load_study_file(ROOT / "studies" / "disorder.toml")
    text = (ROOT / "studies" / "disorder.toml").read_text()
    for word in ("robin-2d", "mixed-2d", "jitter", "seed", "laplacian", "fatehi", "eq4", "129"):
        assert word in text
    assert study is not None


@pytest.mark.parametrize("kappa", [1.2, 2.0])
def test_neighbour_lists_of_a_jittered_set_match_brute_force(kappa):
    from sphfdm.solver.neighbours import neighbour_lists
    problem = registry.load_case("robin-2d")
    grid = Lattice.for_problem(problem, 17)
    pts = disorder.disordered(problem, grid, kappa, True, 0.45, 4).nodes
    radius = 2 * kappa * grid.dx
    indptr, indices = neighbour_lists(pts, radius)
    d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
    for i in range(len(pts)):
        expected = np.flatnonzero((d[i] < radius) & (np.arange(len(pts)) != i))
        np.testing.assert_array_equal(indices[indptr[i]:indptr[i + 1]], expected)
