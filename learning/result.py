"""The result object every learner returns."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .trust import Trust


@dataclass
class LearnerResult:
    """What a learner returns.

    ``policy`` (S, A) row-stochastic; ``weights`` (k,) learned reward weights or None (LPAL
    learns no reward); ``iterations``; ``objective`` the history of the objective (loss for
    MMP, margin for LPAL); ``seconds`` wall time; ``info`` learner-specific diagnostics; ``trust`` the learner's
    self-check (objective reached, convergence, agreement with the demonstrations, see
    :mod:`learning.trust`), None for learners that do not make one.
    """

    policy: np.ndarray
    weights: np.ndarray | None
    iterations: int
    objective: list[float] = field(default_factory=list)
    seconds: float = 0.0
    info: dict = field(default_factory=dict)
    trust: Trust | None = None

    @property
    def agreement(self) -> float | None:
        """Share of demonstrated actions the policy takes (see :class:`learning.trust.Trust`)."""
        return None if self.trust is None else self.trust.agreement

    @property
    def converged(self) -> bool | None:
        return None if self.trust is None else self.trust.converged
