"""What every method returns: nodes, values at t_end, resolution and cost, and typed parts for
interfaces, moving fronts and the energy balance."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

Interpolant = Callable[[np.ndarray], np.ndarray]
"""points (m, d) in m -> T at those points, from a method's own interpolation."""


@dataclass(frozen=True, eq=False)
class InterfaceFields:
    """Fields of an interface case: ``T_right`` (N,) the right-side limit at every node (T^+ at
    the interface with a contact jump, the node value elsewhere) and ``band`` (N,) the nodes
    within 2h of the interface (band of ``core.band``)."""

    T_right: np.ndarray
    band: np.ndarray


@dataclass(frozen=True)
class EnergyBalance:
    """Energy balance of a moving-front run over [t_start, t_end], per unit cross-section (J/m^2).

    ``wall_inflow`` = heat that entered through the walls (left + right); the balance is
    sensible_change + latent_change = wall_inflow up to ``defect``; ``error`` is the relative
    defect |defect| / |wall_inflow| (``core.front.energy_error``). The exact wall
    inflows are given where the case has an exact solution and the method computes them.
    """

    sensible_change: float
    latent_change: float
    wall_inflow_left: float
    wall_inflow_right: float
    error: float
    wall_inflow_exact_left: float | None = None
    wall_inflow_exact_right: float | None = None
    definition: str = ""

    @property
    def wall_inflow(self) -> float:
        return self.wall_inflow_left + self.wall_inflow_right

    @property
    def defect(self) -> float:
        return self.sensible_change + self.latent_change - self.wall_inflow

    @property
    def wall_inflow_exact(self) -> float | None:
        if self.wall_inflow_exact_left is None or self.wall_inflow_exact_right is None:
            return None
        return self.wall_inflow_exact_left + self.wall_inflow_exact_right


@dataclass(frozen=True, eq=False)
class FrontResult:
    """A moving front: its history (``times``, ``positions`` in s and m, subsampled to at most a
    few thousand points), the final position (m), |s - s_exact| at t_end (``error``) and the
    largest |s - s_exact| over all steps (``history_error``, where the method computes it); the
    wall values' mode per wall (how the walls were closed)."""

    times: np.ndarray
    positions: np.ndarray
    position: float
    error: float | None
    history_error: float | None = None
    wall_modes: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Solution:
    """Result of ``Method.solve(problem, n, options)``.

    ``nodes`` (N, d) in m, ``values`` (N,) at time ``t``; ``volumes`` (N,) are the quadrature
    weights of the nodes (m^d, summing to the domain size) used by the L2 norm; ``band`` marks
    the nodes within 2h of a boundary, interface or front (``core.band``). ``dofs`` is the
    number of unknowns the method solved for; ``steps`` the number of time steps of size ``dt``
    (s). ``options`` are the options as resolved by the method (defaults filled in, the dt factor
    the one used), by name; a method passes its options instance (a dataclass), which the Solution
    keeps as ``method_options`` and lists by name in ``options`` (a plugin may pass a mapping;
    ``method_options`` is then None).

    Typed parts: ``interface`` (interface cases), ``front`` and ``energy`` (moving fronts),
    ``interpolant`` (and ``interpolant_right``, the right limit at an interface) where the
    method evaluates its own solution between nodes. ``diagnostics`` holds method-specific
    information for people (iteration counts, the rule used); no study reads it. ``cells`` are
    the mesh cells over ``nodes`` where the method has an unstructured mesh (the FEM triangles of
    a curved domain: (K, 3) node indices, or (K, 6) for P2 in VTK's order, corners then the
    midpoints of edges 01, 12, 20), so that exports can draw the field on them; None otherwise.
    """

    method: str
    case: str
    n: int
    nodes: np.ndarray
    values: np.ndarray
    t: float
    dx: float
    dt: float
    steps: int
    dofs: int
    wall_s: float
    options: Mapping[str, Any]
    band: np.ndarray
    volumes: np.ndarray
    interface: InterfaceFields | None = None
    front: FrontResult | None = None
    energy: EnergyBalance | None = None
    interpolant: Interpolant | None = None
    interpolant_right: Interpolant | None = None
    diagnostics: Mapping[str, Any] = field(default_factory=dict)
    method_options: Any = None
    cells: np.ndarray | None = None

    def __post_init__(self) -> None:
        if dataclasses.is_dataclass(self.options) and not isinstance(self.options, type):
            object.__setattr__(self, "method_options", self.options)
            object.__setattr__(self, "options", dataclasses.asdict(self.options))

    @property
    def dim(self) -> int:
        return self.nodes.shape[1]

    @property
    def x(self) -> np.ndarray:
        return self.nodes[:, 0]

    @property
    def y(self) -> np.ndarray:
        return self.nodes[:, 1] if self.dim >= 2 else np.zeros(len(self.nodes))

    @property
    def z(self) -> np.ndarray | None:
        """The z coordinates in 3D, else None (the fields' z argument)."""
        return self.nodes[:, 2] if self.dim == 3 else None
