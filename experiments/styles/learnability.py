"""Is a style learnable on the rich basis at all? LPAL from the exact feature expectations.

``python -m experiments.styles.learnability``: for each style on the discrete racetrack-1,
LPAL (Eqs. 11-12) given the *exact* Eq. 6 feature expectations of the style's optimal
policy (infinite data), and MMP from many demonstrations; their value under the style's
true weights over the demonstrator's. A ratio near 1 from exact counts says the basis and
the model class can express the style; a learner that stays low with abundant data fails
by its optimiser, not for lack of demonstrations.
"""

from __future__ import annotations

import sys
import time
import warnings

import learning
import models
from experiments import registry
from experiments.styles.demonstrator import style_domain, style_plan
from learning.domains.racetrack import racetrack
from learning.domains.racetrack_styles import load_style, style_names

MANY = (50, 100)  # demonstrations x steps for the abundant-data rows


def main(argv: list[str] | None = None) -> int:
    styles = (argv if argv else None) or style_names()
    base = racetrack(models.load_track("racetrack-1"))
    print("style | learner | data | ratio to the demonstrator | seconds")
    for name in styles:
        dom = style_domain(base, load_style(name))
        plan = style_plan(dom)
        best = learning.policy_value(dom.mdp, plan, dom.weights)
        t0 = time.perf_counter()
        exact = learning.lpal(dom.mdp, expert_features=learning.feature_expectations(dom.mdp, plan))
        print(f"{name} | LPAL | exact counts | {learning.policy_value(dom.mdp, exact.policy, dom.weights) / best:.3f} "
              f"| {time.perf_counter() - t0:.1f}", flush=True)
        demos = learning.sample_trajectories(dom.mdp, plan, MANY[0], MANY[1], seed=1)
        for m in (registry.MMP, registry.BOOTSTRAPPED_MMP):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", learning.TrustWarning)
                out = m.learn(dom.mdp, demos, registry.Context(), {})
            print(f"{name} | {m.label} | {MANY[0]} x {MANY[1]} steps | "
                  f"{learning.policy_value(dom.mdp, out.policy, dom.weights) / best:.3f} | {out.seconds:.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
