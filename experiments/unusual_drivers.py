"""Demonstrators unlike the ones the learners were developed on, to test what ``apprentice race``
makes of a demonstrator it has never seen: continuous-command drivers that weave or jitter
around the centre line but still finish every episode.

* ``NoisyDriver``: another continuous controller's command plus seeded Gaussian noise on
  each axis (a shaky hand);
* ``ZigZagDriver``: the continuous centerline driver's desired velocity plus a sideways
  component whose sign flips every ``period`` decisions (a weaving driver).

Both return ``RacetrackEnv``'s normalised continuous actions (clipped to [-1, 1]).
"""

from __future__ import annotations

import numpy as np

from sim.controllers import CenterlineDriver


class NoisyDriver:
    """``controller``'s continuous command plus N(0, ``sigma``^2) per axis, seeded by ``reset``."""

    def __init__(self, controller, *, sigma: float = 0.3, seed: int = 0) -> None:
        if sigma < 0:
            raise ValueError(f"sigma must be >= 0, got {sigma}")
        self.controller, self.sigma = controller, float(sigma)
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        if hasattr(self.controller, "reset"):
            self.controller.reset(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        command = np.asarray(self.controller(obs), dtype=np.float64)
        return np.clip(command + self.rng.normal(0.0, self.sigma, 2), -1.0, 1.0).astype(np.float32)


class ZigZagDriver:
    """The centerline driver's desired velocity plus ``amplitude`` times its speed sideways,
    the side flipping every ``period`` decisions (counted from ``reset``)."""

    def __init__(self, track, *, amplitude: float = 0.6, period: int = 2, speed_limit: float = 1.0) -> None:
        if period < 1:
            raise ValueError(f"period must be >= 1, got {period}")
        self.driver = CenterlineDriver(track, speed_limit=speed_limit, continuous=True)
        self.amplitude, self.period, self.t = float(amplitude), int(period), 0

    def reset(self, seed: int | None = None) -> None:
        self.t = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        desired = self.driver.desired_velocity(obs)
        side = 1.0 if (self.t // self.period) % 2 == 0 else -1.0
        self.t += 1
        sideways = np.array([-desired[1], desired[0]]) * self.amplitude * side
        # RacetrackEnv's continuous actions are normalised by 2 cells per period.
        return np.clip((desired + sideways) / 2.0, -1.0, 1.0).astype(np.float32)
