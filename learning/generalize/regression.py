"""Section 7.2's "Nonlinear regression" generaliser: a polynomial occupancy model fitted by LP.

sum_a mu(s, a) = phi(s) . alpha + eps(s), phi(s) the monomials of the state's coordinates
up to ``degree`` (degree 2 is the paper's alpha_0 + alpha_1 x + alpha_2 y + alpha_3 x^2 +
alpha_4 y^2 + alpha_5 x y); minimise sum_s |eps(s)| over occupancy measures mu that satisfy
the Bellman-flow constraints (Eq. 5) and follow the expert on S^E; the policy is Eq. 12.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations_with_replacement

import clarabel
import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog
from scipy.sparse.csgraph import breadth_first_order

from ..flow import flow_rows, state_indicator
from ..mdp import MDP, empirical_policy
from ..validate import integer, one_of
from .knn import _check_coordinates

# Occupancy below this (relative to the total 1/(1-gamma)) counts as mu(s) = 0 in Eq. 12.
_ZERO_OCCUPANCY = 1e-9


def polynomial_features(coordinates: np.ndarray, degree: int) -> np.ndarray:
    """(S, p) all monomials of the coordinates up to ``degree``, constant first.

    Coordinates are rescaled to [0, 1] per dimension first: an affine change of the
    coordinates spans the same polynomials, and the LP is better conditioned.
    """
    c = np.asarray(coordinates, dtype=float)
    lo, span = c.min(axis=0), np.ptp(c, axis=0)
    c = (c - lo) / np.where(span > 0, span, 1.0)
    columns = [np.ones(c.shape[0])]
    for k in range(1, degree + 1):
        for combo in combinations_with_replacement(range(c.shape[1]), k):
            columns.append(np.prod(c[:, list(combo)], axis=1))
    return np.stack(columns, axis=1)


def regression(mdp: MDP, demos, *, coordinates: np.ndarray, degree: int = 2, solver: str = "clarabel") -> np.ndarray:
    """Generalise pi^E with the section 7.2 regression LP (sparse). Returns (S, A).

    The policy is Eq. 12 of the LP's occupancy (uniform where mu(s) = 0), and exactly the
    empirical pi^E on S^E. ``solver`` is "clarabel" (interior point on the LP's dual, the
    default; it returns a point inside the optimal face, and falls back to HiGHS if it does
    not reach its tolerances) or "highs" (dual simplex: an optimal vertex, several times slower on
    large grids). Both reach the same optimal misfit, but where the optimum is not unique they
    return different optimal occupancies, hence different policies. Raises ValueError on
    bad input and RuntimeError naming the solvers' status if the LP fails.
    """
    mu, _ = regression_occupancy(mdp, demos, coordinates=coordinates, degree=degree, solver=solver)
    expert, visited = empirical_policy(mdp, demos)
    S, A = mu.shape
    mu_s = mu.sum(axis=1)
    policy = np.full((S, A), 1.0 / A)
    positive = mu_s > _ZERO_OCCUPANCY / (1.0 - mdp.gamma)
    policy[positive] = mu[positive] / mu_s[positive, None]  # Eq. 12
    policy[visited] = expert[visited]
    return policy


def regression_occupancy(mdp: MDP, demos, *, coordinates: np.ndarray, degree: int = 2,
                         solver: str = "clarabel") -> tuple[np.ndarray, np.ndarray]:
    """The section 7.2 LP's optimum: (mu (S, A), polynomial coefficients alpha (p,))."""
    degree = integer("degree", degree, minimum=0)
    one_of("solver", solver, sorted(_SOLVERS))
    coords = _check_coordinates(coordinates, mdp.n_states)
    lp = _regression_lp(mdp, demos, polynomial_features(coords, int(degree)))
    x, theta = _SOLVERS[solver](lp)
    mu = (lp.columns @ np.maximum(x, 0.0)).reshape(mdp.n_states, mdp.n_actions)
    return mu, theta


@dataclass(frozen=True)
class _RegressionLP:
    """min 1.(e+ + e-) s.t. flow x = alpha, states x - phi theta - e+ + e- = 0, x, e+-  >= 0.

    x has one column per (unvisited state, action) and one per demonstrated state, whose
    column is the expert's action mixture: mu(s, .) = pi^E(s, .) x_s is exactly "S^E follows
    the expert", without the rows and fixed columns that saying it on mu would take. Only
    states reachable from alpha's support (through these columns) get columns and flow rows:
    on the others every flow has mu = 0 (their rows of Eq. 5 are a homogeneous system with the
    invertible M^T of a substochastic chain), so the LP is the same with a smaller KKT system;
    their misfit rows stay, with sum_a mu(s, a) = 0.
    """

    flow: sp.csr_matrix      # (R, n) Eq. 5's rows of the R reachable states, in x
    states: sp.csr_matrix    # (S, n) sum_a mu(s, a) in x
    phi: np.ndarray          # (S, p) the polynomial features
    initial: np.ndarray      # (R,) alpha on the reachable states
    columns: sp.csr_matrix   # (S*A, n) mu = columns @ x


