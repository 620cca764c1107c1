"""``sphfdm history bisect --run`` finds a planted bad commit in a throwaway git repository.

The repository holds a copy of the package's sources over four commits: a good one, an edit of a
comment, the planted defect (the closure band switched off in ``core/defects.py``, so sph-fdm's
order on dirichlet-1d drops from 2 to below 1), and another comment. Git's own bisect, run with
the check script, must name the planted commit; the check runs each commit from its own tree.
"""
import subprocess
from pathlib import Path

import pytest
from helpers import copy_sources

from sphfdm.studies.cli import main

PLANT = ('os.environ.get(ENV, "")', '"no-fdm-band"')


def _git(repo: Path, *args: str) -> str:
    env = {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
           "GIT_COMMITTER_EMAIL": "t@t", "PATH": "/usr/bin:/bin"}
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True,
                          env=env).stdout.strip()


def _commit(repo: Path, message: str) -> str:
    _git(repo, "add", "-A")
    _git(repo, "commit", "-q", "-m", message)
    return _git(repo, "rev-parse", "HEAD")


@pytest.fixture(scope="module")
def repo(tmp_path_factory):
    repo = tmp_path_factory.mktemp("bisect") / "repo"
    repo.mkdir()
    copy_sources(repo)
    _git(repo, "init", "-q")
    commits = [_commit(repo, "good")]
    with open(repo / "solver" / "sph.py", "a") as fh:
        fh.write("# a comment\n")
    commits.append(_commit(repo, "comment"))
    defects = repo / "core" / "defects.py"
    text = defects.read_text()
    assert PLANT[0] in text
    defects.write_text(text.replace(PLANT[0], PLANT[1]))
    commits.append(_commit(repo, "planted"))
    with open(repo / "solver" / "sph.py", "a") as fh:
        fh.write("# another comment\n")
    commits.append(_commit(repo, "comment again"))
    return repo, commits


def test_bisect_finds_the_planted_commit(repo, capsys):
    path, commits = repo
    code = main(["history", "bisect", "--repo", str(path), "--good", commits[0], "--bad", commits[-1],
                 "--case", "dirichlet-1d", "--method", "sph-fdm", "--level", "11", "--level", "21",
                 "--level", "41", "--run"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"first bad commit: {commits[2]}" in out
    assert _git(path, "rev-parse", "HEAD") == commits[-1]  # the bisect was reset


def test_bisect_prints_the_commands_without_run(repo, capsys):
    path, commits = repo
    assert main(["history", "bisect", "--repo", str(path), "--good", commits[0], "--bad", commits[-1],
                 "--case", "dirichlet-1d", "--method", "sph-fdm", "--level", "11", "--level", "21"]) == 0
    out = capsys.readouterr().out
    assert f"git bisect start {commits[-1]} {commits[0]}" in out and "git bisect run" in out


@pytest.mark.parametrize("args, message", [
    (["--good", "nosuchcommit", "--bad", "HEAD"], "--good 'nosuchcommit': no such commit"),
    (["--good", "HEAD", "--bad", "HEAD"], "the same commit"),
    (["--good", "HEAD", "--bad", "HEAD~3"], "is not an ancestor"),
])
def test_bad_commits_are_one_line_and_exit_2(repo, capsys, args, message):
    path, _ = repo
    code = main(["history", "bisect", "--repo", str(path), *args, "--case", "dirichlet-1d", "--method", "sph-fdm",
                 "--level", "11", "--level", "21"])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
