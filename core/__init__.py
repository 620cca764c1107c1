"""The shared domain model that every room imports and that imports none of them: the problem,
case, method and options, solution, band, time schemes, budget, registry and the case input."""
