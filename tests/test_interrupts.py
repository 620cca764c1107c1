"""An interrupt ends any command quietly and promptly: SIGINT (Ctrl-C, sent to the whole process
group) or SIGTERM during a pool study stops it within 5 s with exit 130 or 143 and no traceback
from the coordinator or its workers, the runs already written are kept and the next study resumes
them; a SIGINT while the command is still importing ends it the same way (``sphfdm.launcher``).

The commands run in their own session, so that a signal to the process group reaches exactly the
command and its workers, and the group can be checked empty afterwards. Their stderr is one pipe
that the workers inherit, so it holds what every process of the study printed.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sphfdm.studies.store import ResultStore
from sphfdm.studies.suites import load_study_file

PROMPT = 5.0
"""Seconds an interrupted command may take to exit."""

STUDY = '''name = "interrupt-me"
cases = ["robin-2d"]
methods = ["sph-fdm"]
levels = [17, 33, 65, 257]
[options]
kappa = [1.2, 1.5]
'''
"""Eight runs: short ones that finish first, and two at n = 257 (seconds each) that are still in
flight when the signal comes; a coordinator that waited for them would miss the 5 s bound."""

COMMAND = [str(Path(sys.executable).parent / "sphfdm")]


def _start(args, cwd) -> subprocess.Popen:
    return subprocess.Popen(args, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _interrupt(proc: subprocess.Popen, signum: int, group: bool) -> tuple[float, str]:
    """Send ``signum`` (to the process group, as Ctrl-C does, or to the command alone, as
    ``timeout`` and ``kill`` do); (seconds until the command exited, stderr of every process)."""
    sent = time.monotonic()
    (os.killpg if group else os.kill)(proc.pid, signum)
    try:
        proc.wait(timeout=60)
    finally:
        elapsed = time.monotonic() - sent
        _, err = proc.communicate(timeout=30)  # returns once every process holding the pipe is gone
    return elapsed, err


def _group_gone(pgid: int) -> bool:
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


def _assert_quiet(err: str) -> None:
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "sphfdm: interrupted" in err, err


def _records(store_dir: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in (store_dir / "records").glob("*.json")}


@pytest.mark.parametrize("signum, group, code", [(signal.SIGINT, True, 130), (signal.SIGTERM, False, 143)],
                         ids=["ctrl-c-to-the-group", "sigterm-to-the-coordinator"])
def test_an_interrupted_pool_study_ends_quietly_and_resumes(tmp_path, signum, group, code):
    study_file = tmp_path / "study.toml"
    study_file.write_text(STUDY)
    total = len(load_study_file(study_file).runs)
    store_dir = tmp_path / "store"
    args = [*COMMAND, "study", "--study-file", str(study_file), "--store", str(store_dir), "--workers", "2"]
    proc = _start(args, tmp_path)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and len(_records(store_dir)) < 3 and proc.poll() is None:
        time.sleep(0.05)
    elapsed, err = _interrupt(proc, signum, group)
    assert proc.returncode == code, err
    assert elapsed < PROMPT, f"took {elapsed:.1f} s to exit"
    _assert_quiet(err)
    assert _group_gone(proc.pid), "a worker outlived the interrupted study"
    kept = _records(store_dir)
    assert 3 <= len(kept) < total, "the interrupt should land mid-study"
    assert ResultStore(store_dir).scan() == []  # nothing half-written

    resumed = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    after = _records(store_dir)
    assert len(after) == total
    assert all(after[name] == mtime for name, mtime in kept.items())  # the finished runs were skipped
    assert f"[{total - len(kept):>4}/{total - len(kept)}]" in resumed.stderr  # only the others ran


def _handling_installed(pid: int) -> bool:
    """Whether the process catches SIGTERM: the launcher's handling is in place (Python itself
    catches only SIGINT)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:")), 16)
    return bool(caught >> (signal.SIGTERM - 1) & 1)


@pytest.mark.parametrize("command", [COMMAND, [sys.executable, "-m", "sphfdm"]], ids=["sphfdm", "python-m-sphfdm"])
def test_a_sigint_while_importing_ends_quietly(tmp_path, command):
    """The delays count from the moment the launcher's handling is in place, found in
    /proc/PID/status (not from the start: before it, the interpreter and the editable install's
    path finder are still starting, which no code of the package can reach; 0.05 s after start is
    inside that window on a loaded machine). Until about 1 s the command is still importing numpy,
    scipy and the solvers; robin-2d at n = 257 then runs for seconds, so each signal lands before
    the command could end by itself."""
    for delay in (0.0, 0.05, 0.2, 0.5, 1.0):
        proc = _start([*command, "run", "robin-2d", "--n", "257"], tmp_path)
        deadline = time.monotonic() + 60
        while not _handling_installed(proc.pid) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.002)
        assert proc.poll() is None and _handling_installed(proc.pid), "the launcher never installed its handling"
        time.sleep(delay)
        elapsed, err = _interrupt(proc, signal.SIGINT, group=False)
        assert proc.returncode == 130, (delay, err)
        assert elapsed < PROMPT, (delay, elapsed)
        _assert_quiet(err)
