"""The sphfdm command line: output keys, saved fields, and bad input -> status 2, one line."""
import csv
import json
import subprocess
import sys

import pytest

from sphfdm.studies.cli import main

JSON_KEYS = {"case", "method", "n", "dx", "dt", "steps", "dofs", "wall_s", "linf", "l2", "l2_rel", "band_linf"}


def test_run_json_has_the_contract_keys(capsys):
    assert main(["run", "robin-1d", "--method", "sph-fdm", "--n", "21", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert JSON_KEYS <= set(record)
    assert record["case"] == "robin-1d" and record["n"] == 21 and record["linf"] < 1e-3
    resolved = {"kappa": 1.2, "normalize": True, "scheme": "explicit", "dt_factor": 0.5}
    assert resolved.items() <= record["options"].items()  # run --json: the resolved options, as always
    assert record["options"] == record["resolved_options"] and record["requested_options"] == {}


def test_run_text_and_save_2d(tmp_path, capsys):
    out = tmp_path / "field.csv"
    assert main(["run", "mixed-2d", "--n", "17", "--kappa", "1.5", "--no-normalize", "--save", str(out)]) == 0
    text = capsys.readouterr().out
    assert "linf" in text and "band_linf" in text and "normalize=False" in text
    rows = list(csv.reader(out.open()))
    assert rows[0] == ["x", "y", "T", "T_exact"] and len(rows) == 1 + 17 * 17


def test_run_user_case_file(tmp_path, capsys):
    case = tmp_path / "slab.toml"
    case.write_text('''
name = "slab"
dim = 1
extent = [1.0]
t_end = 0.1
[material]
k = 1.0
rho_c = 1.0
[boundary.left]
type = "dirichlet"
value = 0
[boundary.right]
type = "dirichlet"
value = "0*t"
[initial]
T = "sin(pi*x)"
[exact]
T = "exp(-pi**2*t)*sin(pi*x)"
''')
    assert main(["run", "--case-file", str(case), "--n", "41", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["case"] == "slab" and record["linf"] < 2e-5


BAD = {
    "negative k": ["--case-file", "{neg_k}", "--n", "21"],
    "n too small": ["robin-1d", "--n", "4"],
    "unknown method": ["robin-1d", "--method", "nope", "--n", "21"],
    "unknown case": ["no-such-case", "--n", "21"],
    "dt factor beyond stability": ["robin-1d", "--n", "21", "--dt-factor", "1.5"],
    "extent not whole dx": ["--case-file", "{odd_extent}", "--n", "4"],
    "bad expression": ["--case-file", "{bad_expr}", "--n", "21"],
    "unknown flag value": ["robin-1d", "--n", "21", "--scheme", "rk4"],
    "missing n": ["robin-1d"],
}


@pytest.fixture
def case_files(tmp_path):
    base = '''dim = 1
extent = [{L}]
t_end = 0.1
[material]
k = {k}
rho_c = 1.0
[boundary.left]
type = "dirichlet"
value = 0
[boundary.right]
type = "neumann"
flux = 0
[initial]
T = "{T0}"
'''
    files = {}
    for name, fmt in {"neg_k": dict(L=1.0, k=-1.0, T0="x"), "odd_extent": dict(L=1.1, k=1.0, T0="x"),
                      "bad_expr": dict(L=1.0, k=1.0, T0="sin(x) + os.system(1)")}.items():
        path = tmp_path / f"{name}.toml"
        path.write_text(base.format(**fmt))
        files[name] = str(path)
    return files


@pytest.mark.parametrize("what", sorted(BAD))
def test_bad_input_exits_2_with_one_line(what, case_files, tmp_path):
    save = tmp_path / "out.csv"
    args = [a.format(**case_files) for a in BAD[what]] + ["--save", str(save)]
    proc = subprocess.run([sys.executable, "-m", "sphfdm", "run", *args], capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stdout == ""
    assert not save.exists()


def test_cases_lists_every_builtin(capsys):
    assert main(["cases"]) == 0
    out = capsys.readouterr().out
    for name in ("dirichlet-1d", "neumann-1d", "robin-1d", "robin-dirichlet-1d",
                 "dirichlet-2d", "neumann-2d", "robin-2d", "mixed-2d"):
        assert name in out
