"""Exact planning and policy evaluation: policy iteration with sparse linear solves.

Occupancy, feature expectations and values follow Eqs. 2 and 4-7 of the paper.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import connected_components

from .flow import bellman_matrix, feature_counts, policy_rows, policy_transitions, state_action_occupancy
from .mdp import MDP, fixed_rows
from .validate import integer

# Improvement threshold of policy iteration, relative to the value scale: an action only
# replaces the current one if it is better by more than this, so ties never cycle.
_REL_TOL = 1e-10


class Plan(NamedTuple):
    """An optimal policy with its values: ``policy`` (S, A), ``actions`` (S,) (argmax of
    the policy row), ``V`` (S,), ``Q`` (S, A), ``value`` = alpha . V (Eq. 2), ``iterations``,
    and ``factor``, the sparse LU of (I - gamma P_pi), reused for the policy's occupancy."""

    policy: np.ndarray
    actions: np.ndarray
    V: np.ndarray
    Q: np.ndarray
    value: float
    iterations: int
    factor: object = None

    def state_occupancy(self, mdp: MDP, x0: np.ndarray | None = None) -> np.ndarray:
        """mu(s) (S,) of this plan's policy (Eq. 5); ``x0`` warm-starts the solve."""
        if self.factor is None:
            return occupancy(mdp, self.policy).sum(axis=1)
        return np.maximum(self.factor.occupancy(mdp.initial, x0), 0.0)

    def occupancy(self, mdp: MDP, x0: np.ndarray | None = None) -> np.ndarray:
        """mu (S, A) of this plan's policy (Eq. 5), from the stored solver."""
        return state_action_occupancy(self.state_occupancy(mdp, x0), self.policy)

    def feature_expectations(self, mdp: MDP, x0: np.ndarray | None = None) -> np.ndarray:
        """v (k,) = F mu (Eq. 6) of this plan's policy."""
        return feature_counts(mdp, self.occupancy(mdp, x0))


def transition_under(mdp: MDP, policy: np.ndarray) -> sp.csr_matrix:
    """P_pi (S, S): P_pi[s, s'] = sum_a pi(s, a) T(s, a, s')."""
    return policy_transitions(mdp, policy)


def _check_finite(x: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(x)):
        raise FloatingPointError("linear solve of the Bellman equation returned non-finite values")
    return x


