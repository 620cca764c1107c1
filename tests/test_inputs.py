"""Reads are bounded (``core.inputs``): every case, study, gates and baseline file goes through one
reader that refuses what is not a regular UTF-8 file of bounded size, and one TOML loader that
refuses deep nesting, each in one line. Without it a symlink to /dev/zero is read forever, a FIFO
blocks, 5 000 ``[`` raise RecursionError, and a study file that is a directory, not UTF-8 or
unreadable is a traceback.
"""
import os
import threading

import pytest
from helpers import sine_slab_toml
from sphfdm.core.inputs import MAX_INPUT_BYTES, MAX_TOML_DEPTH, InputError, load_toml_file, parse_toml, read_text_file
from sphfdm.studies import cli

STUDY = 'cases = ["dirichlet-1d"]\nmethods = ["sph-fdm"]\nlevels = [11]\n'
GATES = '[[gate]]\ncase = "robin-1d"\nmethod = "sph-fdm"\nmin_order = 1.8\n'


def one_error_line(capsys, argv) -> str:
    """``cli.main(argv)`` exits 2 with exactly one line ``sphfdm: error: ...`` and no traceback."""
    code = cli.main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("sphfdm: error:") and "Traceback" not in err, err
    return err


def within(seconds: float, function, *args):
    """``function(*args)`` in a thread that must end within ``seconds`` (an unbounded read of
    /dev/zero, or an open of a FIFO, would never end)."""
    box = {}

    def call():
        try:
            box["value"] = function(*args)
        except Exception as err:  # noqa: BLE001 - handed back to the test
            box["error"] = err
    thread = threading.Thread(target=call, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"{function.__name__} did not return within {seconds} s"
    if "error" in box:
        raise box["error"]
    return box["value"]


# --- the reader ---------------------------------------------------------------------------------

def test_a_regular_file_and_a_symlink_to_one_are_read(tmp_path):
    path = tmp_path / "a.toml"
    path.write_text("x = 'é'\n", encoding="utf-8")
    (tmp_path / "link.toml").symlink_to(path)
    assert read_text_file(path, "case file") == read_text_file(tmp_path / "link.toml", "case file") == "x = 'é'\n"


def test_a_symlink_to_dev_zero_is_refused_at_once(tmp_path):
    """The issue's reproduction: it was read forever (and filled the memory)."""
    link = tmp_path / "zero.toml"
    link.symlink_to("/dev/zero")
    with pytest.raises(InputError, match="zero.toml: is a character device, not a case file"):
        within(5, read_text_file, link, "case file")


def test_a_fifo_is_refused_without_blocking(tmp_path):
    """Opening a FIFO for reading blocks until a writer comes: the reader never opens one."""
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="is a FIFO"):
        within(5, read_text_file, fifo, "study file")


