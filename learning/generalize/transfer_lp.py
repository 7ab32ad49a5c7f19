"""The transfer-error LP of Eq. 24 between two restrained local MDPs.

min e  s.t.  for all s_i in s^d, s_k in s'^d, a:
    | sum_j T_s(s_i, a, s_j) f(s_j, s_k) - sum_j f(s_i, s_j) T_s'(s_j, a, s_k) | <= e,
    f >= 0, sum_k f(s_i, s_k) = 1,
plus f(s, s') = 1 (root to root). Without that last constraint the LP is often satisfied
trivially: mapping every state onto an absorbing state of M^{s',d} preserves all
transitions (both sides equal 1 in that column, 0 elsewhere) whatever s looks like.

The LPs are tiny (25 + 1 variables on a grid), so building them densely and calling HiGHS
directly matters: the per-call overhead of scipy.optimize.linprog or a cvxpy problem with
Parameters exceeds the solve (experiments/bench/bench_generalizers.py compares them).
"""

from __future__ import annotations

import os
import sys

import highspy
import numpy as np

_SOLVER: highspy.Highs | None = None
# Above this many mapping variables (n m) the QR of _equalities_too_far, O(A (n m)^3), costs
# more than the LP it would save (e.g. ~0.3 s against ~10 ms at n = m = 15); the LP then
# decides alone, which it does the same way (the QR is only a proof of the LP's infeasibility).
QR_MAX_VARIABLES = 100


def _solver() -> highspy.Highs:
    global _SOLVER
    if _SOLVER is None:
        # HiGHS prints a banner on stdout when the first instance is built, before any
        # option can silence it; a generaliser must not write to stdout.
        sys.stdout.flush()
        saved = os.dup(1)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 1)
                _SOLVER = highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        _SOLVER.setOptionValue("output_flag", False)
        # presolve costs more than it saves on LPs of a few dozen variables (same optima)
        _SOLVER.setOptionValue("presolve", "off")
    return _SOLVER


def _residual(local: np.ndarray, other: np.ndarray) -> tuple[np.ndarray, int, int]:
    """vec(T_a F) - vec(F T'_a) as one (A n m, n m) matrix acting on f, with n and m.

    (T_a kron I_m)[(i,k),(j,l)] = T_a[i,j] d_kl and (I_n kron T'_a^T)[(i,k),(j,l)] = d_ij T'_a[l,k],
    built for all actions by one broadcast (np.kron per action costs more than the LP here).
    """
    local = np.asarray(local, dtype=float)
    other = np.asarray(other, dtype=float)
    if local.ndim != 3 or other.ndim != 3 or local.shape[0] != other.shape[0]:
        raise ValueError(f"local MDPs must be (A, n, n) arrays with the same A, got {local.shape}, {other.shape}")
    A, n, m = local.shape[0], local.shape[1], other.shape[1]
    eye_m, eye_n = np.eye(m), np.eye(n)
    residual = (local[:, :, None, :, None] * eye_m[None, None, :, None, :]
                - eye_n[None, :, None, :, None] * other.transpose(0, 2, 1)[:, None, :, None, :]).reshape(A * n * m, n * m)
    return residual, n, m


