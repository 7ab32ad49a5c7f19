"""Finite MDPs without reward (MDP\\R of section 2) with linear reward features (Eq. 1)."""

from __future__ import annotations

import numbers
from functools import cached_property
from typing import Mapping, NamedTuple, Sequence

import numpy as np
import scipy.sparse as sp

from .flow import flow_rows, policy_rows, state_indicator

ROW_SUM_TOL = 1e-9

Trajectory = list[tuple[int, int]]


class MDP:
    """A finite MDP ``(S, A, T, alpha, gamma)`` with features ``f_i(s, a)``, immutable.

    ``transitions``: a dense array (S, A, S) or a scipy.sparse matrix (S*A, S) whose row
    ``s*A + a`` is ``T(s, a, .)``; stored as CSR (S*A, S) in ``T``.
    ``features``: (S, A, k) for ``f_i(s, a)``, or (S, k) for state-only features
    (broadcast over actions); dense or scipy.sparse; stored as CSR (S*A, k) in ``F``.
    ``initial``: the start distribution alpha (S,). ``gamma`` in [0, 1).

    The inputs are copied and every stored array is read-only; assigning an attribute
    raises AttributeError. The views derived from ``T``, ``F`` and ``gamma`` (``T_transposed``,
    ``flow``, ``bellman_rows``, ``successors``, ``transition_cdf``) are computed once, on
    first use, and stay valid because nothing they depend on can change.

    Validation raises ValueError naming the first bad state/action.
    """

    T: sp.csr_matrix
    F: sp.csr_matrix
    initial: np.ndarray
    gamma: float
    n_states: int
    n_actions: int
    n_features: int

    def __init__(self, transitions, features, initial, gamma: float, *, n_actions: int | None = None):
        gamma = _check_gamma(gamma)
        T, n_states, n_actions = _as_transition_matrix(transitions, n_actions)
        F = _as_feature_matrix(features, n_states, n_actions)
        fields = dict(gamma=gamma, T=_read_only(T), n_states=n_states, n_actions=n_actions, F=_read_only(F),
                      n_features=int(F.shape[1]), initial=_read_only(_check_initial(initial, n_states)))
        self.__dict__.update(fields)

    def __setattr__(self, name: str, value) -> None:
        raise AttributeError(
            f"MDP is immutable: cannot set {name!r}; build a new MDP (learning.mdp.with_initial "
            "gives one with another start distribution)"
        )

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"MDP is immutable: cannot delete {name!r}")

    def replace_initial(self, initial) -> "MDP":
        """This MDP with the start distribution ``initial`` (S,); shares T, F and the derived views
        (none of them depends on alpha)."""
        out = object.__new__(MDP)
        out.__dict__.update(self.__dict__)
        out.__dict__["initial"] = _read_only(_check_initial(initial, self.n_states))
        return out

    # ---- derived views, computed once -------------------------------------------------------
    @property
    def features(self) -> np.ndarray:
        """Dense (S, A, k) feature array (built on demand)."""
        return self.F.toarray().reshape(self.n_states, self.n_actions, self.n_features)

    @cached_property
    def T_transposed(self) -> sp.csr_matrix:
        """``T.T`` as CSR (S, S*A), used by the flow equations (Eq. 5)."""
        return _read_only(self.T.T.tocsr())

    @cached_property
    def action_sum(self) -> sp.csr_matrix:
        """(S, S*A) CSR summing over actions: ``(action_sum @ mu)(s) = sum_a mu(s, a)``."""
        return _read_only(state_indicator(np.repeat(np.arange(self.n_states), self.n_actions), self.n_states))

    @cached_property
    def flow(self) -> sp.csr_matrix:
        """The Bellman-flow matrix of Eq. 5, (S, S*A): ``flow @ mu = alpha`` for every occupancy mu.

        Row s: sum_a mu(s, a) - gamma sum_{s', a} mu(s', a) T(s', a, s).
        """
        return _read_only(flow_rows(self, self.action_sum))

    @cached_property
    def bellman_rows(self) -> sp.csr_matrix:
        """(S*A, S) CSR whose row s*A + a is e_s - gamma T(s, a, .): the rows of I - gamma P_pi."""
        S, A = self.n_states, self.n_actions
        E = sp.csr_matrix((np.ones(S * A), (np.arange(S * A), np.repeat(np.arange(S), A))), shape=(S * A, S))
        B = (E - self.gamma * self.T).tocsr()
        B.sum_duplicates()
        B.sort_indices()
        return _read_only(B)

    @cached_property
    def action_aliases(self) -> np.ndarray:
        """(S, A) int: for each (s, a) the smallest action b whose transition row T(s, b, .) and
        feature row F(s, b, .) equal a's exactly: actions no reward of the basis can tell apart
        (a move into a wall, an acceleration at the top speed). a itself when it has none."""
        S, A = self.n_states, self.n_actions
        rep = np.tile(np.arange(A), (S, 1))
        rows = np.arange(S) * A
        # each action's (S, S) transition and (S, k) feature rows, sliced once
        blocks = [(self.T[rows + a], self.F[rows + a]) for a in range(A)]
        for a in range(1, A):
            for b in range(a):
                same = rep[:, a] == a  # not yet given to a smaller action
                for Ma, Mb in zip(blocks[a], blocks[b]):
                    same &= np.asarray(abs(Ma - Mb).sum(axis=1)).ravel() == 0
                rep[same, a] = rep[same, b]
        return _read_only(rep)

    @cached_property
    def successors(self) -> sp.csr_matrix:
        """Boolean-pattern (S, S) matrix: s' is reachable from s in one step by some action."""
        succ = (self.action_sum @ self.T).tocsr()
        succ.data[:] = 1.0
        return _read_only(succ)

    @cached_property
    def transition_cdf(self) -> np.ndarray:
        """Running sum of ``T.data`` (nnz,): the inverse-CDF table of :func:`learning.sampling.sample_rows`."""
        return _read_only(np.cumsum(self.T.data))

    def reward_vector(self, reward) -> np.ndarray:
        """Flat (S*A,) reward from weights (k,) (R = F w, Eq. 1) or a table (S, A)."""
        reward = np.asarray(reward, dtype=float)
        if reward.shape == (self.n_features,) and reward.shape != (self.n_states, self.n_actions):
            r = self.F @ reward
        elif reward.shape == (self.n_states, self.n_actions):
            r = reward.reshape(-1)
        elif reward.shape == (self.n_states * self.n_actions,):
            r = reward
        else:
            raise ValueError(
                f"reward must be weights ({self.n_features},) or a table ({self.n_states}, {self.n_actions}), "
                f"got shape {reward.shape}"
            )
        if not np.all(np.isfinite(r)):
            raise ValueError("reward contains NaN or infinite values")
        return np.asarray(r, dtype=float)

    def policy_matrix(self, policy: np.ndarray) -> sp.csr_matrix:
        """Sparse (S, S*A) matrix Pi with Pi[s, s*A + a] = pi(s, a); ``Pi @ T`` is P_pi."""
        S = self.n_states
        return policy_rows(np.asarray(policy, dtype=float).reshape(S, self.n_actions), np.arange(S), S)

    def check_policy(self, policy) -> np.ndarray:
        """Validate a policy: (S, A), finite, non-negative rows summing to 1."""
        return check_policy_matrix(policy, shape=(self.n_states, self.n_actions))

    def check_demonstrations(self, demos: Sequence[Sequence[tuple[int, int]]]) -> list[np.ndarray]:
        """Validate demonstrations (lists of (state, action) pairs); returns (H, 2) int arrays."""
        if demos is None or len(demos) == 0:
            raise ValueError("no demonstrations given (need at least one trajectory)")
        out = []
        for m, traj in enumerate(demos):
            arr = np.asarray(traj)
            if arr.size == 0:
                raise ValueError(f"demonstration {m} is empty")
            if arr.ndim != 2 or arr.shape[1] != 2:
                raise ValueError(f"demonstration {m} must be a list of (state, action) pairs, got shape {arr.shape}")
            if not np.issubdtype(arr.dtype, np.integer):
                if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
                    raise ValueError(f"demonstration {m} holds non-integer states or actions")
                arr = arr.astype(int)
            bad = np.flatnonzero((arr[:, 0] < 0) | (arr[:, 0] >= self.n_states))
            if bad.size:
                raise ValueError(
                    f"demonstration {m}, step {bad[0]}: state {arr[bad[0], 0]} out of range [0, {self.n_states})"
                )
            bad = np.flatnonzero((arr[:, 1] < 0) | (arr[:, 1] >= self.n_actions))
            if bad.size:
                raise ValueError(
                    f"demonstration {m}, step {bad[0]}: action {arr[bad[0], 1]} out of range [0, {self.n_actions})"
                )
            out.append(arr.astype(np.int64))
        return out

    def __repr__(self) -> str:
        return f"MDP(n_states={self.n_states}, n_actions={self.n_actions}, n_features={self.n_features}, gamma={self.gamma})"


