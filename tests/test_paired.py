"""Per-seed paired differences and their t-interval (experiments.paired), and the C8 lines built on them."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.paired import paired
from experiments.racetrack import report


def test_t_interval_matches_the_textbook_value():
    # differences 1, 2, 3: mean 2, sd 1, t(0.975, 2 df) = 4.302653
    p = paired({0: 2.0, 1: 4.0, 2: 6.0}, {0: 1.0, 1: 2.0, 2: 3.0})
    assert p.mean == pytest.approx(2.0)
    assert p.high - p.mean == pytest.approx(4.302653 / np.sqrt(3), rel=1e-6)
    assert p.low == pytest.approx(2.0 - 4.302653 / np.sqrt(3), rel=1e-6)
    assert not p.holds  # the interval reaches below 0


def test_only_common_seeds_are_paired_and_order_is_by_seed():
    p = paired({3: 1.0, 1: 0.5, 7: 2.0}, {1: 0.25, 3: 0.5})
    assert p.seeds == (1, 3)
    assert p.differences.tolist() == [0.25, 0.5]
    assert not p.holds  # two seeds: t(0.975, 1 df) = 12.7 makes the interval wide
    with pytest.raises(ValueError, match="no seed"):
        paired({0: 1.0}, {1: 1.0})


def _rows(lpal_gap: float) -> list[dict]:
    rows = [dict(track="tiny", method="expert", seed="", n_trajectories="", reward_per_step=10.0)]
    for seed in range(5):
        for method, value in ((report.BOOT_MMP, 9.5 + 0.1 * seed), (report.MC_LPAL, 9.5 + 0.1 * seed - lpal_gap),
                              (report.BOOT_LPAL, 4.0 + 0.2 * seed)):
            rows.append(dict(track="tiny", method=method, seed=seed, n_trajectories=1, reward_per_step=value))
    return rows


def test_c8_lines_judge_each_lpal_variant_by_its_paired_interval(monkeypatch):
    monkeypatch.setattr(report, "summarise", lambda rows: {})
    text = report.claims_fig7(_rows(lpal_gap=0.0), ("tiny",))
    mc = next(line for line in text.splitlines() if line.startswith("- tiny, n = 1") and "Monte Carlo LPAL" in line)
    boot = next(line for line in text.splitlines() if line.startswith("- tiny, n = 1") and "bootstrapped LPAL" in line)
    assert "+0.000 [+0.000, +0.000]" in mc and "does not hold" in mc  # the same values on every seed
    assert "holds, clearly" in boot
    assert "per seed: +0.550, +0.540, +0.530, +0.520, +0.510" in boot
