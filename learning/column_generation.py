"""The LP of Eqs. 11 / 20 solved by column generation (Dantzig-Wolfe) over deterministic policies.

The LPAL objective depends on an occupancy measure mu only through its feature counts
F^T mu (Eq. 6), and the occupancy polytope G of Eq. 5 is the convex hull of the occupancies
of deterministic policies. So

    max_{mu in G} min_i (F_i mu - v^E_i)  =  max_{lambda in simplex} min_i (sum_j lambda_j Phi_ji - v^E_i)

over the feature counts Phi_j of deterministic policies pi_j. The restricted master over
the policies found so far is a (k + 1)-row LP; its dual prices w (a point of the simplex,
the reward weights of the dual game) price a new column by one exact planning problem with
reward F w. When no policy beats the master's value under w, the master is optimal for the
full LP (the two bounds meet), and mu = sum_j lambda_j mu_j is an optimal occupancy.

With k features this needs a few dozen plans, each warm-started from the last one, instead
of one LP with S*A variables; for the racetrack (k = 3, 29,500 variables) that is the
difference between seconds and a few hundred milliseconds.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.optimize import linprog

from .errors import SolverError
from .mdp import MDP
from .planning import Plan, solve
from .validate import integer, non_negative, real, vector


class ColumnGenerationResult(NamedTuple):
    """``mu`` (S, A) optimal occupancy, ``margin`` the LP optimum, ``iterations`` plans run,
    ``gap`` the final dual gap (<= tolerance), ``policies`` how many columns carry weight."""

    mu: np.ndarray
    margin: float
    iterations: int
    gap: float
    policies: int


def _master(Phi: np.ndarray, vE: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, float]:
    """Restricted master: max v s.t. v <= sum_j lam_j Phi_ji - vE_i, sum lam = 1, lam >= 0.

    Returns (lam, v, w, z) with w >= 0, sum w = 1 the prices of the k margin rows and z the
    price of the convexity row, so that the dual bound is max_pi w . Phi(pi) - w . vE.
    """
    m, k = Phi.shape
    # In margins D = Phi - vE (v <= D lam), with round-off dust cleared: entries of 1e-20 next
    # to 100 make HiGHS's simplex report an unknown status.
    D = Phi - vE
    D[np.abs(D) < 1e-12 * max(1.0, float(np.abs(D).max()))] = 0.0
    c = np.zeros(m + 1)
    c[-1] = -1.0
    A_ub = np.hstack([-D.T, np.ones((k, 1))])
    A_eq = np.zeros((1, m + 1))
    A_eq[0, :m] = 1.0
    bounds = [(0, None)] * m + [(None, None)]
    for method in ("highs", "highs-ipm"):
        res = linprog(c, A_ub=A_ub, b_ub=np.zeros(k), A_eq=A_eq, b_eq=[1.0], bounds=bounds, method=method)
        if res.status == 0:
            break
    else:
        raise SolverError(f"LPAL master LP failed: HiGHS status {res.status} ({res.message})")
    w = np.maximum(-np.asarray(res.ineqlin.marginals), 0.0)
    w = w / w.sum() if w.sum() > 0 else np.full(k, 1.0 / k)
    # the convexity row's price in the unshifted master: max_j w . Phi_j at the optimum
    return res.x[:m], float(res.x[-1]), w, -float(res.eqlin.marginals[0]) + float(w @ vE)


def max_margin_columns(mdp: MDP, expert_features: np.ndarray, *, tol: float = 1e-9, max_iter: int = 500,
                       smoothing: float = 0.5) -> ColumnGenerationResult:
    """Eqs. 11 / 20 by column generation: the same optimum as the full LP (to ``tol``
    relative to the feature scale), mu as a mixture of a few deterministic policies.

    Pricing uses Wentges' dual smoothing: the prices are ``smoothing`` times the best dual
    point so far (the w with the lowest upper bound max_pi w . Phi(pi) - w . v^E) plus the
    rest of the master's prices, which stops the prices from oscillating between vertices
    when k is large; when a smoothed price finds no improving column, the master's own
    prices are tried, and the loop stops when they find none either or the bounds meet.
    """
    k = mdp.n_features
    vE = vector("expert_features", expert_features, k)
    tol, max_iter = non_negative("tol", tol), integer("max_iter", max_iter, minimum=1)
    if not 0.0 <= real("smoothing", smoothing) < 1.0:
        raise ValueError(f"smoothing must be in [0, 1), got {smoothing!r}")
    plans: list[Plan] = []
    Phi = np.zeros((0, k))
    # One column per feature (reward = f_i) makes the first master informative in every
    # direction; later columns come from the prices.
    warm: Plan | None = None
    for i in range(k):
        warm = solve(mdp, np.eye(k)[i], init=warm)
        plans.append(warm)
        Phi = np.vstack([Phi, warm.feature_expectations(mdp)])
    scale = max(1.0, float(np.abs(Phi).max()), float(np.abs(vE).max()))
    center, upper = None, np.inf
    plans_run = k

    def price(w: np.ndarray, init: Plan | None) -> tuple[Plan, np.ndarray]:
        nonlocal center, upper, plans_run
        plan = solve(mdp, w, init=init)
        plans_run += 1
        phi = plan.feature_expectations(mdp)
        bound = float(w @ (phi - vE))  # Lagrangian upper bound on the LP optimum at prices w
        if bound < upper:
            upper, center = bound, w
        return plan, phi

    for _ in range(max_iter):
        lam, v, w_master, z = _master(Phi, vE)
        w = w_master if center is None else smoothing * center + (1.0 - smoothing) * w_master
        candidate, phi = price(w, warm)
        at_master = w is w_master
        if not at_master and upper - v > tol * scale and float(w_master @ phi) - z <= tol * scale:
            candidate, phi = price(w_master, candidate)  # mis-priced: the master's own prices
            at_master = True
        # upper - v bounds the gap at any prices; the reduced cost only when phi is the best
        # column for the master's own prices
        gap = min(upper - v, float(w_master @ phi) - z) if at_master else upper - v
        if gap <= tol * scale:
            active = np.flatnonzero(lam > 1e-12)
            mu = sum(lam[j] * plans[j].occupancy(mdp) for j in active)
            return ColumnGenerationResult(np.asarray(mu), v, plans_run, max(gap, 0.0), int(active.size))
        plans.append(candidate)
        Phi = np.vstack([Phi, phi])
        warm = candidate
    raise SolverError(f"LPAL column generation did not converge in {max_iter} iterations (gap {gap:.3g})")
