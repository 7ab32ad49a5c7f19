"""Linear programming apprenticeship learning (LPAL, section 3.3) and its analytical
bootstrapping (section 5.3)."""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from .column_generation import max_margin_columns
from .errors import SolverError
from .mdp import MDP, expert_fixed, with_initial
from .planning import solve_many
from .result import LearnerResult
from .sampling import monte_carlo_feature_expectations
from .validate import one_of, vector


def flow_constraints(mdp: MDP) -> sp.csr_matrix:
    """The Bellman-flow equalities of Eq. 5 as a sparse (S, S*A) matrix M with M mu = alpha.

    Row s: sum_a mu(s, a) - gamma sum_{s', a} mu(s', a) T(s', a, s).
    """
    return mdp.flow


def policy_from_occupancy(mu: np.ndarray) -> np.ndarray:
    """pi(s, a) = mu(s, a) / sum_a' mu(s, a') (Eq. 12); uniform where mu(s) = 0.

    States the policy never visits have no occupancy to read an action from; a uniform
    row keeps the policy complete without favouring any action there.
    """
    mu = np.maximum(np.asarray(mu, dtype=float), 0.0)
    total = mu.sum(axis=1, keepdims=True)
    A = mu.shape[1]
    safe = total > 1e-12 * max(1.0, float(total.max()))
    return np.where(safe, mu / np.where(safe, total, 1.0), 1.0 / A)


SOLVERS = ("auto", "columns", "highs-ipm")


def _prefer_columns(n_states: int, n_features: int) -> bool:
    """The ``"auto"`` choice. Column generation runs about k plans, the full LP's cost grows
    with S*A: measured (python -m experiments.bench --only learners, "LPAL solvers"), columns
    win at every size with k <= 4 and from 1024 states with k <= 16; the LP wins on 16x16
    grids with 16 or more regions and everywhere with k >= 64."""
    return n_features <= 4 or (n_features <= 16 and n_states >= 1024)


def max_margin_occupancy(mdp: MDP, expert_features: np.ndarray, *, solver: str = "auto") -> tuple[np.ndarray, float]:
    """Solve the LP of Eqs. 11 / 20: max nu s.t. nu <= F_i mu - v^E_i for all i, mu in G.

    Returns (mu (S, A), nu). ``solver``: ``"columns"`` (column generation over
    deterministic policies, :mod:`learning.column_generation`), ``"highs-ipm"`` (the whole
    sparse LP in HiGHS), or ``"auto"`` (the faster of the two for the problem's size, see
    ``_prefer_columns``; if HiGHS fails on the whole LP, column generation is tried before
    giving up). Both reach the same optimum; they may return different optimal occupancies
    when the optimum is not unique.
    """
    S, A, k = mdp.n_states, mdp.n_actions, mdp.n_features
    vE = vector("expert_features", expert_features, k)
    one_of("solver", solver, SOLVERS)
    if solver == "columns" or (solver == "auto" and _prefer_columns(S, k)):
        res = max_margin_columns(mdp, vE)
        return res.mu, res.margin
    try:
        return _max_margin_lp(mdp, vE)
    except SolverError:
        if solver != "auto":
            raise
        res = max_margin_columns(mdp, vE)  # e.g. HiGHS's IPM stalls on some 48x48 bootstrapped bounds
        return res.mu, res.margin


def _max_margin_lp(mdp: MDP, vE: np.ndarray) -> tuple[np.ndarray, float]:
    """Eqs. 11 / 20 as one sparse LP in HiGHS (interior point)."""
    S, A, k = mdp.n_states, mdp.n_actions, mdp.n_features
    n = S * A
    # variables: mu (n) then nu; minimise -nu
    c = np.zeros(n + 1)
    c[-1] = -1.0
    A_ub = sp.hstack([-mdp.F.T, sp.csr_matrix(np.ones((k, 1)))]).tocsr()
    b_ub = -vE
    A_eq = sp.hstack([flow_constraints(mdp), sp.csr_matrix((S, 1))]).tocsr()
    bounds = np.zeros((n + 1, 2))
    bounds[:, 1] = np.inf
    bounds[-1] = (-np.inf, np.inf)
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=mdp.initial, bounds=bounds, method="highs-ipm")
    if res.status != 0:
        raise SolverError(f"LPAL linear program failed: HiGHS status {res.status} ({res.message})")
    return res.x[:n].reshape(S, A), float(res.x[-1])


def lpal(mdp: MDP, demos=None, *, expert_features: np.ndarray | None = None, solver: str = "auto") -> LearnerResult:
    """LPAL (Eqs. 11-12): the policy maximising the worst-case feature margin over the expert.

    Give either ``demos`` (the expert's counts are then the Monte Carlo estimate of Eq. 13)
    or ``expert_features`` (e.g. the exact counts of a generalised policy, section 6).
    """
    t0 = time.perf_counter()
    if (demos is None) == (expert_features is None):
        raise ValueError("lpal needs exactly one of demos or expert_features")
    vE = monte_carlo_feature_expectations(mdp, demos) if expert_features is None else expert_features
    return _max_margin_result(mdp, vE, t0, solver)


def _max_margin_result(mdp: MDP, expert_features: np.ndarray, t0: float, solver: str) -> LearnerResult:
    mu, margin = max_margin_occupancy(mdp, expert_features, solver=solver)
    return LearnerResult(
        policy=policy_from_occupancy(mu),
        weights=None,
        iterations=1,
        objective=[margin],
        seconds=time.perf_counter() - t0,
        info={"margin": margin, "expert_features": np.asarray(expert_features, dtype=float), "solver": solver},
    )


def bootstrapped_feature_bounds(mdp: MDP, demos) -> np.ndarray:
    """v^E_i = max over policies agreeing with the expert on S^E of v_i (Eq. 19-20).

    Solves the k planning problems (reward = feature i) with the expert's empirical
    actions forced on the demonstrated states, in one batched policy iteration.
    """
    fixed = expert_fixed(mdp, demos)
    rewards = mdp.F.toarray()  # (S*A, k): one reward per feature
    _, V = solve_many(mdp, rewards, fixed=fixed)
    return V @ mdp.initial


def bootstrapped_lpal(mdp: MDP, demos, *, solver: str = "auto", initial=None) -> LearnerResult:
    """Analytically bootstrapped LPAL (Eqs. 19-20): LPAL against v^E_i, the best value of
    each feature among the policies that agree with the expert on the demonstrated states.
    ``initial`` as for ``bootstrapped_mmp`` (the start distribution of Eqs. 19-20)."""
    t0 = time.perf_counter()
    mdp = with_initial(mdp, demos, initial)
    return _max_margin_result(mdp, bootstrapped_feature_bounds(mdp, demos), t0, solver)
