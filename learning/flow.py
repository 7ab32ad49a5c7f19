"""The Bellman flow of Eq. 5, occupancy measures (Eq. 4) and their feature counts (Eq. 6).

Shapes: S states, A actions, k features; an occupancy ``mu`` is (S, A), or flat (S*A,) in
the row order ``s*A + a`` of ``MDP.T`` and ``MDP.F``.
"""

from __future__ import annotations

import weakref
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
    """I - gamma P_pi (S, S) as CSR: policy evaluation solves it, Eq. 5 its transpose.

    The non-zero pattern depends only on which actions have a positive probability, which
    stays the same along the soft policies of one solve (all actions, or the demonstrated
    action on the fixed states). The last few patterns with some state mixing several
    actions are kept per model and later matrices with the same support are filled into them
    (:class:`_Support`), with the sums of the sparse product in its order: the same matrix,
    entry for entry, at a third of the cost.
    """
    pi = np.asarray(policy, dtype=float)
    if pi.shape != (mdp.n_states, mdp.n_actions) or np.all(np.count_nonzero(pi, axis=1) <= 1):
        return _bellman_product(mdp, pi)  # a deterministic policy: planning's own rows serve it
    support = pi > 0
    key = np.packbits(support).tobytes()
    patterns = _PATTERNS.setdefault(mdp, {})
    pattern = patterns.pop(key, None)
    M = None if pattern is None else pattern.matrix(pi)
    if M is None:
        M = _bellman_product(mdp, pi)
        pattern = pattern or _Support.of(mdp, M, support)
    if pattern is not None:
        patterns[key] = pattern  # most recently used last
    while len(patterns) > _PATTERNS_PER_MODEL:
        patterns.pop(next(iter(patterns)))
    return M


def _bellman_product(mdp: "MDP", policy: np.ndarray) -> sp.csr_matrix:
    return (sp.identity(mdp.n_states, format="csr") - mdp.gamma * policy_transitions(mdp, policy)).tocsr()


class _Support:
    """The pattern of I - gamma P_pi for the policies with one support (pi(s, a) > 0).

    ``pattern`` is the first such matrix (its rows in the order the sparse product left them;
    the matrix-vector products sum in that order, so it is kept, not sorted); each non-zero
    T(s, a, s') of a supported action knows its entry (s, s'). P_pi's entries are then
    sum_a pi(s, a) T(s, a, s') accumulated over a in increasing order from 0, as the product
    does, and the matrix is 1 - gamma P on the diagonal and -gamma P off it, as the
    subtraction gives.
    """

    def __init__(self, mdp: "MDP", pattern: sp.csr_matrix, support: np.ndarray):
        S, T = mdp.n_states, mdp.T
        self._gamma, self._S = mdp.gamma, S
        self._indptr, self._indices = pattern.indptr.copy(), pattern.indices.copy()
        keys = np.repeat(np.arange(S, dtype=np.int64), np.diff(pattern.indptr)) * S + pattern.indices
        order = np.argsort(keys, kind="stable")
        ordered = keys[order]
        source = np.repeat(np.arange(T.shape[0], dtype=np.int64), np.diff(T.indptr))  # row s*A + a
        used = support.reshape(-1)[source] & (T.data != 0)
        wanted = source[used] // mdp.n_actions * S + T.indices[used]
        found = np.minimum(np.searchsorted(ordered, wanted), keys.size - 1)
        diagonal = np.arange(S, dtype=np.int64) * (S + 1)
        on_diagonal = np.minimum(np.searchsorted(ordered, diagonal), keys.size - 1)
        # an entry whose terms all underflowed is left out of the product's matrix: no pattern then
        self.complete = not (np.any(ordered[found] != wanted) or np.any(ordered[on_diagonal] != diagonal))
        self._entry, self._diagonal = order[found], order[on_diagonal]
        self._source, self._values, self._size = source[used], T.data[used], keys.size
        self._has_terms = np.bincount(self._entry, minlength=keys.size) > 0

    @classmethod
    def of(cls, mdp: "MDP", pattern: sp.csr_matrix, support: np.ndarray) -> "_Support | None":
        made = cls(mdp, pattern, support)
        return made if made.complete else None

    def matrix(self, pi: np.ndarray) -> sp.csr_matrix | None:
        """The matrix of ``pi`` (with this support), or None if one of its entries underflows to
        0, which the product would leave out."""
        # T's entries are ordered by (s, a): bincount adds each entry's terms in increasing a
        P = np.bincount(self._entry, weights=pi.reshape(-1)[self._source] * self._values, minlength=self._size)
        if np.any(P[self._has_terms] == 0):
            return None
        data = P * self._gamma
        np.negative(data, out=data)
        data[self._diagonal] += 1.0
        return sp.csr_matrix((data, self._indices.copy(), self._indptr.copy()), shape=(self._S, self._S), copy=False)


# model -> {support: pattern}, a soft solve's few supports (free and fixed states) per model
_PATTERNS: "weakref.WeakKeyDictionary[MDP, dict[bytes, _Support]]" = weakref.WeakKeyDictionary()
_PATTERNS_PER_MODEL = 4


def state_action_occupancy(state_occupancy: np.ndarray, policy: np.ndarray) -> np.ndarray:
    """mu(s, a) = mu(s) pi(s, a) (S, A) from the state occupancy mu(s) (S,) of Eq. 5.

    Negative mu(s) can only be round-off of the linear solve (the exact solution is
    non-negative), so it is clipped to 0.
    """
    return np.maximum(state_occupancy, 0.0)[:, None] * policy


def feature_counts(mdp: "MDP", mu: np.ndarray) -> np.ndarray:
    """v (k,) = F^T mu, the feature expectations of an occupancy mu (S, A) (Eq. 6)."""
    return np.asarray(mdp.F.T @ np.asarray(mu).reshape(-1)).ravel()