# I - gamma P_pi is strictly diagonally dominant, so LU needs no pivoting; a symmetric
# minimum-degree ordering keeps the fill-in of grid-like transition graphs low.
_LU_OPTIONS = dict(permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
# For the block-diagonal systems of solve_many the minimum-degree ordering of the whole
# matrix costs more than it saves; COLAMD orders the blocks faster.
_BLOCK_LU_OPTIONS = dict(permc_spec="COLAMD", diag_pivot_thresh=0.0)


# A warm-started Krylov solve must reach this relative residual to stand in for the LU.
_KRYLOV_RTOL = 1e-13
_KRYLOV_MAXITER = 100
# Below this many states SuperLU is faster than even a warm-started Krylov solve (gridworlds of
# 256-2304 states are faster with the LU; the 5100/5900-state racetracks and 128x128 with Krylov).
_KRYLOV_MIN_STATES = 4000


def bicgstab(A: sp.spmatrix, b: np.ndarray, x0: np.ndarray, *, rtol: float, maxiter: int,
             psolve=None) -> tuple[np.ndarray, int]:
    """BiCGSTAB on A x = b from x0 to |b - A x| < rtol |b|: ``(x, info)``, info 0 when
    converged, > 0 (the iterations) when not, < 0 on a breakdown; ``psolve(y)`` applies a
    (right) preconditioner, an approximation of A^-1.

    The same floating-point operations in the same order as ``scipy.sparse.linalg.bicgstab``
    (so the same iterates), with the sparse products called directly.
    """
    x, info, _ = _bicgstab(A, b, x0, rtol=rtol, maxiter=maxiter, psolve=psolve)
    return x, info


try:  # scipy's CSR kernels, the ones ``A @ x`` and ``A[rows]`` end in, without the layers around them
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
    from scipy.sparse._sparsetools import csr_row_index as _csr_row_index
except ImportError:  # pragma: no cover - a scipy that moved them: the public operations answer
    _csr_matvec = _csr_row_index = None


def take_rows(A: sp.csr_matrix, rows: np.ndarray) -> sp.csr_matrix:
    """``A[rows]`` for a CSR matrix and an integer index array: the same matrix, from scipy's own
    kernel (policy iteration takes a policy's rows twice per sweep; the checks around the kernel
    cost three times what it does on the racetracks)."""
    if _csr_row_index is None or A.indices.dtype != A.indptr.dtype:
        return A[rows]
    idx = np.asarray(rows, dtype=A.indptr.dtype)
    indptr = np.zeros(idx.size + 1, dtype=A.indptr.dtype)
    np.cumsum(A.indptr[idx + 1] - A.indptr[idx], out=indptr[1:])
    indices = np.empty(indptr[-1], dtype=A.indices.dtype)
    data = np.empty(indptr[-1], dtype=A.data.dtype)
    _csr_row_index(idx.size, idx, A.indptr, A.indices, A.data, indices, data)
    return sp.csr_matrix((data, indices, indptr), shape=(idx.size, A.shape[1]), copy=False)


def _product(A):
    """``x -> A @ x``: for a float CSR matrix scipy's own kernel called directly (the same sums in
    the same order, so the same bits; the layers around it cost as much as the kernel on the
    racetracks' few-successor rows), else the ``@`` of ``A``."""
    if isinstance(A, _LazyTranspose):
        return A.product
    if _csr_matvec is None or not sp.issparse(A) or A.format != "csr" or A.dtype != np.float64:
        return A.__matmul__
    n, m = A.shape
    indptr, indices, data = A.indptr, A.indices, A.data

    def product(x: np.ndarray) -> np.ndarray:
        y = np.zeros(n)
        _csr_matvec(n, m, indptr, indices, data, np.ascontiguousarray(x, dtype=np.float64), y)
        return y

    return product


def _bicgstab(A, b, x0, *, rtol: float, maxiter: int, psolve=None) -> tuple[np.ndarray, int, int]:
    """:func:`bicgstab` with the number of iterations it took."""
    identity = psolve is None
    Ax = _product(A)
    b = np.asarray(b, dtype=float).ravel()
    x = np.array(x0, dtype=float).ravel()
    bnrm2 = np.sqrt(b.dot(b))
    if bnrm2 == 0:
        return b, 0, 0
    atol = float(rtol) * float(bnrm2)
    # scipy's (Fortran-inherited) breakdown thresholds
    rhotol = np.finfo(float).eps ** 2
    omegatol = rhotol
    rho_prev = omega = alpha = v = s = None
    r = b - Ax(x) if x.any() else b.copy()
    rtilde = r.copy()
    for iteration in range(maxiter):
        if np.sqrt(r.dot(r)) < atol:
            return x, 0, iteration
        rho = rtilde.dot(r)
        if np.abs(rho) < rhotol:
            return x, -10, iteration
        if iteration > 0:
            if np.abs(omega) < omegatol:
                return x, -11, iteration
            beta = (rho / rho_prev) * (alpha / omega)
            p -= omega * v
            p *= beta
            p += r
        else:
            s = np.empty_like(r)
            p = r.copy()
        phat = p if identity else psolve(p)
        v = Ax(phat)
        rv = rtilde.dot(v)
        if rv == 0:
            return x, -11, iteration
        alpha = rho / rv
        r -= alpha * v
        s[:] = r[:]
        if np.sqrt(s.dot(s)) < atol:
            x += alpha * phat
            return x, 0, iteration
        shat = s if identity else psolve(s)
        t = Ax(shat)
        omega = t.dot(s) / t.dot(t)
        x += alpha * phat
        x += omega * shat
        r -= omega * t
        rho_prev = rho
    return x, maxiter, maxiter


class BellmanFactor:
    """Solves with M = I - gamma P_pi, given M's CSR rows (= M^T in CSC, no copy).

    ``values(b, x0)`` solves M x = b (policy evaluation); ``occupancy(alpha, x0)`` solves
    M^T x = alpha (the flow equations of Eq. 5).

    With ``order`` (from :func:`component_order`: M is block upper triangular in it) both
    are solved by one sparse LU of the permuted M in that order, which fills in only inside
    the strongly connected components. Otherwise, with a warm start ``x0`` (the previous
    policy's solution inside a policy iteration or a subgradient loop) a BiCGSTAB solve to
    a relative residual of 1e-13 is tried first: successive policies differ in few states,
    so it converges in a few sparse products, cheaper on large models than SuperLU's
    factorisation of every new policy. If it does not get there within
    ``_KRYLOV_MAXITER`` iterations, or the system is small, the sparse LU (built once,
    lazily) answers.
    """

    def __init__(self, rows: sp.csr_matrix, *, block: bool = False, order: np.ndarray | None = None):
        self._rows = rows
        self._block = block
        self._order = order
        self._lu = None

    def _factor(self):
        if self._lu is None:
            n = self._rows.shape[0]
            if self._order is not None:
                self._lu = _ordered_lu(self._rows, self._order)
            else:
                MT = sp.csc_matrix((self._rows.data, self._rows.indices, self._rows.indptr), shape=(n, n))
                self._lu = spla.splu(MT, **(_BLOCK_LU_OPTIONS if self._block else _LU_OPTIONS))
        return self._lu

    def _krylov(self, A, b: np.ndarray, x0: np.ndarray | None) -> np.ndarray | None:
        if (x0 is None or self._lu is not None or self._order is not None
                or self._rows.shape[0] < _KRYLOV_MIN_STATES):
            return None
        x, info = bicgstab(A, b, x0, rtol=_KRYLOV_RTOL, maxiter=_KRYLOV_MAXITER)
        if info != 0 or not np.all(np.isfinite(x)):
            return None
        return x

    def _ordered_solve(self, b: np.ndarray, trans: str) -> np.ndarray:
        x = np.empty_like(b)
        x[self._order] = self._factor().solve(b[self._order], trans=trans)
        return x

    def values(self, b: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        b = np.asarray(b, dtype=float)
        if self._order is not None:
            return _check_finite(self._ordered_solve(b, "T"))
        x = self._krylov(self._rows, b, x0)
        return _check_finite(self._factor().solve(b, trans="T") if x is None else x)

    def occupancy(self, alpha: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        alpha = np.asarray(alpha, dtype=float)
        if self._order is not None:
            return _check_finite(self._ordered_solve(alpha, "N"))
        # M^T's own CSR: its products are the CSC transpose's, in the same order, at half the cost
        x = self._krylov(_LazyTranspose(self._rows), alpha, x0)
        return _check_finite(self._factor().solve(alpha) if x is None else x)


# The largest strongly connected component (as a share of the states) up to which
# component_order is used: fill-in stays inside the components. The analytic racetracks'
# policies have one of 7-18 % of the states beside singletons (LU 2 ms on racetrack-1); on
# the MuJoCo-estimated racetrack-1 (4.8 entries per row) 19-33 %, where the ordered LU took
# 14-17 ms against 11-24 ms for a warm BiCGSTAB solve of the values alone. A policy graph that
# is one big cycle (a gridworld with slip) gets nothing from the order.
_COMPONENT_SHARE = 1.0 / 3.0
_ORDERED_LU_OPTIONS = dict(permc_spec="NATURAL", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))


def component_order(rows: sp.csr_matrix) -> np.ndarray | None:
    """States ordered so that M = I - gamma P_pi (CSR ``rows``) is block upper triangular, the
    strongly connected components of P_pi's graph in topological order; None when the largest
    holds more than ``_COMPONENT_SHARE`` of the states.

    A car that only moves forward has a nearly acyclic policy graph: on racetrack-1 a policy's
    LU in this order costs about 2 ms, against 13 ms for a warm BiCGSTAB solve and 26 ms for
    SuperLU's own minimum-degree ordering, and the same factor answers Eq. 5's transpose.
    """
    n = rows.shape[0]
    _, label = connected_components(rows, directed=True, connection="strong")
    if np.bincount(label).max() > _COMPONENT_SHARE * n:
        return None
    # scipy's algorithm (Pearce's) numbers the components in reverse topological order, so an
    # edge s -> s' has label[s] >= label[s']; that is not its documented contract, so it is checked
    source = np.repeat(label, np.diff(rows.indptr))
    if np.any(source < label[rows.indices]):
        return None
    # a stable sort of 16-bit keys is numpy's radix sort: the same permutation in 0.15 ms less
    key = -label.astype(np.int16) if label.max() < 2 ** 15 else -label
    return np.argsort(key, kind="stable")


def _ordered_lu(rows: sp.csr_matrix, order: np.ndarray):
    """SuperLU of M permuted symmetrically by ``order``, in that order (no reordering, no pivoting)."""
    n = rows.shape[0]
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    Mp = take_rows(rows, order)
    # M's CSR rows in the new order are M^T's CSC columns: SuperLU factors M^T, solve(trans="T") is M
    MT = sp.csc_matrix((Mp.data, rank[Mp.indices], Mp.indptr), shape=(n, n))
    MT.sort_indices()
    return spla.splu(MT, **_ORDERED_LU_OPTIONS)


class _LazyTranspose:
    """A^T for BiCGSTAB, converted to CSR at its first product (never if the LU answers)."""

    def __init__(self, A: sp.csr_matrix):
        self._A, self._product = A, None

    def product(self, x: np.ndarray) -> np.ndarray:
        if self._product is None:
            self._product = _product(self._A.T.tocsr())
        return self._product(x)


def bellman_rows(mdp: MDP) -> sp.csr_matrix:
    """(S*A, S) CSR whose row s*A + a is e_s - gamma T(s, a, .): the rows of I - gamma P_pi."""
    return mdp.bellman_rows


def policy_factor(mdp: MDP, policy: np.ndarray) -> BellmanFactor:
    """The solver of I - gamma P_pi for a checked policy (S, A): values and Eq. 5."""
    return _factor_of(bellman_matrix(mdp, policy))


def _factor_of(rows: sp.csr_matrix) -> BellmanFactor:
    """The solver for M's rows: in component order on large nearly acyclic models (see
    :func:`component_order`), else warm BiCGSTAB with the LU behind it. Below
    ``_KRYLOV_MIN_STATES`` states the LU with its own ordering answers, as it always has (on
    the gridworlds it is the faster one, and their results stay bit for bit)."""
    order = component_order(rows) if rows.shape[0] >= _KRYLOV_MIN_STATES else None
    return BellmanFactor(rows, order=order)


def evaluate(mdp: MDP, policy: np.ndarray, reward) -> np.ndarray:
    """V_pi (S,) solving (I - gamma P_pi) V = r_pi exactly (sparse LU)."""
    pi = mdp.check_policy(policy)
    r = mdp.reward_vector(reward).reshape(mdp.n_states, mdp.n_actions)
    r_pi = (pi * r).sum(axis=1)
    return policy_factor(mdp, pi).values(r_pi)


def occupancy(mdp: MDP, policy: np.ndarray) -> np.ndarray:
    """mu_pi (S, A), the discounted state-action visit distribution (Eq. 4), from Eq. 5.

    mu(s) solves mu = alpha + gamma P_pi^T mu; mu(s, a) = mu(s) pi(s, a). Sums to 1/(1-gamma).
    """
    pi = mdp.check_policy(policy)
    return state_action_occupancy(policy_factor(mdp, pi).occupancy(mdp.initial), pi)


def feature_expectations(mdp: MDP, policy: np.ndarray) -> np.ndarray:
    """v_pi (k,) = F mu_pi (Eq. 6)."""
    return feature_counts(mdp, occupancy(mdp, policy))


def policy_value(mdp: MDP, policy: np.ndarray, reward) -> float:
    """V(pi) = sum_{s,a} mu_pi(s, a) R(s, a) (Eqs. 2 and 7), exact."""
    return float(occupancy(mdp, policy).reshape(-1) @ mdp.reward_vector(reward))


def _initial_actions(mdp: MDP, r: np.ndarray, init) -> np.ndarray:
    S, A = mdp.n_states, mdp.n_actions
    if isinstance(init, Plan):
        return init.actions.copy()
    if init is None:
        return np.argmax(r.reshape(S, A), axis=1)
    init = np.asarray(init)
    if init.shape == (S, A):
        return np.argmax(init, axis=1)
    if init.shape == (S,):
        return init.astype(np.int64)
    raise ValueError(f"init must be actions ({S},) or a policy ({S}, {A}), got {init.shape}")


def solve(mdp: MDP, reward, *, fixed=None, init=None, max_iter: int = 10_000) -> Plan:
    """Optimal policy by policy iteration (exact sparse solves), optionally warm-started.

    ``fixed`` forces actions (or action distributions) in some states: the optimum is then
    over the policies that agree with it there, the set G_piE of Eq. 18. ``init`` is a
    previous Plan (its actions and values warm-start the iteration), actions (S,) or a
    policy (S, A).
    """
    max_iter = integer("max_iter", max_iter, minimum=1)
    S, A = mdp.n_states, mdp.n_actions
    r = mdp.reward_vector(reward)
    V = init.V if isinstance(init, Plan) else None
    f_states, f_rows = fixed_rows(mdp, fixed)
    free = np.ones(S, dtype=bool)
    free[f_states] = False
    actions = _initial_actions(mdp, r, init)
    # Forced one-hot rows are plain actions; only genuinely stochastic rows need mixing.
    stochastic = f_rows.max(axis=1) < 1.0 if f_states.size else np.zeros(0, dtype=bool)
    if f_states.size:
        actions[f_states] = np.argmax(f_rows, axis=1)
    mix_states, mix_rows = f_states[stochastic], f_rows[stochastic]
    R = r.reshape(S, A)
    B = mdp.bellman_rows
    arange = np.arange(S)
    if mix_states.size:
        B_mix = (policy_rows(mix_rows, mix_states, S) @ B).tocsr()
        r_mix = (mix_rows * R[mix_states]).sum(axis=1)
    for it in range(1, max_iter + 1):
        rows = arange * A + actions
        M = take_rows(B, rows)
        r_pi = r[rows]
        if mix_states.size:
            M = _replace_rows(M, mix_states, B_mix)
            r_pi = r_pi.copy()
            r_pi[mix_states] = r_mix
        # a warm start from a plan of the same policy (a cutting-plane loop's previous plan) begins
        # with its matrix: its ordered LU is the one a new factorisation would build
        lu = init.factor if it == 1 and _same_ordered_matrix(init, M) else _factor_of(M)
        V = lu.values(r_pi, V)
        Q = R + mdp.gamma * (mdp.T @ V).reshape(S, A)
        best = np.argmax(Q, axis=1)
        tol = _REL_TOL * max(1.0, float(np.max(np.abs(V))))
        improve = free & (Q[arange, best] > Q[arange, actions] + tol)
        if not improve.any():
            pi = np.zeros((S, A))
            pi[arange, actions] = 1.0
            if mix_states.size:
                pi[mix_states] = mix_rows
            return Plan(pi, actions, V, Q, float(mdp.initial @ V), it, lu)
        actions = np.where(improve, best, actions)
    raise RuntimeError(f"policy iteration did not converge in {max_iter} iterations")


def _same_ordered_matrix(init, M: sp.csr_matrix) -> bool:
    """Whether ``init`` is a Plan whose factor is an ordered LU of exactly the matrix ``M``."""
    f = init.factor if isinstance(init, Plan) else None
    if not isinstance(f, BellmanFactor) or f._order is None or f._rows.shape != M.shape or f._rows.nnz != M.nnz:
        return False
    return all(np.array_equal(a, b) for a, b in ((f._rows.indptr, M.indptr), (f._rows.indices, M.indices),
                                                 (f._rows.data, M.data)))


def _replace_rows(P: sp.csr_matrix, states: np.ndarray, rows: sp.csr_matrix) -> sp.csr_matrix:
    """P with the rows ``states`` replaced by ``rows`` (CSR, same column count)."""
    keep = np.ones(P.shape[0], dtype=bool)
    keep[states] = False
    stacked = sp.vstack([P[keep], rows]).tocsr()
    order = np.concatenate([np.flatnonzero(keep), states])
    return stacked[np.argsort(order)]


def plan(mdp: MDP, reward, *, fixed=None, init=None) -> np.ndarray:
    """An optimal deterministic policy (S, A) one-hot for ``reward`` (weights (k,) or (S, A)).

    ``fixed`` maps states to forced actions (G_piE of Eq. 18); ``init`` warm-starts policy
    iteration from previous actions (S,) or a previous policy (S, A).
    """
    return solve(mdp, reward, fixed=fixed, init=init).policy


def _backup(mdp: MDP, R: np.ndarray, V: np.ndarray) -> np.ndarray:
    """R + gamma T V (S*A, k), in place of the product (the same numbers, no temporaries)."""
    Q = mdp.T @ V
    Q *= mdp.gamma
    Q += R
    return Q


def _max_over_actions(Q: np.ndarray) -> np.ndarray:
    """max_a Q[:, a, :] of a (S, A, k) array: ``Q.max(axis=1)``, the same numbers (a maximum is
    exact; of +0 and -0 either may come out, which no comparison and no sum can tell).

    For few rewards it takes A - 1 elementwise maxima of (S, k) slices: numpy reduces the short
    middle axis slowly (1.9 ms against 0.4 ms on racetrack-1 with 3 rewards, where the warm
    sweeps of bootstrapped LPAL's bounds were half of its learn); from 16 on the reduction is as
    fast."""
    if Q.shape[2] >= 16:
        return Q.max(axis=1)
    out = Q[:, 0, :].copy()
    for a in range(1, Q.shape[1]):
        np.maximum(out, Q[:, a, :], out=out)
    return out


def solve_many(
    mdp: MDP, rewards: np.ndarray, *, fixed=None, warm_sweeps: int = 150, max_iter: int = 10_000,
    per_block: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Optimal policies for k reward vectors at once: rewards (S*A, k) or (S, A, k).

    Runs k policy iterations in lock-step, solving the unconverged ones as one
    block-diagonal sparse system per sweep. The initial policies come from ``warm_sweeps``
    sweeps of batched value iteration (one sparse-dense product each), which brings policy
    iteration close to the optimum before the first exact solve; the result is exact
    regardless. Returns ``(actions (k, S), V (k, S))``; fixed states follow ``fixed``.
    ``per_block`` factors each reward's system on its own (with the single-policy ordering)
    instead of the block-diagonal whole: the same solutions to rounding, and 2-3x faster on
    large models, where the whole matrix's COLAMD ordering fills far more.
    """
    warm_sweeps = integer("warm_sweeps", warm_sweeps, minimum=0)
    max_iter = integer("max_iter", max_iter, minimum=1)
    S, A = mdp.n_states, mdp.n_actions
    R = np.asarray(rewards, dtype=float).reshape(S * A, -1)
    k = R.shape[1]
    if not np.all(np.isfinite(R)):
        raise ValueError("rewards contain NaN or infinite values")
    f_states, f_rows = fixed_rows(mdp, fixed)
    free = np.ones(S, dtype=bool)
    free[f_states] = False
    Vw = np.zeros((S, k))
    for _ in range(warm_sweeps):
        Qw = _backup(mdp, R, Vw).reshape(S, A, k)
        Vw = _max_over_actions(Qw)
        if f_states.size:
            Vw[f_states] = np.einsum("na,nak->nk", f_rows, Qw[f_states])
    Qw = _backup(mdp, R, Vw).reshape(S, A, k)
    actions = np.argmax(Qw, axis=1).T.copy()  # (k, S)
    if f_states.size:
        actions[:, f_states] = np.argmax(f_rows, axis=1)
    # Rows of P_pi and r_pi for fixed states do not change between sweeps.
    if f_states.size:
        P_fixed = (policy_rows(f_rows, f_states, S) @ mdp.T).tocsr()
        r_fixed = np.einsum("na,nak->kn", f_rows, R.reshape(S, A, k)[f_states])  # (k, n)
    V = np.zeros((k, S))
    active = np.arange(k)
    it = 0
    while active.size:
        it += 1
        if it > max_iter:
            raise RuntimeError(f"batched policy iteration did not converge in {max_iter} sweeps")
        n = active.size
        rows_idx = np.arange(S)[None, :] * A + actions[active]  # (n, S)
        P = mdp.T[rows_idx.reshape(-1)]  # (n*S, S), rows of the deterministic choices
        r_pi = R[rows_idx.reshape(-1), np.repeat(active, S)].reshape(n, S)
        if f_states.size:
            # replace the fixed states' rows by their mixture rows
            fix_pos = (np.arange(n)[:, None] * S + f_states[None, :]).reshape(-1)
            P = _replace_rows(P, fix_pos, sp.vstack([P_fixed] * n).tocsr())
            r_pi[:, f_states] = r_fixed[active]
        P = P.tocsr()
        if per_block:
            # each reward's I - gamma P_pi from its own rows (a row slice, no 2-D indexing)
            eye = sp.identity(S, format="csr")
            Vn = np.vstack([BellmanFactor((eye - mdp.gamma * P[i * S:(i + 1) * S]).tocsr()).values(r_pi[i])
                            for i in range(n)])
        else:
            block = np.repeat(np.arange(n), np.diff(P.indptr).reshape(n, S).sum(axis=1))
            Pb = sp.csr_matrix((P.data, P.indices + block * S, P.indptr), shape=(n * S, n * S))
            M = (sp.identity(n * S, format="csr") - mdp.gamma * Pb).tocsr()
            Vn = BellmanFactor(M, block=True).values(r_pi.reshape(-1)).reshape(n, S)
        V[active] = Vn
        Q = R[:, active].T.reshape(n, S, A) + mdp.gamma * (mdp.T @ Vn.T).T.reshape(n, S, A)
        best = np.argmax(Q, axis=2)
        cur = np.take_along_axis(Q, actions[active][:, :, None], axis=2)[:, :, 0]
        tol = _REL_TOL * np.maximum(1.0, np.abs(Vn).max(axis=1))
        improve = free[None, :] & (np.take_along_axis(Q, best[:, :, None], axis=2)[:, :, 0] > cur + tol[:, None])
        changed = improve.any(axis=1)
        actions[active] = np.where(improve, best, actions[active])
        active = active[changed]
    return actions, V
