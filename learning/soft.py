"""The soft (maximum causal entropy) Bellman equation, solved by soft policy iteration.

With a temperature tau > 0 the soft-optimal values satisfy (Ziebart 2010, discounted form)

    Q(s, a) = R(s, a) + gamma * sum_s' T(s, a, s') V(s')
    V(s)    = tau * log sum_a exp(Q(s, a) / tau)          (the soft max over actions)
    pi(a|s) = exp((Q(s, a) - V(s)) / tau)

i.e. V is the value of the policy maximising E[sum_t gamma^t (R(s_t, a_t) + tau H(pi(.|s_t)))]
from every state. As tau -> 0 the soft max becomes the max and pi the greedy optimum of
``learning.plan``.

Instead of soft value iteration (a gamma-contraction: ~log(tol)/log(gamma) ~ 2000 sweeps at
gamma = 0.99) we use soft policy iteration, which is Newton's method on this equation:
evaluate the current softmax policy *exactly* (one sparse LU of I - gamma P_pi, with the
entropy bonus in the reward), then improve it (softmax of the new Q). It converges
monotonically from any start and quadratically near the fixed point: a few solves from a cold
start, one or two when warm-started from the previous weights' values.

``fixed`` rows (the set G_piE of Eq. 18) keep their given action distributions: V is then the
best soft value over the policies that agree with them there. What a fixed row earns as its
entropy bonus is ``fixed_entropy``: ``"own"``, the entropy of its given distribution (zero for
a deterministic expert), or ``"max"``, tau log |A|, the most any row can earn. With ``"own"``
a demonstrated state is worth up to tau log |A| per visit less than a free one, for no reason
but being demonstrated, so the soft completion learns to *avoid* the expert's states (and
bootstrapped MaxEnt then rewards the features it flees to); ``"max"`` removes that penalty.
Either way the bonus does not depend on the reward, so the envelope theorem still gives
d(alpha . V)/dw = the exact feature counts of the returned policy.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.special import xlogy

from .flow import bellman_matrix, feature_counts, state_action_occupancy
from .mdp import MDP, FixedRows, fixed_rows
from .chain_solver import ChainFactor, ChainSolver
from .planning import BellmanFactor
from .validate import integer, non_negative, one_of, positive


class SoftPlan(NamedTuple):
    """A soft-optimal policy with its exact values.

    ``policy`` (S, A) is the last *evaluated* policy: ``V`` (S,) is its exact soft value
    (reward plus tau times entropy, discounted), ``Q`` (S, A) the matching soft Q; ``value``
    = alpha . V; ``residual`` the sup-norm soft Bellman residual of V at exit; ``iterations``
    the number of exact evaluations; ``factor`` the solver of (I - gamma P_pi), reused for
    the occupancy (Eq. 5 is its transpose system).
    """

    policy: np.ndarray
    V: np.ndarray
    Q: np.ndarray
    value: float
    residual: float
    iterations: int
    factor: BellmanFactor | ChainFactor


def _softmax(Q: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Row-wise softmax of Q / tau and the soft max tau*logsumexp(Q/tau), overflow-safe."""
    top = Q.max(axis=1, keepdims=True)
    z = np.exp((Q - top) / tau)
    total = z.sum(axis=1, keepdims=True)
    return z / total, (top + tau * np.log(total))[:, 0]


def soft_solve(
    mdp: MDP,
    reward,
    *,
    temperature: float = 1.0,
    fixed=None,
    fixed_entropy: str = "own",
    init: np.ndarray | None = None,
    tol: float = 1e-9,
    max_iter: int = 200,
    chain: ChainSolver | None = None,
) -> SoftPlan:
    """Solve the soft Bellman equation for ``reward`` (weights (k,) or a table (S, A)).

    ``fixed``: forced action distributions on some states (as in ``learning.solve``), the
    soft counterpart of G_piE (Eq. 18). ``init``: values V (S,) to warm-start from (e.g.
    the previous gradient step's). ``fixed_entropy``: ``"own"`` or ``"max"`` (module docstring).
    Stops when the sup-norm soft Bellman residual is below
    ``tol * max(1, |V|_inf)``. ``chain``: a :class:`learning.chain_solver.ChainSolver` shared
    by a sequence of nearby solves (the steps of an optimiser), which then evaluates each
    policy by BiCGSTAB warm-started from the chain's previous values instead of a new sparse
    LU (the same values to its relative residual, 1e-14); None factorises every policy.
    """
    tau = positive("temperature", temperature)
    one_of("fixed_entropy", fixed_entropy, ("own", "max"))
    tol = non_negative("tol", tol)
    max_iter = integer("max_iter", max_iter, minimum=1)
    S, A = mdp.n_states, mdp.n_actions
    R = mdp.reward_vector(reward).reshape(S, A)
    f_states, f_rows = fixed_rows(mdp, fixed)
    max_credit = fixed_entropy == "max" and f_states.size > 0
    free = np.ones(S, dtype=bool)
    free[f_states] = False
    V = None
    if init is None:
        Q = R.copy()
    else:
        V0 = np.asarray(init, dtype=float)
        if V0.shape != (S,) or not np.all(np.isfinite(V0)):
            raise ValueError(f"init must be finite values of shape ({S},), got {V0.shape}")
        Q = R + mdp.gamma * (mdp.T @ V0).reshape(S, A)
        V = V0
    pi, _ = _softmax(Q, tau)
    pi[f_states] = f_rows
    for it in range(1, max_iter + 1):
        # Exact evaluation with the entropy bonus: r_pi(s) = sum_a pi (R - tau log pi).
        r_pi = (pi * R).sum(axis=1) - tau * xlogy(pi, pi).sum(axis=1)
        if max_credit:
            r_pi[f_states] = (f_rows * R[f_states]).sum(axis=1) + tau * np.log(A)
        if chain is None:
            factor = BellmanFactor(bellman_matrix(mdp, pi))
            V = factor.values(r_pi)
        else:
            factor = chain.factor(bellman_matrix(mdp, pi))
            V = factor.values(r_pi, V)
        Q = R + mdp.gamma * (mdp.T @ V).reshape(S, A)
        new_pi, soft_max = _softmax(Q, tau)
        # Fixed rows satisfy their own (linear) equation exactly; only free rows have a residual.
        residual = float(np.max(np.abs(soft_max - V)[free])) if free.any() else 0.0
        if residual <= tol * max(1.0, float(np.max(np.abs(V)))):
            return SoftPlan(pi, V, Q, float(mdp.initial @ V), residual, it, factor)
        new_pi[f_states] = f_rows
        pi = new_pi
    raise RuntimeError(f"soft policy iteration did not converge in {max_iter} iterations (residual {residual:.3g})")


def soft_occupancy(mdp: MDP, plan: SoftPlan) -> np.ndarray:
    """mu (S, A) of ``plan.policy`` from Eq. 5, reusing the evaluation's LU (transpose solve)."""
    return state_action_occupancy(plan.factor.occupancy(mdp.initial), plan.policy)


def soft_feature_expectations(mdp: MDP, plan: SoftPlan) -> np.ndarray:
    """v_pi (k,) = F mu_pi (Eq. 6) of the soft plan's policy, exactly."""
    return feature_counts(mdp, soft_occupancy(mdp, plan))
