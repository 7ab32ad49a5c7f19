"""Policy evaluation (Eq. 5 and its transpose) for a chain of nearby stochastic policies.

Soft policy iteration and the L-BFGS steps of MaxEnt IRL evaluate one soft policy after
another. A soft policy mixes every action's successors, so the sparse LU of I - gamma P_pi
fills to 20-30 times the matrix: on a model of a few thousand states one factorisation costs
as much as several hundred sparse matrix-vector products. BiCGSTAB needs far fewer: the
spectrum of gamma P_pi lies in the disc of radius gamma whatever the policy, and it converges
in 50-100 iterations at gamma = 0.99 to a relative residual of 1e-14, i.e. to the LU's own
rounding. :class:`ChainSolver` solves every system of the chain that way, warm-started from
the chain's previous solution, and falls back to the sparse LU of
``learning.planning.BellmanFactor`` for small models (where the LU is cheaper) and for any
system on which BiCGSTAB does not reach its tolerance within ``max_iter`` iterations.
Below ``min_states`` states every solve is that LU: on gridworlds the LU fills little and wins
up to about 4000 states (a 48x48 grid), on the racetracks' position x velocity models it fills
20-30x and loses from 5000.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .planning import BellmanFactor, _bicgstab, _LazyTranspose
from .validate import integer, positive


class ChainSolver:
    """The warm starts and counters of one chain of systems M = I - gamma P_pi.

    ``factor(rows)`` wraps the CSR rows of the chain's next M in a :class:`ChainFactor`
    (below ``min_states`` states, a plain ``BellmanFactor``: the sparse LU). ``krylov_solves``,
    ``krylov_iterations`` and ``factorisations`` count what the solves cost.
    """

    def __init__(self, *, rtol: float = 1e-14, max_iter: int = 500, min_states: int = 4000):
        self.rtol = positive("rtol", rtol)
        self.max_iter = integer("max_iter", max_iter, minimum=1)
        self.min_states = integer("min_states", min_states, minimum=0)
        self.last_values: np.ndarray | None = None
        self.last_occupancy: np.ndarray | None = None
        self.krylov_solves = 0
        self.krylov_iterations = 0
        self.factorisations = 0

    def factor(self, rows: sp.csr_matrix) -> "ChainFactor | BellmanFactor":
        if rows.shape[0] < self.min_states:
            return BellmanFactor(rows)
        return ChainFactor(rows, self)

    def _krylov(self, A, b: np.ndarray, x0: np.ndarray | None) -> np.ndarray | None:
        # planning's BiCGSTAB: scipy's iterates, without its operator layers
        x, info, steps = _bicgstab(A, b, np.zeros_like(b) if x0 is None else x0, rtol=self.rtol, maxiter=self.max_iter)
        self.krylov_iterations += steps
        if info != 0 or not np.all(np.isfinite(x)):
            return None
        self.krylov_solves += 1
        return x


class ChainFactor:
    """Solves with one matrix M = I - gamma P_pi of a :class:`ChainSolver`'s chain, with the
    interface of ``learning.planning.BellmanFactor``.

    ``values(b, x0)`` solves M x = b, ``occupancy(alpha, x0)`` M^T x = alpha (Eq. 5); without
    ``x0`` the chain's previous solution of the same kind warm-starts BiCGSTAB. Once a solve
    has fallen back to the LU, the other one of the same matrix uses it too.
    """

    def __init__(self, rows: sp.csr_matrix, chain: ChainSolver):
        self._rows, self._chain = rows, chain
        self._lu: BellmanFactor | None = None

    def _fallback(self) -> BellmanFactor:
        if self._lu is None:
            self._lu = BellmanFactor(self._rows)
            self._chain.factorisations += 1
        return self._lu

    def values(self, b: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        chain, b = self._chain, np.asarray(b, dtype=float)
        x = None if self._lu is not None else chain._krylov(self._rows, b, chain.last_values if x0 is None else x0)
        if x is None:
            x = self._fallback().values(b)
        chain.last_values = x
        return x

    def occupancy(self, alpha: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        chain, alpha = self._chain, np.asarray(alpha, dtype=float)
        x = None if self._lu is not None else chain._krylov(_LazyTranspose(self._rows), alpha,
                                                            chain.last_occupancy if x0 is None else x0)
        if x is None:
            x = self._fallback().occupancy(alpha)
        chain.last_occupancy = x
        return x
