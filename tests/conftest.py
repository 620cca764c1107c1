"""Test-session rules shared by every test file."""
import pytest


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config):
    """A benchmark run (``--benchmark-only``) runs in one process: the default ``-n 2`` of
    pyproject.toml would spread it over xdist workers, under which pytest-benchmark does not
    time anything (and two benchmarks would share the two cores)."""
    if config.getoption("benchmark_only", False) and config.getoption("numprocesses", None):
        config.option.numprocesses = 0
        config.option.dist = "no"
