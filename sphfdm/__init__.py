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
"""
from . import legacy_paths  # noqa: F401  (installs the finder of the old module paths)
from .core.case import Case, CaseTags
from .core.method import Method, NoOptions, option
from .core.problem import Dirichlet, Field, Interface, Material, Neumann, PhaseChange, Problem, ProblemError, Robin
from .core.registry import cases, get_case, get_method, load_case, methods, plugin_problems, solve
from .core.solution import EnergyBalance, FrontResult, InterfaceFields, Solution

__all__ = ["Case", "CaseTags", "Dirichlet", "EnergyBalance", "Field", "FrontResult", "Interface", "InterfaceFields",
           "Material", "Method", "Neumann", "NoOptions", "PhaseChange", "Problem", "ProblemError", "Robin",
           "Solution", "cases", "get_case", "get_method", "load_case", "methods", "option", "plugin_problems",
           "solve"]
