"""The builtin 3D cases (docs/cases.md): each exact solution is a true solution of its problem.

Checked on the Problem objects themselves (no solver): the heat equation rho_c T_t = k lap T + q
at interior points, every face condition at samples of the face (edges and corners included)
with the face's outward normal, and the initial field against the exact one at t_start.

Tolerances: derivatives are fourth-order central differences, step 1e-2 in space and 1e-3 in
time. In space the wavenumbers are at most pi, so a second difference errs by at most
1e-8 pi^6 / 90 = 1.1e-7 |T| per axis, a first one by 1e-8 pi^5 / 30 = 1e-7 |T|; in time the decay
rate is at most 3 pi^2 = 29.6 1/s, so T_t errs by 1e-12 29.6^5 / 30 = 8e-7 |T| against
|T_t| = 29.6 |T|; rounding stays below 1e-11. The checks hold to 1e-6 relative to the size of the
terms compared (at least 1); measured: at most 1.5e-8 (heat equation) and 5e-9 (faces). A wrong
datum (test_a_wrong_face_datum_is_caught) misses by 1e-1. Values that need no derivative
(Dirichlet faces, the initial field) hold to 1e-13.
"""
from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from sphfdm import registry
from sphfdm.core.problem import FACES_3D, Dirichlet, Field, Neumann, Problem, Robin
from sphfdm.references.cases import CASES
from sphfdm.references.cases.separable import robin_dirichlet_eigenvalue, robin_eigenvalue

NAMES = ("dirichlet-3d", "robin-3d", "mixed-3d", "mms-3d")
TIMES = (0.0, 0.02, 0.05)
STEP, TIME_STEP = 1e-2, 1e-3
TOL, VALUE_TOL = 1e-6, 1e-13
FACE = {"left": (0, 0), "right": (0, 1), "bottom": (1, 0), "top": (1, 1), "front": (2, 0), "back": (2, 1)}
"""Face -> (axis, 0 for the plane at 0 / 1 for the plane at L)."""
RNG = np.random.default_rng(22)


@pytest.fixture(scope="module")
def problems() -> dict[str, Problem]:
    return {name: registry.load_case(name) for name in NAMES}


def exact(problem: Problem, p: np.ndarray, t: float) -> np.ndarray:
    return np.asarray(problem.exact(p[:, 0], p[:, 1], t, z=p[:, 2]), dtype=float)


def d1(f, p: np.ndarray, axis: int) -> np.ndarray:
    """df/d(axis) at the points p, fourth order."""
    e = np.zeros(3)
    e[axis] = STEP
    return (f(p - 2 * e) - 8 * f(p - e) + 8 * f(p + e) - f(p + 2 * e)) / (12 * STEP)


def d2(f, p: np.ndarray, axis: int) -> np.ndarray:
    """d^2f/d(axis)^2 at the points p, fourth order."""
    e = np.zeros(3)
    e[axis] = STEP
    return (-f(p - 2 * e) + 16 * f(p - e) - 30 * f(p) + 16 * f(p + e) - f(p + 2 * e)) / (12 * STEP ** 2)


def close(a: np.ndarray, b: np.ndarray, tol: float = TOL) -> float:
    """max |a - b| over the scale of the terms (at least 1); asserted below tol by the callers."""
    scale = max(1.0, float(np.max(np.abs(a))), float(np.max(np.abs(b))))
    return float(np.max(np.abs(a - b))) / scale


def interior(problem: Problem, count: int = 60) -> np.ndarray:
    return RNG.uniform(0.05, 0.95, (count, 3)) * np.array(problem.extent)


def face_points(problem: Problem, face: str, count: int = 60) -> np.ndarray:
    """Random points of the face, with its four edges and four corners among them."""
    axis, high = FACE[face]
    L = np.array(problem.extent)
    p = RNG.uniform(0.0, 1.0, (count, 3))
    others = [a for a in range(3) if a != axis]
    corners = np.array(list(itertools.product((0.0, 1.0), repeat=2)))
    p[:4, others] = corners
    p[4:8, others[0]] = corners[:, 0]
    p = p * L
    p[:, axis] = high * L[axis]
    return p


def residual_of_heat_equation(problem: Problem, p: np.ndarray, t: float) -> float:
    m = problem.material
    T_t = (exact(problem, p, t - 2 * TIME_STEP) - 8 * exact(problem, p, t - TIME_STEP)
           + 8 * exact(problem, p, t + TIME_STEP) - exact(problem, p, t + 2 * TIME_STEP)) / (12 * TIME_STEP)
    lap = sum(d2(lambda q: exact(problem, q, t), p, axis) for axis in range(3))
    q = 0.0 if problem.source is None else problem.source.at(p, t)
    return close(m.rho_c * T_t, m.k * lap + q)


