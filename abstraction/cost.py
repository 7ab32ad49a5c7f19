"""What estimating a track's model will cost, from the map alone (before the world is built).

The figures are measured peak resident sizes of :func:`abstraction.estimate_model` and the
race's planning and learning on racetrack-1 (5,900 states, 20 samples: about 180 bytes per
rollout and a few hundred bytes per (state, action) pair), rounded up, and the rollout rate
of one core (see docs/benchmarks.md).
"""

from __future__ import annotations

from typing import Any

from learning.domains.racetrack import N_ACTIONS, N_VELOCITIES
from learning.resources import BASELINE_BYTES, Cost

BYTES_PER_ROLLOUT = 256  # start, final state, codes and flags of every rollout are held at once
BYTES_PER_PAIR = 2_048  # outcome counts, the estimate, the analytic prior, the MDP and a learner's copies
ROLLOUTS_PER_SECOND = 20_000  # one core, mujoco.rollout
WORLD_BYTES_PER_CELL = 4_096  # MuJoCo bodies of the road tiles and walls


def estimation_cost(track: Any, samples: int, holdout_pairs: int = 1000, holdout_samples: int = 50,
                    jobs: int | None = None) -> Cost:
    """The cost of ``estimate_model`` (and the race around it) on ``track`` (a ``models.Track``: its
    ``name``, ``road_cells`` and ``finish_cells``) with ``samples`` rollouts per pair."""
    cells = len(track.road_cells)
    states = cells * N_VELOCITIES
    decided = (cells - len(track.finish_cells)) * N_VELOCITIES * N_ACTIONS
    rollouts = decided * samples + min(holdout_pairs, decided) * holdout_samples
    memory = BASELINE_BYTES + cells * WORLD_BYTES_PER_CELL + states * N_ACTIONS * BYTES_PER_PAIR \
        + rollouts * BYTES_PER_ROLLOUT
    seconds = rollouts / (ROLLOUTS_PER_SECOND * max(1, jobs or 1))
    return Cost(f"estimating the model of {track.name!r}",
                f"{cells:,} road cells, {states:,} states, {rollouts:,} rollouts at {samples:,} per pair",
                memory, seconds)
