"""FEM P2 references: Richardson estimate, refinement rule, on-disk cache."""
from __future__ import annotations

import numpy as np
import pytest

from sphfdm.references import fem
from sphfdm.references import reference as ref
from sphfdm.references.reference import ReferenceAccuracyError, ReferenceSettings, reference_solution
from sphfdm.core.registry import get_case
from sphfdm.studies.norms import error_norms


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SPHFDM_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture
def solves(monkeypatch):
    """Counts the FEM solves made by the reference module."""
    calls = []
    real = fem.solve_fem

    def counting(problem, n, *args, **kwargs):
        calls.append(n)
        return real(problem, n, *args, **kwargs)

    monkeypatch.setattr(fem, "solve_fem", counting)
    return calls


@pytest.mark.parametrize("case, settings, target", [
    ("robin-dirichlet-1d", ReferenceSettings(n_start=11), 1e-4),
    ("mixed-2d", ReferenceSettings(n_start=9), 1e-3),
])
def test_estimate_within_factor_3_of_true_error(case, settings, target, solves):
    problem = get_case(case)
    result = reference_solution(problem, target, settings)
    assert result.error_estimate <= target / settings.safety
    assert solves[-2:] == [result.coarse_n, result.n] and result.n == 2 * result.coarse_n - 1
    points = ref.gauss_points(result.solution)
    y = points[:, 1] if problem.dim == 2 else np.zeros(len(points))
    true = np.max(np.abs(result.interpolate(points) - problem.exact(points[:, 0], y, problem.t_end)))
    # Factor 3 from the issue; measured estimate/true = 1.24-1.28 on every builtin exact case.
    assert true / 3 <= result.error_estimate <= 3 * true, (result.error_estimate, true)
    # the nodal errors the norms report are below the estimate (superconvergent nodes)
    assert error_norms(result.solution, problem.exact)["linf"] <= result.error_estimate


def test_refines_until_the_target(solves):
    settings = ReferenceSettings(n_start=11)
    result = reference_solution(get_case("robin-dirichlet-1d"), 1e-6, settings)
    # measured estimates 5.5e-6, 6.8e-7, 8.5e-8, 1.1e-8 at n = 21...161: 161 is the first <= 2e-8
    assert solves == [11, 21, 41, 81, 161]
    assert result.error_estimate <= 1e-6 / 50


def test_cache_hit_returns_the_same_without_solving(solves, cache):
    problem, settings = get_case("robin-1d"), ReferenceSettings(n_start=11)
    first = reference_solution(problem, 1e-4, settings)
    assert len(solves) == 2
    assert not list(cache.glob("*.part"))  # atomic writes leave no temporary files
    assert len(list(cache.glob("*.npz"))) == len(list(cache.glob("*.json"))) == 2
    again = reference_solution(problem, 1e-4, settings)
    assert len(solves) == 2
    np.testing.assert_array_equal(again.solution.values, first.solution.values)
    assert again.error_estimate == first.error_estimate
    assert (again.n, again.coarse_n, again.solution.dt) == (first.n, first.coarse_n, first.solution.dt)
    points = np.linspace(0, 1, 7)[:, None]
    np.testing.assert_array_equal(again.interpolate(points), first.interpolate(points))


def test_cache_keys_differ_by_problem_level_and_settings():
    settings = ReferenceSettings()
    a = ref.cache_key(get_case("robin-1d"), 21, settings)
    assert len(a) == 64 and a == ref.cache_key(get_case("robin-1d"), 21, settings)
    assert a != ref.cache_key(get_case("neumann-1d"), 21, settings)
    assert a != ref.cache_key(get_case("robin-1d"), 41, settings)
    assert a != ref.cache_key(get_case("robin-1d"), 21, ReferenceSettings(dt_factor=0.01))


def test_cap_reached_is_a_clear_error():
    with pytest.raises(ReferenceAccuracyError, match="cap n = 21"):
        reference_solution(get_case("robin-1d"), 1e-12, ReferenceSettings(n_start=11, n_max=21))