def _regression_lp(mdp: MDP, demos, phi: np.ndarray) -> _RegressionLP:
    expert, visited = empirical_policy(mdp, demos)
    S, A = mdp.n_states, mdp.n_actions
    free = np.setdiff1d(np.arange(S), visited)
    n_free = free.size * A
    pairs = np.concatenate([(free[:, None] * A + np.arange(A)).reshape(-1), (visited[:, None] * A + np.arange(A)).reshape(-1)])
    column = np.concatenate([np.arange(n_free), n_free + np.repeat(np.arange(visited.size), A)])
    weight = np.concatenate([np.ones(n_free), expert[visited].reshape(-1)])
    used = weight > 0
    n = n_free + visited.size
    columns = sp.csr_matrix((weight[used], (pairs[used], column[used])), shape=(S * A, n))
    state_of = np.concatenate([np.repeat(free, A), visited])
    reachable = _reachable(mdp, columns, state_of)
    keep = reachable[state_of]
    columns, state_of = columns[:, keep].tocsr(), state_of[keep]
    states = state_indicator(state_of, S)
    flow = flow_rows(mdp, states, columns)[np.flatnonzero(reachable)]
    return _RegressionLP(flow, states, phi, np.asarray(mdp.initial, dtype=float)[reachable], columns)


def _reachable(mdp: MDP, columns: sp.csr_matrix, state_of: np.ndarray) -> np.ndarray:
    """(S,) bool: the states some flow of the LP's columns reaches from alpha's support."""
    S = mdp.n_states
    step = (state_indicator(state_of, S) @ (columns.T @ mdp.T)).tocsr()  # (S, S): s -> s' by a column of s
    step.data[:] = 1.0
    reached = np.zeros(S, dtype=bool)
    for start in np.flatnonzero(np.asarray(mdp.initial) > 0):
        if not reached[start]:
            reached[breadth_first_order(step, start, directed=True, return_predecessors=False)] = True
    return reached


def _equalities(lp: _RegressionLP) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
    """The R + S equality rows over [x | theta | e+ | e-], their right-hand side and the cost."""
    S, p = lp.phi.shape
    R, n = lp.flow.shape
    eye = sp.identity(S, format="csr")
    rows = sp.vstack([
        sp.hstack([lp.flow, sp.csr_matrix((R, p + 2 * S))]),
        sp.hstack([lp.states, -sp.csr_matrix(lp.phi), -eye, eye]),
    ]).tocsc()
    return rows, np.concatenate([lp.initial, np.zeros(S)]), np.concatenate([np.zeros(n + p), np.ones(2 * S)])


def _solve_clarabel(lp: _RegressionLP) -> tuple[np.ndarray, np.ndarray]:
    """The LP by Clarabel through its dual, whose multipliers are the primal (x, theta).

    The dual, max alpha . u s.t. flow^T u + states^T v <= 0, phi^T v = 0, -1 <= v <= 1, has one
    variable per reachable state and per state (u, v) instead of one per column and misfit
    sign: its KKT systems are half the size (on the estimated racetrack-1 model 1.3x faster
    to solve than the primal's). x is the multiplier of the column rows, theta minus that of
    phi^T v = 0.
    """
    S, p = lp.phi.shape
    R, n = lp.flow.shape
    eye = sp.identity(S, format="csr")
    constraints = sp.vstack([
        sp.hstack([sp.csr_matrix((p, R)), sp.csr_matrix(lp.phi.T)]),
        sp.hstack([lp.flow.T, lp.states.T]),
        sp.hstack([sp.csr_matrix((S, R)), eye]),
        sp.hstack([sp.csr_matrix((S, R)), -eye]),
    ]).tocsc()
    rhs = np.concatenate([np.zeros(p + n), np.ones(2 * S)])
    cost = np.concatenate([-lp.initial, np.zeros(S)])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    # faer's supernodal LDL on one thread factorises these KKT systems 2x faster than QDLDL on
    # the estimated racetrack-1 model; its multithreaded mode, Clarabel's "auto", is slower.
    settings.direct_solve_method = "faer"
    settings.max_threads = 1
    solution = clarabel.DefaultSolver(sp.csc_matrix((R + S, R + S)), cost, constraints, rhs,
                                      [clarabel.ZeroConeT(p), clarabel.NonnegativeConeT(n + 2 * S)], settings).solve()
    if solution.status != clarabel.SolverStatus.Solved:
        # Only a numerically hard LP gets here; the simplex route is slower but exact.
        try:
            return _solve_highs(lp)
        except RuntimeError as error:
            raise RuntimeError(f"regression LP failed: Clarabel status {solution.status}; {error}") from None
    multipliers = np.asarray(solution.z)
    return multipliers[p:p + n], -multipliers[:p]


def _solve_highs(lp: _RegressionLP) -> tuple[np.ndarray, np.ndarray]:
    S, p = lp.phi.shape
    n = lp.flow.shape[1]
    bounds = np.zeros((n + p + 2 * S, 2))
    bounds[:, 1] = np.inf
    bounds[n:n + p, 0] = -np.inf
    rows, rhs, cost = _equalities(lp)
    res = linprog(cost, A_eq=rows, b_eq=rhs, bounds=bounds, method="highs")
    if res.status != 0:
        raise RuntimeError(f"regression LP failed: HiGHS status {res.status} ({res.message})")
    return res.x[:n], res.x[n:n + p].copy()


_SOLVERS = {"clarabel": _solve_clarabel, "highs": _solve_highs}
