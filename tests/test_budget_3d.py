"""The budget in 3D: runs are estimated from the measured 3D per-unknown costs
(``core.budget.BYTES_PER_UNKNOWN_3D``, ``BYTES_PER_UNKNOWN_IMPLICIT_3D``) and one that would not
fit is refused up front, in one line, with the estimate; ``--max-memory`` overrides it. The 1D
and 2D estimates keep their constants.
"""
import json
import subprocess
import sys

import pytest

from sphfdm import registry
from sphfdm.core import budget
from sphfdm.core.registry import get_case

from test_cli_guards import one_line_error


def estimate(case: str, n: int, method: str = "sph-fdm", **options):
    return budget.estimate_run(registry.get_method(method), get_case(case), n, options)


@pytest.mark.parametrize("scheme, per_unknown", [("explicit", budget.BYTES_PER_UNKNOWN_3D),
                                                 ("cn", budget.BYTES_PER_UNKNOWN_IMPLICIT_3D)])
def test_3d_runs_are_estimated_with_the_3d_costs(scheme, per_unknown):
    """n = 65 on the unit cube: 65^3 unknowns at the 3D cost of the scheme."""
    est = estimate("dirichlet-3d", 65, scheme=scheme)
    assert est.unknowns == pytest.approx(65 ** 3, rel=1e-12)
    assert est.memory_bytes == pytest.approx(65 ** 3 * per_unknown, rel=1e-12)


def test_2d_and_1d_estimates_are_unchanged():
    """The 2D and 1D constants (4 KiB explicit, 10 KiB implicit) and their estimates at the levels
    ``test_cli_guards`` quotes: 2D CN at n = 1001 is 9.56 GiB."""
    assert (budget.BYTES_PER_UNKNOWN, budget.BYTES_PER_UNKNOWN_IMPLICIT) == (4096, 10240)
    assert estimate("robin-2d", 1001, scheme="cn").memory_bytes / budget.GIB == pytest.approx(9.5558, abs=1e-4)
    assert estimate("robin-2d", 1001).memory_bytes == pytest.approx(1001 ** 2 * 4096, rel=1e-12)
    assert estimate("dirichlet-1d", 1001).memory_bytes == pytest.approx(1001 * 4096, rel=1e-12)


def test_the_3d_costs_exceed_the_2d_ones():
    """A 3D row holds 57 entries against 21 in 2D: the 2D constant would underestimate the
    measured 4.2 KiB per unknown of an explicit 3D assembly; the implicit one keeps twice the
    largest implicit peak measured (fem-p1 CN, 11.3 KiB per unknown at 65^3)."""
    assert budget.BYTES_PER_UNKNOWN_3D > 4.2 * 1024 > budget.BYTES_PER_UNKNOWN
    assert budget.BYTES_PER_UNKNOWN_IMPLICIT_3D > 2 * 11.3 * 1024  # fem-p1 CN at 65^3, twice over


def test_a_3d_run_that_does_not_fit_is_refused_in_one_line(capsys):
    """257^3 (1.7e7 unknowns) at 6 KiB: about 97 GiB, over an 8 GiB limit; before any solve."""
    line = one_line_error(capsys, ["run", "dirichlet-3d", "--n", "257", "--max-memory", "8"])
    assert "would need about 1.7e+07 unknowns, 97.1 GiB" in line and "--max-memory" in line


def test_max_memory_overrides_the_3d_refusal(capsys):
    """With --max-memory above the estimate the memory check passes; the steps limit then refuses
    it (so no 257^3 run starts): the refusal names --max-steps, not --max-memory."""
    line = one_line_error(capsys, ["run", "dirichlet-3d", "--n", "257", "--max-memory", "200", "--max-steps", "10"])
    assert "--max-steps" in line and "over the memory limit" not in line


def test_128_cubed_explicit_is_over_8_gib():
    """The issue's 128^3 explicit run is estimated above 8 GiB: its assembly was measured over
    8 GB (docs/performance.md), so the default limit of a machine with less than 24 GB free refuses it."""
    assert estimate("robin-3d", 128).memory_bytes > 8 * budget.GIB


CHILD = r"""
import json, resource, sys
from sphfdm import registry
from sphfdm.core.registry import get_case
registry.methods()
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
registry.solve(get_case(sys.argv[1]), int(sys.argv[2]), sys.argv[3], scheme=sys.argv[4])
print(json.dumps({"used": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - base}))
"""


@pytest.mark.parametrize("case, n, method, scheme", [("robin-3d", 33, "sph-fdm", "explicit"),
                                                     ("robin-3d", 17, "sph-fdm", "cn"),
                                                     ("robin-3d", 17, "fem-p1", "cn")])
def test_the_3d_estimate_bounds_the_measured_peak(case, n, method, scheme):
    """The peak memory of a run above the interpreter (ru_maxrss of a fresh child) is below its
    estimate: the constants are upper bounds, not fits. A first child at n = 9 fills numba's cache,
    so that the measured child loads the compiled kernels instead of compiling them (on a fresh
    checkout LLVM's compilation alone peaks above the estimate of a 17^3 run). A run whose peak stays
below the interpreter's import peak measures 0 (seen on a fresh checkout): still within the bound."""
    for level in (9, n):
        out = subprocess.run([sys.executable, "-c", CHILD, case, str(level), method, scheme], capture_output=True,
                             text=True, check=True, timeout=600)
    used = json.loads(out.stdout.strip().splitlines()[-1])["used"]
    assert 0 <= used < estimate(case, n, method, scheme=scheme).memory_bytes