def test_best_effort_at_the_cap_returns_the_finest_pair_with_its_estimate():
    """With best_effort the cap gives the finest level (n = 21, from 11) and its estimate, which
    is above the unreachable target: the caller (the claims' margin rule) must judge it."""
    result = reference_solution(get_case("robin-1d"), 1e-12, ReferenceSettings(n_start=11, n_max=21),
                                best_effort=True)
    assert (result.n, result.coarse_n) == (21, 11) and result.error_estimate > 1e-12 / 50


def test_as_callable_is_a_norm_reference():
    problem = get_case("mixed-2d")
    result = reference_solution(problem, 1e-2, ReferenceSettings(n_start=9))
    T = result.as_callable()
    x, y = np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 4))
    values = T(x, y, problem.t_end)
    assert values.shape == x.shape
    np.testing.assert_array_equal(values.ravel(), result.interpolate(np.column_stack([x.ravel(), y.ravel()])))
    with pytest.raises(ValueError, match="t_end"):
        T(x, y, 0.0)
    coarse = fem.solve_fem(problem, 9, 1)
    # a P1 n = 9 error (9e-4) measured against the reference equals its exact error to the
    # reference's own error (nodal ~3e-7, estimate 1.3e-5): 2 % covers it
    assert error_norms(coarse, T)["linf"] == pytest.approx(error_norms(coarse, problem.exact)["linf"], rel=0.02)


@pytest.mark.parametrize("damage", ["{}", '{"dt": "y"}', "[", "[" * 100000, "not json", "identity", "values-text",
                                    "values-shape", "values-nan"])
def test_a_damaged_cache_entry_is_reported_and_solved_again(damage, solves, cache, capsys):
    """A cache entry is used only once validated whole, like a store record: a cached ``{}`` gave
    KeyError 'dt' and was never recomputed; a text saved as .npz gave numpy's pickle message.
    Each damage here is reported in one warning line, solved again, and the entry repaired."""
    problem, settings = get_case("robin-1d"), ReferenceSettings(n_start=11)
    first = ref.level_solution(problem, 11, settings)
    key = ref.cache_key(problem, 11, settings)
    meta, values = cache / f"{key}.json", cache / f"{key}.npz"
    good = meta.read_text()
    if damage == "identity":
        meta.write_text(good.replace('"n": 11', '"n": 21'))
    elif damage == "values-text":
        values.write_text("a text saved as .npz\n")
    elif damage.startswith("values-"):
        np.savez(values, values=np.full(3 if damage == "values-shape" else first.values.size, np.nan))
    else:
        meta.write_text(damage)
    assert len(solves) == 1
    again = ref.level_solution(problem, 11, settings)
    assert len(solves) == 2
    np.testing.assert_array_equal(again.values, first.values)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sphfdm: warning: reference cache:") and "solved again" in err[0], err
    assert "Traceback" not in err[0] and "pickle" not in err[0]
    if damage == "values-text":
        assert "not a field file" in err[0]
    ref.level_solution(problem, 11, settings)  # repaired: read from the cache, no warning
    assert len(solves) == 2 and capsys.readouterr().err == ""


@pytest.mark.parametrize("where", ["", "file"])
def test_a_cache_location_that_is_empty_or_a_file_is_one_error(where, tmp_path, monkeypatch):
    """``SPHFDM_CACHE=`` must not mean the current directory, and a cache path that is a file was
    a FileExistsError traceback: both are one ReferenceCacheError (a ProblemError: exit 2)."""
    if where == "file":
        (tmp_path / "f").write_text("x")
        monkeypatch.setenv("SPHFDM_CACHE", str(tmp_path / "f"))
    else:
        monkeypatch.setenv("SPHFDM_CACHE", "")
    with pytest.raises(ref.ReferenceCacheError, match="empty" if where == "" else "not a directory"):
        ref.level_solution(get_case("robin-1d"), 11, ReferenceSettings(n_start=11))
