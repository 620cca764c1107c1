"""Reference solutions (exact, FEM and FVM) and the builtin cases of the verification suite."""