@pytest.mark.parametrize("make, message", [
    (lambda p: p.mkdir(), "is a directory, not a gates file"),
    (lambda p: p.write_bytes(b'name = "\xff\xfe"\n'), "not a UTF-8 text file"),
    (lambda p: p.write_bytes(b"x" * 101), "larger than 100 bytes"),
    (lambda p: None, "no such gates file"),
    (lambda p: p.symlink_to(p), "cannot read the gates file: Too many levels of symbolic links"),
])
def test_what_is_not_a_small_utf8_file_is_one_line(tmp_path, make, message):
    path = tmp_path / "g.toml"
    make(path)
    with pytest.raises(InputError, match=message) as err:
        read_text_file(path, "gates file", max_bytes=100)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_a_file_at_the_limit_is_read(tmp_path):
    path = tmp_path / "g.toml"
    path.write_bytes(b"x" * 100)
    assert len(read_text_file(path, "gates file", max_bytes=100)) == 100


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads a file of mode 000")
def test_an_unreadable_file_is_one_line(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(STUDY)
    path.chmod(0)
    with pytest.raises(InputError, match="cannot read the study file: Permission denied"):
        read_text_file(path, "study file")


# --- the TOML loader ----------------------------------------------------------------------------

@pytest.mark.parametrize("text", ["x = " + "[" * 5000 + "]" * 5000, "x = " + "{a = " * 5000 + "1" + "}" * 5000,
                                  "x = " + "[" * (MAX_TOML_DEPTH + 1) + "]" * (MAX_TOML_DEPTH + 1)])
def test_deeply_nested_toml_is_one_line_not_a_recursion_error(text):
    """5 000 ``[`` gave a RecursionError from tomllib; anything deeper than MAX_TOML_DEPTH is
    refused too, so that no later step recurses on it."""
    with pytest.raises(InputError, match=f"nested more than {MAX_TOML_DEPTH} levels deep"):
        parse_toml(text, "deep.toml")


def test_nesting_within_the_limit_and_the_projects_own_files_load():
    depth = MAX_TOML_DEPTH - 1  # the top table is one level
    assert parse_toml("x = " + "[" * depth + "]" * depth, "ok.toml")
    from sphfdm.studies import gate, suites
    assert load_toml_file(gate.DEFAULT_GATES, "gates file")["gate"]
    assert load_toml_file(suites.Path(suites.__file__).parent / "disorder.toml", "study file")["cases"]


def test_a_syntax_error_is_one_line():
    with pytest.raises(InputError, match=r"bad.toml: invalid TOML: .*line 2") as err:
        parse_toml("a = 1\n[[gate]\n", "bad.toml")
    assert "\n" not in str(err.value)


# --- every command that reads such a file ---------------------------------------------------------

def _zero(tmp_path, name):
    link = tmp_path / name
    link.symlink_to("/dev/zero")
    return link


def test_every_input_file_that_is_dev_zero_is_one_line(tmp_path, capsys):
    """Case, study, gates and baseline files: the issue's symlink to /dev/zero, through the CLI."""
    store = tmp_path / "S"
    gates = tmp_path / "gates.toml"
    gates.write_text(GATES)
    for argv, what in [(["run", "--case-file", _zero(tmp_path, "c.toml"), "--n", "11"], "case file"),
                       (["study", "--study-file", _zero(tmp_path, "s.toml"), "--store", store], "study file"),
                       (["gate", "--store", store, "--gates", _zero(tmp_path, "g.toml")], "gates file"),
                       (["gate", "--store", store, "--gates", gates, "--baseline", _zero(tmp_path, "b.json")],
                        "baseline file")]:
        err = within(30, one_error_line, capsys, argv)
        assert f"is a character device, not a {what}" in err


@pytest.mark.parametrize("kind", ["case", "study", "gates"])
def test_deep_toml_in_every_input_file_is_one_line(kind, tmp_path, capsys):
    path = tmp_path / f"{kind}.toml"
    path.write_text({"case": sine_slab_toml(), "study": STUDY, "gates": GATES}[kind]
                    + "deep = " + "[" * 5000 + "]" * 5000 + "\n")
    argv = {"case": ["run", "--case-file", path, "--n", "11"],
            "study": ["study", "--study-file", path, "--store", tmp_path / "S"],
            "gates": ["gate", "--store", tmp_path / "S", "--gates", path]}[kind]
    assert "nested more than" in one_error_line(capsys, argv)


@pytest.mark.parametrize("make, message", [
    (lambda p: p.mkdir(), "is a directory"),
    (lambda p: p.write_bytes(b'name = "\xff"\n' + STUDY.encode()), "not a UTF-8 text file"),
    (lambda p: (p.write_text(STUDY), p.chmod(0)), "Permission denied"),
])
def test_a_study_file_that_cannot_be_read_is_one_line(tmp_path, capsys, make, message):
    """These were tracebacks (case files already said one line; both now share the reader)."""
    if message == "Permission denied" and os.geteuid() == 0:
        pytest.skip("root reads a file of mode 000")
    path = tmp_path / "s.toml"
    make(path)
    assert message in one_error_line(capsys, ["study", "--study-file", path, "--store", tmp_path / "S"])


def test_a_baseline_over_the_size_limit_is_one_line(tmp_path):
    """The size limit (MAX_INPUT_BYTES) applies to the JSON baseline as to the TOML files (a
    sparse file: no disk is used)."""
    from sphfdm.studies.gate import GateUsageError, load_baseline

    path = tmp_path / "b.json"
    with open(path, "wb") as fh:
        fh.truncate(MAX_INPUT_BYTES + 1)
    with pytest.raises(GateUsageError, match=f"larger than {MAX_INPUT_BYTES} bytes"):
        load_baseline(path)
