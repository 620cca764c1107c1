"""The module paths of before the core moved to ``sphfdm.core``, kept importable.

``import sphfdm.solver.band`` (or ``sphfdm.registry``, ...) loads ``sphfdm.core.band`` and binds
the same module object under the old name, so a user script or plugin written against the old
paths keeps working and sees the same objects (one ``Problem`` class, one registry). Nothing in
the package imports these names; a meta-path finder serves them on demand, so no moved module is
imported before it is asked for (sympy stays lazy).
"""
from __future__ import annotations

import importlib
import importlib.util
import sys

MOVED = {**{f"sphfdm.solver.{name}": f"sphfdm.core.{name}"
            for name in ("band", "budget", "case", "case_file", "defects", "expressions", "manufactured",
                         "method", "problem", "solution")},
         "sphfdm.solver.particles": "sphfdm.core.lattice", "sphfdm.solver.front_common": "sphfdm.core.front",
         "sphfdm.registry": "sphfdm.core.registry"}
"""Old module path -> the module it is now."""


class _Alias:
    """A loader (the two methods the import system calls) that hands back the target module."""

    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec):
        return importlib.import_module(self.target)

    def exec_module(self, module) -> None:
        """The target module is already executed."""


class _MovedModules:
    """A meta-path finder (``find_spec``) of the old module paths."""

    def find_spec(self, fullname, path, target=None):
        new = MOVED.get(fullname)
        return None if new is None else importlib.util.spec_from_loader(fullname, _Alias(new))


if not any(isinstance(f, _MovedModules) for f in sys.meta_path):
    sys.meta_path.append(_MovedModules())
