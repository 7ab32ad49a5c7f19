"""The Hoeffding bound of Theorem 1 on the Monte Carlo feature-count error (Eq. 14)."""

from __future__ import annotations

import math

from .validate import integer, positive, real


def _check(gamma: float, horizon: int, epsilon: float, f_min: float, f_max: float) -> None:
    if not 0.0 <= real("gamma", gamma) < 1.0:
        raise ValueError(f"gamma must be in [0, 1), got {gamma}")
    integer("horizon", horizon, minimum=1)
    positive("epsilon", epsilon)
    if real("f_min", f_min) > real("f_max", f_max):
        raise ValueError(f"need f_min <= f_max, got {f_min}, {f_max}")


def hoeffding_bound(n_trajectories: int, horizon: int, epsilon: float, *, gamma: float, f_min: float, f_max: float) -> float:
    """Pr(|v_hat_i - v_i| >= epsilon) <= this (Theorem 1, Eq. 14), capped at 1.

    The bound is informative only when (1 - gamma) epsilon > gamma^H f_max, i.e. when the
    error allowed exceeds the discounted tail the finite horizon cuts off; otherwise it is 1.
    """
    _check(gamma, horizon, epsilon, f_min, f_max)
    integer("n_trajectories", n_trajectories, minimum=1)
    slack = (1.0 - gamma) * epsilon - gamma**horizon * f_max
    if slack <= 0 or f_max == f_min:
        return 1.0 if slack <= 0 else 0.0
    exponent = 2.0 * n_trajectories * slack**2 / ((1.0 - gamma**horizon) ** 2 * (f_max - f_min) ** 2)
    return min(1.0, 2.0 * math.exp(-exponent))


def trajectories_needed(horizon: int, epsilon: float, delta: float, *, gamma: float, f_min: float, f_max: float) -> float:
    """The inverse of Theorem 1: the fewest trajectories M with error < epsilon at confidence
    1 - delta. ``math.inf`` when no M suffices (the horizon's tail alone exceeds epsilon)."""
    _check(gamma, horizon, epsilon, f_min, f_max)
    if not 0.0 < real("delta", delta) < 1.0:
        raise ValueError(f"delta must be in (0, 1), got {delta}")
    slack = (1.0 - gamma) * epsilon - gamma**horizon * f_max
    if slack <= 0:
        return math.inf
    if f_max == f_min:
        return 1
    m = math.log(2.0 / delta) * (1.0 - gamma**horizon) ** 2 * (f_max - f_min) ** 2 / (2.0 * slack**2)
    return max(1, math.ceil(m))
