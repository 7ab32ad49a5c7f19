"""Estimate the discrete racetrack MDP from the MuJoCo car (the paper's "known model", section 5.1).

For every discrete state ``s`` (road cell x velocity levels, the indexing of
:mod:`learning.domains.racetrack`) and action ``a``, ``samples`` continuous start states are
drawn inside ``s`` (:meth:`Discretizer.sample`) and rolled out for one decision period
with ``sim.step_batch`` (the env's physics, slip events drawn from the seeded RNG). Each
rollout has one *outcome*:

* ``finish``  the car centre entered a finish cell during the period (whatever else);
* ``off-road`` it touched a wall (sim's wall-contact event: the reward-0 step), and
  ended in the discrete state of its final continuous state;
* ``on-road``  neither, and ended in the discrete state of its final state.

Outcome frequencies are the estimated model: ``on_road[sa, s']``, ``off_road[sa, s']``
and ``finish[sa]`` of :class:`learning.domains.racetrack.RacetrackDynamics`, so
:func:`build_racetrack_mdp` gives it exactly the features of the analytic model
(``[P(on-road), P(off-road), P(finish)]``, true weights (5, 0, 200)) and the same restart
after a finish. Unlike the analytic model, an off-road step does not reset the velocity
to zero or keep the cell: the physics decides where a wall contact leaves the car.

Prior (what the rollouts never reach)
    * States on a finish cell are never rolled out: an episode ends when the car enters
      the finish, so the car never decides there. They keep the analytic convention
      (any action there finishes), which also makes them harmless if a policy is asked.
    * Every other pair is rolled out ``samples`` times, so no pair is unvisited; but an
      outcome never seen in ``samples`` rollouts gets probability 0. ``prior_weight`` > 0
      adds that many pseudo-rollouts distributed as the analytic model (section 7.4's
      0.9/0.5): ``P = (counts + w P_analytic) / (samples + w)``. The default is 0 (the
      estimate is the physics alone); the report's held-out distance says what it costs.

The report (:class:`ModelReport`) holds the per-pair outcome counts, the held-out total
variation distance of the estimated rows against fresh rollouts (with the distance an exact
model would show against as many fresh rollouts, the sampling floor), the distance to the
analytic model, and the measured success probability of an acceleration at low and high
speed beside the paper's 0.9 and 0.5. Results are cached (:mod:`abstraction.cache`).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import scipy.sparse as sp

from learning import MDP
from learning.resources import require_fits
from learning.domains.racetrack import (
    FINISH, N_ACTIONS, N_VELOCITIES, OFF_ROAD, TRUE_WEIGHTS, RacetrackDomain,
    RacetrackDynamics, build_racetrack_mdp, racetrack_outcomes, start_distribution,
)
from sim.executor import Executor

from . import cache as model_cache
from .cost import estimation_cost
from .discretizer import VELOCITY_SPREAD, Discretizer
from .rollout_tasks import CHUNK, outcome_codes, run_rollouts, run_streams, success_rates

__all__ = ["CHUNK", "ModelReport", "analytic_outcome_matrix", "dynamics_from_matrix", "estimate_model",
           "outcome_codes", "outcome_matrix", "row_tv"]
Progress = Callable[[int, int], None]


@dataclass
class ModelReport:
    """What the estimation measured (see the module docstring).

    ``counts`` (S*A, 2S+1): outcome counts per pair, columns ``[on-road next state (S) |
    off-road next state (S) | finish]``; ``pair_samples`` (S*A,) rollouts per pair (0 on
    finish cells); ``holdout_rows`` (H,) held-out pairs with ``holdout_tv`` (H,) their
    total variation distance to ``holdout_samples`` fresh rollouts each and
    ``holdout_floor`` (H,) the distance an exact model would show, ``holdout_floor_estimate``
    (H,) the distance a perfect estimate from ``samples`` rollouts would show (both by
    resampling the estimated row; the held-out distance should be near the latter when the
    estimate is as good as its sample size allows); ``analytic_tv`` (S*A,)
    the distance to the analytic model per pair (NaN on finish cells); ``success`` the
    measured acceleration success rates.
    """

    track: str
    samples: int
    seed: int
    prior_weight: float
    settings: dict[str, Any]
    counts: sp.csr_matrix
    pair_samples: np.ndarray
    holdout_rows: np.ndarray
    holdout_tv: np.ndarray
    holdout_floor: np.ndarray
    holdout_floor_estimate: np.ndarray
    holdout_samples: int
    analytic_tv: np.ndarray
    success: dict[str, dict[str, float]]
    seconds: float
    cpu_seconds: float
    n_rollouts: int
    cached: bool = False
    cache_path: Path | None = None
    domain: RacetrackDomain | None = field(default=None, repr=False)

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures (for results.json and the benchmark)."""
        est = self.pair_samples > 0
        a_tv = self.analytic_tv[est]
        return {
            "track": self.track, "samples_per_pair": self.samples, "seed": self.seed, "prior_weight": self.prior_weight,
            "pairs_estimated": int(est.sum()), "rollouts": self.n_rollouts,
            "seconds": round(self.seconds, 3), "cpu_seconds": round(self.cpu_seconds, 3), "cached": self.cached,
            "holdout_pairs": int(self.holdout_rows.size), "holdout_samples": self.holdout_samples,
            "holdout_tv_mean": _mean(self.holdout_tv), "holdout_tv_floor_mean": _mean(self.holdout_floor),
            "holdout_tv_floor_estimate_mean": _mean(self.holdout_floor_estimate),
            "analytic_tv_mean": _mean(a_tv), "analytic_tv_median": float(np.median(a_tv)) if a_tv.size else float("nan"),
            "success": self.success,
        }


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if np.size(x) else float("nan")


