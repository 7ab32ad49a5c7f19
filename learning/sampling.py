"""Sampling trajectories and the Monte Carlo estimates of section 3.4 (Eq. 13)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .mdp import MDP, Trajectory, parse_start
from .validate import integer


def sample_rows(M: sp.csr_matrix, rows: np.ndarray, rng: np.random.Generator,
                cumulative: np.ndarray | None = None) -> np.ndarray:
    """A column of each of ``rows`` of the CSR matrix ``M``, drawn proportionally to the
    row's entries (vectorised inverse CDF on the CSR data); ``cumulative`` is
    ``np.cumsum(M.data)`` if already known (``MDP.transition_cdf`` for ``M = T``)."""
    cum = np.cumsum(M.data) if cumulative is None else cumulative
    lo, hi = M.indptr[rows], M.indptr[rows + 1]
    base = np.where(lo > 0, cum[np.maximum(lo - 1, 0)], 0.0)
    u = rng.random(rows.size)
    pos = np.searchsorted(cum, base + u * (cum[hi - 1] - base), side="right")
    return M.indices[np.clip(pos, lo, hi - 1)]


def next_states(mdp: MDP, rows: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Next states (n,) drawn from T for the transition rows ``s*A + a`` (n,)."""
    return sample_rows(mdp.T, rows, rng, mdp.transition_cdf)


def sample_actions(policy: np.ndarray, states: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """An action (n,) for each of ``states`` (n,), drawn from the rows of ``policy`` (S, A)."""
    cdf = np.cumsum(policy[states], axis=1)
    u = rng.random(states.size)[:, None] * cdf[:, -1:]
    return np.minimum((u >= cdf).sum(axis=1), policy.shape[1] - 1)


def sample_trajectories(
    mdp: MDP, policy: np.ndarray, n: int, horizon: int, *, seed: int | np.random.Generator, start: int | None = None
) -> list[Trajectory]:
    """``n`` trajectories of ``horizon`` (state, action) pairs following ``policy``.

    Start states are drawn from ``mdp.initial`` unless ``start`` gives one state.
    """
    pi = mdp.check_policy(policy)
    n, horizon = integer("n", n, minimum=1), integer("horizon", horizon, minimum=1)
    rng = np.random.default_rng(seed)
    S, A = mdp.n_states, mdp.n_actions
    if start is None:
        states = rng.choice(S, size=n, p=mdp.initial)
    else:
        parse_start(mdp, integer("start", start))  # range check
        states = np.full(n, int(start))
    traj_s = np.empty((horizon, n), dtype=np.int64)
    traj_a = np.empty((horizon, n), dtype=np.int64)
    for t in range(horizon):
        actions = sample_actions(pi, states, rng)
        traj_s[t], traj_a[t] = states, actions
        states = next_states(mdp, states * A + actions, rng)
    return [list(zip(traj_s[:, m].tolist(), traj_a[:, m].tolist())) for m in range(n)]


def monte_carlo_feature_expectations(mdp: MDP, demos) -> np.ndarray:
    """Eq. 13 exactly as written: (1/M) sum_m sum_{t=1}^{H} gamma^t f(s_t, a_t).

    Note the paper's sum starts at t = 1, so the first step is discounted by gamma, and it
    stops at the demonstration's horizon H (the finite-horizon bias of section 3.4).
    """
    trajs = mdp.check_demonstrations(demos)
    total = np.zeros(mdp.n_features)
    for arr in trajs:
        disc = mdp.gamma ** np.arange(1, len(arr) + 1)
        rows = arr[:, 0] * mdp.n_actions + arr[:, 1]
        total += np.asarray(mdp.F[rows].T @ disc).ravel()
    return total / len(trajs)
