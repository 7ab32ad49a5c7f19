"""The linear solvers behind policy iteration: the direct BiCGSTAB."""

import numpy as np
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
