"""What the case families share: the exact-solution protocol and its checks, the boundary flux of an
exact solution, and the declaration of a builtin case.

Heat equation ``rho_c T_t = div(k grad T)`` in SI units: lengths in m, t in s, T in K,
k in W/(m K), rho_c in J/(m^3 K), alpha = k/rho_c in m^2/s, h and h_c in W/(m^2 K),
latent heat per unit volume in J/m^3.

Every exact solution is a callable ``T(x, y, t) -> ndarray``: x and y are arrays or scalars that
broadcast together (y is accepted and ignored by the 1D cases), t is a float. Every solution
also has an analytic ``grad(x, y, t) -> (dT/dx, dT/dy)`` so that boundary fluxes can be
computed exactly (see ``flux_into_body``). A 3D solution also takes the keyword ``z``:
``T(x, y, t, z=z)`` and ``grad(x, y, t, z=z) -> (dT/dx, dT/dy, dT/dz)``.

Sign conventions (docs/method.md, boundary closures), with n the outward normal of the body:
  * Neumann: ``-k dT/dn = -q``, q the heat flux INTO the body, i.e. ``q = k dT/dn``.
  * Robin:   ``-k dT/dn = h (T - T_inf)``; the 1D/2D cases use ``h = Bi k`` on a unit length.

All eigenvalues and similarity constants are computed with ``scipy.optimize.brentq`` on
brackets derived in their docstrings; nothing is a typed-in constant.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...core.case import Case
from ...core.problem import Field, Material, Problem

Array = NDArray[np.float64]
Edge = Literal["left", "right", "bottom", "top"]

XTOL = 1e-15
"""Absolute root tolerance of brentq; its default relative tolerance (4 eps) also applies."""

UNIT = Material(k=1.0, rho_c=1.0)
"""k = rho_c = 1: the material of the dimensionless cases."""

_OUTWARD_NORMALS: dict[str, tuple[float, float]] = {
    "left": (-1.0, 0.0),
    "right": (1.0, 0.0),
    "bottom": (0.0, -1.0),
    "top": (0.0, 1.0),
}


class ExactSolution(Protocol):
    """What every exact solution offers: its value and its analytic gradient (a 3D solution also
    takes ``z=``)."""

    def __call__(self, x: ArrayLike, y: ArrayLike, t: float) -> Array: ...

    def grad(self, x: ArrayLike, y: ArrayLike, t: float) -> tuple[Array, ...]: ...


def xy(x: ArrayLike, y: ArrayLike) -> tuple[Array, Array]:
    """x and y as float arrays broadcast to a common shape."""
    bx, by = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    return bx, by


def require_positive(**values: float) -> None:
    for name, value in values.items():
        if not value > 0.0:
            raise ValueError(f"{name} must be positive, got {value!r}")


def require_interface(a: float, length: float) -> None:
    require_positive(length=length)
    if not 0.0 < a < length:
        raise ValueError(f"interface a = {a!r} must lie strictly inside (0, {length!r})")


def flux_into_body(solution: ExactSolution, edge: Edge,
                   k: float = 1.0) -> Callable[[ArrayLike, ArrayLike, float], Array]:
    """q_in(x, y, t) = k grad(T) . n_out on the named edge, from the analytic gradient.

    Edges: "left" (n = -x), "right" (+x), "bottom" (-y), "top" (+y); 1D uses left/right. This
    is the Neumann datum q (-k dT/dn = -q, q the heat flux into the body), W/m^2. (1D and 2D:
    no 3D case takes a face flux from here.)
    """
    nx, ny = _OUTWARD_NORMALS[edge]

    def q_in(x: ArrayLike, y: ArrayLike, t: float) -> Array:
        dtdx, dtdy = solution.grad(x, y, t)
        return k * (nx * dtdx + ny * dtdy)

    return q_in


def initial_from_exact(sol: ExactSolution, name: str) -> Field:
    """The initial field T(x, y, 0) (T(x, y, z, 0) in 3D) sampled from the exact solution of case
    ``name``."""
    def initial(x: ArrayLike, y: ArrayLike, t: float, z: ArrayLike | None = None) -> Array:
        return sol(x, y, 0.0) if z is None else sol(x, y, 0.0, z=z)

    return Field.function(initial, f"exact:{name}@t=0", time_dependent=False)


def declare(cases: list[Case], name: str, claims: tuple[str, ...], purpose: str,
            expected_order: float | None = None):
    """Decorator: ``builder(name) -> Problem`` becomes the argument-free builder of the ``Case``
    ``name`` (claims, purpose, and the L-infinity order theory predicts when it is below 2,
    ``Case.expected_order``), which is appended to ``cases``; so the name is written once."""
    def register(builder: Callable[[str], Problem]) -> Callable[[], Problem]:
        def build() -> Problem:
            return builder(name)
        build.__name__, build.__qualname__, build.__doc__ = builder.__name__, builder.__qualname__, builder.__doc__
        build.__module__ = builder.__module__
        cases.append(Case(name, build, claims, purpose, expected_order=expected_order))
        return build
    return register


def declare_text(cases: list[Case], texts: dict[str, str], name: str, claims: tuple[str, ...], purpose: str,
                 body: str) -> None:
    """Declare the case ``name`` from the case-file text ``body`` (all but its name line), kept in
    ``texts`` by name and appended to ``cases``; the purpose is also the problem's description."""
    texts[name] = f'\nname = "{name}"\n{body}'

    def build() -> Problem:
        from dataclasses import replace

        from ...core.case_file import load_case_text  # sympy is imported only when a case is built

        problem = load_case_text(texts[name], f"builtin:{name}")
        return replace(problem, description=purpose)
    build.__name__ = name.replace("-", "_")
    cases.append(Case(name, build, claims, purpose))
