"""SPH-FDM heat-conduction solver: problem spec, the particle methods and the Method type."""
