"""Bad user input gives one line ``sphfdm: error: ...`` naming the file and key, exit status 2.

One test (or parametrised family) per class of bad input: case files, expressions, gates files
and baselines, stored records and fields, study names. Everything goes through ``cli.main``
in-process where the CLI reaches the input; no test solves anything bigger than n = 11.
"""
import json
import time

import numpy as np
import pytest

from helpers import sine_slab_toml
from sphfdm.core.case_file import CaseFileError, load_case_file
from sphfdm.core.expressions import MAX_LENGTH, ExpressionError, parse_expression
from sphfdm.studies import cli
from sphfdm.studies.gate import DEFAULT_BASELINE, GateUsageError, load_baseline, load_gates
from sphfdm.studies.store import ResultStore

CASE_TEXT = "name=demo;extent=[1.0];k=1.0;rho_c=1.0;t=[0.0,0.1];T0=sin(pi*x)"

ROBIN_TOML = '''dim = 1
extent = [1.0]
t_end = 0.05
[material]
k = 1
rho_c = 1
[boundary.left]
type = "robin"
h = H_VALUE
T_inf = 0
ALLOW
[boundary.right]
type = "dirichlet"
value = 0
[initial]
T = "sin(pi*x)"
'''


def robin_toml(h: str, allow: str = "") -> str:
    return ROBIN_TOML.replace("H_VALUE", h).replace("ALLOW", allow)


def one_error_line(code: int, err: str, *needles: str) -> str:
    """Exit 2 and exactly one stderr line, ``sphfdm: error: ...``, containing every needle."""
    lines = err.splitlines()
    assert code == 2, err
    assert len(lines) == 1, err
    assert lines[0].startswith("sphfdm: error:"), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# --- 1. case files ---------------------------------------------------------------------------

