"""How exactly DCA's convex steps are solved (learning.margin._INNER_REL), decided by cost
and by the training objective alone.

    python -m experiments.mmp_tolerance_check

For each inner tolerance it runs bootstrapped MMP on gridworld draws the reproductions do
not report (demonstration seeds 1000+) and prints the median seconds (the feature scale
computed beforehand, so only the optimiser is timed), the final objective J at the rho
each run chose relative to the tightest tolerance's, and the agreement with the
demonstrated actions. No true reward is read: the tolerance is an accuracy of the
optimiser, so it is chosen as the loosest whose J and agreement match the tight one's.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

import learning
import learning.margin as margin
from learning.domains import gridworld

ROWS = ((16, 16), (16, 64), (16, 256), (24, 64), (24, 144), (24, 576))
TOLERANCES = (1e-4, 1e-3, 1e-2)


def _run(mdp, demos, tol: float) -> tuple[float, float, float]:
    old = margin._INNER_REL
    margin._INNER_REL = tol
    try:
        t0 = time.perf_counter()
        res = learning.bootstrapped_mmp(mdp, demos)
        return time.perf_counter() - t0, float(res.info["best_loss"]), float(res.trust.agreement)
    finally:
        margin._INNER_REL = old


def main() -> int:
    warnings.simplefilter("ignore", learning.TrustWarning)
    print("size regions | " + " | ".join(f"tol {t:g}: median s, J / J(tight) max, agreement min" for t in TOLERANCES))
    for size, regions in ROWS:
        cells = {t: [] for t in TOLERANCES}
        for seed in range(3):
            d = gridworld(size, regions, seed=seed)
            margin.feature_scale(d.mdp)
            expert = learning.plan(d.mdp, d.weights)
            demos = learning.sample_trajectories(d.mdp, expert, 10, 50, seed=1000 + seed)
            for t in TOLERANCES:
                cells[t].append(_run(d.mdp, demos, t))
        tight = np.array([c[1] for c in cells[TOLERANCES[0]]])
        parts = []
        for t in TOLERANCES:
            arr = np.array(cells[t])
            ratio = np.max(arr[:, 1] / np.maximum(tight, 1e-12))
            parts.append(f"{np.median(arr[:, 0]):.3f}, {ratio:.3f}, {arr[:, 2].min():.3f}")
        print(f"{size}x{size} {regions} | " + " | ".join(parts), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
