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
