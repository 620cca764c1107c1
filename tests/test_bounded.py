"""``core.bounded.run_bounded``: work of unknown cost in a forked child, within a wall-time and a
memory limit. It is what bounds the manufactured derivation (tests/test_manufactured.py holds the
issue's reproductions); here, the mechanism itself.
"""
import os
import time

import pytest
from sphfdm.core.bounded import LimitExceeded, run_bounded
from sphfdm.core.manufactured import ManufactureError


def _spin(seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


def _grow() -> list:
    chunks = []
    while True:
        chunks.append(bytearray(16 * 1024 * 1024))


def test_the_answer_comes_back_and_the_child_is_gone():
    before = os.getpid()
    answer, child = run_bounded(lambda a, b: (a + b, os.getpid()), 2, 3, seconds=10, megabytes=100)
    assert answer == 5 and os.getpid() == before and child != before
    with pytest.raises(ChildProcessError):  # reaped: no zombie left (asked of this child alone: the test
        os.waitpid(child, os.WNOHANG)       # process may have other children, e.g. under pytest-xdist)


def test_an_exception_of_the_work_is_raised_again_with_its_fields():
    """A ManufactureError keeps its key and message across the process boundary (it pickles)."""
    def fail():
        raise ManufactureError("manufactured.T", "no")
    with pytest.raises(ManufactureError) as err:
        run_bounded(fail, seconds=10, megabytes=100)
    assert (err.value.key, err.value.message) == ("manufactured.T", "no")


def test_work_over_the_time_limit_is_stopped_at_the_limit():
    start = time.monotonic()
    with pytest.raises(LimitExceeded, match="took longer than 0.5 s") as err:
        run_bounded(_spin, 60, seconds=0.5, megabytes=100)
    assert err.value.limit == "time"
    assert time.monotonic() - start < 5


def test_work_over_the_memory_limit_is_stopped():
    """The child may use ``megabytes`` beyond what it shares with the parent, no more."""
    start = time.monotonic()
    with pytest.raises(LimitExceeded) as err:
        run_bounded(_grow, seconds=30, megabytes=200)
    assert err.value.limit == "memory"
    assert time.monotonic() - start < 20
    assert run_bounded(lambda: len(bytearray(100 * 1024 * 1024)), seconds=30, megabytes=200) == 100 * 1024 * 1024
