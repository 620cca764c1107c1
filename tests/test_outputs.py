"""Outputs never clobber: every file the command line writes goes through core.files, which
refuses links, devices, FIFOs, directories and the command's own inputs before any work, creates
files with the umask's permissions, and leaves the old file whole when a write fails.

The behaviour is the process's (exit status, stderr, what is left on disk), so most tests run
``python -m sphfdm`` in a subprocess.
"""
import json
import os
import resource
import stat
import subprocess
import sys

import pytest

from sphfdm.core.files import OutputError, atomic_write, check_output_target, check_outputs

STUDY = 'name = "out"\ncases = ["dirichlet-1d"]\nmethods = ["sph-fdm"]\nlevels = [11, 21, 41]\n'
GATES = '[[gate]]\ncase = "dirichlet-1d"\nmethod = "sph-fdm"\nmin_order = 1.5\nmax_error_ratio = 1.5\n'


def sphfdm(*args, cwd=None, preexec_fn=None, stdout=subprocess.PIPE) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sphfdm", *map(str, args)], stdout=stdout, stderr=subprocess.PIPE,
                          text=True, cwd=cwd, preexec_fn=preexec_fn)


def one_line_error(proc: subprocess.CompletedProcess) -> str:
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("sphfdm: error: "), proc.stderr
    return lines[0]