def check_policy_matrix(policy, *, name: str = "policy", shape: tuple[int, int] | None = None) -> np.ndarray:
    """``policy`` as a float (S, A) array of finite, non-negative rows summing to 1
    (of shape ``shape`` when given); ValueError naming the first bad state otherwise."""
    pi = np.asarray(policy, dtype=float)
    if shape is not None and pi.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {pi.shape}")
    if pi.ndim != 2 or pi.shape[1] == 0:
        raise ValueError(f"{name} must be an (S, A) matrix, got shape {pi.shape}")
    if not np.all(np.isfinite(pi)):
        bad = int(np.argwhere(~np.isfinite(pi))[0][0])
        raise ValueError(f"{name} is not finite at state {bad}")
    if np.any(pi < 0):
        s, a = np.argwhere(pi < 0)[0]
        raise ValueError(f"{name} is negative at state {s}, action {a}")
    sums = pi.sum(axis=1)
    bad = np.flatnonzero(np.abs(sums - 1.0) > 1e-8)
    if bad.size:
        raise ValueError(f"{name} row of state {bad[0]} sums to {sums[bad[0]]:.12g}, not 1")
    return pi


def _read_only(x):
    """``x`` (an ndarray or a CSR matrix) with its arrays marked read-only."""
    for arr in (x.data, x.indices, x.indptr) if sp.issparse(x) else (x,):
        arr.setflags(write=False)
    return x


