"""Seeded mutation fuzzing of everything a user types or points at, through ``cli.main``.

Valid case files, study files, gates files, baselines and store records are mutated (a key
deleted, a value replaced by a list / table / string / bool / huge number / negative / NaN-like
string / path-like name, the file truncated, garbage inserted) and fed to the CLI in-process. For
every mutant: the exit code is 0, 1 or 2, stderr has no traceback, cli.main raises nothing, and
nothing is written outside the test's tmp directory. The generator is ``random.Random`` with
fixed seeds, so a failure is reproducible (its message shows the mutant); the whole module runs
in well under 60 s (solves only at n = 11 and only for mutants whose cost is bounded, see
``_expensive``).
"""
from __future__ import annotations

import json
import random
import warnings
from pathlib import Path

import pytest

from helpers import sine_slab_toml
from sphfdm.core.case_file import load_case_file
from sphfdm.studies import cli
from sphfdm.studies.gate import DEFAULT_GATES
from sphfdm.studies.store import ResultStore

ESCAPE = "sphfdm-fuzz-escape"
TOML_VALUES = ['[1]', '["robin"]', '{a = 1}', '{}', '[]', '"str"', '""', 'true', 'false', '1e308', '-1e308',
               "9" * 40, '-1', '0', '-0.5', '"nan"', 'nan', 'inf', '-inf', '"inf"', '1979-05-27',
               '"' + "(" * 300 + 'x' + ")" * 300 + '"', '"x**x**x"', '"1/x"', '"../../' + ESCAPE + '"',
               '"/' + ESCAPE + '"', '[[1, 2], {a = 1}]', '"robin"', '"dirichlet"']
JSON_VALUES = [[1], ["a"], {"a": 1}, {}, [], "str", "", True, False, None, 1e308, -1e308, 10 ** 40, -1, 0,
               "nan", "81", "ok", [0.1], {"kappa": [1]}, "../../" + ESCAPE]
GARBAGE = ["\x00\x01", "]]]", "[[[", "= = =", "\ufffd\ufeff", "key = ", '"""', "{", "\n[boundary]\n"]

ROBIN_CASE = sine_slab_toml("fuzzcase").replace('type = "dirichlet"\nvalue = 0',
                                                 'type = "robin"\nh = 2.0\nT_inf = 0.1', 1)
STUDY = 'name = "fuzz"\ncases = ["slab.toml"]\nmethods = ["sph-fdm"]\nlevels = [11]\n[options]\nkappa = 1.2\n'


def mutate_text(text: str, rng: random.Random) -> str:
    """One random mutation of a TOML (or any line-based) text."""
    lines = text.splitlines()
    kind = rng.choice(["delete", "value", "value", "value", "truncate", "garbage", "duplicate"])
    keyed = [i for i, line in enumerate(lines) if " = " in line]
    if kind == "delete" and lines:
        del lines[rng.randrange(len(lines))]
    elif kind == "value" and keyed:
        i = rng.choice(keyed)
        lines[i] = lines[i].split(" = ", 1)[0] + " = " + rng.choice(TOML_VALUES)
    elif kind == "truncate":
        return text[:rng.randrange(len(text))]
    elif kind == "garbage":
        lines.insert(rng.randrange(len(lines) + 1), rng.choice(GARBAGE))
    elif lines:
        lines.insert(rng.randrange(len(lines) + 1), rng.choice(lines))
    return "\n".join(lines) + "\n"


def mutate_json(data, rng: random.Random):
    """One random mutation of a JSON document: returns the new text."""
    data = json.loads(json.dumps(data))
    kind = rng.choice(["delete", "value", "value", "value", "truncate", "garbage", "toplevel"])
    text = json.dumps(data)
    if kind == "truncate":
        return text[:rng.randrange(len(text))]
    if kind == "garbage":
        at = rng.randrange(len(text) + 1)
        return text[:at] + rng.choice(GARBAGE) + text[at:]
    if kind == "toplevel":
        return json.dumps(rng.choice([[data], 5, "x", None, []]))
    # descend into a random dict (the document or one of its entries)
    node = data
    while isinstance(node, dict) and node and rng.random() < 0.5:
        inner = [v for v in node.values() if isinstance(v, (dict, list)) and v]
        if not inner:
            break
        child = rng.choice(inner)
        node = rng.choice(child) if isinstance(child, list) else child
    if isinstance(node, dict) and node:
        key = rng.choice(sorted(node))
        if kind == "delete":
            del node[key]
        else:
            node[key] = rng.choice(JSON_VALUES)
    return json.dumps(data, allow_nan=True)


