"""``python -m experiments.policy_fit_check``: how often ``learning.policy_fit`` flags a learned
policy on the trust bench's discrete cases (``experiments.bench --only trust``: the gridworld and
the analytic racetrack-1, clean demonstrations, 30 % of the labels replaced at random, and a
demonstrator that acts at random 30 % of the time; bootstrapped and Monte Carlo MMP, 3 seeds).
Beside each count: how many of those cases fail (the learned policy earns under 0.9 of the
optimal average reward). The test judges behaviour: where the demonstrations are noisy and the
learned policy is the clean one, it flags a policy that does not fail."""

from __future__ import annotations

import sys
import warnings
from collections import defaultdict

import learning
from experiments import registry
from experiments.bench.bench_trust import FAIL_RATIO, discrete_cases
from experiments.output import markdown_table


def main() -> int:
    warnings.simplefilter("ignore", learning.TrustWarning)
    counts: dict = defaultdict(lambda: [0, 0, 0, 0])  # cases, fail, flagged, flagged and not failing
    for name, mdp, w, horizon, ctx, best, seed, kind, demos in discrete_cases():
        for method in (registry.BOOTSTRAPPED_MMP, registry.COMPARED):
            policy = method.learn(mdp, demos, ctx, {}).policy
            fails = learning.average_reward(mdp, policy, w, horizon) / best < FAIL_RATIO
            flagged = not learning.policy_fit(mdp, demos, policy, seed=seed).fits
            c = counts[(name, kind)]
            c[0] += 1
            c[1] += fails
            c[2] += flagged
            c[3] += flagged and not fails
    rows = [[name, kind, str(c[0]), str(c[1]), f"{c[2]}/{c[0]}", str(c[3])] for (name, kind), c in counts.items()]
    print(markdown_table(["domain", "demonstrations", "cases", "fail", "policy fit flags", "flagged, not failing"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