def _replace(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


BASE = sine_slab_toml()
BAD_CASES = {
    "type-list": (_replace(BASE, 'type = "dirichlet"', 'type = ["robin"]'), "boundary.left.type"),
    "type-table": (_replace(BASE, 'type = "dirichlet"', 'type = {a = 1}'), "boundary.left.type"),
    "number-table": (_replace(BASE, "k = 1\n", "k = {v = 1}\n"), "material.k"),
    "number-string": (_replace(BASE, "t_end = 0.05", 't_end = "0.05"'), "t_end"),
    "number-huge-int": (_replace(BASE, "k = 1\n", "k = " + "9" * 400 + "\n"), "material.k"),
    "value-list": (_replace(BASE, "value = 0", "value = [0]"), "boundary.left.value"),
    "value-huge-int": (_replace(BASE, "value = 0", "value = " + "9" * 400), "boundary.left.value"),
    "name-list": ('name = [1]\n' + BASE, "name"),
    "dim-string": (_replace(BASE, "dim = 1", 'dim = "2"'), "dim"),
    "dim-float": (_replace(BASE, "dim = 1", "dim = 1.0"), "dim"),
    "dim-list": (_replace(BASE, "dim = 1", "dim = [1]"), "dim"),
    "extent-scalar": (_replace(BASE, "extent = [1.0]", "extent = 5"), "extent"),
    "extent-string": (_replace(BASE, "extent = [1.0]", 'extent = ["1.0"]'), "extent[0]"),
    "extent-table": (_replace(BASE, "extent = [1.0]", "extent = {a = 1}"), "extent"),
    "robin-negative-h": (robin_toml("-2.0"), "boundary.left.h"),
    "robin-zero-h": (robin_toml("0"), "boundary.left.h"),
    "robin-negative-h-expression": (robin_toml('"x - 1"'), "boundary.left.h"),
    "robin-nan-h": (robin_toml("nan", "allow_negative_h = true"), "boundary.left.h"),
    "robin-inf-h": (robin_toml("inf", "allow_negative_h = true"), "boundary.left.h"),
    "robin-infinite-expression-h": (robin_toml('"1/x"', "allow_negative_h = true"), "boundary.left.h"),
    "robin-allow-not-bool": (robin_toml("1.0", 'allow_negative_h = "yes"'), "boundary.left.allow_negative_h"),
    "allow-on-dirichlet": (_replace(BASE, "value = 0", "value = 0\nallow_negative_h = true"),
                           "boundary.left.allow_negative_h"),
    "not-utf8": (None, "case"),
}


@pytest.mark.parametrize("which", sorted(BAD_CASES))
def test_bad_case_file_is_one_error_line_naming_file_and_key(which, tmp_path, capsys):
    """``sphfdm run --case-file bad.toml --n 21``: each wrong-typed or out-of-range value is one
    error line with the file and the dotted key, exit 2 (the loader fails before any solve)."""
    text, key = BAD_CASES[which]
    path = tmp_path / f"{which}.toml"
    if text is None:
        path.write_bytes(b"dim = 1\nname = \"\xff\xfe\"\n")
        key = "not a UTF-8 text file"
    else:
        path.write_text(text)
    code, out, err = run(capsys, "run", "--case-file", path, "--n", "21")
    one_error_line(code, err, str(path), key)
    assert out == ""


def test_negative_robin_h_is_accepted_when_allowed(tmp_path):
    """``allow_negative_h = true`` in the boundary table accepts h <= 0 (still finite)."""
    path = tmp_path / "neg.toml"
    path.write_text(robin_toml("-2.0", "allow_negative_h = true"))
    problem = load_case_file(path)
    assert problem.boundaries["left"].kind == "robin"
    path.write_text(robin_toml("2.0"))
    assert load_case_file(path).boundaries["left"].kind == "robin"
    path.write_text(robin_toml("-2.0"))
    with pytest.raises(CaseFileError, match="allow_negative_h"):
        load_case_file(path)


def test_case_file_that_is_a_directory_is_an_error(tmp_path, capsys):
    (tmp_path / "dir.toml").mkdir()
    code, _, err = run(capsys, "run", "--case-file", tmp_path / "dir.toml", "--n", "21")
    one_error_line(code, err, "dir.toml")


# --- 2. expressions ---------------------------------------------------------------------------

def test_huge_expression_is_refused_fast():
    """A 20 MB expression is refused by its length before tokenising: well under 0.5 s (the
    tokeniser would need many seconds for 20 MB); the limit is MAX_LENGTH characters."""
    text = "x+" * (10 * 1024 * 1024) + "x"
    start = time.perf_counter()
    with pytest.raises(ExpressionError, match="too long"):
        parse_expression(text)
    assert time.perf_counter() - start < 0.5
    assert len("1+" * (MAX_LENGTH // 2 - 1) + "1") <= MAX_LENGTH
    parse_expression("1+" * (MAX_LENGTH // 2 - 1) + "1")  # just within the limit parses


@pytest.mark.parametrize("text", ["(" * 5000 + "x" + ")" * 5000, "-" * 5000 + "x", "x**" * 3000 + "x",
                                  "sin(" * 3000 + "x" + ")" * 3000])
def test_deep_nesting_is_an_expression_error_not_recursion(text):
    with pytest.raises(ExpressionError, match="nested too deeply"):
        parse_expression(text)


def test_huge_expression_in_a_case_file_is_one_line(tmp_path, capsys):
    path = tmp_path / "big.toml"
    path.write_text(_replace(BASE, 'T = "sin(pi*x)"', 'T = "' + "(" * 3000 + "x" + ")" * 3000 + '"'))
    code, _, err = run(capsys, "run", "--case-file", path, "--n", "21")
    one_error_line(code, err, str(path), "initial.T", "nested too deeply")
    path.write_text(_replace(BASE, 'T = "sin(pi*x)"', 'T = "' + "x+" * 200_000 + 'x"'))
    code, _, err = run(capsys, "run", "--case-file", path, "--n", "21")
    one_error_line(code, err, str(path), "initial.T", "too long")


# --- 3. gates files and baselines -------------------------------------------------------------

GOOD_GATE = '[[gate]]\ncase = "robin-1d"\nmethod = "sph-fdm"\nmin_order = 1.8\n'
BAD_GATES = {
    "min-order-string": ('[[gate]]\ncase = "robin-1d"\nmethod = "sph-fdm"\nmin_order = "abc"\n', "min_order"),
    "min-order-bool": ('[[gate]]\ncase = "robin-1d"\nmethod = "sph-fdm"\nmin_order = true\n', "min_order"),
    "options-int": (GOOD_GATE + "options = 5\n", "options"),
    "options-datetime": (GOOD_GATE + "options = {when = 1979-05-27}\n", "options"),
    "no-case": ('[[gate]]\nmethod = "sph-fdm"\nmin_order = 1.8\n', "case"),
    "no-method": ('[[gate]]\ncase = "robin-1d"\nmin_order = 1.8\n', "method"),
    "case-list": ('[[gate]]\ncase = ["robin-1d"]\nmethod = "sph-fdm"\nmin_order = 1.8\n', "case"),
    "gate-not-array": ('gate = 5\n', "gate"),
    "gate-entry-not-table": ('gate = [1, 2]\n', "gate 1"),
    "ratio-negative": ('[[gate]]\ncase = "robin-1d"\nmethod = "sph-fdm"\nmax_error_ratio = -1\n',
                       "max_error_ratio"),
    "no-bound": ('[[gate]]\ncase = "robin-1d"\nmethod = "sph-fdm"\n', "no bound"),
    "not-toml": ("[[gate]\n", "invalid TOML"),
}


@pytest.mark.parametrize("which", sorted(BAD_GATES))
def test_bad_gates_file_is_one_error_line(which, tmp_path, capsys):
    """``sphfdm gate --store S --gates bad.toml``: the gates file is read before the store."""
    text, key = BAD_GATES[which]
    path = tmp_path / "gates.toml"
    path.write_text(text)
    code, _, err = run(capsys, "gate", "--store", tmp_path / "S", "--gates", path)
    line = one_error_line(code, err, str(path), key)
    if which not in ("not-toml", "gate-not-array"):
        assert "gate 1" in line
    with pytest.raises(GateUsageError):
        load_gates(path)


def _baseline_entry(**changes):
    entry = {"case": "robin-1d", "method": "sph-fdm", "options": {}, "n": 161, "linf": 1e-6,
             "band_linf": 1e-6, "key": "0" * 24}
    entry.update(changes)
    return {k: v for k, v in entry.items() if v is not ...}


BAD_BASELINES = {
    "no-n": (json.dumps({"entries": [_baseline_entry(n=...)]}), "n"),
    "n-string": (json.dumps({"entries": [_baseline_entry(n="161")]}), "n"),
    "linf-zero": (json.dumps({"entries": [_baseline_entry(linf=0)]}), "linf"),
    "linf-negative": (json.dumps({"entries": [_baseline_entry(linf=-1e-6)]}), "linf"),
    "linf-nan": ('{"entries": [{"case": "robin-1d", "method": "sph-fdm", "options": {}, "n": 161, '
                 '"linf": NaN}]}', "linf"),
    "linf-string": (json.dumps({"entries": [_baseline_entry(linf="1e-6")]}), "linf"),
    "no-case": (json.dumps({"entries": [_baseline_entry(case=...)]}), "case"),
    "options-list": (json.dumps({"entries": [_baseline_entry(options=[1])]}), "options"),
    "entry-not-object": (json.dumps({"entries": [5]}), "entry 1"),
    "entries-not-list": (json.dumps({"entries": {"a": 1}}), "entries"),
    "no-entries": (json.dumps({"created_utc": "x"}), "entries"),
    "a-list": (json.dumps([_baseline_entry()]), "JSON object"),
    "not-json": ("this is not JSON", "invalid baseline JSON"),
    "truncated": (json.dumps({"entries": [_baseline_entry()]})[:40], "invalid baseline JSON"),
}


@pytest.mark.parametrize("which", sorted(BAD_BASELINES))
def test_bad_baseline_is_one_error_line(which, tmp_path, capsys):
    """``sphfdm gate --baseline bad.json``: wrong-typed or missing fields name the file and the
    entry; linf = 0 used to be a ZeroDivisionError in the error-ratio check."""
    text, key = BAD_BASELINES[which]
    path = tmp_path / "baseline.json"
    path.write_text(text)
    code, _, err = run(capsys, "gate", "--store", tmp_path / "S", "--baseline", path)
    line = one_error_line(code, err, str(path), key)
    if which in ("no-n", "n-string", "linf-zero", "linf-negative", "linf-string", "options-list"):
        assert "entry 1 (robin-1d/sph-fdm)" in line


def test_missing_explicit_baseline_is_an_error(tmp_path, capsys):
    """An explicit ``--baseline`` that does not exist is an error (it used to mean 'no baseline');
    ``required=False`` keeps the old behaviour for callers that want it."""
    missing = tmp_path / "nope.json"
    code, _, err = run(capsys, "gate", "--store", tmp_path / "S", "--baseline", missing)
    one_error_line(code, err, str(missing))
    assert load_baseline(missing, required=False) is None
    assert load_baseline(DEFAULT_BASELINE)["entries"]


# --- 4. store records and fields --------------------------------------------------------------

def good_record(n=21, **changes):
    dx = 1.0 / (n - 1)
    rec = {"case": "demo", "case_text": CASE_TEXT, "method": "sph-fdm", "n": n, "options": {"kappa": 1.2},
           "dx": dx, "dt": 0.1 * dx ** 2, "steps": 100, "dofs": n, "wall_s": 0.01,
           "linf": 3 * dx ** 2, "l2": 2 * dx ** 2, "l2_rel": 1e-3, "band_linf": None, "status": "ok"}
    rec.update(changes)
    return rec


WRONG_TYPES = {"n": "21", "options": 5, "method": 3, "case": None, "linf": "0.1", "status": 7,
               "steps": "100", "dx": [0.05], "case_text": 1, "sphfdm_version": 2, "timestamp_utc": None,
               "case_tags": 3, "defects": ["x"], "l2": True}


@pytest.mark.parametrize("field", sorted(WRONG_TYPES))
def test_wrong_typed_record_is_skipped_and_reported_once(field, tmp_path, capsys):
    """``sphfdm results --store S`` with one record whose field has the wrong type: exit 0, the
    good record is listed, the bad one is reported once (as a store warning) and skipped."""
    store = ResultStore(tmp_path / "S")
    good = store.put(good_record(21))
    bad = store.put(good_record(41))
    path = store.records_dir / f"{bad}.json"
    data = json.loads(path.read_text())
    data[field] = WRONG_TYPES[field]
    path.write_text(json.dumps(data))
    problems = store.scan()
    assert [p.path for p in problems] == [str(path)], problems
    assert problems[0].kind in ("bad-value", "key-mismatch")
    code, out, err = run(capsys, "results", "--store", tmp_path / "S", "--format", "json")
    assert code == 0 and "Traceback" not in err
    assert [r["key"] for r in json.loads(out)] == [good]
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sphfdm: warning:") and lines[0].count(path.name) == 1, lines


def test_wrong_typed_record_is_recomputed_by_a_study(tmp_path, capsys):
    """A study treats a wrong-typed record as missing: it is recomputed (the record is valid again)."""
    case = tmp_path / "slab.toml"
    case.write_text(sine_slab_toml("slab"))
    study = tmp_path / "study.toml"
    study.write_text(f'name = "tiny"\ncases = ["{case.name}"]\nmethods = ["sph-fdm"]\nlevels = [11]\n')
    store_dir = tmp_path / "S"
    code, _, _ = run(capsys, "study", "--study-file", study, "--store", store_dir)
    assert code == 0
    store = ResultStore(store_dir)
    (path,) = store.records_dir.glob("*.json")
    data = json.loads(path.read_text())
    data["n"] = str(data["n"])
    path.write_text(json.dumps(data))
    assert store.get(path.stem) is None
    code, _, err = run(capsys, "study", "--study-file", study, "--store", store_dir)
    assert code == 0 and "recomputes it" in err and "Traceback" not in err
    assert store.get(path.stem)["n"] == 11


def _garbage_fields(store: ResultStore, key: str):
    path = store.fields_dir / f"{key}.npz"
    yield "garbage", lambda: path.write_bytes(b"not an npz at all" * 10)
    yield "truncated", lambda: path.write_bytes(path.read_bytes()[:40])
    yield "missing-values", lambda: np.savez(path, nodes=np.zeros((3, 1)))
    yield "wrong-shape", lambda: np.savez(path, nodes=np.zeros((3, 1)), values=np.zeros(4))
    yield "nodes-3d", lambda: np.savez(path, nodes=np.zeros((3, 1, 1)), values=np.zeros(3))
    yield "strings", lambda: np.savez(path, nodes=np.array([["a"]]), values=np.zeros(1))
    yield "empty-file", lambda: path.write_bytes(b"")


def test_unusable_field_file_is_no_field_and_reported(tmp_path, capsys):
    """``load_field`` on a garbage, truncated, incomplete or wrong-shaped npz returns None, warns
    on stderr naming the file; it never raises."""
    store = ResultStore(tmp_path / "S")
    key = store.put(good_record(21))
    for name, damage in _garbage_fields(store, key):
        store.save_field(key, np.linspace(0, 1, 5)[:, None], np.zeros(5), np.zeros(5))
        assert store.load_field(key) is not None
        capsys.readouterr()
        damage()
        assert store.load_field(key) is None, name
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("sphfdm: warning:") and f"{key}.npz" in err, (name, err)
    code, _, err = run(capsys, "export", "--store", tmp_path / "S", "--case", "demo", "--method", "sph-fdm",
                       "--level", "21", "--out", tmp_path / "out.vtu")
    assert code == 2 and "Traceback" not in err and err.splitlines()[-1].startswith("sphfdm: error:")
    assert not (tmp_path / "out.vtu").exists()


# --- 5. study names ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["../../x", "ABSOLUTE", "a/b", ".hidden", "", "x" * 101, "a b"])
def test_study_name_must_be_plain(name, tmp_path, capsys):
    """``sphfdm study --study-file f.toml --store S`` with a path-like name: exit 2, one line naming
    the study name, no manifest written anywhere (the runs themselves stay inside S)."""
    work = tmp_path / "work"
    work.mkdir()
    if name == "ABSOLUTE":
        name = str(tmp_path / "abs")
    case = work / "slab.toml"
    case.write_text(sine_slab_toml("slab"))
    study = work / "study.toml"
    study.write_text(f'name = {json.dumps(name)}\ncases = ["slab.toml"]\nmethods = ["sph-fdm"]\nlevels = [11]\n')
    store_dir = work / "S"
    before = {p for p in tmp_path.rglob("*") if not p.is_relative_to(store_dir)}
    code, _, err = run(capsys, "study", "--study-file", study, "--store", store_dir)
    lines = [line for line in err.splitlines() if not line.startswith("study ")]  # progress line
    one_error_line(code, "\n".join(lines), "study name")
    after = {p for p in tmp_path.rglob("*") if not p.is_relative_to(store_dir)}
    assert after == before, after - before
    assert not list((store_dir / "studies").glob("*")) if (store_dir / "studies").exists() else True
    assert not (tmp_path / "x.json").exists() and not (tmp_path / "abs.json").exists()


def test_report_with_a_path_like_study_is_an_error(tmp_path, capsys):
    store = ResultStore(tmp_path / "S")
    store.put(good_record(21))
    code, _, err = run(capsys, "report", "--store", tmp_path / "S", "--study", "../../etc/passwd",
                       "--out", tmp_path / "R", "--format", "html")
    assert code == 2 and "Traceback" not in err
    assert err.splitlines()[-1].startswith("sphfdm: error:")