# ---- outcome coding ------------------------------------------------------------------------------

def outcome_matrix(codes: np.ndarray, rows: np.ndarray, n_rows: int, n_states: int) -> sp.csr_matrix:
    """Counts (n_rows, 2S+1) of outcome ``codes`` (event * S + next state, finish = 2S)."""
    m = sp.csr_matrix((np.ones(codes.size), (rows, codes)), shape=(n_rows, 2 * n_states + 1))
    m.sum_duplicates()
    return m


def analytic_outcome_matrix(disc: Discretizer) -> sp.csr_matrix:
    """Section 7.4's model (0.9/0.5, off-road = stay and stop) in the same (S*A, 2S+1) coding."""
    S = disc.n_states
    out = racetrack_outcomes(disc.states)
    SA = out.prob.shape[0]
    code = np.where(out.event == FINISH, 2 * S, np.where(out.event == OFF_ROAD, S + out.next_state, out.next_state))
    rows = np.repeat(np.arange(SA), 2)
    keep = out.prob.ravel() > 0
    m = sp.csr_matrix((out.prob.ravel()[keep], (rows[keep], code.ravel()[keep])), shape=(SA, 2 * S + 1))
    m.sum_duplicates()
    return m


def dynamics_from_matrix(P: sp.csr_matrix, n_states: int) -> RacetrackDynamics:
    """Split the (S*A, 2S+1) outcome probabilities into the racetrack's event matrices."""
    S = n_states
    P = sp.csr_matrix(P)
    return RacetrackDynamics(P[:, :S].tocsr(), P[:, S:2 * S].tocsr(), np.asarray(P[:, 2 * S].todense()).ravel())


def row_tv(P: sp.csr_matrix, Q: sp.csr_matrix) -> np.ndarray:
    """Total variation distance between matching rows of two row-stochastic matrices."""
    return 0.5 * np.asarray(abs(sp.csr_matrix(P) - sp.csr_matrix(Q)).sum(axis=1)).ravel()


# ---- held-out distance ----------------------------------------------------------------------

