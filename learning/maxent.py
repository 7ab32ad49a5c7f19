"""Maximum causal entropy IRL (Ziebart 2010), discounted and infinite-horizon, and its
analytically bootstrapped variant (section 5 carried over to MaxEnt; future work of section 9).

``maxent_irl`` minimises the convex dual of the maximum causal entropy problem

    g(w) = (1 - gamma) * (alpha . V_tau(w) - w . v_E) + (l2 / 2) |w|^2,
    grad g(w) = (1 - gamma) * (v_pi(w) - v_E) + l2 * w,

where V_tau(w) is the soft-optimal value for the reward R = F w (Eq. 1) at temperature tau
(``learning.soft``) and v_pi(w) the exact feature counts (Eq. 6, occupancy of Eq. 5) of its
soft-optimal policy: the gradient is "policy counts minus expert counts", the classic MaxEnt
IRL gradient, by the envelope theorem. The factor (1 - gamma) turns discounted counts
(mass 1 / (1 - gamma)) into per-step feature frequencies, so ``l2`` and ``tol`` do not depend
on gamma.

``bootstrapped_maxent_irl`` replaces v_E, at every w, by the counts of the *best soft policy
under w that agrees with the expert on the demonstrated states S^E* (the soft counterpart of
Eqs. 17-18): soft-optimal on S \\ S^E, the empirical expert policy on S^E. Its objective

    g_B(w) = (1 - gamma) * (alpha . V_tau(w) - alpha . V_tau^{G_piE}(w)) + (l2 / 2) |w|^2

is, like Eq. 17, a difference of two convex functions (no longer convex); its gradient is
(1 - gamma) * (v_pi(w) - v_piE(w)) + l2 * w. By default the expert's fixed rows are credited
the largest entropy bonus, tau log |A| (``fixed_entropy="max"``, see ``learning.soft``): with
their own (zero) entropy, demonstrated states would look worse than free ones to the soft
completion, which then avoids them and the gradient rewards whatever features it flees to.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from .chain_solver import ChainSolver
from .mdp import MDP, expert_fixed
from .planning import plan as hard_plan
from .result import LearnerResult
from .sampling import monte_carlo_feature_expectations
from .soft import SoftPlan, soft_feature_expectations, soft_solve
from .trust import Trust, assess, expert_set_regret, policy_agreement, q_agreement, warn_if_untrusted
from .validate import integer, non_negative, one_of, positive, real, vector

METHODS = ("lbfgs", "adam")
POLICIES = ("soft", "greedy")
# linear_solver: how each soft policy's Bellman system is solved (learning.chain_solver).
_CHAIN_OPTIONS = {"auto": {}, "krylov": {"min_states": 0}}
LINEAR_SOLVERS = ("auto", "krylov", "lu")


class _SoftCounts:
    """w -> (soft plan, exact counts v_pi(w)), warm-starting each solve from the last V.

    The solves share a :class:`ChainSolver` (``linear_solver`` of the learners).
    """

    # The soft solve's relative residual tolerance. The counts are those of the last evaluated
    # policy, whose error is about the square root of the residual (Newton), so the gradient
    # is accurate to ~1e-6 at 1e-12; the extra precision costs at most one more solve.
    TOL = 1e-12

    def __init__(self, mdp: MDP, temperature: float, fixed=None, fixed_entropy: str = "own",
                 linear_solver: str = "auto"):
        self.mdp, self.temperature, self.fixed, self.fixed_entropy = mdp, temperature, fixed, fixed_entropy
        self.chain = None if linear_solver == "lu" else ChainSolver(**_CHAIN_OPTIONS[linear_solver])
        self.V: np.ndarray | None = None
        self.solves = 0
        self.last: SoftPlan | None = None

    def __call__(self, w: np.ndarray) -> tuple[SoftPlan, np.ndarray]:
        p = soft_solve(self.mdp, self.mdp.F @ w, temperature=self.temperature, fixed=self.fixed,
                       fixed_entropy=self.fixed_entropy, init=self.V, tol=self.TOL, chain=self.chain)
        self.V, self.last = p.V, p
        self.solves += p.iterations
        return p, soft_feature_expectations(self.mdp, p)


def _check_options(mdp: MDP, temperature: float, l2: float, method: str, iterations: int, step_size: float,
                   tol: float, policy: str, init, linear_solver: str) -> np.ndarray:
    for name, val in (("temperature", temperature), ("step_size", step_size), ("tol", tol)):
        positive(name, val)
    non_negative("l2", l2)
    one_of("method", method, METHODS)
    one_of("policy", policy, POLICIES)
    one_of("linear_solver", linear_solver, LINEAR_SOLVERS)
    integer("iterations", iterations, minimum=1)
    return np.zeros(mdp.n_features) if init is None else vector("init", init, mdp.n_features)


def _lbfgs(fun: Callable[[np.ndarray], tuple[float, np.ndarray]], w0: np.ndarray, *, iterations: int,
           tol: float, memory: int = 20) -> tuple[np.ndarray, list[float], int, bool, str]:
    """L-BFGS (two-loop recursion, Barzilai-Borwein initial scaling) with Armijo backtracking.

    Our own, in numpy, rather than scipy's L-BFGS-B: with k of tens to hundreds, its inner
    BLAS calls cost more than our whole objective on a busy machine (threads spinning up). Curvature pairs with s.y <= 0 (possible on the nonconvex
    bootstrapped objective) are skipped, and a non-descent direction restarts from -g.
    """
    w = w0.copy()
    f, g = fun(w)
    history = [float(f)]
    S: list[np.ndarray] = []
    Y: list[np.ndarray] = []
    for it in range(1, int(iterations) + 1):
        if np.max(np.abs(g)) <= tol:
            return w, history, it - 1, True, "gradient below tol"
        q = g.copy()
        coeffs = []
        for s, y in zip(reversed(S), reversed(Y)):
            rho = 1.0 / (y @ s)
            a = rho * (s @ q)
            q -= a * y
            coeffs.append((rho, a))
        q *= (S[-1] @ Y[-1]) / (Y[-1] @ Y[-1]) if S else 1.0
        for (s, y), (rho, a) in zip(zip(S, Y), reversed(coeffs)):
            q += s * (a - rho * (y @ q))
        d = -q
        slope = g @ d
        if slope >= 0:
            S.clear(), Y.clear()
            d, slope = -g, -(g @ g)
        step = 1.0
        while True:
            w_new = w + step * d
            f_new, g_new = fun(w_new)
            if f_new <= f + 1e-4 * step * slope:
                break
            step *= 0.5
            if step < 1e-12:
                # No decrease along a descent direction: the gradient is as accurate as the
                # soft solves allow; stop here.
                return w, history, it, bool(np.max(np.abs(g)) <= tol), "line search found no decrease"
        s_k, y_k = w_new - w, g_new - g
        if s_k @ y_k > 1e-12 * (np.linalg.norm(s_k) * np.linalg.norm(y_k)):
            S.append(s_k)
            Y.append(y_k)
            if len(S) > memory:
                S.pop(0), Y.pop(0)
        w, f, g = w_new, f_new, g_new
        history.append(float(f))
    return w, history, int(iterations), bool(np.max(np.abs(g)) <= tol), "iteration limit"


def _adam(fun: Callable[[np.ndarray], tuple[float, np.ndarray]], w0: np.ndarray, *, iterations: int,
          step_size: float, tol: float) -> tuple[np.ndarray, list[float], int, bool, str]:
    """Adam (Kingma & Ba) with the usual moment constants and bias correction."""
    w = w0.copy()
    m = np.zeros_like(w)
    v = np.zeros_like(w)
    b1, b2, eps = 0.9, 0.999, 1e-8
    history: list[float] = []
    for t in range(1, int(iterations) + 1):
        f, g = fun(w)
        history.append(float(f))
        if np.max(np.abs(g)) <= tol:
            return w, history, t - 1, True, "gradient below tol"
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g * g
        w = w - step_size * (m / (1 - b1**t)) / (np.sqrt(v / (1 - b2**t)) + eps)
    f, g = fun(w)
    history.append(float(f))
    return w, history, int(iterations), bool(np.max(np.abs(g)) <= tol), "iteration limit"


def _minimise(fun: Callable[[np.ndarray], tuple[float, np.ndarray]], w0: np.ndarray, *, method: str,
              iterations: int, step_size: float, tol: float) -> tuple[np.ndarray, list[float], int, bool, str]:
    """Minimise a smooth objective given value and gradient; stops when the gradient's sup
    norm (per-step feature frequencies) is below ``tol``.
    Returns (w, objective history, iterations, converged, message)."""
    if method == "lbfgs":
        return _lbfgs(fun, w0, iterations=iterations, tol=tol)
    return _adam(fun, w0, iterations=iterations, step_size=step_size, tol=tol)


def _output_policy(mdp: MDP, w: np.ndarray, soft: SoftPlan, policy: str) -> np.ndarray:
    return soft.policy.copy() if policy == "soft" else hard_plan(mdp, w)


def _trust(mdp: MDP, demos, w: np.ndarray, soft: SoftPlan, out: np.ndarray, policy: str, objective: float,
           converged: bool, name: str, regret: float | None = None) -> tuple[Trust, float]:
    """The trust report (:mod:`learning.trust`) and the expected share of demonstrated actions
    the returned policy takes. The soft policy is judged by its most probable action (the
    argmax of the soft Q), the greedy one as it is; only w = 0 counts as degenerate: soft Q
    values tie exactly where the reward's routes are symmetric, which singles out a policy
    all the same."""
    expected = policy_agreement(mdp, demos, out)
    agree = q_agreement(mdp, demos, soft.Q)[0] if policy == "soft" else expected
    trust = assess(objective, converged, agree, expert_set_regret=regret, weights=w)
    warn_if_untrusted(trust, name, stacklevel=4)
    return trust, expected


def expert_counts_from_demonstrations(mdp: MDP, demos, expert_scale="occupancy") -> tuple[np.ndarray, float]:
    """Monte Carlo expert counts (Eq. 13) and the factor they were multiplied by.

    Eq. 13 sums gamma^t over t = 1..H only (mass sum_t gamma^t, about 39.5 for H = 50 and
    gamma = 0.99) while the learner's counts are infinite-horizon occupancies (mass
    1 / (1 - gamma) = 100): the scale mismatch of section 3.4. ``expert_scale="occupancy"``
    rescales the estimate to the occupancy's mass, i.e. compares the *distributions* of
    features (the remaining bias is in their shape: later steps are missing); ``"none"``
    keeps Eq. 13 as written; a number multiplies it.
    """
    v = monte_carlo_feature_expectations(mdp, demos)
    if isinstance(expert_scale, str):
        if expert_scale == "none":
            return v, 1.0
        if expert_scale != "occupancy":
            raise ValueError(f"expert_scale must be 'occupancy', 'none' or a positive number, got {expert_scale!r}")
        trajs = mdp.check_demonstrations(demos)
        mass = np.mean([np.sum(mdp.gamma ** np.arange(1, len(a) + 1)) for a in trajs])
        scale = 1.0 / ((1.0 - mdp.gamma) * mass)
        return v * scale, float(scale)
    return v * positive("expert_scale", expert_scale), float(expert_scale)


def maxent_irl(
    mdp: MDP,
    demos=None,
    *,
    expert_features: np.ndarray | None = None,
    temperature: float = 1.0,
    l2: float = 1e-3,
    method: str = "lbfgs",
    iterations: int = 500,
    step_size: float = 0.1,
    tol: float = 1e-5,
    expert_scale="occupancy",
    policy: str = "soft",
    init: np.ndarray | None = None,
    linear_solver: str = "auto",
) -> LearnerResult:
    """Discounted maximum causal entropy IRL: weights w whose soft-optimal policy matches
    the expert's feature counts.

    Exactly one of ``demos`` (Monte Carlo counts of Eq. 13, rescaled by ``expert_scale``,
    see ``expert_counts_from_demonstrations``) or ``expert_features`` (k,) (discounted counts
    on the occupancy's scale, e.g. Eq. 6 of a generalised policy) is given.

    Soft: the policy (softmax of the soft Q at ``temperature``) and its value. Exact: its
    feature counts (sparse solve of Eq. 5) and so the gradient. ``method``: ``"lbfgs"``
    (the dual is convex and smooth, so quasi-Newton converges in tens of steps) or
    ``"adam"`` (``iterations`` steps of size ``step_size``). Stops when the per-step
    feature-frequency mismatch (plus the L2 term) is below ``tol`` in sup norm.
    ``policy``: return the soft policy (``"soft"``) or the greedy optimum of the learned
    reward (``"greedy"``, by ``learning.plan``). ``linear_solver``: how each soft policy is
    evaluated (Eq. 5 and its transpose), ``"lu"`` (a sparse LU per policy), ``"krylov"``
    (warm-started BiCGSTAB to a relative residual of 1e-14, the LU as its fallback; see
    ``learning.chain_solver``) or ``"auto"`` (Krylov from 4000 states, where it was the
    faster on the gridworlds and racetracks measured); all give the same values to rounding. With ``demos``, ``.trust`` holds the trust
    report (:mod:`learning.trust`; a :class:`learning.TrustWarning` when the policy takes
    fewer demonstrated actions than the threshold, or w = 0).
    """
    start = time.perf_counter()
    w0 = _check_options(mdp, temperature, l2, method, iterations, step_size, tol, policy, init, linear_solver)
    if (demos is None) == (expert_features is None):
        raise ValueError("give exactly one of demos or expert_features")
    if expert_features is None:
        v_E, scale = expert_counts_from_demonstrations(mdp, demos, expert_scale)
    else:
        v_E = vector("expert_features", expert_features, mdp.n_features)
        scale = 1.0
    counts = _SoftCounts(mdp, temperature, linear_solver=linear_solver)
    c = 1.0 - mdp.gamma

    def fun(w: np.ndarray) -> tuple[float, np.ndarray]:
        p, v = counts(w)
        f = c * (p.value - w @ v_E) + 0.5 * l2 * (w @ w)
        return f, c * (v - v_E) + l2 * w

    w, history, its, converged, message = _minimise(fun, w0, method=method, iterations=iterations,
                                                    step_size=step_size, tol=tol)
    p, v = counts(w)
    out = _output_policy(mdp, w, p, policy)
    info = {"converged": converged, "message": message, "soft_solves": counts.solves,
            "expert_features": v_E, "expert_scale": scale, "policy_features": v,
            "gradient_inf": float(np.max(np.abs(c * (v - v_E) + l2 * w))), "soft_policy": p.policy}
    trust = None
    if demos is not None:  # counts given as expert_features: no demonstrated actions to check
        trust, info["expected_agreement"] = _trust(mdp, demos, w, p, out, policy, history[-1], converged,
                                                   "maxent_irl")
    return LearnerResult(policy=out, weights=w, iterations=its, objective=history,
                         seconds=time.perf_counter() - start, info=info, trust=trust)


def bootstrapped_maxent_irl(
    mdp: MDP,
    demos,
    *,
    temperature: float = 1.0,
    l2: float = 1e-3,
    method: str = "lbfgs",
    iterations: int = 500,
    step_size: float = 0.1,
    tol: float = 1e-5,
    policy: str = "soft",
    init: np.ndarray | None = None,
    fixed_entropy: str = "max",
    linear_solver: str = "auto",
) -> LearnerResult:
    """MaxEnt IRL with the analytic bootstrapping of section 5: the expert's counts are, at
    each w, the exact counts of the best soft policy under w that follows the empirical
    expert policy on the demonstrated states S^E (soft counterpart of Eqs. 17-18).

    Soft: both policies (the unconstrained one and the one in G_piE) are soft-optimal at
    ``temperature`` on their free states, by soft policy iteration with fixed rows.
    Exact: the empirical expert policy on S^E (action frequencies), both occupancies (Eq. 5
    and Eq. 18, sparse solves) and hence both feature counts and the gradient; no Monte
    Carlo estimate (Eq. 13) is used. ``fixed_entropy``: the entropy bonus of the expert's
    rows, ``"max"`` (default) or ``"own"`` (module docstring). Other options as in
    ``maxent_irl``; ``info["expert_features"]`` holds the bootstrapped counts at the end;
    ``.trust`` as for ``maxent_irl``, with ``expert_set_regret`` as for bootstrapped MMP.
    """
    start = time.perf_counter()
    w0 = _check_options(mdp, temperature, l2, method, iterations, step_size, tol, policy, init, linear_solver)
    one_of("fixed_entropy", fixed_entropy, ("own", "max"))
    fixed = expert_fixed(mdp, demos)
    visited = fixed.states
    free_counts = _SoftCounts(mdp, temperature, linear_solver=linear_solver)
    expert_counts = _SoftCounts(mdp, temperature, fixed=fixed, fixed_entropy=fixed_entropy,
                                linear_solver=linear_solver)
    c = 1.0 - mdp.gamma

    def fun(w: np.ndarray) -> tuple[float, np.ndarray]:
        p, v = free_counts(w)
        pE, vE = expert_counts(w)
        f = c * (p.value - pE.value) + 0.5 * l2 * (w @ w)
        return f, c * (v - vE) + l2 * w

    w, history, its, converged, message = _minimise(fun, w0, method=method, iterations=iterations,
                                                    step_size=step_size, tol=tol)
    p, v = free_counts(w)
    _, vE = expert_counts(w)
    out = _output_policy(mdp, w, p, policy)
    info = {"converged": converged, "message": message,
            "soft_solves": free_counts.solves + expert_counts.solves, "demonstrated_states": visited,
            "expert_features": vE, "policy_features": v,
            "gradient_inf": float(np.max(np.abs(c * (v - vE) + l2 * w))), "soft_policy": p.policy}
    regret = expert_set_regret(mdp, w, fixed)
    trust, info["expected_agreement"] = _trust(mdp, demos, w, p, out, policy, history[-1], converged,
                                               "bootstrapped_maxent_irl", regret)
    return LearnerResult(policy=out, weights=w, iterations=its, objective=history,
                         seconds=time.perf_counter() - start, info=info, trust=trust)