def _check_gamma(gamma) -> float:
    if isinstance(gamma, (bool, np.bool_)) or not isinstance(gamma, numbers.Real):
        raise ValueError(f"gamma must be a real number in [0, 1), got {gamma!r} ({type(gamma).__name__})")
    if not np.isfinite(gamma) or not 0.0 <= float(gamma) < 1.0:
        raise ValueError(f"gamma must be a finite number in [0, 1), got {gamma!r}")
    return float(gamma)


def _reject_complex(name: str, x) -> None:
    if np.iscomplexobj(x.data if sp.issparse(x) else x):
        raise ValueError(f"{name} must be real numbers, got complex values")


def _check_initial(initial, n_states: int) -> np.ndarray:
    _reject_complex("initial", initial)
    initial = np.array(initial, dtype=float)
    if initial.shape != (n_states,):
        raise ValueError(f"initial must have shape ({n_states},), got {initial.shape}")
    if not np.all(np.isfinite(initial)):
        bad = int(np.flatnonzero(~np.isfinite(initial))[0])
        raise ValueError(f"initial distribution is not finite at state {bad}")
    if np.any(initial < 0):
        bad = int(np.flatnonzero(initial < 0)[0])
        raise ValueError(f"initial distribution is negative at state {bad}: {initial[bad]}")
    if abs(initial.sum() - 1.0) > ROW_SUM_TOL:
        raise ValueError(f"initial distribution sums to {initial.sum():.12g}, not 1")
    return initial


