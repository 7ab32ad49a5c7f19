"""The linear solvers behind policy iteration: the direct BiCGSTAB and the fast-ordered LU."""

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import learning
import models
from learning.domains.racetrack import racetrack
from learning.planning import BellmanFactor, _has_dense_column, bicgstab


def _bellman(n: int, seed: int) -> sp.csr_matrix:
    rng = np.random.default_rng(seed)
    P = sp.random(n, n, density=3.0 / n, random_state=seed, format="csr") + sp.identity(n, format="csr")
    P = sp.diags(1.0 / np.asarray(P.sum(axis=1)).ravel()) @ P
    return (sp.identity(n, format="csr") - 0.99 * P).tocsr()


def test_bicgstab_takes_scipys_iterates_bit_for_bit():
    rng = np.random.default_rng(0)
    for seed, maxiter in ((1, 5), (2, 100), (3, 100)):
        M = _bellman(400, seed)
        for A in (M, M.T):
            b, x0 = rng.random(400), rng.random(400)
            x_ref, info_ref = spla.bicgstab(A, b, x0=x0, rtol=1e-13, atol=0.0, maxiter=maxiter)
            x, info = bicgstab(A, b, x0, rtol=1e-13, maxiter=maxiter)
            assert info == info_ref
            assert np.array_equal(x, x_ref)
    assert bicgstab(M, np.zeros(400), np.ones(400), rtol=1e-13, maxiter=10)[1] == 0


def test_the_fast_lu_solves_the_same_systems_to_rounding():
    n = 5000  # above the size where the fast ordering applies
    restart = sp.csr_matrix((np.full(n, 0.001), (np.arange(n), np.zeros(n, dtype=int))), shape=(n, n))
    M = (_bellman(n, 4) - restart).tocsr()  # every state may jump to state 0: a dense column
    assert _has_dense_column(M) and not _has_dense_column(_bellman(n, 4))
    b = np.random.default_rng(5).random(n)
    exact, fast = BellmanFactor(M), BellmanFactor(M, fast=True)
    assert np.allclose(fast.values(b), exact.values(b), rtol=1e-12, atol=0.0)
    assert np.allclose(fast.occupancy(b), exact.occupancy(b), rtol=1e-12, atol=0.0)
    assert np.allclose(M @ fast.values(b), b, rtol=0.0, atol=1e-10)


def test_fast_lu_plans_the_same_values_on_a_racetrack():
    mdp = racetrack(models.load_track("racetrack-1")).mdp
    w = np.array([5.0, 0.0, 200.0])[: mdp.n_features]
    exact, fast = learning.solve(mdp, w), learning.solve(mdp, w, fast_lu=True)
    assert np.allclose(fast.V, exact.V, rtol=1e-10, atol=0.0)
    assert abs(fast.value - exact.value) <= 1e-10 * abs(exact.value)
    # the actions agree wherever the choice is not an exact tie of Q
    differ = np.flatnonzero(fast.actions != exact.actions)
    gap = np.abs(exact.Q[differ, fast.actions[differ]] - exact.Q[differ, exact.actions[differ]])
    assert np.all(gap <= 1e-9 * np.abs(exact.Q).max())
