"""Linear programming apprenticeship learning (LPAL, section 3.3) and its analytical
bootstrapping (section 5.3)."""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from .column_generation import max_margin_columns
from .errors import SolverError
from .lpal_clarabel import max_margin_clarabel, spread_occupancy
from .mdp import MDP, expert_fixed, with_initial
from .planning import solve_many
from .result import LearnerResult
from .sampling import monte_carlo_feature_expectations
from .trust import assess, policy_agreement, warn_if_untrusted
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


SOLVERS = ("auto", "columns", "clarabel", "highs-ipm")
SELECT = ("spread", "solver")


def _prefer_columns(n_states: int, n_features: int) -> bool:
    """The ``"auto"`` choice. Column generation runs a few plans per feature, the full LP's
    cost grows with S*A (python -m experiments.bench --only lpal_solvers).

    The gridworld part (columns with k <= 4, and from 1024 states with k <= 16) was measured
    against HiGHS's LP, the LP route of the time; against Clarabel, the LP route now, the same
    table shows the LP faster on those grids (0.2 s against 1.1 s at 48x48 with 16 regions). It
    is kept because the default ``select="solver"`` returns the route's own optimal occupancy,
    so a change of route changes the committed gridworld results. On racetrack-1 with the
    32-feature rich basis (5900 states) columns take 1.2-2.3 s against 3.5-7.1 s for Clarabel,
    which also stops short (AlmostSolved) on the margin-0 LP of a generalised policy's own
    counts."""
    return n_features <= 4 or (n_features <= 16 and n_states >= 1024) or (n_features <= 32 and n_states >= 4000)


def max_margin_occupancy(mdp: MDP, expert_features: np.ndarray, *, solver: str = "auto") -> tuple[np.ndarray, float]:
    """Solve the LP of Eqs. 11 / 20: max nu s.t. nu <= F_i mu - v^E_i for all i, mu in G.

    Returns (mu (S, A), nu). ``solver``: ``"columns"`` (column generation over
    deterministic policies, :mod:`learning.column_generation`), ``"clarabel"`` (the whole
    sparse LP in Clarabel, :mod:`learning.lpal_clarabel`), ``"highs-ipm"`` (the whole LP in
    HiGHS, slower), or ``"auto"`` (columns or Clarabel, whichever is faster for the problem's
    size, see ``_prefer_columns``; if it fails, the other one and then HiGHS are tried before
    a :class:`SolverError` naming each failure). All reach the same optimum; they may return different optimal occupancies
    when the optimum is not unique (the learners' ``select="spread"`` picks a unique one).
    """
    S, A, k = mdp.n_states, mdp.n_actions, mdp.n_features
    vE = vector("expert_features", expert_features, k)
    one_of("solver", solver, SOLVERS)
    if solver != "auto":
        return _solve_by(solver, mdp, vE)
    # the faster route for the size first; a route that fails (Clarabel short of optimal on a
    # degenerate LP, column generation tailing off past its iteration cap) hands over to the next
    order = ("columns", "clarabel", "highs-ipm") if _prefer_columns(S, k) else ("clarabel", "columns", "highs-ipm")
    failures = []
    for route in order:
        try:
            return _solve_by(route, mdp, vE)
        except SolverError as err:
            failures.append(f"{route}: {err}")
    raise SolverError("LPAL linear program failed by every route (" + "; ".join(failures) + ")")


def _solve_by(route: str, mdp: MDP, vE: np.ndarray) -> tuple[np.ndarray, float]:
    """(mu, nu) of Eqs. 11 / 20 by one route: ``"columns"``, ``"clarabel"`` or ``"highs-ipm"``."""
    if route == "columns":
        res = max_margin_columns(mdp, vE)
        return res.mu, res.margin
    if route == "clarabel":
        return max_margin_clarabel(mdp, vE)
    return _max_margin_lp(mdp, vE)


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


SIGNS = ("nonnegative", "free")


def signed_features(mdp: MDP) -> MDP:
    """``mdp`` with features [F, -F]: the game of Eqs. 11 / 20 over these 2k features is the
    one over every sign of the reward weights (the margin then measures how far the policy's
    counts stay inside the expert's on both sides)."""
    F = sp.hstack([mdp.F, -mdp.F]).tocsr()
    return MDP(mdp.T, F, mdp.initial, mdp.gamma, n_actions=mdp.n_actions)


def _check_signs(signs: str) -> None:
    if signs not in SIGNS:
        raise ValueError(f"signs must be one of {SIGNS}, got {signs!r}")


