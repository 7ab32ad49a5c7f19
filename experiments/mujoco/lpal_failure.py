"""Why bootstrapped LPAL does not finish in MuJoCo: its per-feature bounds (Eq. 19) against the
expert's counts and the counts of the policy the LP returns (Eq. 20), measured on one model
and one set of demonstrations.

Counts are per step: discounted feature expectations times (1 - gamma), on the features of
``learning.domains.racetrack`` (on-road step, off-road step, finish).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SIGNS = ("nonnegative", "free")


@dataclass(frozen=True)
class LpalCounts:
    """Per-step counts of one bootstrapped-LPAL problem (on-road, off-road, finish)."""

    n_demonstrations: int
    bounds: np.ndarray  # v^E of Eq. 19: the best count of each feature alone among expert-consistent policies
    expert: np.ndarray  # the expert policy's counts
    learned: dict  # signs -> the returned policy's counts
    margin: dict  # signs -> the LP's margin (Eq. 20), per step

    def shortfalls(self, signs: str = "nonnegative") -> np.ndarray:
        """Bound minus the returned policy's count, per feature (the LP maximises the least of -these)."""
        return self.bounds - self.learned[signs]


def lpal_counts(mdp, demos, expert: np.ndarray) -> LpalCounts:
    """The bounds, the expert's counts and bootstrapped LPAL's (both sign options) on ``demos``."""
    import warnings

    import learning
    from learning.lpal import bootstrapped_feature_bounds

    per_step = 1.0 - mdp.gamma
    learned, margin = {}, {}
    for signs in SIGNS:
        with warnings.catch_warnings():  # its low agreement is what this module explains
            warnings.simplefilter("ignore", learning.TrustWarning)
            res = learning.bootstrapped_lpal(mdp, demos, signs=signs)
        learned[signs] = learning.feature_expectations(mdp, res.policy) * per_step
        margin[signs] = float(res.info["margin"]) * per_step
    return LpalCounts(len(demos), bootstrapped_feature_bounds(mdp, demos) * per_step,
                      learning.feature_expectations(mdp, expert) * per_step, learned, margin)


def _fmt(v: np.ndarray) -> str:
    return ", ".join(f"{x:.3f}" for x in v)


def lpal_finding(counts: list[LpalCounts], where: str) -> str:
    """The Markdown bullet explaining the failure from ``counts`` (measured ``where``)."""
    parts = []
    for c in counts:
        short = c.shortfalls()
        worst = int(np.argmax(short))
        trade = (c.bounds[0] + c.bounds[1] - 1.0) / 2.0  # on + off = 1 per step before the finish
        free_same = (abs(c.margin["free"] - c.margin["nonnegative"]) < 1e-3
                     and np.allclose(c.learned["free"], c.learned["nonnegative"], atol=1e-3))
        parts.append(
            f"n = {c.n_demonstrations}: bounds (on-road, off-road, finish) {_fmt(c.bounds)}, the expert's own counts "
            f"{_fmt(c.expert)}, the returned policy's {_fmt(c.learned['nonnegative'])} (margin "
            f"{c.margin['nonnegative']:+.3f}); the worst shortfall is the "
            f"{('on-road', 'off-road', 'finish')[worst]} feature's ({short[worst]:.3f}), the finish's is "
            f"{short[2]:.3f}; no policy comes within {trade:.3f} of both the on-road and the off-road bound; "
            "signs='free' " + ("reaches the same margin and counts" if free_same else
                                                            f"reaches margin {c.margin['free']:+.3f}, counts "
                                                            f"{_fmt(c.learned['free'])}"))
    first = counts[0]
    finish_ignored = all(c.shortfalls()[2] < c.shortfalls().max() for c in counts)
    why = ("the finish's shortfall is never the worst feature, so the max-min optimum (Eq. 20) is set by the "
           "on-road/off-road trade-off alone and is indifferent to finishing: the returned policy's finish count is "
           f"{first.learned['nonnegative'][2]:.3f} per step" if finish_ignored else
           "the finish is the worst feature in some case, so this mechanism does not explain every case")
    return (f"* Why bootstrapped LPAL does not finish (measured on {where}, `experiments.mujoco.lpal_failure`): "
            "its bounds v^E (Eq. 19) are the best count of each feature alone among the expert-consistent "
            "policies, and on-road and off-road steps sum to at most one per step, so the two bounds cannot both "
            "be approached. " + "; ".join(parts) + f". So {why}. The simplex's sign assumption (the zero-weight off-road "
            "feature is sought like a reward) is not the cause when signs='free' returns the same counts: the "
            "per-feature bounds are.")
