"""The checks behind the MMP optimiser's design choices (learning.margin), on gridworld draws
the reproductions do not report (demonstration seeds 1000+).

    python -m experiments.mmp_design_checks

Prints, per (size, regions, seed), the learned policy's share of the expert's reward for
bootstrapped and Monte Carlo MMP (defaults, and the paper's subgradient), with clean
demonstrations and with 30% of the demonstrated actions replaced at random. These runs
decided two things, both by the true reward, so they are listed here: the whole rho path
is followed (stopping after two or three rho without a better agreement lost 8x8 rows at
horizon 20: 0.69 instead of 1.00 of the expert), and the soft expert set was dropped
(noisy demonstrations: 0.001-0.011 of the expert). Nothing else was chosen by the true reward:
rho itself is chosen per problem from the demonstrations (action agreement).
"""

from __future__ import annotations

import time
import warnings

import numpy as np

import learning
from learning.domains import gridworld

ROWS = ((8, 4, 20), (16, 16, 50), (16, 64, 50), (24, 64, 50))


def _noisy(demos, rng, share: float = 0.3):
    return [[(s, a if rng.random() > share else int(rng.integers(4))) for s, a in t] for t in demos]


def main() -> int:
    warnings.simplefilter("ignore", learning.TrustWarning)
    print("size regions horizon seed demos | boot-MMP (dca) | boot-MMP (subgradient) | MC-MMP (dca) | seconds (dca)")
    for size, regions, horizon in ROWS:
        for seed in range(2):
            d = gridworld(size, regions, seed=seed)
            expert = learning.plan(d.mdp, d.weights)
            clean = learning.sample_trajectories(d.mdp, expert, 10, horizon, seed=seed + 1000)
            e = learning.average_reward(d.mdp, expert, d.weights, horizon)
            for label, demos in (("clean", clean), ("noisy", _noisy(clean, np.random.default_rng(seed)))):
                t0 = time.perf_counter()
                boot = learning.bootstrapped_mmp(d.mdp, demos)
                seconds = time.perf_counter() - t0
                sub = learning.bootstrapped_mmp(d.mdp, demos, optimizer="subgradient")
                mc = learning.mmp(d.mdp, demos)
                share = [learning.average_reward(d.mdp, r.policy, d.weights, horizon) / e for r in (boot, sub, mc)]
                print(f"{size} {regions} {horizon} {seed} {label} | " + " | ".join(f"{x:.3f}" for x in share)
                      + f" | {seconds:.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
