"""``PlanServo``: track a discrete plan with continuous commands at the physics rate.

:class:`~sim.controllers.PlanTracker` gives one command per decision period, which the
drive servos then hold. ``PlanServo`` closes the loop at every physics step instead:

* at the decision time the plan's action in the car's discrete state fixes the period's
  target velocity level (the current level with one axis changed), as for the tracker;
* at every physics step the command is that level plus a proportional pull, from the
  car's state *at that step*, of the along-track speed towards the exact level and of the
  position across the motion towards the centre line of the car's cell, each clipped to
  ``max_correction`` cells per period (< 0.5, so the decision-time command still rounds to
  the planned level and the discretised demonstration names the plan's action).

The target level is held for the whole period: re-reading the level mid-period would turn
one planned acceleration into two. The result is a demonstrator the estimated model, whose
actions hold one target for a period, cannot represent exactly.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..actions import CONTINUOUS_SCALE, target_levels, velocity_levels
from .plan_tracker import PlanTracker


class PlanServo(PlanTracker):
    """``PlanServo(plan, state_of, gain=0.6, max_correction=0.3)``: a :class:`PlanTracker`
    whose corrections are recomputed at every physics step (``substep``, see ``sim.drive``)."""

    def __init__(self, plan: np.ndarray, state_of: Callable[[np.ndarray], int], *, gain: float = 0.6,
                 max_correction: float = 0.3) -> None:
        super().__init__(plan, state_of, gain=gain, max_correction=max_correction)
        self._target: np.ndarray | None = None

    def reset(self, seed: int | None = None) -> None:
        """Forget the last period's target level."""
        self._target = None

    def _correct(self, state: np.ndarray, target: np.ndarray) -> np.ndarray:
        moving = np.abs(target) > 0
        centre = np.floor(state[:2]) + 0.5 - state[:2]
        correction = np.where(moving, target - state[2:4], centre)
        return target + np.clip(self.gain * correction, -self.max_correction, self.max_correction)

    def command(self, obs: np.ndarray) -> np.ndarray:
        """The decision-time command (cells per period); fixes the period's target level."""
        obs = np.asarray(obs, dtype=np.float64)
        self._target = target_levels(velocity_levels(obs[2:4]), self.planned_action(obs)).astype(np.float64)
        return self._correct(obs, self._target)

    def substep(self, k: int, state: np.ndarray) -> np.ndarray:
        """The normalised command for physics step ``k`` >= 1 from the state (track units) after step k - 1."""
        if self._target is None:
            raise RuntimeError("PlanServo.substep before a decision-time command")
        return (self._correct(np.asarray(state, dtype=np.float64), self._target) / CONTINUOUS_SCALE).astype(np.float32)
