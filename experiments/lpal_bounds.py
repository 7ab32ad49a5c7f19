"""Why bootstrapped LPAL never finishes in MuJoCo: its per-feature bounds against the
expert's counts and the LP's policy, on the `apprentice race` default model and demonstration.

    python -m experiments.lpal_bounds [--cache-dir DIR]
"""

from __future__ import annotations

import argparse

import numpy as np

import abstraction
import learning
import sim
from experiments.mujoco.job import DEMO_SEED
from experiments.mujoco.lpal_failure import SIGNS, lpal_counts
from learning.domains.racetrack import TRUE_WEIGHTS


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cache-dir", default="default", help="model cache (default $APPRENTICE_CACHE_DIR or runs/cache)")
    args = p.parse_args(argv)
    env = sim.RacetrackEnv("racetrack-1", max_steps=200, start="fixed")
    disc = abstraction.Discretizer.for_env(env)
    mdp, _ = abstraction.estimate_model(env, samples=20, seed=0, jobs=1, gamma=0.99, start="fixed",
                                        cache_dir=args.cache_dir, holdout_pairs=1000)
    expert = learning.plan(mdp, TRUE_WEIGHTS)
    trajs = sim.drive(env, abstraction.TablePolicy(expert, disc), episodes=1, seed=DEMO_SEED, discretizer=disc)
    demos = abstraction.discretize_demonstrations(trajs, disc)
    c = lpal_counts(mdp, demos, expert)
    print("features: on-road, off-road, finish (per step)")
    print("bootstrapped bounds v^E (Eq. 19):", np.round(c.bounds, 4))
    print("expert's counts:                 ", np.round(c.expert, 4))
    for signs in SIGNS:
        v = c.learned[signs]
        print(f"bootstrapped LPAL, signs={signs}: counts {np.round(v, 4)}, margin "
              f"{c.margin[signs]:.4f}, reward per step {float(v @ TRUE_WEIGHTS):.3f}")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
