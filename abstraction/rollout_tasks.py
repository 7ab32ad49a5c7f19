"""The model estimate's rollouts as independent tasks for a ``sim.executor.Executor``.

The rollouts of :func:`abstraction.estimate_model` (``n`` per (state, action) pair) are cut
into chunks of :data:`CHUNK` rollouts in pair order. Chunk ``i`` of stream ``k`` draws its
start states and slip events from ``numpy.random.SeedSequence(seed, spawn_key=(k, i))``, so
the draws depend on the seed and the chunk alone, never on the backend, the number of
workers or the order the chunks finish in: in this process, in a local pool or on a Ray
cluster the estimate is the same to the bit.

The model's rollouts and the held-out ones are two such sets, run as one list of tasks
(:func:`run_streams`).

A task carries a :class:`ModelSpec` (the track and the settings that rebuild the physics and
the discretiser), the chunk's pair rows and its seed, never a MuJoCo object; each worker
process builds the physics once per spec and keeps it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from learning.domains.racetrack import ACTION_AXIS, ACTION_DELTA, N_ACTIONS
from sim.actions import velocity_levels
from sim.executor import Executor

from .discretizer import Discretizer

CHUNK = 32_768  # rollouts per task: a few seconds of physics, small enough to balance two workers
SUCCESS_GROUPS = (("low", 0.9), ("high", 0.5))  # the paper's acceleration success (section 7.4)

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class ModelSpec:
    """What a worker needs to rebuild the env's physics and the discretiser (picklable)."""

    track: Any  # models.Track
    cell_size: float
    decision_period: float
    substeps: int
    slip: Any  # sim.physics.SlipModel
    wall_margin: float
    velocity_spread: float
    resolution: int
    settings: str  # JSON of the physics settings: the worker checks its rebuild against it

    @classmethod
    def of(cls, env, disc: Discretizer) -> "ModelSpec":
        base = getattr(env, "unwrapped", env)
        world, physics = base.world, base.physics
        return cls(world.track, float(world.cell_size), float(world.decision_period), int(world.substeps),
                   physics.slip, disc.wall_margin, disc.velocity_spread, disc.resolution,
                   json.dumps(physics.settings(), sort_keys=True, default=str))

    def build(self):
        """``(physics, discretizer)``, rebuilt from the settings; ValueError if the rebuild
        differs from the env the spec was taken from (a world built with options the spec
        does not carry, such as another car model)."""
        from sim.physics import CarPhysics
        from sim.world import build_track

        world = build_track(self.track, cell_size=self.cell_size, decision_period=self.decision_period,
                            substeps=self.substeps)
        physics = CarPhysics(world, self.slip)
        if json.dumps(physics.settings(), sort_keys=True, default=str) != self.settings:
            raise ValueError("the env's physics cannot be rebuilt from its settings in a worker "
                             "(a custom car model or servo?); estimate it with the local backend and jobs=1")
        disc = Discretizer(world.track, wall_margin=self.wall_margin, velocity_spread=self.velocity_spread,
                           resolution=self.resolution)
        return physics, disc


@dataclass(frozen=True)
class RolloutTask:
    """One chunk, its seed and its step_batch threads. The chunk's rollouts are the pair indices
    ``s * A + a`` of ``rows``, each repeated ``repeat`` times, from position ``offset`` on,
    ``count`` of them (default: to the end): a chunk of the pair order ``np.repeat(rows, n)``
    travels as its few distinct pairs instead of one index per rollout."""

    spec: ModelSpec
    rows: np.ndarray
    entropy: int
    spawn_key: tuple[int, int]
    threads: int | None
    repeat: int = 1
    offset: int = 0
    count: int | None = None

    def pair_rows(self) -> np.ndarray:
        """The pair index of each rollout of the chunk (int64)."""
        rows = np.repeat(np.asarray(self.rows, dtype=np.int64), self.repeat)[self.offset:]
        return rows if self.count is None else rows[:self.count]


@dataclass
class ChunkResult:
    """Per rollout the outcome code (in the smallest unsigned dtype that holds 2S, to keep the
    result small on its way back to the driver); per success group the (rollouts, successes,
    unchanged) tallies."""

    codes: np.ndarray
    tallies: np.ndarray  # (len(SUCCESS_GROUPS), 3) int64