def lpal(mdp: MDP, demos=None, *, expert_features: np.ndarray | None = None, solver: str = "auto",
         signs: str = "nonnegative", select: str = "solver") -> LearnerResult:
    """LPAL (Eqs. 11-12): the policy maximising the worst-case feature margin over the expert.

    Give either ``demos`` (the expert's counts are then the Monte Carlo estimate of Eq. 13)
    or ``expert_features`` (e.g. the exact counts of a generalised policy, section 6).

    Sign assumption: the game of Eq. 11 is over reward weights in the simplex (Syed &
    Schapire), i.e. it assumes every true weight is non-negative, so a policy that collects
    *more* of every feature than the expert wins. With a feature whose true weight is
    negative (a penalty), that policy collects the penalty too and can score below a random
    one. ``signs="free"`` drops the assumption: the game is played over [F, -F]
    (:func:`signed_features`), so the policy's counts must match the expert's from both sides.

    ``select``: which optimal occupancy to return when the optimum is not unique:
    ``"solver"`` (default) whichever the solver returned; ``"spread"`` the least-norm one on
    the optimal face, the same whatever the solver (to 1e-5 of the expert's reward between
    column generation and Clarabel on 16x16 and 48x48 gridworlds), at the cost of one QP
    over the occupancies (:func:`learning.lpal_clarabel.spread_occupancy`; 1-5 s at those
    sizes, hence not the default).
    """
    t0 = time.perf_counter()
    if (demos is None) == (expert_features is None):
        raise ValueError("lpal needs exactly one of demos or expert_features")
    _check_signs(signs)
    if expert_features is not None:
        vE = expert_features
    elif signs == "free":
        # matching counts from both sides needs them on the occupancy's scale: Eq. 13 stops at
        # the demonstrations' horizon (see learning.maxent.expert_counts_from_demonstrations)
        from .maxent import expert_counts_from_demonstrations

        vE, _ = expert_counts_from_demonstrations(mdp, demos, "occupancy")
    else:
        vE = monte_carlo_feature_expectations(mdp, demos)
    if signs == "free":
        vE = np.asarray(vE, dtype=float)
        result = _max_margin_result(signed_features(mdp), np.r_[vE, -vE], t0, solver, select)
    else:
        result = _max_margin_result(mdp, vE, t0, solver, select)
    return _with_trust(mdp, demos, result, "monte_carlo_lpal", signs)


def _with_trust(mdp: MDP, demos, result: LearnerResult, name: str, signs: str) -> LearnerResult:
    """Attach the agreement check (when there are demonstrations) and warn if it fails."""
    result.info["signs"] = signs
    if demos is None:
        return result
    result.trust = assess(result.objective[-1], True, policy_agreement(mdp, demos, result.policy))
    warn_if_untrusted(result.trust, name, stacklevel=4)
    return result


def _max_margin_result(mdp: MDP, expert_features: np.ndarray, t0: float, solver: str,
                       select: str = "solver") -> LearnerResult:
    if select not in SELECT:
        raise ValueError(f"select must be one of {SELECT}, got {select!r}")
    mu, margin = max_margin_occupancy(mdp, expert_features, solver=solver)
    if select == "spread":
        mu = spread_occupancy(mdp, np.asarray(expert_features, dtype=float), margin)
    return LearnerResult(
        policy=policy_from_occupancy(mu),
        weights=None,
        iterations=1,
        objective=[margin],
        seconds=time.perf_counter() - t0,
        info={"margin": margin, "expert_features": np.asarray(expert_features, dtype=float), "solver": solver,
              "select": select},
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


def bootstrapped_lpal(mdp: MDP, demos, *, solver: str = "auto", initial=None,
                      signs: str = "nonnegative", select: str = "solver") -> LearnerResult:
    """Analytically bootstrapped LPAL (Eqs. 19-20): LPAL against v^E_i, the best value of
    each feature among the policies that agree with the expert on the demonstrated states.
    ``initial`` as for ``bootstrapped_mmp`` (the start distribution of Eqs. 19-20).

    Sign assumption as for :func:`lpal`: v^E_i is the *largest* count of feature i the
    expert-consistent policies reach, so the learner seeks as much of every feature as they
    could; a penalised feature (negative true weight) is sought too. ``signs="free"`` plays
    the game over [F, -F], whose bounds are the largest and the smallest count of each
    feature in G_piE: the policy keeps every count inside what the demonstrations allow.
    ``select`` as for :func:`lpal`.
    """
    t0 = time.perf_counter()
    _check_signs(signs)
    mdp = with_initial(mdp, demos, initial)
    game = signed_features(mdp) if signs == "free" else mdp
    result = _max_margin_result(game, bootstrapped_feature_bounds(game, demos), t0, solver, select)
    return _with_trust(mdp, demos, result, "bootstrapped_lpal", signs)
