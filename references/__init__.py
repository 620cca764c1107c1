"""Reference solutions (exact, FEM and FVM) for the SPH-FDM verification suite."""
