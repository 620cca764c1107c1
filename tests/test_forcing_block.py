"""Time-dependent forcing evaluated for a block of step times at once gives the same solution,
bit for bit, as one evaluation per step (the same times t0 + k dt, the same elementwise values)."""
import numpy as np
import pytest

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