def _sampling_floor(P: sp.csr_matrix, rows: np.ndarray, n: int, rng: np.random.Generator,
                    n_estimate: int | None = None) -> np.ndarray:
    """Sampling floors of the held-out distance, by resampling each row p of P: TV(p, n draws)
    (an exact model against ``n`` fresh rollouts) or, with ``n_estimate``,
    TV(n_estimate draws, n draws) (a perfect ``n_estimate``-rollout estimate against them)."""
    out = np.empty(rows.size)
    for i, r in enumerate(rows):
        lo, hi = P.indptr[r], P.indptr[r + 1]
        p = P.data[lo:hi] / P.data[lo:hi].sum()
        fresh = rng.multinomial(n, p) / n
        ref = p if n_estimate is None else rng.multinomial(n_estimate, p) / n_estimate
        out[i] = 0.5 * np.abs(fresh - ref).sum()
    return out


# ---- the estimate --------------------------------------------------------------------------------

def _physics_settings(env) -> dict[str, Any]:
    return getattr(env, "unwrapped", env).physics.settings()


def estimate_model(
    env,
    *,
    samples: int = 20,
    seed: int = 0,
    jobs: int | None = None,
    gamma: float = 0.99,
    start: str | None = None,
    velocity_spread: float = VELOCITY_SPREAD,
    resolution: int = 1,
    prior_weight: float = 0.0,
    holdout_pairs: int = 1000,
    holdout_samples: int = 50,
    cache_dir: str | Path | None = "default",
    progress: Progress | None = None,
    check_size: bool = True,
    executor: Executor | None = None,
) -> tuple[MDP, ModelReport]:
    """Estimate the discrete MDP of ``env`` (a ``sim.RacetrackEnv``, wrapped or not).

    ``samples`` rollouts per (state, action) pair, drawn from ``seed``; ``jobs`` threads
    for ``sim.step_batch`` (default: one per core); the MDP has discount ``gamma`` and
    restarts from ``start`` (default: the env's own start, ``"fixed"`` or ``"random"``).
    ``holdout_pairs`` random pairs get ``holdout_samples`` fresh rollouts each for the
    held-out distance (0 to skip). ``cache_dir``: ``"default"`` (``$APPRENTICE_CACHE_DIR``
    or ``runs/cache``), a directory, or None (no cache). ``progress(done, total)`` is
    called as rollouts complete. ``executor`` (a ``sim.executor.Executor``) runs the rollouts
    as chunk tasks carrying their own seeds (:mod:`abstraction.rollout_tasks`), so the estimate
    is the same on every backend; the default runs them here with ``jobs`` threads.
    ``resolution`` splits every map cell into ``resolution`` x ``resolution`` discrete cells
    (:class:`Discretizer`; the analytic model, the prior and ``analytic_tv`` exist at 1 only).
    Returns ``(mdp, report)``; ``report.domain`` is the ``RacetrackDomain`` of the estimated
    model (for ``learning.domains.racetrack_metrics``).
    A corrupt cache file is moved aside and recomputed; a second process asking for a
    model being estimated waits for it. With ``check_size`` (the default) an estimate that
    would not fit in free memory raises ``learning.resources.ResourceLimitError`` first.
    """
    _check_options(samples, prior_weight, holdout_pairs, holdout_samples, jobs)
    if prior_weight > 0 and resolution != 1:
        raise ValueError("prior_weight > 0 needs resolution 1: the analytic model exists on the paper's grid only")
    base = getattr(env, "unwrapped", env)
    if getattr(base, "action_mode", "discrete") != "discrete":
        raise ValueError("estimate_model needs a discrete-action RacetrackEnv")
    start = start or getattr(base, "start", "fixed")
    disc = Discretizer.for_env(base, velocity_spread=velocity_spread, resolution=resolution)
    S, A = disc.n_states, N_ACTIONS
    key = {"physics": _physics_settings(base), "sampler": disc.settings(), "samples": int(samples), "seed": int(seed),
           "prior_weight": float(prior_weight), "holdout_pairs": int(holdout_pairs),
           "holdout_samples": int(holdout_samples)}
    if cache_dir is None:
        return _estimate(base, disc, key, None, samples, seed, jobs, gamma, start, prior_weight, holdout_pairs,
                         holdout_samples, progress, check_size, executor)
    directory = Path(model_cache.default_cache_dir() if cache_dir == "default" else cache_dir)
    path = model_cache.cache_path(directory, base.track.name, key)
    cached = _load_cached(path, key, S, A)  # a read-only cache that holds the model is enough
    if cached is not None:
        return _finish(disc, *cached, gamma, start)
    model_cache.check_cache_dir(directory)  # before the work, not at the save
    with model_cache.claim(path) as waited:
        cached = _load_cached(path, key, S, A) if waited else None  # the other process's estimate
        if cached is not None:
            return _finish(disc, *cached, gamma, start)
        return _estimate(base, disc, key, path, samples, seed, jobs, gamma, start, prior_weight, holdout_pairs,
                         holdout_samples, progress, check_size, executor)


