"""The LP of Eqs. 11 / 20 as one sparse conic problem in Clarabel, and a unique choice among
its optimal occupancies.

The flow equalities of Eq. 5 go into a zero cone, the k margin rows and mu >= 0 into a
non-negative cone; Clarabel's interior point with the QDLDL factorisation solves the
whole LP at 48x48 with 64 regions in a fraction of a second, where HiGHS's interior point
takes seconds.

The optimum of Eq. 11 is often not unique (a whole face of occupancies reaches the same
margin), and different solvers return different points of that face, worth different
rewards. :func:`spread_occupancy` makes the choice explicit and solver-independent: the
occupancy of least Euclidean norm on the optimal face (strictly convex, so unique), the one
that spreads its mass most evenly over the state-action pairs the face allows.
"""

from __future__ import annotations

import clarabel
import numpy as np
import scipy.sparse as sp

from .errors import SolverError
from .mdp import MDP

# Margin slack allowed on the optimal face, relative to the scale of the counts.
FACE_TOL = 1e-7


def _settings() -> clarabel.DefaultSettings:
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    # "auto" picks the multithreaded faer factorisation on large systems, slower than QDLDL here
    settings.direct_solve_method = "qdldl"
    return settings


def _constraints(mdp: MDP, vE: np.ndarray, nu_floor: float | None):
    """Rows of A x + s = b, s in (zero cone for the flow, non-negative cone for the rest)."""
    S, A, k = mdp.n_states, mdp.n_actions, mdp.n_features
    n = S * A
    flow = mdp.flow
    FT = mdp.F.T.tocsr()
    if nu_floor is None:  # variables (mu, nu): nu <= F_i mu - vE_i
        A_eq = sp.hstack([flow, sp.csr_matrix((S, 1))])
        A_margin = sp.hstack([-FT, sp.csr_matrix(np.ones((k, 1)))])
        A_pos = sp.hstack([-sp.identity(n, format="csr"), sp.csr_matrix((n, 1))])
        b_margin = -vE
    else:  # variables mu: F_i mu - vE_i >= nu_floor
        A_eq, A_margin, A_pos = flow, -FT, -sp.identity(n, format="csr")
        b_margin = -(vE + nu_floor)
    A_all = sp.vstack([A_eq, A_margin, A_pos]).tocsc()
    b = np.concatenate([mdp.initial, b_margin, np.zeros(n)])
    return A_all, b, [clarabel.ZeroConeT(S), clarabel.NonnegativeConeT(k + n)]


def max_margin_clarabel(mdp: MDP, expert_features: np.ndarray) -> tuple[np.ndarray, float]:
    """Eqs. 11 / 20 as one LP in Clarabel: returns (mu (S, A), nu)."""
    vE = np.asarray(expert_features, dtype=float)
    n = mdp.n_states * mdp.n_actions
    A_all, b, cones = _constraints(mdp, vE, None)
    q = np.zeros(n + 1)
    q[-1] = -1.0
    sol = clarabel.DefaultSolver(sp.csc_matrix((n + 1, n + 1)), q, A_all, b, cones, _settings()).solve()
    if sol.status != clarabel.SolverStatus.Solved:
        raise SolverError(f"LPAL linear program failed: Clarabel status {sol.status}")
    x = np.asarray(sol.x)
    return np.maximum(x[:n], 0.0).reshape(mdp.n_states, mdp.n_actions), float(x[-1])


def spread_occupancy(mdp: MDP, expert_features: np.ndarray, margin: float) -> np.ndarray:
    """The least-norm occupancy mu (S, A) of G whose margin is within FACE_TOL of ``margin``
    (the optimum of Eqs. 11 / 20): unique, so independent of the solver that found ``margin``."""
    vE = np.asarray(expert_features, dtype=float)
    n = mdp.n_states * mdp.n_actions
    scale = max(1.0, float(np.abs(vE).max()), abs(margin))
    A_all, b, cones = _constraints(mdp, vE, margin - FACE_TOL * scale)
    P = sp.identity(n, format="csc")
    sol = clarabel.DefaultSolver(P, np.zeros(n), A_all, b, cones, _settings()).solve()
    if sol.status not in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved):
        raise SolverError(f"LPAL occupancy choice failed: Clarabel status {sol.status}")
    return np.maximum(np.asarray(sol.x), 0.0).reshape(mdp.n_states, mdp.n_actions)
