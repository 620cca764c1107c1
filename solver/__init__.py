"""The particle methods: SPH-FDM, its SPH baselines and their kernels, operators and closures."""