@pytest.fixture(scope="module")
def small_store(tmp_path_factory):
    """A store of dirichlet-1d with sph-fdm at n = 11, 21, 41, and a gates file."""
    work = tmp_path_factory.mktemp("outputs")
    (work / "study.toml").write_text(STUDY)
    (work / "gates.toml").write_text(GATES)
    proc = sphfdm("study", "--study-file", work / "study.toml", "--store", work / "store", "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    return work


# -- the target rule ----------------------------------------------------------------------------

def test_a_symlinked_save_is_refused_and_both_files_stay(tmp_path):
    """The issue's reproduction: `--save link.csv` used to replace the link by a new file."""
    target, link = tmp_path / "target.csv", tmp_path / "link.csv"
    target.write_text("kept\n")
    link.symlink_to(target.name)
    line = one_line_error(sphfdm("run", "dirichlet-1d", "--n", "11", "--save", "link.csv", cwd=tmp_path))
    assert "symbolic link" in line and "--save" in line
    assert link.is_symlink() and target.read_text() == "kept\n"


def test_a_fifo_is_refused_before_the_solve(tmp_path):
    """A FIFO (like /dev/null, which as root was replaced) is no output: refused, left in place."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    line = one_line_error(sphfdm("run", "dirichlet-1d", "--n", "11", "--save", fifo))
    assert "FIFO" in line
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


@pytest.mark.parametrize("path, needle", [("/dev/null", "character device"), ("/dev/full", "character device"),
                                          ("-", "not stdout"), (".", "directory")])
def test_devices_directories_and_dash_are_no_targets(path, needle):
    with pytest.raises(OutputError, match=needle):
        check_output_target(path, "--save")


def test_atomic_write_refuses_a_link_too(tmp_path):
    """The rule is in the writer itself, so that no output (the store's too) can skip it."""
    (tmp_path / "real").write_text("kept")
    (tmp_path / "link").symlink_to("real")
    with pytest.raises(OutputError, match="symbolic link"):
        atomic_write(tmp_path / "link", lambda fh: fh.write(b"new"))
    assert (tmp_path / "real").read_text() == "kept" and (tmp_path / "link").is_symlink()


# -- an output is no input ------------------------------------------------------------------------

def test_the_case_file_is_not_overwritten_by_save(tmp_path):
    """`run --case-file c.toml --save c.toml` replaced the case file with CSV; also through a
    hard link and a symbolic link to the case file."""
    from helpers import sine_slab_toml

    case = tmp_path / "c.toml"
    case.write_text(sine_slab_toml())
    os.link(case, tmp_path / "hard.toml")
    (tmp_path / "soft.toml").symlink_to("c.toml")
    for case_arg, save in (("c.toml", "c.toml"), ("c.toml", "hard.toml"), ("soft.toml", "c.toml")):
        line = one_line_error(sphfdm("run", "--case-file", case_arg, "--n", "11", "--save", save, cwd=tmp_path))
        assert "also the input --case-file" in line
    assert case.read_text() == sine_slab_toml()


def test_two_outputs_on_one_path_are_refused(tmp_path):
    line = one_line_error(sphfdm("run", "stefan-1d", "--n", "11", "--save", "f.csv", "--save-front", "f.csv",
                                 cwd=tmp_path))
    assert "--save-front" in line and "also the output --save" in line
    assert not (tmp_path / "f.csv").exists()


def test_check_outputs_compares_resolved_paths(tmp_path):
    (tmp_path / "sub").mkdir()
    with pytest.raises(OutputError, match="also the output"):
        check_outputs({"--a": tmp_path / "x", "--b": tmp_path / "sub" / ".." / "x"})


# -- umask --------------------------------------------------------------------------------------

def _umask_027():
    os.umask(0o027)


def test_every_output_kind_gets_the_umask_permissions(small_store, tmp_path):
    """Files are created 0666 & ~umask (0640 under umask 027), like any Unix tool; they were 0600."""
    store = small_store / "store"
    key = next(json.loads(p.read_text())["key"] for p in (store / "records").glob("*.json")
               if json.loads(p.read_text())["n"] == 41 and json.loads(p.read_text())["case"] == "dirichlet-1d")
    commands = [
        ("run", "dirichlet-1d", "--n", "11", "--save", tmp_path / "f.csv"),
        ("run", "stefan-1d", "--n", "41", "--save-front", tmp_path / "front.csv"),
        ("export", "--store", store, "--case", "dirichlet-1d", "--method", "sph-fdm", "--level", "41",
         "--out", tmp_path / "f.vtu"),
        ("export", "--store", store, "--case", "dirichlet-1d", "--method", "sph-fdm", "--level", "41",
         "--format", "xdmf", "--out", tmp_path / "f.xdmf"),
        ("report", "--store", store, "--format", "html", "--out", tmp_path / "report"),
        ("gate", "--store", store, "--gates", small_store / "gates.toml", "--baseline", tmp_path / "b.json",
         "--update-baseline"),
        ("gate", "--store", store, "--gates", small_store / "gates.toml", "--baseline", tmp_path / "b.json",
         "--json", tmp_path / "g.json", "--junit", tmp_path / "g.xml"),
        ("study", "--study-file", small_store / "study.toml", "--store", tmp_path / "s", "--workers", "1"),
    ]
    for argv in commands:
        proc = sphfdm(*argv, preexec_fn=_umask_027)
        assert proc.returncode == 0, (argv, proc.stderr)
    written = [tmp_path / name for name in ("f.csv", "front.csv", "f.vtu", "f.xdmf", "b.json", "g.json", "g.xml")]
    written += sorted((tmp_path / "report").iterdir())
    written += [p for sub in ("records", "fields", "studies") for p in (tmp_path / "s" / sub).iterdir()]
    assert {p.name.split(".")[-1] for p in written} >= {"csv", "vtu", "xdmf", "json", "xml", "html", "npz"}
    for path in written:
        assert stat.S_IMODE(path.stat().st_mode) == 0o640, path
    assert key in {p.stem for p in (store / "fields").iterdir()}


# -- failed writes --------------------------------------------------------------------------------

def _no_file_growth():
    """`ulimit -f 0`: writing any byte to a file fails with EFBIG (Python ignores SIGXFSZ)."""
    resource.setrlimit(resource.RLIMIT_FSIZE, (0, 0))


def test_update_baseline_under_a_file_size_limit_keeps_the_old_baseline(small_store, tmp_path):
    """Under `ulimit -f 0` the baseline became 0 bytes; now the old one stays whole, no temporary."""
    baseline = tmp_path / "b.json"
    args = ("gate", "--store", small_store / "store", "--gates", small_store / "gates.toml", "--baseline", baseline)
    assert sphfdm(*args, "--update-baseline").returncode == 0
    before = baseline.read_bytes()
    line = one_line_error(sphfdm(*args, "--update-baseline", preexec_fn=_no_file_growth))
    assert "cannot write" in line and str(baseline) in line
    assert baseline.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["b.json"]


def test_gate_json_that_cannot_be_written_is_exit_2(small_store, tmp_path):
    """`gate --json /dev/full` exited 1 after "1 passed": a device is refused before the checks,
    and a write that fails after the table (a file size limit) is exit 2, not the gate's verdict."""
    args = ("gate", "--store", small_store / "store", "--gates", small_store / "gates.toml",
            "--baseline", tmp_path / "b.json")
    assert sphfdm(*args, "--update-baseline").returncode == 0
    refused = sphfdm(*args, "--json", "/dev/full")
    assert "character device" in one_line_error(refused) and refused.stdout == ""
    failed = sphfdm(*args, "--json", tmp_path / "g.json", preexec_fn=_no_file_growth)
    assert "cannot write" in one_line_error(failed) and "passed" in failed.stdout
    assert not (tmp_path / "g.json").exists()


def test_save_on_a_full_disk_is_one_line(tmp_path, monkeypatch):
    """A write that fails in the writer (ENOSPC here) is an OutputError naming the path; the
    target is untouched and no temporary is left."""
    target = tmp_path / "f.csv"
    target.write_text("old")

    def full(fh):
        raise OSError(28, "No space left on device")

    with pytest.raises(OutputError, match="f.csv: cannot write: No space left on device"):
        atomic_write(target, full)
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["f.csv"]


# -- stdout ---------------------------------------------------------------------------------------

def test_stdout_to_dev_full_is_one_line():
    with open("/dev/full", "w") as full:
        proc = sphfdm("run", "dirichlet-1d", "--n", "11", "--json", stdout=full)
    assert "cannot write to stdout" in one_line_error(proc)


@pytest.mark.parametrize("argv", [("cases",), ("methods",), ("run", "dirichlet-1d", "--n", "11")])
def test_a_closed_stdout_pipe_ends_quietly(argv):
    """`sphfdm cases | head -1` printed a BrokenPipeError traceback: now a quiet exit 141 (128 +
    SIGPIPE), nothing on stderr, not even "Exception ignored" at interpreter exit."""
    proc = subprocess.Popen([sys.executable, "-m", "sphfdm", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    proc.stdout.close()  # the reader is gone before the first line
    err = proc.stderr.read()
    assert proc.wait() == 141 and err == "", err