def _estimate(base, disc: Discretizer, key: dict, path: Path | None, samples: int, seed: int, jobs: int | None,
              gamma: float, start: str, prior_weight: float, holdout_pairs: int, holdout_samples: int,
              progress: Progress | None, check_size: bool, executor: Executor | None) -> tuple[MDP, ModelReport]:
    if check_size:
        require_fits(estimation_cost(disc.track, samples, holdout_pairs, holdout_samples, jobs), "check_size=False")
    t0, c0 = time.perf_counter(), time.process_time()
    rows = estimated_rows(disc)
    H = min(holdout_pairs, rows.size)
    total = rows.size * samples + H * holdout_samples
    # The model's and the held-out rollouts go out as one list of tasks (the held-out pairs
    # do not depend on the model), so the workers do not idle between the two.
    streams = [(rows, samples, MODEL_STREAM)]
    if H:
        streams.append((draw_holdout_rows(rows, H, seed)[0], holdout_samples, HOLDOUT_STREAM))
    rolled = run_streams(base, disc, streams, seed, executor, jobs, progress)
    counts, pair_samples, success = sample_counts(base, disc, rows, samples, seed, jobs, None, executor,
                                                  rollouts=rolled[0])
    P, analytic_tv = mix_prior(disc, counts, pair_samples, prior_weight)
    hold_rows, holdout_tv, holdout_floor, holdout_floor_estimate = holdout_distance(
        base, disc, P, rows, H, holdout_samples, samples, seed, jobs, None, executor,
        rollouts=rolled[1] if H else None)
    report = ModelReport(
        track=base.track.name, samples=samples, seed=seed, prior_weight=float(prior_weight), settings=key,
        counts=counts, pair_samples=pair_samples, holdout_rows=hold_rows, holdout_tv=holdout_tv,
        holdout_floor=holdout_floor, holdout_floor_estimate=holdout_floor_estimate, holdout_samples=holdout_samples,
        analytic_tv=analytic_tv, success=success,
        seconds=time.perf_counter() - t0, cpu_seconds=time.process_time() - c0, n_rollouts=int(total),
        cache_path=path,
    )
    if path is not None:
        _save(path, report, P)
    return _finish(disc, report, P, gamma, start)


def _check_options(samples: int, prior_weight: float, holdout_pairs: int, holdout_samples: int,
                   jobs: int | None) -> None:
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    if prior_weight < 0:
        raise ValueError(f"prior_weight must be >= 0, got {prior_weight}")
    if holdout_pairs < 0 or holdout_samples < 1:
        raise ValueError("need holdout_pairs >= 0 and holdout_samples >= 1")
    if jobs is not None and jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")


