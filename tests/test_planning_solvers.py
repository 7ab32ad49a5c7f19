"""The linear solvers behind policy iteration: the direct BiCGSTAB."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from learning.planning import bicgstab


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


def test_bicgstab_products_are_scipys_to_the_bit():
    import scipy.sparse as sp

    from learning.planning import _LazyTranspose, _product

    rng = np.random.default_rng(4)
    A = sp.random(300, 300, density=0.02, random_state=5, format="csr") + sp.eye(300, format="csr")
    x = rng.normal(size=300)
    assert np.array_equal(_product(A)(x), A @ x)
    big = A.copy()
    big.indices, big.indptr = big.indices.astype(np.int64), big.indptr.astype(np.int64)
    assert np.array_equal(_product(big)(x), A @ x)
    assert np.array_equal(_product(_LazyTranspose(A))(x), A.T.tocsr() @ x)
    assert np.array_equal(_product(A.tocsc())(x), A.tocsc() @ x)  # other formats: their own product
    assert np.array_equal(_product(A)(x[::-1].copy()[::-1]), A @ x)  # a strided vector is made contiguous


def _forward_bellman(n: int, seed: int, loop: tuple[int, int] | None = None) -> sp.csr_matrix:
    """I - 0.99 P for a graph whose edges only go forward (s -> s + 1..3, the last state absorbing),
    with the block ``loop`` = (start, stop) made one cycle (its last state returns to its first)."""
    rng = np.random.default_rng(seed)
    rows, cols, vals = [], [], []
    for s in range(n):
        succ = [min(s + d, n - 1) for d in (0, 1, 3)]
        if loop is not None and s == loop[1] - 1:
            succ[2] = loop[0]
        w = rng.random(3)
        rows += [s] * 3
        cols += succ
        vals += list(w / w.sum())
    P = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    P.sum_duplicates()
    perm = rng.permutation(n)  # hide the order: the states of a real model come in any order
    P = P[perm][:, perm]
    return (sp.identity(n, format="csr") - 0.99 * P).tocsr()


def test_component_order_makes_the_bellman_matrix_block_triangular_and_solves_it_exactly():
    from scipy.sparse.csgraph import connected_components

    from learning.planning import BellmanFactor, component_order

    rng = np.random.default_rng(7)
    for loop in (None, (40, 90)):
        M = _forward_bellman(300, 3, loop)
        order = component_order(M)
        assert order is not None and np.array_equal(np.sort(order), np.arange(300))
        _, label = connected_components(M, directed=True, connection="strong")
        Mp = M[order][:, order].tocoo()
        # every entry below the diagonal lies inside one component
        below = Mp.row > Mp.col
        assert np.all(label[order][Mp.row[below]] == label[order][Mp.col[below]])
        assert np.any(below) == (loop is not None)
        b = rng.normal(size=300)
        f = BellmanFactor(M, order=order)
        dense = M.toarray()
        assert np.allclose(f.values(b), np.linalg.solve(dense, b), rtol=0, atol=1e-10)
        assert np.allclose(f.occupancy(b), np.linalg.solve(dense.T, b), rtol=0, atol=1e-10)


def test_component_order_declines_a_policy_graph_that_is_one_big_cycle():
    from learning.planning import component_order

    assert component_order(_forward_bellman(300, 4, loop=(0, 300))) is None  # one component
    assert component_order(_forward_bellman(300, 4, loop=(0, 101))) is None  # over a third
    assert component_order(_forward_bellman(300, 4, loop=(0, 99))) is not None


def test_policy_iteration_in_component_order_finds_the_same_plan_as_the_lu():
    """On a 4500-state forward-moving MDP (component order on) the plan equals the one found with
    the order switched off, and its occupancy sums to 1 / (1 - gamma)."""
    import learning.planning as planning
    from learning.mdp import MDP

    rng = np.random.default_rng(11)
    n, A = 4500, 3
    T = []
    for s in range(n):
        for a in range(A):
            succ = [min(s + a + 1, n - 1), s]
            p = 0.8 + 0.1 * a / A
            T.append({succ[0]: p, succ[1]: 1 - p} if succ[0] != succ[1] else {s: 1.0})
    rows = [s * A + a for s in range(n) for a in range(A) for _ in T[s * A + a]]
    cols = [c for t in T for c in t]
    vals = [v for t in T for v in t.values()]
    Tm = sp.csr_matrix((vals, (rows, cols)), shape=(n * A, n))
    F = sp.csr_matrix(rng.normal(size=(n * A, 2)))
    mdp = MDP(Tm, F, np.r_[1.0, np.zeros(n - 1)], 0.95)
    w = np.array([1.0, -0.5])
    rows_m = mdp.bellman_rows[np.arange(n) * A]
    assert planning.component_order(rows_m) is not None
    fast = planning.solve(mdp, w)
    old = planning._COMPONENT_SHARE
    try:
        planning._COMPONENT_SHARE = -1.0  # never ordered: warm BiCGSTAB and the LU
        slow = planning.solve(mdp, w)
    finally:
        planning._COMPONENT_SHARE = old
    assert np.array_equal(fast.actions, slow.actions)
    assert np.allclose(fast.V, slow.V, rtol=1e-10, atol=1e-10)
    assert np.isclose(fast.occupancy(mdp).sum(), 1 / (1 - 0.95), rtol=1e-10)
    # a warm start from a plan of the same policy begins with that plan's factor: the same bits as
    # factorising afresh
    w2 = np.array([1.0, -0.4])
    assert planning._same_ordered_matrix(fast, mdp.bellman_rows[np.arange(n) * A + fast.actions])
    reused = planning.solve(mdp, w2, init=fast)
    original = planning._same_ordered_matrix
    try:
        planning._same_ordered_matrix = lambda init, M: False
        fresh = planning.solve(mdp, w2, init=fast)
    finally:
        planning._same_ordered_matrix = original
    assert np.array_equal(reused.actions, fresh.actions) and np.array_equal(reused.V, fresh.V)
    assert not planning._same_ordered_matrix(slow, mdp.bellman_rows[np.arange(n) * A + slow.actions])


def test_take_rows_is_scipys_row_indexing():
    from learning.planning import take_rows

    A = sp.random(50, 30, density=0.1, random_state=2, format="csr")
    idx = np.array([3, 3, 0, 49, 17])
    for M in (A, A.astype(np.float32)):
        got, ref = take_rows(M, idx), M[idx]
        assert got.shape == ref.shape and got.dtype == ref.dtype
        assert np.array_equal(got.indptr, ref.indptr) and np.array_equal(got.indices, ref.indices)
        assert np.array_equal(got.data, ref.data)


@pytest.mark.parametrize("k", [1, 3, 15, 16, 40])
def test_max_over_actions_is_numpys_maximum(k):
    from learning.planning import _max_over_actions

    rng = np.random.default_rng(k)
    Q = rng.standard_normal((300, 5, k))
    Q[rng.random(Q.shape) < 0.2] = 0.0  # ties
    Q[rng.random(Q.shape) < 0.1] = -0.0
    Q[rng.random(Q.shape) < 0.05] = -np.inf
    got, want = _max_over_actions(Q), Q.max(axis=1)
    assert np.array_equal(got, want)  # equal values; a zero maximum may carry either sign
    nonzero = want != 0
    assert np.array_equal(np.signbit(got[nonzero]), np.signbit(want[nonzero]))
