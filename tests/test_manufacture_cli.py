"""sphfdm manufacture: the derived data as text, and an equivalent hand-written case file."""
import json

from sphfdm.studies import cli

CASE = """name = "mms-cli"
dim = 1
extent = [1.0]
t_end = 0.1
[material]
k = 1.0
rho_c = 1.0
[boundary.left]
type = "robin"
h = 2.0
[boundary.right]
type = "neumann"
[manufactured]
T = "1 + exp(-2*t)*sin(2*x + 0.5) + 0.5*x**2*t"
"""


def test_manufacture_prints_the_derived_data_and_a_case_file_that_runs_alike(tmp_path, capsys):
    path = tmp_path / "mms.toml"
    path.write_text(CASE)
    assert cli.main(["manufacture", str(path)]) == 0
    text = capsys.readouterr().out
    assert "source" in text.lower() and "boundary.left" in text and "T_inf" in text
    assert cli.main(["manufacture", str(path), "--toml"]) == 0
    hand = tmp_path / "hand.toml"
    hand.write_text(capsys.readouterr().out)
    runs = []
    for case in (path, hand):
        assert cli.main(["run", "--case-file", str(case), "--n", "41", "--json"]) == 0
        runs.append(json.loads(capsys.readouterr().out))
    assert runs[0]["linf"] == runs[1]["linf"] < 1e-3


def test_manufacture_of_a_bad_file_is_one_line(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(CASE.replace("sin(", "sinn("))
    assert cli.main(["manufacture", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sphfdm: error:") and "sinn" in err[0]
