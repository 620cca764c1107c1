"""Shape of the package: one import package ``sphfdm``, no import cycles, ``python -m sphfdm``."""
import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"sphfdm": ROOT / "sphfdm", "sphfdm.core": ROOT / "core", "sphfdm.solver": ROOT / "solver",
            "sphfdm.references": ROOT / "references", "sphfdm.studies": ROOT / "studies"}


def _modules() -> dict[str, Path]:
    out = {}
    for package, folder in PACKAGES.items():
        for path in folder.glob("*.py"):
            out[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return out


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The sphfdm modules ``name`` imports anywhere (module level or inside functions)."""
    package = name if path.stem == "__init__" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        found |= {t for t in targets if t in known and t != name}
    return found


def test_no_import_cycles():
    modules = _modules()
    graph = {name: _imports(name, path, set(modules)) for name, path in modules.items()}
    graph = {k: {v for v in vs if v != "sphfdm"} for k, vs in graph.items()}  # the facade imports all
    state: dict[str, int] = {}

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                pytest.fail("import cycle: " + " -> ".join(stack[stack.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])


def _python(code_or_args, cwd):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([sys.executable, *code_or_args], capture_output=True, text=True, cwd=cwd, env=env)


@pytest.mark.parametrize("generic", ["solver", "references", "studies"])
def test_no_generic_top_level_module_outside_the_repository(tmp_path, generic):
    proc = _python(["-c", f"import {generic}"], tmp_path)
    assert proc.returncode == 1 and f"No module named '{generic}'" in proc.stderr


def test_python_m_sphfdm_is_the_command(tmp_path):
    proc = _python(["-m", "sphfdm", "methods"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert any(line.split()[0] == "sph-fdm" for line in proc.stdout.splitlines())


def test_public_api():
    import sphfdm

    problem = sphfdm.get_case("robin-1d")
    solution = sphfdm.solve(problem, 21, "sph-fdm", kappa=1.5)
    assert isinstance(solution, sphfdm.Solution) and solution.options["kappa"] == 1.5
    assert isinstance(sphfdm.methods()["fem-p1"], sphfdm.Method)
    assert isinstance(sphfdm.cases()["robin-1d"], sphfdm.Case)
    assert sphfdm.cases()["robin-2d"].tags.dim == 2 and "C3" in sphfdm.cases()["robin-2d"].claims
