"""sphfdm: a verification and benchmark suite for the SPH-FDM heat-conduction method.

The public API::

    from sphfdm import Problem, Case, Method, Solution, solve, methods, cases

* ``Problem`` (with ``Field``, ``Material``, ``Dirichlet``, ``Neumann``, ``Robin``, ``Interface``,
  ``PhaseChange``): the solver-agnostic physics of a case;
* ``Case``: a named problem builder with the claims it is evidence for (``CaseTags`` derived);
* ``Method`` (with ``option`` for its options dataclass): a solver by name;
* ``Solution`` (with ``InterfaceFields``, ``FrontResult``, ``EnergyBalance``): what a method returns;
* ``solve(problem, n, method="sph-fdm", **options)``, ``methods()``, ``cases()``,
  ``get_method``, ``get_case``, ``load_case``: the registries, builtins and plugins (entry-point
  groups ``sphfdm.methods`` and ``sphfdm.cases``).

The command line is ``sphfdm`` (or ``python -m sphfdm``); see ``docs/``.

The shared model moved from ``sphfdm.solver`` (and ``sphfdm.registry``) to ``sphfdm.core``; the old
module paths, which user scripts and plugins import (docs/plugins.md), stay importable as aliases of
the new modules (``legacy_paths``).

The names are bound on first use (PEP 562 ``__getattr__``): ``import sphfdm`` itself imports no
model, so the ``sphfdm`` command (``launcher``) has its signal handling in place before numpy,
scipy and the solvers load.
"""
import importlib

from . import legacy_paths  # noqa: F401  (installs the finder of the old module paths)

_SOURCES = {
    "core.case": ("Case", "CaseTags"),
    "core.method": ("Method", "NoOptions", "option"),
    "core.problem": ("Dirichlet", "Field", "Interface", "Material", "Neumann", "PhaseChange", "Problem",
                     "ProblemError", "Robin"),
    "core.registry": ("cases", "get_case", "get_method", "load_case", "methods", "plugin_problems", "solve"),
    "core.solution": ("EnergyBalance", "FrontResult", "InterfaceFields", "Solution"),
}
_MODULE_OF = {name: module for module, names in _SOURCES.items() for name in names}

__all__ = ["Case", "CaseTags", "Dirichlet", "EnergyBalance", "Field", "FrontResult", "Interface", "InterfaceFields",
           "Material", "Method", "Neumann", "NoOptions", "PhaseChange", "Problem", "ProblemError", "Robin",
           "Solution", "cases", "get_case", "get_method", "load_case", "methods", "option", "plugin_problems",
           "solve"]


def __getattr__(name: str):
    """A public name, imported from its module on first use and then bound here."""
    if name not in _MODULE_OF:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_MODULE_OF[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