def _as_transition_matrix(transitions, n_actions: int | None) -> tuple[sp.csr_matrix, int, int]:
    _reject_complex("transitions", transitions)
    if sp.issparse(transitions):
        T = sp.csr_matrix(transitions, dtype=float, copy=True)
        SA, S = T.shape
        if n_actions is None:
            if S == 0 or SA % S:
                raise ValueError(f"sparse transitions must have shape (S*A, S), got {T.shape}")
            n_actions = SA // S
        if SA != S * n_actions:
            raise ValueError(f"sparse transitions have {SA} rows, expected S*A = {S}*{n_actions}")
        A = n_actions
    else:
        arr = np.asarray(transitions, dtype=float)
        if arr.ndim != 3 or arr.shape[0] != arr.shape[2]:
            raise ValueError(f"dense transitions must have shape (S, A, S), got {arr.shape}")
        S, A, _ = arr.shape
        T = sp.csr_matrix(arr.reshape(S * A, S))
    if S == 0 or A == 0:
        raise ValueError("an MDP needs at least one state and one action")
    T.sum_duplicates()
    T.eliminate_zeros()
    if not np.all(np.isfinite(T.data)):
        row = int(np.searchsorted(T.indptr, np.flatnonzero(~np.isfinite(T.data))[0], side="right") - 1)
        raise ValueError(f"transition T(s={row // A}, a={row % A}, .) contains NaN or infinite values")
    if np.any(T.data < 0):
        row = int(np.searchsorted(T.indptr, np.flatnonzero(T.data < 0)[0], side="right") - 1)
        raise ValueError(f"transition T(s={row // A}, a={row % A}, .) has a negative probability")
    sums = np.asarray(T.sum(axis=1)).ravel()
    bad = np.flatnonzero(np.abs(sums - 1.0) > ROW_SUM_TOL)
    if bad.size:
        row = int(bad[0])
        raise ValueError(f"transition row T(s={row // A}, a={row % A}, .) sums to {sums[row]:.12g}, not 1")
    T.sort_indices()
    return T, S, A


def _as_feature_matrix(features, S: int, A: int) -> sp.csr_matrix:
    _reject_complex("features", features)
    if sp.issparse(features):
        F = sp.csr_matrix(features, dtype=float, copy=True)
        if F.shape[0] == S * A:
            pass
        elif F.shape[0] == S:
            F = sp.csr_matrix(sp.kron(F, np.ones((A, 1))))
        else:
            raise ValueError(f"sparse features must have S*A={S * A} or S={S} rows, got {F.shape}")
    else:
        arr = np.asarray(features, dtype=float)
        if arr.ndim == 3:
            if arr.shape[:2] != (S, A):
                raise ValueError(f"features must have shape ({S}, {A}, k), got {arr.shape}")
            arr = arr.reshape(S * A, -1)
        elif arr.ndim == 2:
            if arr.shape[0] != S:
                raise ValueError(f"state features must have shape ({S}, k), got {arr.shape}")
            arr = np.repeat(arr, A, axis=0)
        else:
            raise ValueError(f"features must have shape (S, A, k) or (S, k), got {arr.shape}")
        F = sp.csr_matrix(arr)
    if F.shape[1] == 0:
        raise ValueError("features need at least one column")
    if not np.all(np.isfinite(F.data)):
        row = int(np.searchsorted(F.indptr, np.flatnonzero(~np.isfinite(F.data))[0], side="right") - 1)
        raise ValueError(f"features f(s={row // A}, a={row % A}) contain NaN or infinite values")
    return F


class FixedRows(NamedTuple):
    """Normalised forced rows: ``states`` (n,) and their action distributions ``rows`` (n, A).

    What :func:`fixed_rows` returns; pass one as ``fixed`` to ``learning.solve``, ``solve_many``
    or ``learning.soft.soft_solve`` to skip re-validating the same set at every step.
    """

    states: np.ndarray
    rows: np.ndarray

    @classmethod
    def of(cls, mdp: "MDP", fixed) -> "FixedRows":
        """``fixed`` (any form :func:`fixed_rows` accepts) normalised for ``mdp``."""
        return fixed_rows(mdp, fixed)


