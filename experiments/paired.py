"""Paired comparisons of two learners over seeds: per-seed differences and a t-interval.

Two learners run on the same seed see the same reward draw and the same demonstrations, so
their difference on that seed removes what the seed itself contributes; the claims that
compare two learners are judged on those differences, not on two separate means.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
from scipy import stats

LEVEL = 0.95


@dataclass(frozen=True)
class Paired:
    """Per-seed differences a - b and their mean with a Student-t interval over the seeds."""

    seeds: tuple
    differences: np.ndarray
    mean: float
    low: float
    high: float

    @property
    def holds(self) -> bool:
        """a beats b: the whole interval lies above 0 (with one seed: its difference is > 0)."""
        return self.low > 0.0

    def interval(self, digits: int = 3) -> str:
        return f"{self.mean:+.{digits}f} [{self.low:+.{digits}f}, {self.high:+.{digits}f}]"

    def per_seed(self, digits: int = 3) -> str:
        return ", ".join(f"{d:+.{digits}f}" for d in self.differences)


def paired(a: Mapping, b: Mapping, level: float = LEVEL) -> Paired:
    """Differences a[seed] - b[seed] over the seeds both have, with the mean's two-sided
    ``level`` t-interval (seeds - 1 degrees of freedom; a single seed gives a zero-width one)."""
    seeds = tuple(sorted(set(a) & set(b)))
    if not seeds:
        raise ValueError("no seed is common to both learners")
    d = np.array([float(a[s]) - float(b[s]) for s in seeds])
    mean = float(d.mean())
    if len(d) < 2:
        return Paired(seeds, d, mean, mean, mean)
    half = float(stats.t.ppf(0.5 + level / 2, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d)))
    return Paired(seeds, d, mean, mean - half, mean + half)


INTERVAL_NOTE = (f"Each line gives the per-seed differences (same seed, same demonstrations, same n; seeds in "
                 f"increasing order), their mean and a {LEVEL:.0%} Student-t interval over the seeds (seeds - 1 "
                 "degrees of freedom). A comparison holds when the whole interval lies above 0.")
