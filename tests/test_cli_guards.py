"""Runaway work is refused up front, with the estimate and the flag that overrides the limit;
output paths are checked before any solve; option typos in study files are errors.

Every case: exit status 2 and exactly one line ``sphfdm: error: ...`` on stderr.
"""
import pytest

from helpers import sine_slab_toml
from sphfdm.studies import cli


def one_line_error(capsys, argv) -> str:
    code = cli.main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("sphfdm: error: "), (code, err)
    return err[0]


@pytest.mark.parametrize("argv, needle", [
    (["run", "dirichlet-2d", "--n", "5000"], "--max-memory"),
    (["run", "dirichlet-1d", "--n", "1000000000"], "--max-memory"),
    (["run", "dirichlet-1d", "--n", "99999999999999999999"], "--max-memory"),
    (["run", "dirichlet-2d", "--n", "401", "--max-steps", "1e4"], "--max-steps"),
])
def test_runaway_runs_are_refused_with_the_estimate(capsys, argv, needle):
    line = one_line_error(capsys, argv)
    assert needle in line and "would need about" in line


@pytest.mark.parametrize("edit, needle", [
    (("t_end = 0.05", "t_end = 1e9"), "--max-steps"),
    (("extent = [1.0]", "extent = [1e6]"), "--max-memory"),
])
def test_runaway_case_files_are_refused(tmp_path, capsys, edit, needle):
    text = sine_slab_toml()
    assert edit[0] in text
    path = tmp_path / "case.toml"
    path.write_text(text.replace(*edit))
    assert needle in one_line_error(capsys, ["run", "--case-file", str(path), "--n", "21"])


def test_the_limits_can_be_raised(capsys):
    assert cli.main(["run", "dirichlet-1d", "--n", "21", "--max-steps", "1e9", "--max-memory", "1"]) == 0


@pytest.mark.parametrize("kappa", ["0.4", "1e-9", "9", "nan"])
def test_kappa_outside_its_range(capsys, kappa):
    assert "kappa" in one_line_error(capsys, ["run", "dirichlet-1d", "--n", "41", "--kappa", kappa])


def test_output_paths_are_checked_before_the_solve(tmp_path, capsys):
    assert "is a directory" in one_line_error(capsys, ["run", "dirichlet-1d", "--n", "41", "--save", str(tmp_path)])
    assert "does not exist" in one_line_error(
        capsys, ["run", "dirichlet-1d", "--n", "41", "--save", str(tmp_path / "no" / "f.csv")])
    readme = tmp_path / "README.md"
    readme.write_text("a file")
    assert "not a directory" in one_line_error(capsys, ["study", "--suite", "quick", "--store", str(readme)])
    store = tmp_path / "store"
    assert "not a directory" in one_line_error(capsys, ["report", "--store", str(store), "--out", str(readme)])
    line = one_line_error(capsys, ["gate", "--store", str(store), "--junit", str(tmp_path / "no" / "j.xml")])
    assert "--junit" in line


def test_study_option_typo_is_an_error(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text('cases = ["robin-1d"]\nmethods = ["sph-fdm", "fem-p1"]\nlevels = [21, 41]\n'
                     '[options]\nkapa = [1.5]\n')
    line = one_line_error(capsys, ["study", "--study-file", str(study), "--store", str(tmp_path / "s")])
    assert "options.kapa" in line and "kappa" in line
    study.write_text('cases = ["robin-1d"]\nmethods = ["sph-fdm"]\nlevels = [21, 41]\n[options]\nkappa = ["x"]\n')
    assert "options.kappa" in one_line_error(capsys, ["study", "--study-file", str(study), "--store", str(tmp_path / "s")])


def test_implicit_runs_are_estimated_with_their_lu_factors(capsys):
    """CN keeps sparse LU factors: 10 KiB per unknown (measured 9.2 GB for sph-fdm CN at 1e6
    unknowns), explicit 4 KiB: at 2D n = 1001 (1e6 unknowns) CN is estimated at 9.5 GiB."""
    line = one_line_error(capsys, ["run", "robin-2d", "--n", "1001", "--scheme", "cn", "--max-memory", "5"])
    assert "9.56 GiB" in line and "--max-memory" in line


@pytest.mark.parametrize("argv, needle", [(["--max-memory", "-1"], "--max-memory"), (["--max-memory", "nan"], "--max-memory"),
                                          (["--max-steps", "x"], "--max-steps")])
def test_bad_limits_exit_2(capsys, argv, needle):
    assert needle in one_line_error(capsys, ["run", "dirichlet-1d", "--n", "21", *argv])
