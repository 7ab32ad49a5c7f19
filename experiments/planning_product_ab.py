"""``python -m experiments.planning_product_ab``: BiCGSTAB's sparse product, scipy's ``A @ x``
against the CSR kernel called directly (``learning.planning._product``), timed alternately in one
process (10 rounds x 2000 products) on racetrack-1's policy matrix, so that a virtual machine's
drifting speed affects both alike. The two give the same bits (tests/test_planning_solvers.py)."""

from __future__ import annotations

import sys
import time

import numpy as np

import experiments  # noqa: F401  (one BLAS thread, as every apprentice command)
import learning
import models
from learning.domains.racetrack import TRUE_WEIGHTS, racetrack
from learning.planning import _product, bellman_matrix


def main() -> int:
    mdp = racetrack(models.load_track("racetrack-1")).mdp
    M = bellman_matrix(mdp, learning.plan(mdp, TRUE_WEIGHTS)).tocsr()
    x = np.random.default_rng(0).normal(size=M.shape[0])
    products = {"scipy A @ x": M.__matmul__, "CSR kernel directly": _product(M)}
    times: dict[str, list[float]] = {k: [] for k in products}
    for _ in range(10):
        for name, f in products.items():
            t = time.process_time()
            for _ in range(2000):
                f(x)
            times[name].append((time.process_time() - t) / 2000 * 1e6)
    for name, v in times.items():
        print(f"{name}: median {np.median(v):.1f} us per product ({M.shape[0]} states, {M.nnz} non-zeros)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
