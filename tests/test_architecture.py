"""Shape of the package: one import package ``sphfdm`` made of rooms, imports that name their files,
no import cycles, a core that imports no other room, the old module paths, ``python -m sphfdm``.

The rooms are the top-level folders that pyproject's ``package-dir`` installs as ``sphfdm.<room>``;
their sub-packages (folders with an ``__init__.py``) are found by walking them. The facade
``sphfdm/`` holds the package's own modules (``__init__``, ``__main__``, ``legacy_paths``).
Imports are read with ``ast`` everywhere in a file, inside functions too. Modules named by string
(``importlib``) are out of scope: ``core/registry.py`` names the builtin method and case modules
by string on purpose, so that the core loads them without importing them.
"""
import ast
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FACADE = ROOT / "sphfdm"
_PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
ROOMS = {"sphfdm": FACADE, **{name: ROOT / folder for name, folder in _PYPROJECT["package-dir"].items()}}
"""Top-level package name -> its folder."""


def _packages() -> dict[str, Path]:
    """Every package of the repository (the rooms and their sub-packages) -> its folder."""
    out = {}
    for name, folder in ROOMS.items():
        for init in sorted(folder.rglob("__init__.py")):
            out[".".join((name, *init.parent.relative_to(folder).parts))] = init.parent
    return out


PACKAGES = _packages()


def _modules() -> dict[str, Path]:
    """Every module of the package by dotted name -> its file."""
    out = {}
    for package, folder in PACKAGES.items():
        for path in folder.glob("*.py"):
            out[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path):
    """(node, absolute module, its names as possible submodules) of every import in module ``name``."""
    package = name if path.stem == "__init__" else name.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node, alias.name, []
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            yield node, base, [f"{base}.{a.name}" for a in node.names]


def _sphfdm_imports(name: str, path: Path) -> set[str]:
    """The sphfdm modules ``name`` imports anywhere (module level or inside functions). ``from P
    import m`` of a submodule ``m`` depends on ``P.m``, not on what ``P``'s ``__init__`` binds."""
    found = set()
    for _, module, submodules in _imports(name, path):
        named = [s for s in submodules if s in MODULES]
        found |= {t for t in named + ([module] if len(named) < max(len(submodules), 1) else [])
                  if t in MODULES and t != name}
    return found


def _within(module: str, package: str = "sphfdm") -> bool:
    return module == package or module.startswith(package + ".")


def _where(path: Path, node: ast.stmt) -> str:
    return f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}"


def test_packages_are_discovered_and_installed():
    """Every package folder is listed in pyproject's ``packages`` (else a wheel would leave it out)."""
    assert {"sphfdm", "sphfdm.core", "sphfdm.solver", "sphfdm.references", "sphfdm.studies"} <= set(PACKAGES)
    assert sorted(PACKAGES) == sorted(_PYPROJECT["packages"])


def test_no_import_cycles():
    graph = {name: _sphfdm_imports(name, path) for name, path in MODULES.items()}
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


def test_the_core_imports_only_the_core():
    """``sphfdm.core`` imports nothing from solver/, references/, studies/ or the facade."""
    core = [name for name in MODULES if _within(name, "sphfdm.core")]
    assert "sphfdm.core.problem" in core
    bad = [_where(MODULES[name], node) for name in core for node, module, _ in _imports(name, MODULES[name])
           if _within(module) and not _within(module, "sphfdm.core")]
    assert not bad, "the core imports another room:\n" + "\n".join(bad)


def test_no_absolute_sphfdm_import_in_the_package():
    """Imports between rooms (and within one) are relative: ``from ..core.problem import Problem``."""
    bad = [_where(path, node) for name, path in MODULES.items() for node, module, _ in _imports(name, path)
           if not getattr(node, "level", 0) and _within(module)]
    assert not bad, "absolute sphfdm imports inside the package:\n" + "\n".join(bad)


def _package_folders(init: Path) -> list[Path]:
    """Where the modules of the package whose ``__init__.py`` is ``init`` live: its folder; for the
    top-level package the repository root (the rooms, pyproject ``package-dir``) and the facade."""
    return [ROOT, FACADE] if init == FACADE / "__init__.py" else [init.parent]