def call(argv: list, what: str, mutant: str) -> int:
    """cli.main on ``argv``: exit code in {0, 1, 2}, no traceback, no exception."""
    import io
    from contextlib import redirect_stderr, redirect_stdout

    err, out = io.StringIO(), io.StringIO()
    try:
        with redirect_stderr(err), redirect_stdout(out), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            code = cli.main([str(a) for a in argv])
    except BaseException as exc:  # noqa: BLE001 - any escape is a test failure showing the input
        pytest.fail(f"{what}: cli.main raised {type(exc).__name__}: {exc}\n--- mutant ---\n{mutant[:2000]}")
    assert code in (0, 1, 2), f"{what}: exit {code}\n{err.getvalue()}\n--- mutant ---\n{mutant[:2000]}"
    assert "Traceback" not in err.getvalue(), f"{what}:\n{err.getvalue()}\n--- mutant ---\n{mutant[:2000]}"
    if code == 2:
        last = err.getvalue().splitlines()[-1:]
        assert last and last[0].startswith("sphfdm"), f"{what}: {err.getvalue()}\n--- mutant ---\n{mutant[:2000]}"
    return code


@pytest.fixture
def sandbox(tmp_path, monkeypatch):
    """Work inside tmp_path/work; afterwards nothing new may exist beside it (or at /ESCAPE)."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    before = set(tmp_path.parent.iterdir())
    yield work
    assert set(tmp_path.parent.iterdir()) == before
    assert not list(tmp_path.glob(ESCAPE + "*")) and not Path("/" + ESCAPE + ".json").exists()
    assert not Path("/" + ESCAPE).exists()


def _expensive(path: Path) -> bool:
    """Whether the case at ``path`` loads but is too costly to solve at n = 11: cheap means
    alpha * duration <= 1 (the original is 0.05) and every length <= 10 (at most ~400 explicit
    steps of <= 101 nodes). A case that does not load is not expensive (the CLI refuses it)."""
    try:
        problem = load_case_file(path)
    except ValueError:
        return False
    alphas = [problem.material.alpha] + ([problem.interface.right.alpha] if problem.interface else [])
    return max(alphas) * (problem.t_end - problem.t_start) > 1.0 or max(problem.extent) > 10.0


@pytest.mark.parametrize("seed", range(4))
def test_fuzz_case_files(seed, sandbox):
    """60 mutants of two valid case files per seed: ``sphfdm run --case-file --n 11``, except for
    the few that load but would be costly to solve (``_expensive``: those are only loaded, which
    must not raise anything but a ValueError such as CaseFileError)."""
    rng = random.Random(1000 + seed)
    for i in range(60):
        text = mutate_text(rng.choice([sine_slab_toml("fuzzcase"), ROBIN_CASE]), rng)
        path = sandbox / f"case{i}.toml"
        path.write_text(text, encoding="utf-8", errors="surrogateescape")
        if not _expensive(path):
            call(["run", "--case-file", path, "--n", "11", "--json"], f"seed {seed} case {i}", text)


def _fake_store(path: Path) -> ResultStore:
    """A store with two run families of the gates (robin-1d and dirichlet-1d, sph-fdm, default
    options), four levels each with linf = C dx^2, written without solving."""
    store = ResultStore(path)
    for case, c in (("robin-1d", 0.3), ("dirichlet-1d", 0.1)):
        for n in (21, 41, 81, 161):
            dx = 1.0 / (n - 1)
            store.put({"case": case, "case_text": f"fake {case}", "method": "sph-fdm", "n": n, "options": {},
                       "dx": dx, "dt": 0.1 * dx ** 2, "steps": 10, "dofs": n, "wall_s": 0.01,
                       "linf": c * dx ** 2, "l2": c * dx ** 2, "l2_rel": 1e-3, "band_linf": c * dx ** 2,
                       "status": "ok", "case_tags": {"dim": 1, "interface_x": None}})
    return store


def _gates_text() -> str:
    blocks = DEFAULT_GATES.read_text().split("[[gate]]")
    return "".join("[[gate]]" + b for b in blocks[1:] if 'case = "robin-1d"' in b or 'case = "dirichlet-1d"' in b)


def _baseline() -> dict:
    entries = [{"case": case, "method": "sph-fdm", "options": {}, "n": 161, "linf": c / 160 ** 2,
                "band_linf": c / 160 ** 2, "key": "0" * 24} for case, c in (("robin-1d", 0.3), ("dirichlet-1d", 0.1))]
    return {"created_utc": "2026-01-01T00:00:00+00:00", "provenance": {}, "entries": entries}


def test_fuzz_gates_and_baselines(sandbox):
    """120 mutants each of a gates file and a baseline against a fabricated store (no solving)."""
    rng = random.Random(2024)
    store = _fake_store(sandbox / "S")
    gates, baseline = sandbox / "gates.toml", sandbox / "baseline.json"
    gates.write_text(_gates_text())
    baseline.write_text(json.dumps(_baseline()))
    assert call(["gate", "--store", store.path, "--gates", gates, "--baseline", baseline], "clean", "") == 1
    for i in range(120):
        text = mutate_text(_gates_text(), rng)
        bad = sandbox / f"gates{i}.toml"
        bad.write_text(text)
        call(["gate", "--store", store.path, "--gates", bad, "--baseline", baseline], f"gates {i}", text)
    for i in range(120):
        text = mutate_json(_baseline(), rng)
        bad = sandbox / f"baseline{i}.json"
        bad.write_text(text)
        call(["gate", "--store", store.path, "--gates", gates, "--baseline", bad,
              "--json", sandbox / "out.json"], f"baseline {i}", text)


def test_fuzz_store_records(sandbox):
    """80 mutants of a stored record (one at a time, in a fresh copy of the store) read by
    ``results`` (all three formats) and ``gate``; every 20th also by ``report --format html``."""
    import shutil

    rng = random.Random(77)
    clean = _fake_store(sandbox / "clean")
    gates, baseline = sandbox / "gates.toml", sandbox / "baseline.json"
    gates.write_text(_gates_text())
    baseline.write_text(json.dumps(_baseline()))
    files = sorted(clean.records_dir.glob("*.json"))
    for i in range(80):
        copy = sandbox / f"S{i}"
        shutil.copytree(clean.path, copy)
        target = copy / "records" / rng.choice(files).name
        text = mutate_json(json.loads(target.read_text()), rng)
        target.write_text(text)
        for fmt in ("json", "csv", "table"):
            call(["results", "--store", copy, "--format", fmt], f"record {i} results {fmt}", text)
        call(["gate", "--store", copy, "--gates", gates, "--baseline", baseline], f"record {i} gate", text)
        if i % 20 == 0:
            call(["report", "--store", copy, "--out", sandbox / f"R{i}", "--format", "html"],
                 f"record {i} report", text)
        shutil.rmtree(copy)


def test_fuzz_study_files(sandbox):
    """25 mutants of a one-run study file (sine slab at n = 11): ``sphfdm study``; a path-like
    name must never write a manifest outside the store (checked by the sandbox fixture)."""
    rng = random.Random(5)
    (sandbox / "slab.toml").write_text(sine_slab_toml("slab"))
    for i in range(25):
        text = mutate_text(STUDY, rng)
        study = sandbox / f"study{i}.toml"
        study.write_text(text)
        call(["study", "--study-file", study, "--store", sandbox / "S"], f"study {i}", text)
        studies = sandbox / "S" / "studies"
        if studies.exists():
            assert all(p.parent == studies for p in studies.rglob("*")), text


def _manifest(store: ResultStore) -> dict:
    runs = [{"case": r["case"], "method": r["method"], "options": r["options"], "n": r["n"], "key": r["key"]}
            for r in store.records()]
    return {"name": "fuzz", "notes": ["a note"], "runs": runs}


def test_fuzz_manifests(sandbox):
    """60 mutants of a study manifest read by ``claims --study fuzz`` (the first also by
    ``report``, which reads it the same way): a bad manifest is one line, exit 2."""
    rng = random.Random(31)
    store = _fake_store(sandbox / "S")
    (store.path / "studies").mkdir()
    path = store.path / "studies" / "fuzz.json"
    for i in range(60):
        text = mutate_json(_manifest(store), rng)
        path.write_text(text)
        call(["claims", "--store", store.path, "--study", "fuzz"], f"manifest {i} claims", text)
        if i == 0:
            call(["report", "--store", store.path, "--study", "fuzz", "--out", sandbox / f"R{i}", "--format", "html"],
                 f"manifest {i} report", text)


def test_fuzz_reference_cache(sandbox, monkeypatch):
    """40 mutants of a cached FEM P2 reference entry (its metadata mutated, or its values file
    truncated or replaced by text): every one is used only if valid, else solved again; the level
    solution is always the clean one and nothing but a warning line is printed."""
    import io
    from contextlib import redirect_stderr

    import numpy as np

    from sphfdm.core.registry import get_case
    from sphfdm.references import reference as ref

    monkeypatch.setenv("SPHFDM_CACHE", str(sandbox / "cache"))
    rng = random.Random(11)
    problem, settings = get_case("robin-1d"), ref.ReferenceSettings(n_start=11)
    clean = ref.level_solution(problem, 11, settings).values
    key = ref.cache_key(problem, 11, settings)
    meta, values = sandbox / "cache" / f"{key}.json", sandbox / "cache" / f"{key}.npz"
    good_meta, good_values = json.loads(meta.read_text()), values.read_bytes()
    for i in range(40):
        meta.write_text(json.dumps(good_meta))
        values.write_bytes(good_values)
        if i % 4 == 3:
            mutant = rng.choice(["text", "truncate"])
            values.write_bytes(b"T,x\n1,2\n" if mutant == "text" else good_values[:rng.randrange(len(good_values))])
        else:
            mutant = mutate_json(good_meta, rng)
            meta.write_text(mutant)
        err = io.StringIO()
        try:
            with redirect_stderr(err):
                got = ref.level_solution(problem, 11, settings)
        except BaseException as exc:  # noqa: BLE001 - any escape is a test failure showing the input
            pytest.fail(f"cache {i}: {type(exc).__name__}: {exc}\n--- mutant ---\n{str(mutant)[:2000]}")
        np.testing.assert_array_equal(got.values, clean, err_msg=f"cache {i}: {str(mutant)[:2000]}")
        lines = err.getvalue().strip().splitlines()
        assert len(lines) <= 1 and all(line.startswith("sphfdm: warning: reference cache:") for line in lines), \
            f"cache {i}: {err.getvalue()}\n--- mutant ---\n{str(mutant)[:2000]}"


class _EntryPoint:
    """An installed plugin's entry point, as ``importlib.metadata`` gives it (faked)."""

    def __init__(self, name, load):
        self.name, self.value, self._load = name, f"fuzz_plugin:{name}", load
        self.dist = type("Dist", (), {"name": "fuzz-dist"})()

    def load(self):
        return self._load()


