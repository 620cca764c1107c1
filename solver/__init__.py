"""SPH-FDM heat-conduction solver: problem spec, particle methods and the method registry."""
from .problem import Dirichlet, Field, Material, Neumann, Problem, ProblemError, Robin
from .registry import get, methods, solve
from .solution import Solution

__all__ = ["Dirichlet", "Field", "Material", "Neumann", "Problem", "ProblemError", "Robin",
           "Solution", "get", "methods", "solve"]