def estimated_rows(disc: Discretizer) -> np.ndarray:
    """The (state, action) rows that are rolled out: every pair whose state is not on a finish cell."""
    S, A = disc.n_states, N_ACTIONS
    finish_cell = disc.states.is_finish_cell[np.arange(S * A) // (A * N_VELOCITIES)]  # row = s A + a
    return np.flatnonzero(~finish_cell)


# Streams of SeedSequence(seed, spawn_key=(stream, ...)): 0 the model's rollouts, 1 the
# held-out ones, 2 the held-out pairs and the resampled floors.
MODEL_STREAM, HOLDOUT_STREAM, HOLDOUT_PAIRS_STREAM = 0, 1, 2


def sample_counts(env, disc: Discretizer, rows: np.ndarray, samples: int, seed: int, jobs: int | None,
                  progress: Progress | None, executor: Executor | None = None, rollouts: tuple | None = None,
                  ) -> tuple[sp.csr_matrix, np.ndarray, dict]:
    """``samples`` rollouts per pair of ``rows`` from uniform in-cell starts: the outcome counts
    (S*A, 2S+1), the rollouts per pair (S*A,) and the measured acceleration success rates.
    ``rollouts``: those rollouts already run (a set of ``rollout_tasks.run_streams``)."""
    S, A = disc.n_states, N_ACTIONS
    if rollouts is None:
        rollouts = run_rollouts(env, disc, rows, samples, seed, MODEL_STREAM, executor, jobs, progress)
    rr, codes, tallies = rollouts
    counts = outcome_matrix(codes, rr, S * A, S)
    pair_samples = np.zeros(S * A, dtype=np.int64)
    pair_samples[rows] = samples
    return counts, pair_samples, success_rates(tallies)


def mix_prior(disc: Discretizer, counts: sp.csr_matrix, pair_samples: np.ndarray,
              prior_weight: float) -> tuple[sp.csr_matrix, np.ndarray]:
    """The estimated rows ``P = (counts + w P_analytic) / (samples + w)`` (the analytic row where a
    pair has no sample), and each row's TV distance to the analytic model (NaN where unsampled).
    Finer than the paper's grid there is no analytic model: an unsampled pair (on a finish
    cell) finishes, as the analytic convention has it, and the distances are NaN."""
    scale = 1.0 / np.maximum(pair_samples + prior_weight, 1e-300)  # rows with no sample are replaced below
    if disc.resolution == 1:
        analytic = analytic_outcome_matrix(disc)
    else:
        SA, S = counts.shape[0], disc.n_states
        analytic = sp.csr_matrix((np.ones(SA), (np.arange(SA), np.full(SA, 2 * S))), shape=counts.shape)
    mixed = sp.diags(np.where(pair_samples > 0, scale, 0.0)) @ (counts + prior_weight * analytic)
    P = (mixed + sp.diags((pair_samples == 0).astype(float)) @ analytic).tocsr()
    P.eliminate_zeros()
    if disc.resolution != 1:
        return P, np.full(P.shape[0], np.nan)
    return P, np.where(pair_samples > 0, row_tv(P, analytic), np.nan)


def draw_holdout_rows(rows: np.ndarray, n_pairs: int, seed: int) -> tuple[np.ndarray, np.random.Generator]:
    """The ``n_pairs`` held-out pairs of ``rows`` (sorted), and the generator that drew them (it
    draws the sampling floors next)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(HOLDOUT_PAIRS_STREAM,)))
    return np.sort(rng.choice(rows, size=n_pairs, replace=False)), rng


def holdout_distance(env, disc: Discretizer, P: sp.csr_matrix, rows: np.ndarray, n_pairs: int, n: int, samples: int,
                     seed: int, jobs: int | None, progress: Progress | None, executor: Executor | None = None,
                     rollouts: tuple | None = None):
    """``n_pairs`` random pairs of ``rows`` rolled out ``n`` times afresh: the pairs, their held-out
    TV distance to ``P``, and the two sampling floors (an exact model; a perfect ``samples``-rollout
    estimate). ``rollouts``: those rollouts already run (a set of ``rollout_tasks.run_streams``)."""
    if not n_pairs:
        empty = np.empty(0)
        return np.empty(0, dtype=np.int64), empty, empty, empty
    hold_rows, rng = draw_holdout_rows(rows, n_pairs, seed)
    if rollouts is None:
        rollouts = run_rollouts(env, disc, hold_rows, n, seed, HOLDOUT_STREAM, executor, jobs, progress)
    hr, hcodes, _ = rollouts
    fresh = outcome_matrix(hcodes, np.searchsorted(hold_rows, hr), n_pairs, disc.n_states) / n
    return (hold_rows, row_tv(P[hold_rows], fresh), _sampling_floor(P, hold_rows, n, rng),
            _sampling_floor(P, hold_rows, n, rng, n_estimate=samples))


def _save(path: Path, report: ModelReport, P: sp.csr_matrix) -> None:
    arrays = {**model_cache.pack_csr("P", P), **model_cache.pack_csr("counts", report.counts),
              "pair_samples": report.pair_samples, "holdout_rows": report.holdout_rows,
              "holdout_tv": report.holdout_tv, "holdout_floor": report.holdout_floor,
              "holdout_floor_estimate": report.holdout_floor_estimate, "analytic_tv": report.analytic_tv}
    meta = {"key": report.settings, "track": report.track, "success": report.success, "seconds": report.seconds,
            "cpu_seconds": report.cpu_seconds, "n_rollouts": report.n_rollouts}
    try:
        model_cache.save_npz(path, arrays, meta)
    except OSError as exc:  # a full disk loses the cache entry, not the estimate in hand
        model_cache.log.warning("notice: could not store the model cache %s (%s); continuing without it",
                                path, exc.strerror or exc)
        report.cache_path = None


def _load_cached(path: Path, key: dict, n_states: int, n_actions: int) -> tuple[ModelReport, sp.csr_matrix] | None:
    """The cached report and outcome matrix at ``path``, or None (missing, another version,
    or corrupt: moved aside with a notice)."""
    loaded = model_cache.load_npz(path)
    if loaded is None:
        return None
    SA, cols = n_states * n_actions, 2 * n_states + 1
    try:
        arrays, meta = loaded
        model_cache.check_csr(arrays, "P", (SA, cols), stochastic=True)
        model_cache.check_csr(arrays, "counts", (SA, cols))
        for name, shape in (("pair_samples", (SA,)), ("analytic_tv", (SA,))):
            if name not in arrays or arrays[name].shape != shape:
                raise model_cache.CorruptCache(f"{name} is missing or not of shape {shape}")
        report = _report_from_cache(loaded, key, path)
        if meta.get("key") not in (None, json.loads(json.dumps(key, default=str))):
            raise model_cache.CorruptCache("its settings do not match its key")
        if report.holdout_rows.size and (report.holdout_rows.min() < 0 or report.holdout_rows.max() >= SA):
            raise model_cache.CorruptCache("holdout_rows out of range")
    except model_cache.CorruptCache as exc:
        model_cache.quarantine(path, str(exc))
        return None
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        model_cache.quarantine(path, f"incomplete: {type(exc).__name__} {exc}")
        return None
    return report, model_cache.unpack_csr(arrays, "P")


def _report_from_cache(loaded, key: dict, path: Path) -> ModelReport:
    arrays, meta = loaded
    return ModelReport(
        track=meta["track"], samples=key["samples"], seed=key["seed"], prior_weight=key["prior_weight"], settings=key,
        counts=model_cache.unpack_csr(arrays, "counts"), pair_samples=arrays["pair_samples"],
        holdout_rows=arrays["holdout_rows"], holdout_tv=arrays["holdout_tv"], holdout_floor=arrays["holdout_floor"],
        holdout_floor_estimate=arrays["holdout_floor_estimate"],
        holdout_samples=key["holdout_samples"], analytic_tv=arrays["analytic_tv"], success=meta["success"],
        seconds=float(meta["seconds"]), cpu_seconds=float(meta["cpu_seconds"]), n_rollouts=int(meta["n_rollouts"]),
        cached=True, cache_path=path,
    )


def _finish(disc: Discretizer, report: ModelReport, P: sp.csr_matrix, gamma: float, start: str) -> tuple[MDP, ModelReport]:
    dynamics = dynamics_from_matrix(P, disc.n_states)
    mdp = build_racetrack_mdp(dynamics, start_distribution(disc.states, start), gamma)
    report.domain = RacetrackDomain(mdp, TRUE_WEIGHTS.copy(), disc.states.coordinates, disc.states, disc.track, dynamics)
    return mdp, report


def default_jobs() -> int:
    return max(1, os.cpu_count() or 1)