OPTION_NAMES = ["json", "n", "dx", "store", "kappa", "scheme", "dt_factor", "normalize", "no_normalize", "help",
                "command", "max_steps", "fuzz_a", "fuzz_b", "x" * 60, "_private", "case"]
OPTION_VALUES = [1, 1.5, -1.0, True, False, "a", "", None, [1], float("nan"), 10 ** 40]


def _plugin_method(rng: random.Random):
    """A random plugin method: one to three options of random names, types, defaults, choices."""
    from dataclasses import make_dataclass

    from sphfdm.core.method import Method, option

    fields = []
    for _ in range(rng.randint(1, 3)):
        kind = rng.choice([bool, int, float, str, list, "int | None"])
        choices = rng.choice([None, None, ("a", "b"), (1, 2), ()])
        meta = option(rng.choice(OPTION_VALUES), "fuzzed", **({"choices": choices} if choices is not None else {}))
        fields.append((rng.choice(OPTION_NAMES), kind, meta))
    names = [f[0] for f in fields]
    if len(set(names)) < len(names):
        fields = fields[:1]

    def build():
        options = make_dataclass("FuzzOptions", fields, frozen=True)
        return Method(f"fuzz-{rng.randrange(10 ** 6)}", "a fuzzed plugin", options,
                      fixed=lambda problem, n, o: (_ for _ in ()).throw(RuntimeError("not run")))
    return build


def test_fuzz_plugin_options(sandbox, monkeypatch):
    """30 random plugins, each with one to three options of random names (core flags among them),
    types, defaults and choices: ``sphfdm methods`` and ``sphfdm run`` work, and a plugin that
    cannot be used costs one warning line."""
    from sphfdm.core import registry

    rng = random.Random(99)
    try:
        for i in range(30):
            plugin = _plugin_method(rng)
            monkeypatch.setattr(registry, "_entry_points", lambda group, p=plugin: [_EntryPoint("fuzz", p)]
                                if group == registry.METHOD_GROUP else [])
            registry.methods.cache_clear()
            registry.cases.cache_clear()
            registry._problems.clear()
            call(["methods"], f"plugin {i} methods", repr(plugin.__closure__))
            call(["run", "robin-1d", "--n", "11", "--json"], f"plugin {i} run", repr(plugin.__closure__))
    finally:
        monkeypatch.undo()
        registry.methods.cache_clear()
        registry.cases.cache_clear()
        registry._problems.clear()
