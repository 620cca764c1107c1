"""Number options are checked when the command line is read, and every option of a long command
before its work: each refusal is exit 2 with one line ``sphfdm: error: ...``, nothing run.

`--max-steps nan` used to switch the step limit off (every comparison with NaN is false),
`--max-steps -1` and `--workers 0` were accepted, `--dx 1e-320` overflowed 1/dx, a material whose
k / rho_c underflows to 0 divided by zero in the budget, and `paper --format xyz` was refused only
after the whole suite had run.
"""
import pytest

from helpers import sine_slab_toml
from sphfdm.core.budget import check_budget, estimate_run
from sphfdm.core.problem import ProblemError
from sphfdm.core.registry import get_method, load_case
from sphfdm.studies import cli


def one_line_error(capsys, argv) -> str:
    code = cli.main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("sphfdm: error: "), (code, err)
    return err[0]


@pytest.mark.parametrize("flag, value", [
    ("--max-steps", "nan"), ("--max-steps", "-1"), ("--max-steps", "0"), ("--max-steps", "inf"),
    ("--max-memory", "nan"), ("--max-memory", "-1"), ("--max-memory", "0"),
    ("--dx", "1e-320"), ("--dx", "nan"), ("--dx", "-0.1"), ("--n", "1"), ("--n", "-5"),
])
def test_run_numbers_are_checked_at_parse_time(capsys, flag, value):
    resolution = [] if flag in ("--dx", "--n") else ["--n", "21"]
    line = one_line_error(capsys, ["run", "dirichlet-1d", *resolution, f"{flag}={value}"])
    assert f"argument {flag}" in line and value in line


@pytest.mark.parametrize("value", ["0", "-1", "two"])
def test_workers_must_be_a_positive_integer(capsys, tmp_path, value):
    line = one_line_error(capsys, ["study", "--suite", "quick", "--store", str(tmp_path / "s"), f"--workers={value}"])
    assert "argument --workers" in line


def test_export_level_is_checked(capsys, tmp_path):
    line = one_line_error(capsys, ["export", "--store", str(tmp_path), "--case", "c", "--method", "m", "--level", "0"])
    assert "argument --level" in line


def test_a_nan_limit_is_no_limit_in_the_api_either():
    """check_budget refuses a limit that is not a positive finite number (NaN would pass all)."""
    est = estimate_run(get_method("sph-fdm"), load_case("dirichlet-1d"), 21, {})
    for memory, steps in ((1e9, float("nan")), (float("nan"), 1e8), (1e9, -1.0)):
        with pytest.raises(ProblemError, match="positive finite"):
            check_budget(est, memory, steps, "x")


def test_a_diffusivity_that_underflows_is_one_line(tmp_path, capsys):
    """k = 1e-200, rho_c = 1e200: each is a positive number, but k / rho_c is 0 (ZeroDivisionError
    in the budget before)."""
    case = tmp_path / "c.toml"
    case.write_text(sine_slab_toml().replace("k = 1\n", "k = 1e-200\n").replace("rho_c = 1\n", "rho_c = 1e200\n"))
    for method in ("sph-fdm", "fem-p1", "fvm"):
        line = one_line_error(capsys, ["run", "--case-file", str(case), "--n", "11", "--method", method])
        assert "diffusivity" in line


def test_workers_are_capped_at_the_cpus(capsys, monkeypatch):
    """More workers than CPUs only compete: capped, with a warning; --oversubscribe keeps them."""
    monkeypatch.setattr(cli, "available_cpus", lambda: 2)
    assert cli._workers(2, False) == 2 and capsys.readouterr().err == ""
    assert cli._workers(64, False) == 2
    assert "capped at the 2 CPUs" in capsys.readouterr().err
    assert cli._workers(64, True) == 64
    assert "--oversubscribe" in capsys.readouterr().err


def test_the_study_runs_the_capped_number(capsys, monkeypatch, tmp_path):
    seen = {}

    def run_study(study, store, executor, workers, scheduler, **_):
        seen["w"] = workers
        return []

    monkeypatch.setattr(cli, "available_cpus", lambda: 1)
    monkeypatch.setattr(cli, "run_study", run_study)
    monkeypatch.setattr(cli, "study_records", lambda *a: [])
    monkeypatch.setattr(cli, "write_manifest", lambda *a: None)
    study = tmp_path / "study.toml"
    study.write_text('cases = ["dirichlet-1d"]\nmethods = ["sph-fdm"]\nlevels = [11, 21]\n')
    cli.main(["study", "--study-file", str(study), "--store", str(tmp_path / "s"), "--workers", "8"])
    assert seen["w"] == 1 and "capped at the 1 CPUs" in capsys.readouterr().err


def test_paper_format_is_refused_before_the_suite(capsys, tmp_path):
    """`paper --format xyz` ran the seven-minute suite first. (--max-steps 1 would refuse the
    suite itself, so the format error shows that the format is checked first.)"""
    line = one_line_error(capsys, ["paper", "--format", "xyz", "--store", str(tmp_path / "s"),
                                   "--out", str(tmp_path / "r"), "--max-steps", "1"])
    assert "unknown report format 'xyz'" in line and not (tmp_path / "s").exists()


def test_paper_report_files_are_checked_before_the_suite(capsys, tmp_path):
    (tmp_path / "r" / "paper.html").mkdir(parents=True)
    line = one_line_error(capsys, ["paper", "--format", "html", "--store", str(tmp_path / "s"),
                                   "--out", str(tmp_path / "r"), "--max-steps", "1"])
    assert "paper.html is a directory" in line


@pytest.mark.parametrize("extra", [["--json", "x.json"], ["--junit", "x.xml"], ["--update-baseline"],
                                   ["--format", "markdown"]])
def test_self_test_refuses_options_it_would_ignore(capsys, tmp_path, extra):
    """The self-test runs for minutes and never writes --json or --junit: refused up front."""
    assert "--self-test does not take" in one_line_error(capsys, ["gate", "--self-test", *extra])
