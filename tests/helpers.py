"""Small pieces shared by the study tests (tests/test_report.py, tests/test_sweep.py)."""
from __future__ import annotations

import shutil
from pathlib import Path


class QuietProgress:
    """A ``run_study`` progress sink that prints nothing."""

    def update(self, label, status):
        pass


def sine_slab_toml(name: str | None = None) -> str:
    """A user case file (TOML text): the unit slab, T = 0 walls, T0 = sin(pi x) and its exact
    decay exp(-pi^2 t) sin(pi x), t_end 0.05; ``name`` (written verbatim, unescaped) if given."""
    head = "" if name is None else f'name = "{name}"\n'
    return head + '''dim = 1
extent = [1.0]
t_end = 0.05
[material]
k = 1
rho_c = 1
[boundary.left]
type = "dirichlet"
value = 0
[boundary.right]
type = "dirichlet"
value = 0
[initial]
T = "sin(pi*x)"
[exact]
T = "exp(-pi**2*t)*sin(pi*x)"
'''


def synthetic_family(case: str, method: str, order: float, levels, band_order: float | None = None,
                     dim: int = 2, shape: str = "box") -> list[dict]:
    """Stored records of one synthetic family: errors 0.5 dx^order (band: dx^band_order) with a
    ±1 % wobble at the given levels, so every fit is asymptotic with a narrow CI."""
    band_order = order if band_order is None else band_order
    out = []
    for k, n in enumerate(levels):
        dx = 1.0 / (n - 1)
        wobble = 1.0 + 0.01 * (-1) ** k
        out.append({"case": case, "case_text": f"name={case};synthetic", "method": method, "options": {},
                    "resolved_options": {"kappa": 1.2, "normalize": method == "sph-fdm"}, "n": n, "dx": dx,
                    "dt": dx * dx, "linf": 0.5 * dx ** order * wobble, "l2": 0.1 * dx ** order,
                    "band_linf": 0.5 * dx ** band_order * wobble, "wall_s": 0.1 * 4 ** k, "status": "ok",
                    "case_tags": {"dim": dim, "shape": shape}})
    return out


PROJECT_ROOT = Path(__file__).resolve().parents[1]
PROJECT_SOURCES = ("sphfdm", "core", "solver", "references", "studies", "pyproject.toml")
"""What a copy of the installable project needs: the package's rooms and its build file."""


def copy_sources(dest: Path) -> None:
    """Copy the project's sources (``PROJECT_SOURCES``, without caches) into the folder ``dest``."""
    for name in PROJECT_SOURCES:
        src = PROJECT_ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy(src, dest / name)
