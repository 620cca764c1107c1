"""Time-dependent forcing evaluated for a block of step times at once gives the same solution,
bit for bit, as one evaluation per step (the same times t0 + k dt, the same elementwise values)."""
import numpy as np
import pytest

from registries import case_fields
from sphfdm import registry
from sphfdm.solver import affine


@pytest.mark.parametrize("case, n", [("mms-interface-2d", 17), ("mms-robin-corners-2d", 17), ("mms-robin-1d", 41),
                                     ("neumann-2d", 17)])
def test_block_forcing_equals_per_step_forcing(case, n, monkeypatch):
    problem = registry.get_case(case)
    blocked = registry.solve(problem, n, "sph-fdm").values

    def no_block(self, times):
        raise TypeError("per-step forcing")

    monkeypatch.setattr(affine.ReducedSystem, "forcing_block", no_block)
    per_step = registry.solve(problem, n, "sph-fdm").values
    np.testing.assert_array_equal(blocked, per_step)


@pytest.mark.parametrize("case", ["neumann-2d", "neumann-1d", "robin-2d", "dirichlet-3d"])
def test_separable_fields_take_array_times_bit_for_bit(case):
    """The separable solution and its wall fluxes evaluate points x times in one call (so the forcing
    block of neumann-2d is one evaluation, no per-time fallback), each column bitwise its scalar call."""
    problem = registry.get_case(case)
    x = np.linspace(0.0, 1.0, 7)[:, None]
    y = np.linspace(0.0, 1.0, 7)[::-1, None]
    times = 0.003 + np.arange(5)[None, :] * 1.7e-4
    fields = [problem.exact] + [c.flux_in for c in problem.boundaries.values() if c.kind == "neumann"]
    for f in fields:
        block = f(x, y, times)
        assert block.shape == (7, 5)
        for k in range(5):
            assert np.array_equal(block[:, k], f(x[:, 0], y[:, 0], float(times[0, k])))


def _points(dim: int) -> np.ndarray:
    return np.random.default_rng(dim).uniform(0.0, 1.0, (40, dim))


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("text", ["3*y*x**2*(t + 1)/10 + 1 + exp(-t)*sin(2*x + y) + cos(2*x + y)*exp(-t)",
                                  "450 + 120*exp(-t/8000)*sin(2/5)", "where(x < 0.5, z + t, -y*t) + 2"])
def test_a_field_at_fixed_points_has_the_bits_of_field_at(dim, text):
    """``FieldAtPoints`` computes an expression's parts that do not depend on t once; its value at
    each time, and its block of times, are those of ``Field.at`` to the bit (exact equality; a
    source with spatial parts, a field of t alone, and one with z, in 1D, 2D and 3D)."""
    from sphfdm.core.problem import Field, FieldAtPoints
    field, points = Field.expression(text), _points(dim)
    at = FieldAtPoints(field, points)
    times = np.array([0.0, 0.37, 2.5, 1e4])
    block = at.block(times)
    assert block.shape == (len(points), len(times))
    for k, t in enumerate(times):
        expected = field.at(points, t)
        assert at(t).tolist() == expected.tolist() and block[:, k].tolist() == expected.tolist()


def test_a_field_of_python_functions_at_fixed_points():
    """A field of functions that take a scalar t only is evaluated once per time in a block, and a
    field constant in time once (its value a fresh copy each time)."""
    import math
    from sphfdm.core.problem import Field, FieldAtPoints
    scalar_t = Field.function(lambda x, y, t, z=None: x * math.exp(-t) + y, "scalar t")
    points = _points(2)
    at = FieldAtPoints(scalar_t, points)
    assert at.block(np.array([0.0, 1.0])).tolist() == np.stack([scalar_t.at(points, 0.0), scalar_t.at(points, 1.0)],
                                                               axis=1).tolist()
    constant = FieldAtPoints(Field.expression("x + 2*y"), points)
    first = constant(0.0)
    first[:] = 0.0
    assert constant(5.0).tolist() == Field.expression("x + 2*y").at(points, 5.0).tolist()


@pytest.mark.parametrize("case, key, field", case_fields(lambda f: getattr(f, "at_points", None) is not None), ids=lambda v: str(v)[:30])
def test_a_fields_own_at_points_has_the_bits_of_field_at(case, key, field):
    """A case's own ``at_points`` (its parts without t computed once) gives the bits of
    ``Field.at`` at every time, alone and in a block (exact equality)."""
    from sphfdm.core.problem import FieldAtPoints
    lo, hi = np.array(registry.get_case(case).domain.bounds[:2]), np.array(registry.get_case(case).domain.bounds[2:])
    points = lo + (hi - lo) * np.random.default_rng(3).uniform(0.05, 0.95, (60, 2))
    at, times = FieldAtPoints(field, points), np.array([0.0, 0.01, 0.05])
    block = at.block(times)
    for k, t in enumerate(times):
        assert at(t).tolist() == field.at(points, t).tolist() == block[:, k].tolist()
