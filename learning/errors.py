"""The learning core's own exception types."""

from __future__ import annotations


class SolverError(RuntimeError):
    """An LP solver did not return an optimal solution; the message names its status."""
