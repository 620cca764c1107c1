"""Studies layer: builtin cases, norms, convergence studies and the command line."""
