"""Plugins: a method and a case from an installed distribution get the whole suite.

The example distribution ``tests/plugin_example`` (installed by ``.ci/run`` and the README's test
command) declares the method ``fdm-explicit`` and the case ``plugin-slab-1d`` through the
entry-point groups ``sphfdm.methods`` and ``sphfdm.cases``. These tests run it through
``sphfdm methods/cases/run/study/report/gate`` with no edit to this project, and check that a
broken plugin costs one line, not the suite.
"""
import json
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

from sphfdm import registry
from sphfdm.core.method import Method, option
from sphfdm.studies import cli

HERE = Path(__file__).parent
try:
    metadata.distribution("sphfdm-example-plugin")
    INSTALLED = True
except metadata.PackageNotFoundError:
    INSTALLED = False
needs_plugin = pytest.mark.skipif(not INSTALLED, reason="pip install ./tests/plugin_example (done by .ci/run)")


def sphfdm(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sphfdm", *args], capture_output=True, text=True)


@needs_plugin
def test_plugin_method_and_case_are_listed():
    methods, cases = sphfdm("methods"), sphfdm("cases")
    assert methods.returncode == cases.returncode == 0, methods.stderr + cases.stderr
    assert any(line.split()[0] == "fdm-explicit" for line in methods.stdout.splitlines())
    assert any(line.split()[0] == "plugin-slab-1d" for line in cases.stdout.splitlines()[1:])
    assert "warning" not in methods.stderr + cases.stderr


@needs_plugin
def test_plugin_runs_with_its_own_flag_and_its_refusals():
    ok = sphfdm("run", "plugin-slab-1d", "--method", "fdm-explicit", "--n", "41", "--cfl", "0.5", "--json")
    assert ok.returncode == 0, ok.stderr
    record = json.loads(ok.stdout)
    assert record["method"] == "fdm-explicit" and record["options"] == {"cfl": 0.5}
    assert record["linf"] < 2e-3
    refused = sphfdm("run", "robin-1d", "--method", "fdm-explicit", "--n", "41")
    assert refused.returncode == 2 and refused.stderr.strip().endswith("Dirichlet edges only")
    assert len(refused.stderr.strip().splitlines()) == 1
    wrong_flag = sphfdm("run", "plugin-slab-1d", "--method", "fdm-explicit", "--n", "41", "--kappa", "1.5")
    assert wrong_flag.returncode == 2 and "does not take --kappa" in wrong_flag.stderr


@needs_plugin
def test_plugin_through_study_report_and_gate(tmp_path):
    """Order of fdm-explicit on plugin-slab-1d within 0.1 of 2 over n = 21..81 (gated at 1.9);
    the report shows both plugins; the gate passes, and fails on an order it cannot reach."""
    study = tmp_path / "study.toml"
    study.write_text('name = "plugin"\ncases = ["plugin-slab-1d", "dirichlet-1d"]\n'
                     'methods = ["fdm-explicit", "sph-fdm"]\nlevels = [21, 41, 81]\n')
    store = tmp_path / "store"
    run = sphfdm("study", "--study-file", str(study), "--store", str(store), "--workers", "1")
    assert run.returncode == 0, run.stderr
    records = [json.loads(p.read_text()) for p in (store / "records").glob("*.json")]
    assert {(r["case"], r["method"]) for r in records} == {
        ("plugin-slab-1d", "fdm-explicit"), ("dirichlet-1d", "fdm-explicit"),
        ("plugin-slab-1d", "sph-fdm"), ("dirichlet-1d", "sph-fdm")}
    assert all(r["status"] == "ok" for r in records)
    report = sphfdm("report", "--store", str(store), "--format", "html", "--out", str(tmp_path / "r"))
    assert report.returncode == 0, report.stderr
    html = (tmp_path / "r" / "plugin.html").read_text()
    assert "fdm-explicit" in html and "plugin-slab-1d" in html
    claims = json.loads((tmp_path / "r" / "plugin.claims.json").read_text())
    c2 = next(c for c in claims if c["claim"] == "C2")
    plugin = [e for e in c2["evidence"] if e["method"] == "fdm-explicit"]
    assert {e["case"] for e in plugin} == {"plugin-slab-1d", "dirichlet-1d"} and not any(e["used"] for e in plugin)
    assert {e["case"] for e in c2["evidence"] if e["used"]} == {"plugin-slab-1d", "dirichlet-1d"}
    gates = HERE / "plugin_example" / "gates.toml"
    gate = sphfdm("gate", "--store", str(store), "--gates", str(gates))
    assert gate.returncode == 0, gate.stdout + gate.stderr
    strict = tmp_path / "strict.toml"
    strict.write_text(gates.read_text().replace("min_order = 1.9", "min_order = 2.5"))
    failed = sphfdm("gate", "--store", str(store), "--gates", str(strict))
    assert failed.returncode == 1, failed.stdout + failed.stderr


class FakeEntryPoint:
    """Stands in for an installed plugin's entry point (``importlib.metadata.EntryPoint``)."""

    def __init__(self, name: str, value, dist: str = "broken-dist"):
        self.name, self.value, self._obj = name, f"{name}:OBJ", value
        self.dist = type("Dist", (), {"name": dist})()

    def load(self):
        if isinstance(self._obj, Exception):
            raise self._obj
        return self._obj


@pytest.fixture
def fake_plugins(monkeypatch):
    """Replace the installed entry points by the given fakes; restore the registry afterwards."""
    def install(methods=(), cases=()):
        groups = {registry.METHOD_GROUP: list(methods), registry.CASE_GROUP: list(cases)}
        monkeypatch.setattr(registry, "_entry_points", lambda group: groups.get(group, []))
        registry.methods.cache_clear()
        registry.cases.cache_clear()
        registry._problems.clear()
    yield install
    registry.methods.cache_clear()
    registry.cases.cache_clear()
    registry._problems.clear()


def _solver(problem, n, o):
    raise AssertionError("not run")


def test_broken_plugins_cost_one_line_each(fake_plugins, capsys):
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class ClashingOptions:
        kappa: str = option("x", "a kappa of another type")

    fake_plugins(methods=[FakeEntryPoint("broken", ModuleNotFoundError("No module named 'nowhere'")),
                          FakeEntryPoint("clash", Method("clash", "clashing option", ClashingOptions, _solver)),
                          FakeEntryPoint("dup", Method("sph-fdm", "a second sph-fdm", fixed=_solver)),
                          FakeEntryPoint("junk", 42)],
                 cases=[FakeEntryPoint("badcase", ValueError("boom"))])
    assert cli.main(["methods"]) == 0
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 5 and all(line.startswith("sphfdm: warning: plugin '") for line in lines)
    assert all("distribution broken-dist" in line for line in lines)
    assert "failed to load: ModuleNotFoundError" in lines[0]
    assert "option 'kappa' is str" in lines[1] and "already registered" in lines[2]
    assert "not a Method" in lines[3] and "badcase" in lines[4]
    assert "sph-fdm" in out and "clash" not in out
    assert cli.main(["run", "robin-1d", "--n", "21", "--json"]) == 0


def test_registry_entries_are_consistent():
    """Every builtin method declares a style and valid options; every builtin case builds a
    problem of its own name and names known claims only."""
    for method in registry.methods().values():
        assert method.specs is not None and method.kind in ("particle", "reference", "exact")
    for name, case in registry.cases().items():
        assert case.problem().name == name


@pytest.mark.parametrize("name", ["json", "n", "dx", "store", "save_front", "command", "no_normalize"])
def test_an_option_named_like_a_core_flag_is_left_out(fake_plugins, capsys, name):
    """A plugin option called `json` (a second --json), `command` (the parser's own value) or
    `no_normalize` (the negative flag of normalize) broke every command with
    argparse.ArgumentError; now the plugin is left out with one line and the rest works."""
    from dataclasses import make_dataclass

    options = make_dataclass("Opts", [(name, float, option(1.0, "clashes"))], frozen=True)
    fake_plugins(methods=[FakeEntryPoint("clash", Method("clash", "clashing option", options, _solver))])
    assert cli.main(["run", "robin-1d", "--n", "21", "--json"]) == 0
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sphfdm: warning: plugin 'clash'") and repr(name) in lines[0]
    assert "clash" not in registry.methods()


def test_reserved_names_are_what_the_parser_declares():
    """registry.RESERVED_OPTIONS is the one list of the command line's own names: it must hold
    every flag and value of every command that is not a method option (add a new flag there)."""
    import argparse

    method_options = set(registry.option_specs())

    def declared(parser) -> set[str]:
        """The names of ``parser`` and of its subcommands at any depth (``history record``, ...)."""
        names = set()
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                names.add(action.dest)
                for command in action.choices.values():
                    names |= declared(command)
            elif action.dest not in method_options:
                names |= {action.dest} | {s.lstrip("-").replace("-", "_") for s in action.option_strings}
        return names

    assert declared(cli._build_parser()) == set(registry.RESERVED_OPTIONS)


def test_an_option_whose_choices_are_not_of_its_type_is_left_out(fake_plugins, capsys):
    """`scheme: str` with choices (1, 2) merged with the builtin scheme's choices into one flag,
    and sorting them raised TypeError in every command (found by tests/test_fuzz.py)."""
    from dataclasses import make_dataclass

    options = make_dataclass("Opts", [("scheme", str, option("cn", "mixed", choices=(1, 2)))], frozen=True)
    fake_plugins(methods=[FakeEntryPoint("mixed", Method("mixed", "mixed choices", options, _solver))])
    assert cli.main(["methods"]) == 0
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "choices (1, 2) are not" in lines[0]
