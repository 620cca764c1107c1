"""Small pieces shared by the study tests (tests/test_report.py, tests/test_sweep.py)."""
from __future__ import annotations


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
