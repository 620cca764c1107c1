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


def sphfdm(*args, env=None, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sphfdm", *map(str, args)], capture_output=True, text=True,
                          env=env, cwd=cwd)


def test_run_json_has_no_nan_at_any_depth(tmp_path):
    """A run that goes non-finite printed `NaN` inside `probes` and `targets` (only the top level
    was made null): every nested non-finite value is null, and the output is strict JSON."""
    from helpers import sine_slab_toml

    case = tmp_path / "big.toml"
    case.write_text(sine_slab_toml().replace('T = "sin(pi*x)"', 'T = "1e308*sin(pi*x)"')
                    + '[[target]]\nx = 0.5\nt = 0.05\nT = 1.0\ntol = 0.1\nsource = "made up"\n')
    proc = sphfdm("run", "--case-file", case, "--n", "11", "--probe", "0.5", "--json")
    assert proc.returncode == 1 and "NaN" not in proc.stdout and "Infinity" not in proc.stdout
    record = json.loads(proc.stdout, parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    assert record["probes"][0]["T"] is None and record["targets"][0]["T"] is None


def test_user_names_are_escaped_in_error_lines(tmp_path):
    """A case name with a newline and a terminal escape was printed raw: two lines, and a colour
    change on the user's terminal. main's one-line printer escapes every message."""
    from helpers import sine_slab_toml

    case = tmp_path / "evil.toml"
    case.write_text(sine_slab_toml(r"evil\nsphfdm: fake line\u001b[31m"))
    proc = sphfdm("run", "--case-file", case, "--n", "100001", "--max-steps", "10")
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "\x1b" not in proc.stderr
    assert r"evil\nsphfdm: fake line\x1b[31m" in lines[0]


def test_printable_escapes_controls_only():
    from sphfdm.studies.cli import printable

    assert printable("a\tb\nc\x1bd\u202ee\u2028f") == r"a\tb\nc\x1bd\u202ee\u2028f"
    assert printable("κ = 1.2 — L∞ ≥ 0, café") == "κ = 1.2 — L∞ ≥ 0, café"


def test_a_run_with_defects_says_so(tmp_path):
    """SPHFDM_DEFECTS=robin-sign gave an error 6 000x larger with no warning."""
    import os

    env = dict(os.environ, SPHFDM_DEFECTS="robin-sign")
    proc = sphfdm("run", "robin-1d", "--n", "21", "--json", env=env)
    assert proc.returncode == 0 and "injected defects" in proc.stderr and "robin-sign" in proc.stderr
    assert json.loads(proc.stdout)["defects"] == "robin-sign"
    clean = json.loads(sphfdm("run", "robin-1d", "--n", "21", "--json",
                              env={k: v for k, v in os.environ.items() if k != "SPHFDM_DEFECTS"}).stdout)
    assert clean["defects"] is None


@pytest.mark.parametrize("command", [["study", "--suite", "quick"], ["paper", "--format", "html"]])
def test_studies_refuse_defects_without_the_self_test_flag(tmp_path, command):
    """A study with defects poisoned the store for good: refused unless --allow-defects."""
    import os

    env = dict(os.environ, SPHFDM_DEFECTS="robin-sign")
    proc = sphfdm(*command, "--store", tmp_path / "s", env=env, cwd=tmp_path)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "--allow-defects" in lines[0], proc.stderr
    assert not (tmp_path / "s").exists()


def test_allow_defects_runs_the_study_and_the_gate_refuses_its_store(tmp_path):
    import os

    study = tmp_path / "study.toml"
    study.write_text('cases = ["robin-1d"]\nmethods = ["sph-fdm"]\nlevels = [11, 21]\n')
    env = dict(os.environ, SPHFDM_DEFECTS="robin-sign")
    proc = sphfdm("study", "--study-file", study, "--store", tmp_path / "s", "--workers", "1", "--allow-defects",
                  env=env)
    assert proc.returncode == 0 and "injected defects" in proc.stderr, proc.stderr
    gate = sphfdm("gate", "--store", tmp_path / "s")
    assert gate.returncode == 2 and "injected defects" in gate.stderr