def _find(folders: list[Path], parts: list[str]) -> Path | None:
    """The file (``module.py`` or ``package/__init__.py``) of the dotted ``parts`` below ``folders``."""
    for base in folders:
        target = base.joinpath(*parts)
        for candidate in (target / "__init__.py", target.with_suffix(".py")):
            if candidate.is_file():
                return candidate
    return None


def _bound_names(path: Path) -> set[str]:
    """The names a module binds at its top level (definitions, assignments, imports) and those its
    ``__all__`` lists (a module ``__getattr__`` may provide them on first use)."""
    names = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names |= {n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)}
            if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
                names |= {c.value for c in ast.walk(node.value) if isinstance(c, ast.Constant)}
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
    return names


def _unresolved(path: Path, node: ast.ImportFrom) -> list[str]:
    """What a relative import in ``path`` names that is no file of the repository, found from the
    importing file's folder alone (each further dot is the folder above). The module it imports
    from must be a file; a name imported from a package must be a module file of that package or
    a name its ``__init__.py`` binds."""
    init = FACADE / "__init__.py" if path.parent == FACADE else path.parent / "__init__.py"
    for _ in range(node.level - 1):
        if init == FACADE / "__init__.py":
            return ["beyond the top-level package"]
        init = init.parent.parent / "__init__.py"
        init = FACADE / "__init__.py" if init.parent == ROOT else init
    source = init if not node.module else _find(_package_folders(init), node.module.split("."))
    if source is None:
        return [f"no file for {'.' * node.level}{node.module}"]
    if source.name != "__init__.py":
        return []
    bound = _bound_names(source)
    return [f"{a.name} is neither a module of {source.parent.relative_to(ROOT)} nor bound by its __init__.py"
            for a in node.names if a.name != "*" and a.name not in bound and _find(_package_folders(source), [a.name]) is None]


def test_every_relative_import_resolves_to_a_repository_file():
    unresolved, checked = [], 0
    for name, path in MODULES.items():
        for node, _, _ in _imports(name, path):
            if isinstance(node, ast.ImportFrom) and node.level:
                checked += 1
                unresolved += [f"{_where(path, node)}  ({why})" for why in _unresolved(path, node)]
    assert checked > 100
    assert not unresolved, "relative imports that name no file of the repository:\n" + "\n".join(unresolved)


def test_the_resolution_finds_files_and_rejects_missing_ones():
    def problems(path, source):
        return _unresolved(path, ast.parse(source).body[0])

    assert problems(ROOT / "solver" / "sph.py", "from ..core.problem import Problem") == []
    assert problems(FACADE / "__init__.py", "from .core import registry") == []
    assert problems(FACADE / "__init__.py", "from . import legacy_paths") == []
    assert problems(ROOT / "studies" / "cli.py", "from . import store") == []
    assert problems(ROOT / "solver" / "sph.py", "from .problem import Problem") == ["no file for .problem"]
    assert problems(ROOT / "solver" / "sph.py", "from ...core import problem") == ["beyond the top-level package"]
    assert problems(ROOT / "studies" / "cli.py", "from . import nothing_here") == [
        "nothing_here is neither a module of studies nor bound by its __init__.py"]


def _python(code_or_args, cwd):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([sys.executable, *code_or_args], capture_output=True, text=True, cwd=cwd, env=env)


def test_old_module_paths_are_the_core_modules(tmp_path):
    """Every path of before the move imports, in a fresh interpreter, as the very module object of
    its ``sphfdm.core`` target; sympy is imported by the manufactured module only."""
    code = """if True:
        import importlib, sys
        from sphfdm.legacy_paths import MOVED
        lazy = {old: new for old, new in MOVED.items() if not new.endswith(".manufactured")}
        assert len(lazy) < len(MOVED)
        for old, new in lazy.items():
            exec(f"import {old}")
            assert sys.modules[old] is importlib.import_module(new), old
            parent, _, leaf = old.rpartition(".")
            assert getattr(sys.modules[parent], leaf) is sys.modules[new], old
        assert "sympy" not in sys.modules, "sympy imported by a non-manufactured module"
        for old, new in MOVED.items():
            assert importlib.import_module(old) is importlib.import_module(new), old
        from sphfdm.solver import problem
        from sphfdm.core.problem import Problem
        assert problem.Problem is Problem
        print(len(MOVED))
    """
    proc = _python(["-c", code], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout) >= 11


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
