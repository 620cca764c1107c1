"""A field at fixed points as modes of space and time (``core.separable``): the values of
``Field.at`` to rounding, a block of times the rows of one time at a time to the bit, and the
separation rules (what separates, what is left as the remainder, the mode limit)."""
import math

import numpy as np
import pytest

from registries import case_fields
from sphfdm import registry
from sphfdm.core.problem import Field, FieldAtPoints
from sphfdm.core.separable import MAX_MODES, SeparatedField

TIMES = np.array([0.001, 0.013, 0.37, 2.5])  # after t = 0, where a Stefan case's similarity variable is singular
ROUNDING = 64 * np.finfo(float).eps
"""|rows - Field.at| relative to the field's largest value: a mode's factors are multiplied, and its
terms summed, in another order than the tree's (measured: at most 6e-16 on the builtin sources);
64 eps leaves room for terms some ten times larger than the field they sum to."""


def _points(problem_or_dim, count: int = 60) -> np.ndarray:
    """Points inside the bounds of a problem's domain (or the unit cube of a dimension)."""
    if isinstance(problem_or_dim, int):
        return np.random.default_rng(problem_or_dim).uniform(0.0, 1.0, (count, problem_or_dim))
    bounds = np.asarray(problem_or_dim.domain.bounds, dtype=float)
    dim = len(bounds) // 2
    lo, hi = bounds[:dim], bounds[dim:]
    return lo + (hi - lo) * np.random.default_rng(dim).uniform(0.05, 0.95, (count, dim))


@pytest.mark.parametrize("case, key, field", case_fields(lambda f: f.time_dependent), ids=lambda v: str(v)[:30])
def test_a_case_field_as_modes_is_field_at_to_rounding(case, key, field):
    """Every time-dependent source and wall datum of the registry, weighted, at points of its
    domain: ``rows`` is w Field.at to ROUNDING, and its rows are those of one time at a time to
    the bit (the forcing block and the per-step forcing agree exactly)."""
    problem = registry.get_case(case)
    points = _points(problem)
    weight = np.linspace(0.5, 2.0, len(points))
    separated = SeparatedField(field, points, weight)
    rows = separated.rows(TIMES)
    assert rows.shape == (len(TIMES), len(points)) and rows.flags.c_contiguous
    expected = np.stack([weight * field.at(points, t) for t in TIMES])
    scale = max(float(np.max(np.abs(expected))), 1e-300)
    assert np.max(np.abs(rows - expected)) <= ROUNDING * scale
    for k, t in enumerate(TIMES):
        assert separated(t).tolist() == rows[k].tolist()


@pytest.mark.parametrize("text, count, rest", [
    ("3*y*x**2/10 - 3*y*(t + 1)/5 + 4*exp(-t)*sin(2*x + y)", 3, False),  # space, (t + 1), exp(-t)
    ("exp(-t)*sin(x) + 2*cos(y)*exp(-t)", 1, False),                    # one time factor shared
    ("-exp(-t)*x/(1 + t) + t**2*y", 2, False),                           # a quotient by time
    ("where(x < 0.5, y*exp(-t), 2 + t)", 2, False),                      # where(c(x), ...): exp(-t), 2 + t
    ("(x + y)*(t + 1)*(2 - t)", 1, False),                               # a product of time factors
    ("sin(x + t) + x*exp(-t)", 1, True),                                  # one term does not separate
    ("x*exp(-t)/(1 + x*t)", 0, True),                                     # a divisor of both
    ("where(t < 0.5, x, y)", 0, True),                                    # a condition in t
    (" + ".join(f"x**{k}*t**{k}" for k in range(1, MAX_MODES + 2)), 0, True),  # past the mode limit
])
def test_what_separates(text, count, rest):
    """The separation rules of the module doc: modes per distinct time factor (the space-only part
    one more), the terms that mix x and t left as the remainder, nothing separated past the limit;
    the values are Field.at's to ROUNDING either way."""
    field, points = Field.expression(text), _points(2)
    separated = SeparatedField(field, points)
    assert (len(separated.modes), separated.has_rest) == (count, rest)
    expected = np.stack([field.at(points, t) for t in TIMES])
    assert np.max(np.abs(separated.rows(TIMES) - expected)) <= ROUNDING * np.max(np.abs(expected))


def test_a_field_that_is_not_an_expression_is_its_field_at_points():
    """A field of Python functions (a case's exact solution) is evaluated as ``FieldAtPoints`` does,
    once per time or on points x times, weighted: to the bit."""
    field = Field.function(lambda x, y, t, z=None: x * math.exp(-t) + y, "scalar t")
    points, weight = _points(2), np.full(60, 0.25)
    separated = SeparatedField(field, points, weight)
    assert separated.modes == [] and separated.has_rest
    assert separated.rows(TIMES).tolist() == (FieldAtPoints(field, points).block(TIMES).T * weight).tolist()


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_modes_in_every_dimension(dim):
    """y is 0 in 1D and z is 0 below 3D, as in ``Field.at``."""
    field = Field.expression("(1 + y + z)*x*exp(-t) + z*t")
    points = _points(dim)
    separated = SeparatedField(field, points)
    expected = np.stack([field.at(points, t) for t in TIMES])
    assert np.max(np.abs(separated.rows(TIMES) - expected)) <= ROUNDING * np.max(np.abs(expected))


def _separable_sources():
    """The registered cases on the box whose source separates (the FEM load terms that use modes)."""
    out = []
    for name in registry.cases():
        problem = registry.get_case(name)
        if problem.source is not None and problem.domain.fits_lattice and problem.interface is None:
            if SeparatedField(problem.source, _points(problem, 4)).modes:
                out.append(name)
    return out


@pytest.mark.parametrize("case", _separable_sources())
def test_a_fem_load_term_of_modes_is_the_quadrature_product_to_rounding(case):
    """``fem_assembly.LoadTerm`` of a separable source (sum_k c_k(t) operator S_k) against the product
    of its operator with the source at the quadrature points, P1 and P2, at several times: to
    ROUNDING of the largest |phi_i w_q q(x_q)| sum, the scale of the load's entries."""
    from sphfdm.references.fem_assembly import LoadTerm, build_basis
    problem = registry.get_case(case)
    for order in (1, 2):
        basis = build_basis(problem, 5 if problem.dim == 3 else 9, order)
        term = LoadTerm(basis, problem.source, True)
        points = np.stack([np.ravel(c) for c in term.points], axis=1)
        at = FieldAtPoints(problem.source, points)
        for t in TIMES:
            expected = term.operator @ at(t)
            scale = float(np.max(abs(term.operator) @ np.abs(at(t))))
            assert np.max(np.abs(term.assemble(t) - expected)) <= ROUNDING * scale