def face_mismatch(problem: Problem, face: str, t: float) -> tuple[float, float]:
    """(mismatch, tolerance) of the face condition at the face samples (outward normal
    n = +-e_axis): a Dirichlet value needs no derivative (VALUE_TOL), the others do (TOL)."""
    axis, high = FACE[face]
    sign = 1.0 if high else -1.0
    p = face_points(problem, face)
    cond, k = problem.boundaries[face], problem.material.k
    T = exact(problem, p, t)
    if isinstance(cond, Dirichlet):
        return close(T, cond.value.at(p, t)), VALUE_TOL
    dTdn = sign * d1(lambda q: exact(problem, q, t), p, axis)
    if isinstance(cond, Neumann):
        return close(k * dTdn, cond.flux_in.at(p, t)), TOL
    assert isinstance(cond, Robin)
    return close(-k * dTdn, cond.h.at(p, t) * (T - cond.T_inf.at(p, t))), TOL


@pytest.mark.parametrize("name", NAMES)
def test_declared_with_claims_and_purpose(problems, name):
    case = {c.name: c for c in CASES}[name]
    assert problems[name].dim == 3 and problems[name].edges == FACES_3D
    assert case.purpose and "3D" in case.purpose
    assert set(case.claims) == ({"C1", "C2"} if name == "dirichlet-3d" else {"C3"} if name == "mms-3d"
                                else {"C1", "C3"})
    assert case.tags.exact and case.tags.dim == 3 and case.tags.fixed_boundary


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("t", TIMES[1:])
def test_heat_equation_holds_inside(problems, name, t):
    assert residual_of_heat_equation(problems[name], interior(problems[name]), t) < TOL


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("face", FACES_3D)
def test_every_face_condition_holds(problems, name, face):
    for t in TIMES:
        mismatch, tol = face_mismatch(problems[name], face, t)
        assert mismatch < tol, (face, t, mismatch)


@pytest.mark.parametrize("name", NAMES)
def test_initial_field_is_the_exact_one(problems, name):
    problem = problems[name]
    p = np.vstack([interior(problem)] + [face_points(problem, f) for f in FACES_3D])
    assert close(problem.initial.at(p, problem.t_start), exact(problem, p, problem.t_start), VALUE_TOL) < VALUE_TOL


@pytest.mark.parametrize("name", NAMES)
def test_gradient_is_the_derivative(problems, name):
    """``grad(x, y, t, z=z)`` gives the three components (docs: references/cases/common.py)."""
    problem, t = problems[name], 0.03
    p = interior(problem)
    grads = problem.exact.grad(p[:, 0], p[:, 1], t, z=p[:, 2])
    assert len(grads) == 3
    for axis, g in enumerate(grads):
        assert close(np.asarray(g), d1(lambda q: exact(problem, q, t), p, axis)) < TOL


@pytest.mark.parametrize("name", NAMES)
def test_solution_stays_well_above_rounding_at_t_end(problems, name):
    problem = problems[name]
    p = interior(problem, 400)
    spread = np.ptp(exact(problem, p, problem.t_end))
    assert spread > 0.1, spread


def test_a_wrong_face_datum_is_caught():
    """The checks can fail: robin-3d with T_inf = 0.4 instead of 0.5 on its back face misses by
    h |0.5 - 0.4| / scale ~ 0.1, and with a stray source q = 0.1 by 0.1 / scale, both far above
    the tolerance."""
    problem = registry.load_case("robin-3d")
    wrong = dict(problem.boundaries, back=Robin(Field.constant(1.0), Field.constant(0.4)))
    assert face_mismatch(replace(problem, boundaries=wrong), "back", 0.02)[0] > 100 * TOL
    with_source = replace(problem, source=Field.constant(0.1))
    assert residual_of_heat_equation(with_source, interior(problem), 0.02) > 100 * TOL


def test_mixed_3d_meets_every_kind_of_edge_and_corner(problems):
    """Its twelve edges join every pair of kinds and some corner joins all three."""
    kinds = {f: problems["mixed-3d"].boundaries[f].kind for f in FACES_3D}
    pairs = {frozenset((kinds[a], kinds[b])) for a, b in itertools.combinations(FACES_3D, 2)
             if FACE[a][0] != FACE[b][0]}
    corners = {frozenset(kinds[f] for f in trio) for trio in itertools.product(*(
        [f for f in FACES_3D if FACE[f][0] == axis] for axis in range(3)))}
    every = {"dirichlet", "neumann", "robin"}
    assert pairs == {frozenset(p) for p in itertools.combinations_with_replacement(every, 2)}
    assert frozenset(every) in corners


def test_eigenvalues_are_those_of_the_1d_cases():
    """robin-3d and mixed-3d reuse the 1D Robin roots (lam tan lam = Bi, beta cot beta = -Bi)."""
    lam, beta = robin_eigenvalue(1.0), robin_dirichlet_eigenvalue(1.0)
    robin, mixed = registry.load_case("robin-3d").exact, registry.load_case("mixed-3d").exact
    assert robin.wx == robin.wy == robin.wz == lam
    assert (mixed.wx, mixed.wy, mixed.wz) == (beta, lam, 0.5 * np.pi)
    assert lam * np.tan(lam) == pytest.approx(1.0, abs=1e-13)
