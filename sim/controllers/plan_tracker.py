"""``PlanTracker``: drive a discrete plan with continuous commands.

A demonstrator whose behaviour is a plan over the discrete racetrack states (for a driving
style, the optimal policy of the estimated model under the style's reward) but whose
commands are continuous target velocities, as a human driver's would be:

* the plan's action in the car's discrete state names the velocity level to aim at (the
  current level with one axis changed, as the discrete model's actions do);
* to that level the tracker adds a proportional pull towards the centre line of its cell
  across the direction of motion and a pull of the along-track speed towards the exact
  level, each clipped to ``max_correction`` cells per period (< 0.5, so the command still
  rounds to the planned level: the discretised demonstration names the plan's action);
* the command is the sum, normalised like ``RacetrackEnv``'s continuous actions (divided
  by 2 cells per period).

``sim`` does not know the discrete model: ``state_of`` (observation -> state index, e.g.
``abstraction.Discretizer``) and the plan (one action per state) are given.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..actions import CONTINUOUS_SCALE, N_ACTIONS, target_levels, velocity_levels


class PlanTracker:
    """``PlanTracker(plan, state_of, gain=0.6, max_correction=0.3)``; ``plan`` (S,) actions or an (S, A) table."""

    def __init__(self, plan: np.ndarray, state_of: Callable[[np.ndarray], int], *, gain: float = 0.6,
                 max_correction: float = 0.3) -> None:
        plan = np.asarray(plan)
        if plan.ndim == 2:
            if plan.shape[1] != N_ACTIONS:
                raise ValueError(f"a plan table must have {N_ACTIONS} columns, got shape {plan.shape}")
            plan = np.argmax(plan, axis=1)
        if plan.ndim != 1 or plan.size == 0 or np.any((plan < 0) | (plan >= N_ACTIONS)):
            raise ValueError(f"plan must hold one action in 0..{N_ACTIONS - 1} per state")
        if not 0.0 <= max_correction < 0.5:
            raise ValueError(f"max_correction must be in [0, 0.5) cells per period, got {max_correction}")
        if gain < 0:
            raise ValueError(f"gain must be >= 0, got {gain}")
        self.plan = plan.astype(np.int64)
        self.state_of = state_of
        self.gain = float(gain)
        self.max_correction = float(max_correction)

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset: the tracker is deterministic and memoryless."""

    def planned_action(self, obs: np.ndarray) -> int:
        return int(self.plan[self.state_of(obs)])

    def command(self, obs: np.ndarray) -> np.ndarray:
        """The target velocity (cells per period) the tracker commands in ``obs``."""
        obs = np.asarray(obs, dtype=np.float64)
        level = velocity_levels(obs[2:4])
        target = target_levels(level, self.planned_action(obs)).astype(np.float64)
        moving = np.abs(target) > 0
        # across the motion (an axis aimed at 0): pull the car to the centre of its cell;
        # along it: hold the exact level (the servo's residue after a slip)
        centre = np.floor(obs[:2]) + 0.5 - obs[:2]
        correction = np.where(moving, target - obs[2:4], centre)
        correction = np.clip(self.gain * correction, -self.max_correction, self.max_correction)
        return target + correction

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return (self.command(obs) / CONTINUOUS_SCALE).astype(np.float32)
