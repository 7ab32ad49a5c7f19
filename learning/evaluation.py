"""Evaluating policies by average reward per step: exact propagation and Monte Carlo."""

from __future__ import annotations

import numpy as np

from .flow import policy_transitions
from .mdp import MDP, parse_start
from .sampling import next_states, sample_actions
from .validate import integer


def average_reward(mdp: MDP, policy: np.ndarray, reward, horizon: int, *, start=None) -> float:
    """Expected average reward per step over ``horizon`` steps, exactly.

    Propagates the state distribution d_{t+1} = d_t P_pi from alpha (or ``start``) and
    averages d_t . r_pi for t = 0..horizon-1: what the paper's trials estimate.
    """
    horizon = integer("horizon", horizon, minimum=1)
    pi = mdp.check_policy(policy)
    r = mdp.reward_vector(reward).reshape(mdp.n_states, mdp.n_actions)
    r_pi = (pi * r).sum(axis=1)
    PT = policy_transitions(mdp, pi).T.tocsr()
    d = parse_start(mdp, start)
    total = 0.0
    for _ in range(horizon):
        total += float(d @ r_pi)
        d = PT @ d
    return total / horizon


def monte_carlo_average_reward(
    mdp: MDP, policy: np.ndarray, reward, horizon: int, *, trials: int = 1000, seed=0, start=None
) -> tuple[float, float]:
    """The paper's estimate: ``trials`` independent runs of ``horizon`` steps.

    Returns (mean reward per step, standard error of the mean over trials).
    """
    pi = mdp.check_policy(policy)
    horizon, trials = integer("horizon", horizon, minimum=1), integer("trials", trials, minimum=1)
    r = mdp.reward_vector(reward).reshape(mdp.n_states, mdp.n_actions)
    rng = np.random.default_rng(seed)
    d = parse_start(mdp, start)
    states = rng.choice(mdp.n_states, size=trials, p=d)
    totals = np.zeros(trials)
    for _ in range(horizon):
        actions = sample_actions(pi, states, rng)
        totals += r[states, actions]
        states = next_states(mdp, states * mdp.n_actions + actions, rng)
    per_step = totals / horizon
    return float(per_step.mean()), float(per_step.std(ddof=1) / np.sqrt(trials)) if trials > 1 else 0.0
