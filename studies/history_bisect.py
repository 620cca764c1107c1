"""``sphfdm history bisect``: git's own ``git bisect run`` over one run family.

``prepare`` writes the check script (a copy of ``history_check``, which imports nothing of the
package) and its configuration into a new temporary folder, and returns the commands; ``run``
runs them in the repository: ``git bisect start BAD GOOD``, ``git bisect run python check.py
config.json``, ``git bisect reset``. At each commit the script runs the family from the checked-out
tree itself (nothing is installed) and exits 0 (good), 1 (bad: a step by the rule of
``history_check``) or 125 (skip: the family does not run there).
"""
from __future__ import annotations

import json
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

from . import history_check
from .history import HistoryError


def _git(repo: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True)


def repository(start: Path) -> Path:
    """The top of the git work tree holding ``start``, else a HistoryError."""
    done = _git(start, "rev-parse", "--show-toplevel")
    if done.returncode != 0:
        raise HistoryError(f"history bisect: {start} is not in a git repository")
    return Path(done.stdout.strip())


def resolve(repo: Path, commit: str, flag: str) -> str:
    """The full hash of ``commit`` in ``repo``, else a HistoryError naming ``flag``."""
    done = _git(repo, "rev-parse", "--verify", "--quiet", f"{commit}^{{commit}}")
    if done.returncode != 0 or not done.stdout.strip():
        raise HistoryError(f"{flag} {commit!r}: no such commit in {repo}")
    return done.stdout.strip()


def prepare(repo: Path, good: str, bad: str, case: str, method: str, levels: list[int], options: dict,
            rtol: float) -> tuple[Path, list[list[str]]]:
    """(the folder of the check script, the git commands to run in ``repo``)."""
    good_hash, bad_hash = resolve(repo, good, "--good"), resolve(repo, bad, "--bad")
    if good_hash == bad_hash:
        raise HistoryError("history bisect: --good and --bad are the same commit")
    if _git(repo, "merge-base", "--is-ancestor", good_hash, bad_hash).returncode != 0:
        raise HistoryError(f"history bisect: --good {good} is not an ancestor of --bad {bad}")
    folder = Path(tempfile.mkdtemp(prefix="sphfdm-bisect-"))
    script = folder / "check.py"
    script.write_text(Path(history_check.__file__).read_text())
    config = folder / "config.json"
    config.write_text(json.dumps({"case": case, "method": method, "levels": sorted(levels), "options": options,
                                  "good": good_hash, "rtol": rtol}, indent=1))
    commands = [["git", "bisect", "start", bad_hash, good_hash],
                ["git", "bisect", "run", sys.executable, str(script), str(config)],
                ["git", "bisect", "reset"]]
    return folder, commands


def script_text(repo: Path, commands: list[list[str]]) -> str:
    return f"cd {shlex.quote(str(repo))}\n" + "\n".join(shlex.join(c) for c in commands) + "\n"


def run(repo: Path, commands: list[list[str]]) -> tuple[str | None, str]:
    """Run the bisect in ``repo``; (the first bad commit or None, git bisect run's output). The
    bisect is always reset, also when it fails."""
    if _git(repo, "status", "--porcelain", "--untracked-files=no").stdout.strip():
        raise HistoryError(f"history bisect --run: {repo} has uncommitted changes: commit or stash them first")
    start, bisect, reset = commands
    done = subprocess.run(start, cwd=repo, capture_output=True, text=True)
    if done.returncode != 0:
        raise HistoryError(f"git bisect start: {done.stderr.strip().splitlines()[-1] if done.stderr.strip() else 'failed'}")
    try:
        out = subprocess.run(bisect, cwd=repo, capture_output=True, text=True)
        text = out.stdout + out.stderr
        first = None
        for line in text.splitlines():
            if line.endswith(" is the first bad commit"):
                first = line.split()[0]
        return first, text
    finally:
        subprocess.run(reset, cwd=repo, capture_output=True, text=True)