def fixed_rows(mdp: MDP, fixed) -> FixedRows:
    """Normalise ``fixed`` to (states (n,), rows (n, A)) of forced action distributions.

    ``fixed`` is a mapping state -> action (int) or state -> distribution (A,), a sequence
    of (state, action) pairs, or an (S,) int array with -1 for free states.
    """
    S, A = mdp.n_states, mdp.n_actions
    if fixed is None:
        return FixedRows(np.zeros(0, dtype=np.int64), np.zeros((0, A)))
    if isinstance(fixed, FixedRows):  # already normalised (learners re-plan with the same set)
        return fixed
    if isinstance(fixed, Mapping):
        items = list(fixed.items())
    else:
        arr = np.asarray(fixed)
        if arr.ndim == 1 and arr.shape == (S,) and np.issubdtype(arr.dtype, np.integer):
            states = np.flatnonzero(arr >= 0)
            items = list(zip(states.tolist(), arr[states].tolist()))
        else:
            items = [tuple(p) for p in fixed]
    states = np.empty(len(items), dtype=np.int64)
    rows = np.zeros((len(items), A))
    for i, (s, a) in enumerate(items):
        s = int(s)
        if not 0 <= s < S:
            raise ValueError(f"fixed state {s} out of range [0, {S})")
        states[i] = s
        if np.ndim(a) == 0:
            a = int(a)
            if not 0 <= a < A:
                raise ValueError(f"fixed action {a} for state {s} out of range [0, {A})")
            rows[i, a] = 1.0
        else:
            dist = np.asarray(a, dtype=float)
            if dist.shape != (A,) or np.any(dist < 0) or abs(dist.sum() - 1) > 1e-8:
                raise ValueError(f"fixed distribution for state {s} must be {A} non-negative numbers summing to 1")
            rows[i] = dist
    if len(np.unique(states)) != len(states):
        raise ValueError("fixed names a state twice")
    return FixedRows(states, rows)


def expert_fixed(mdp: MDP, demos) -> FixedRows:
    """The expert's empirical action distributions on S^E as forced rows (G_piE, Eq. 18)."""
    expert, visited = empirical_policy(mdp, demos)
    return FixedRows(visited.astype(np.int64), expert[visited])


def empirical_policy(mdp: MDP, demos) -> tuple[np.ndarray, np.ndarray]:
    """The expert's empirical policy on S^E (action frequencies) and the states S^E.

    Returns ``(policy (S, A), visited (n,))``; rows outside S^E are uniform.
    """
    trajs = mdp.check_demonstrations(demos)
    S, A = mdp.n_states, mdp.n_actions
    counts = np.zeros((S, A))
    for arr in trajs:
        np.add.at(counts, (arr[:, 0], arr[:, 1]), 1.0)
    totals = counts.sum(axis=1)
    visited = np.flatnonzero(totals > 0)
    policy = np.full((S, A), 1.0 / A)
    policy[visited] = counts[visited] / totals[visited, None]
    return policy, visited


def demonstration_starts(mdp: MDP, demos) -> np.ndarray:
    """alpha_hat (S,): the empirical distribution of the demonstrations' first states."""
    trajs = mdp.check_demonstrations(demos)
    alpha = np.zeros(mdp.n_states)
    np.add.at(alpha, [int(arr[0, 0]) for arr in trajs], 1.0)
    return alpha / alpha.sum()


def with_initial(mdp: MDP, demos, initial) -> MDP:
    """``mdp`` with the start distribution a learner should use: ``None`` keeps the model's
    alpha, ``"demonstrations"`` uses :func:`demonstration_starts`, an (S,) array is used as is.

    The bootstrapped losses (Eqs. 17, 19) compare values from alpha; when alpha spreads over
    many states that one demonstration never saw (racetrack 2 starts anywhere), the
    expert's constraints on S^E barely move those values, and the demonstrations' own
    starts (an unbiased sample of alpha, the one Eq. 13 averages over) keep them informative.
    """
    if initial is None:
        return mdp
    if isinstance(initial, str):
        if initial != "demonstrations":
            raise ValueError(f"initial must be None, 'demonstrations' or an (S,) distribution, got {initial!r}")
        initial = demonstration_starts(mdp, demos)
    return mdp.replace_initial(initial)


def parse_start(mdp: MDP, start) -> np.ndarray:
    """The start distribution (S,) named by ``start``: None (the model's alpha), a state
    index, or a distribution over the states."""
    if start is None:
        return mdp.initial.copy()
    if np.ndim(start) == 0:
        if not 0 <= int(start) < mdp.n_states:
            raise ValueError(f"start state {start} out of range [0, {mdp.n_states})")
        d = np.zeros(mdp.n_states)
        d[int(start)] = 1.0
        return d
    d = np.asarray(start, dtype=float)
    if d.shape != (mdp.n_states,) or np.any(d < 0) or abs(d.sum() - 1) > 1e-9:
        raise ValueError("start must be a state index or a distribution over the states")
    return d