def _mapping_bounds(n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of f: f >= 0, and the root row fixed to f(s, s') = 1 (then f(s, s_k) = 0 for s_k != s')."""
    lower, upper = np.zeros(n * m), np.full(n * m, np.inf)
    upper[:m] = 0.0
    lower[0] = upper[0] = 1.0
    return lower, upper


def transfer_lp(local: np.ndarray, other: np.ndarray):
    """Eq. 24 as (c, A (rows, cols) dense, row_lower, row_upper, col_lower, col_upper).

    Variables: f(i, k) row-major at i*m + k, then e. vec(T_a F) = (T_a kron I_m) f and
    vec(F T'_a) = (I_n kron T'_a^T) f.
    """
    residual, n, m = _residual(local, other)
    nm, rows_r = n * m, residual.shape[0]
    minus_e = -np.ones((rows_r, 1))
    rows = np.block([
        [residual, minus_e],    # residual - e <= 0
        [-residual, minus_e],   # -residual - e <= 0
        [_row_sums(n, m), np.zeros((n, 1))],  # sum_k f(i, k) = 1
    ])
    row_lower = np.concatenate([np.full(2 * rows_r, -np.inf), np.ones(n)])
    row_upper = np.concatenate([np.zeros(2 * rows_r), np.ones(n)])
    f_lower, f_upper = _mapping_bounds(n, m)
    col_lower, col_upper = np.append(f_lower, 0.0), np.append(f_upper, np.inf)
    c = np.zeros(nm + 1)
    c[-1] = 1.0
    return c, rows, row_lower, row_upper, col_lower, col_upper


def _run(c, rows, row_lower, row_upper, col_lower, col_upper):
    """Solve with the shared HiGHS instance; returns (status, solver)."""
    # column-wise nonzeros straight from the dense array (scipy's conversion costs more here),
    # passed as plain arrays (the HighsLp object's attribute setters cost more than the solve)
    cols, rows_idx = np.nonzero(rows.T)
    n_row, n_col = rows.shape
    start = np.searchsorted(cols, np.arange(n_col + 1)).astype(np.int32)
    solver = _solver()
    passed = solver.passModel(n_col, n_row, cols.size, int(highspy.MatrixFormat.kColwise), int(highspy.ObjSense.kMinimize), 0.0,
                     c, col_lower, col_upper, row_lower, row_upper, start, rows_idx.astype(np.int32),
                     rows[rows_idx, cols], np.zeros(n_col, dtype=np.int32))  # integrality: all continuous
    if passed == highspy.HighsStatus.kError:
        raise RuntimeError("HiGHS rejected the Eq. 24 LP (passModel returned an error)")
    solver.run()
    return solver.getModelStatus(), solver


def transfer_error(local: np.ndarray, other: np.ndarray) -> float:
    """Optimal e of Eq. 24 from ``local`` (A, n, n) to ``other`` (A, m, m); index 0 is each root.

    Raises RuntimeError naming the HiGHS status if the LP is not solved to optimality.
    """
    status, solver = _run(*transfer_lp(local, other))
    if status != highspy.HighsModelStatus.kOptimal:
        raise RuntimeError(f"Eq. 24 LP failed: HiGHS status {solver.modelStatusToString(status)}")
    return max(float(solver.getSolution().col_value[-1]), 0.0)


def _row_sums(n: int, m: int) -> np.ndarray:
    """The (n, n m) rows sum_k f(i, k) of Eq. 24's mapping."""
    return np.repeat(np.eye(n), m, axis=1)


def _equalities_too_far(rows: np.ndarray, n_residual: int, m: int, epsilon: float) -> bool:
    """A proof that no f meets Eq. 24 within ``epsilon``, from the linear equalities alone.

    ``rows`` are the residual rows (the first ``n_residual``) and the row sums. Drop f >= 0
    and ask for residual f = 0 with the row sums and the root row fixed: if even the
    least-squares solution misses by more than ``epsilon`` (plus HiGHS's tolerance) per row
    on average, every f does, and the LP is infeasible. Most dissimilar pairs are caught
    here (997/1000 sampled racetrack pairs) by one small QR instead of an LP. ``Q`` spans at
    least the columns' span, so the test can only err towards running the LP.
    """
    M = np.vstack([rows, np.eye(m, rows.shape[1])])
    b = np.zeros(M.shape[0])
    b[n_residual:rows.shape[0]] = 1.0  # every row of f sums to 1
    b[rows.shape[0]] = 1.0  # f(s, s') = 1, f(s, s_k) = 0 for the other s_k
    Q, _ = np.linalg.qr(M)
    miss = float(np.linalg.norm(b - Q @ (Q.T @ b)))
    return miss > (epsilon + 1e-6) * np.sqrt(M.shape[0])


def transfer_within(local: np.ndarray, other: np.ndarray, epsilon: float) -> bool:
    """Whether the optimal e of Eq. 24 is at most ``epsilon``: the feasibility problem with e
    fixed (-epsilon <= residual <= epsilon as ranged rows), half the rows of the LP and no
    objective, which is all Algorithm 1 asks of a pair. Raises RuntimeError on any HiGHS status but optimal or infeasible.
    """
    residual, n, m = _residual(local, other)
    rows = np.vstack([residual, _row_sums(n, m)])
    if n * m <= QR_MAX_VARIABLES and _equalities_too_far(rows, residual.shape[0], m, epsilon):
        return False
    row_lower = np.concatenate([np.full(residual.shape[0], -epsilon), np.ones(n)])
    row_upper = np.concatenate([np.full(residual.shape[0], epsilon), np.ones(n)])
    status, solver = _run(np.zeros(n * m), rows, row_lower, row_upper, *_mapping_bounds(n, m))
    if status == highspy.HighsModelStatus.kOptimal:
        return True
    if status == highspy.HighsModelStatus.kInfeasible:
        return False
    raise RuntimeError(f"Eq. 24 feasibility LP failed: HiGHS status {solver.modelStatusToString(status)}")