# spec key -> (pid, physics, discretiser). The pid matters: a forked pool worker inherits the
# driver's entries, whose physics holds a stepper with threads that do not exist in the child.
_BUILT: dict[str, tuple[int, Any, Discretizer]] = {}


def _spec_key(spec: ModelSpec) -> str:
    return json.dumps([spec.settings, spec.wall_margin, spec.velocity_spread, spec.resolution])


def register(spec: ModelSpec, physics, disc: Discretizer) -> None:
    """Let tasks run in this process use the driver's own physics instead of a rebuild."""
    _BUILT[_spec_key(spec)] = (os.getpid(), physics, disc)


def _built(spec: ModelSpec):
    key = _spec_key(spec)
    if key not in _BUILT or _BUILT[key][0] != os.getpid():
        _BUILT[key] = (os.getpid(), *spec.build())
    return _BUILT[key][1:]


def prepare(spec: ModelSpec) -> int:
    """Build this process's physics and discretiser for ``spec`` now, as its first chunk would
    (kept for the later chunks); returns the process id. Lets a benchmark start every worker
    in the same state before it times them."""
    _built(spec)
    return os.getpid()


def run_chunk(task: RolloutTask) -> ChunkResult:
    """The rollouts of one chunk (a top-level function, so any backend can pickle it)."""
    from sim import step_batch

    physics, disc = _built(task.spec)
    rng = np.random.default_rng(np.random.SeedSequence(task.entropy, spawn_key=task.spawn_key))
    rows = task.pair_rows()
    starts = disc.sample(rows // N_ACTIONS, rng)
    actions = rows % N_ACTIONS
    out = step_batch(physics, starts, actions, seed=rng, nthread=task.threads)
    fin, wall = out.finished, out.wall_contact
    # A finishing rollout may end anywhere past the line; its next state is the restart.
    ns = np.zeros(rows.size, dtype=np.int64)
    ns[~fin] = disc.states_of(out.next_states[~fin])
    codes = outcome_codes(ns, wall, fin, disc.n_states).astype(np.min_scalar_type(2 * disc.n_states))
    return ChunkResult(codes, success_tallies(starts, actions, out.next_states, wall, fin))


def outcome_codes(next_states: np.ndarray, wall: np.ndarray, finished: np.ndarray, n_states: int) -> np.ndarray:
    """One column of the (2S+1) outcome coding per rollout (event * S + next state, finish = 2S)."""
    return np.where(finished, 2 * n_states, np.where(wall, n_states + next_states, next_states)).astype(np.int64)


def success_tallies(starts: np.ndarray, actions: np.ndarray, nxt: np.ndarray, wall: np.ndarray,
                    fin: np.ndarray) -> np.ndarray:
    """Per success group: effective accelerations without a wall contact or a finish, how many
    reached their target level and how many kept their level, by the |level| of the changed
    axis (the paper's "low" = |level| <= 1, "high" = 2)."""
    axis, delta = ACTION_AXIS[actions], ACTION_DELTA[actions]
    changes = axis >= 0
    ax = np.where(changes, axis, 0)
    idx = np.arange(actions.size)
    level = velocity_levels(starts[:, 2:4])[idx, ax]
    target = np.clip(level + delta, -2, 2)
    after = velocity_levels(nxt[:, 2:4])[idx, ax]
    ok = changes & (target != level) & ~wall & ~fin
    out = np.zeros((len(SUCCESS_GROUPS), 3), dtype=np.int64)
    for g, sel in enumerate((np.abs(level) <= 1, np.abs(level) == 2)):
        m = ok & sel
        out[g] = (m.sum(), (after[m] == target[m]).sum(), (after[m] == level[m]).sum())
    return out


def success_rates(tallies: np.ndarray) -> dict[str, dict[str, float]]:
    """Measured P(the changed axis reaches its target level) and P(level unchanged) per group,
    beside the paper's figure."""
    out = {}
    for (name, paper), (k, hit, same) in zip(SUCCESS_GROUPS, np.asarray(tallies)):
        out[name] = {"paper": paper, "rollouts": int(k),
                     "success": float(hit / k) if k else float("nan"),
                     "unchanged": float(same / k) if k else float("nan")}
    return out


def _chunk_task(spec: ModelSpec, rows: np.ndarray, n: int, lo: int, count: int, entropy: int,
                spawn_key: tuple[int, int], threads: int | None) -> RolloutTask:
    """The task of rollouts ``lo .. lo + count`` of ``np.repeat(rows, n)``, carrying only the pairs it touches."""
    first, last = lo // n, -(-(lo + count) // n)
    pairs = rows[first:last]
    pairs = pairs.astype(np.min_scalar_type(int(pairs.max(initial=0))))  # a copy, and small to ship
    return RolloutTask(spec, pairs, entropy, spawn_key, threads, repeat=n, offset=lo - first * n, count=count)


Stream = tuple[np.ndarray, int, int]  # (pair rows, rollouts per pair, seed stream)


def run_streams(env, disc: Discretizer, streams: Sequence[Stream], seed: int, executor: Executor | None = None,
                threads: int | None = None, progress: Progress | None = None) -> list[tuple]:
    """The rollouts of several ``(rows, n, stream)`` sets (``n`` rollouts of each pair of
    ``rows``, drawn from stream ``stream`` of ``seed``) as one list of chunk tasks on
    ``executor`` (default: in this process with ``threads`` step_batch threads; tasks elsewhere
    use one thread each), so that no worker waits for the last chunk of one set before the next
    set starts. The full chunks go out first and the partial ones last, which keeps the tail
    short; the results do not depend on that order.

    Returns per set ``(pair row per rollout, outcome code per rollout, success tallies)``.
    ``progress(finished rollouts, total)`` is called in the driver as chunks complete.
    """
    executor = executor or Executor()
    spec = ModelSpec.of(env, disc)
    register(spec, getattr(env, "unwrapped", env).physics, disc)
    tasks, owner, repeated = [], [], []
    for k, (rows, n, stream) in enumerate(streams):
        rows = np.asarray(rows, dtype=np.int64)
        repeated.append(np.repeat(rows, n))
        size = repeated[-1].size
        for i, lo in enumerate(range(0, size, CHUNK)):
            tasks.append(_chunk_task(spec, rows, n, lo, min(CHUNK, size - lo), int(seed), (int(stream), i),
                                     1 if executor.parallel else threads))
            owner.append(k)
    order = sorted(range(len(tasks)), key=lambda j: -tasks[j].count)  # stable: full chunks in set order first
    total = sum(rr.size for rr in repeated)
    finished = [0]

    def on_result(i: int, result: ChunkResult) -> None:
        finished[0] += result.codes.size
        if progress is not None:
            progress(finished[0], total)

    results: list[Any] = [None] * len(tasks)
    for j, result in zip(order, executor.map(run_chunk, [tasks[j] for j in order], on_result)):
        results[j] = result
    out = []
    for k, rr in enumerate(repeated):
        mine = [r for r, o in zip(results, owner) if o == k]
        codes = np.concatenate([r.codes for r in mine]).astype(np.int64) if mine else np.empty(0, dtype=np.int64)
        tallies = sum((r.tallies for r in mine), np.zeros((len(SUCCESS_GROUPS), 3), dtype=np.int64))
        out.append((rr, codes, tallies))
    return out


def run_rollouts(env, disc: Discretizer, rows: np.ndarray, n: int, seed: int, stream: int,
                 executor: Executor | None = None, threads: int | None = None,
                 progress: Progress | None = None, done: int = 0, total: int | None = None):
    """``n`` rollouts of each pair in ``rows`` from stream ``stream`` of ``seed``: one set of
    :func:`run_streams`. Returns ``(pair row per rollout, outcome code per rollout, success
    tallies)``; ``progress(done + finished rollouts, total)`` is called in the driver as chunks
    complete (``total`` defaults to the rollouts of ``rows``).
    """
    tick = None if progress is None else (lambda d, t: progress(done + d, t if total is None else total))
    return run_streams(env, disc, [(rows, n, stream)], seed, executor, threads, tick)[0]
