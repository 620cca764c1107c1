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


def test_manufacture_of_a_field_sympy_cannot_solve_is_one_line(tmp_path, capsys):
    """``T = "min(x, 0.5, t)"`` printed sympy's two-line NotImplementedError."""
    path = tmp_path / "kink.toml"
    path.write_text(CASE.replace('T = "1 + exp(-2*t)*sin(2*x + 0.5) + 0.5*x**2*t"', 'T = "min(x, 0.5, t)"'))
    assert cli.main(["manufacture", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sphfdm: error:") and "Dirac delta" in err[0], err


def test_manufacture_toml_reloads_any_name_and_a_multi_line_field(tmp_path, capsys):
    """``--toml`` wrote JSON escapes: an emoji became the surrogate pair \\ud83d\\ude00, which TOML
    does not read; and a multi-line field broke its header comment. Now the name is written with
    TOML escapes (\\U0001F600) and the comment on one line; the output reloads to the same name."""
    name = 'h\u00e9at \U0001F600 "q" \\ \u0007 \u2028'
    written = 'h\u00e9at \U0001F600 \\"q\\" \\\\ \\u0007 \u2028'  # the TOML of name, as a user types it
    text = CASE.replace('name = "mms-cli"', f'name = "{written}"')
    text = text.replace('T = "1 + exp(-2*t)', 'T = """1\n + exp(-2*t)').replace('x**2*t"', 'x**2*t"""')
    path = tmp_path / "mms.toml"
    path.write_text(text, encoding="utf-8")
    assert cli.main(["manufacture", str(path), "--toml"]) == 0
    out = capsys.readouterr().out
    assert "\\U0001F600" in out and "\\ud83d" not in out.lower()
    hand = tmp_path / "hand.toml"
    hand.write_text(out, encoding="utf-8")
    from sphfdm.core.case_file import load_case_file
    assert load_case_file(hand).name == load_case_file(path).name == name
