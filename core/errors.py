"""The error of an inconsistent or unsupported problem definition, shared by the problem and
its geometry (``core.problem``, ``core.domain``); the CLI prints it as one line and exits 2."""


class ProblemError(ValueError):
    """An inconsistent or unsupported problem definition (one-line message)."""
