"""The Bellman flow of Eq. 5, occupancy measures (Eq. 4) and their feature counts (Eq. 6).

Shapes: S states, A actions, k features; an occupancy ``mu`` is (S, A), or flat (S*A,) in
the row order ``s*A + a`` of ``MDP.T`` and ``MDP.F``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

if TYPE_CHECKING:
    from .mdp import MDP


def state_indicator(column_states: np.ndarray, n_states: int) -> sp.csr_matrix:
    """(S, n) CSR with a 1 at (column_states[j], j): sums the columns that live in each state."""
    n = len(column_states)
    return sp.csr_matrix((np.ones(n), (column_states, np.arange(n))), shape=(n_states, n))


def flow_rows(mdp: "MDP", states: sp.csr_matrix, columns: sp.csr_matrix | None = None) -> sp.csr_matrix:
    """Eq. 5 in variables x with mu = columns @ x: the (S, n) matrix M with M x = alpha.

    ``columns`` (S*A, n) maps x to mu (None: x is mu itself, n = S*A); ``states`` (S, n) sums
    each column's mass into its state (``state_indicator``). Row s of M is
    sum_a mu(s, a) - gamma sum_{s', a} mu(s', a) T(s', a, s).
    """
    inflow = mdp.T_transposed if columns is None else mdp.T_transposed @ columns
    return (states - mdp.gamma * inflow).tocsr()


def policy_rows(rows: np.ndarray, states: np.ndarray, n_states: int) -> sp.csr_matrix:
    """(n, S*A) CSR whose row i holds the action distribution ``rows[i]`` (A,) of state
    ``states[i]`` at columns states[i]*A + a; zeros are left out. With every state in order it
    is Pi of ``MDP.policy_matrix``, and ``policy_rows(...) @ T`` gives those rows of P_pi."""
    n, A = rows.shape
    flat = np.asarray(rows, dtype=float).reshape(-1)
    keep = flat != 0
    columns = (np.asarray(states, dtype=np.int64)[:, None] * A + np.arange(A)).reshape(-1)
    indptr = np.concatenate([[0], np.cumsum(keep.reshape(n, A).sum(axis=1))])
    return sp.csr_matrix((flat[keep], columns[keep], indptr), shape=(n, n_states * A))


def policy_transitions(mdp: "MDP", policy: np.ndarray) -> sp.csr_matrix:
    """P_pi (S, S): P_pi[s, s'] = sum_a pi(s, a) T(s, a, s')."""
    return (mdp.policy_matrix(policy) @ mdp.T).tocsr()


def bellman_matrix(mdp: "MDP", policy: np.ndarray) -> sp.csr_matrix:
    """I - gamma P_pi (S, S) as CSR: policy evaluation solves it, Eq. 5 its transpose."""
    return (sp.identity(mdp.n_states, format="csr") - mdp.gamma * policy_transitions(mdp, policy)).tocsr()


def state_action_occupancy(state_occupancy: np.ndarray, policy: np.ndarray) -> np.ndarray:
    """mu(s, a) = mu(s) pi(s, a) (S, A) from the state occupancy mu(s) (S,) of Eq. 5.

    Negative mu(s) can only be round-off of the linear solve (the exact solution is
    non-negative), so it is clipped to 0.
    """
    return np.maximum(state_occupancy, 0.0)[:, None] * policy


def feature_counts(mdp: "MDP", mu: np.ndarray) -> np.ndarray:
    """v (k,) = F^T mu, the feature expectations of an occupancy mu (S, A) (Eq. 6)."""
    return np.asarray(mdp.F.T @ np.asarray(mu).reshape(-1)).ravel()
