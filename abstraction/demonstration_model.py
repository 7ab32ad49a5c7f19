"""The demonstration-aware model: the rows the demonstrations visit, re-estimated where the car was.

:func:`abstraction.estimate_model` rolls out from continuous states drawn uniformly inside
each discrete state. A continuous controller drives through its own part of each cell and
between velocity levels, so the discrete process it generates is not the one the uniform
rows describe (see :mod:`abstraction.fit`). :func:`demonstration_model` changes only the
rows of the states the demonstrations decided in, every action of them:

1. *visited rollouts*: for each visited state and action, ``rollouts`` one-period
   rollouts, each started from one of the continuous states the demonstrations visited
   there (drawn uniformly among the visits);
2. *merge*: the row becomes the pooled estimate of the uniform rollouts and the visited
   ones, ``(n_u P_uniform + counts_visited + w counts_observed) / (n_u + n_visited + w n_observed)``
   (``n_u`` the uniform rollouts of the pair, with its prior pseudo-counts): the visited
   rollouts describe the demonstrated process, the uniform ones keep the outcomes of the
   rest of the cell, where a learned policy may go;
3. *observed prior*: every demonstrated transition counts as ``observed_weight`` observed
   outcome of the pair (state, assigned action), so no demonstrated transition has
   probability 0. The assigned action is the inferred one (:func:`abstraction.fit.infer_actions`)
   of the model after step 2, or the command action with ``actions="command"``.

Rows of states the demonstrations never decided in are the uniform estimate's. The result
is cached beside the uniform model (same directory; the key adds a digest of the
demonstrations and these options).
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import scipy.sparse as sp

from learning import MDP
from learning.domains.racetrack import N_ACTIONS, RacetrackDomain, build_racetrack_mdp

from . import cache as model_cache
from .discretizer import Discretizer
from .estimate import ModelReport, dynamics_from_matrix, outcome_matrix
from .fit import (
    DemonstratedSteps, InferredActions, demonstrated_steps, infer_actions, outcome_probabilities,
    visited_rollouts,
)

ACTION_RULES = ("inferred", "command")


@dataclass
class DemonstrationModelReport:
    """What :func:`demonstration_model` did: the re-estimated states and pairs, the rollouts,
    the assigned actions (``actions`` (N,) per demonstrated step, with the inverse model's
    agreement with the command actions) and the time it took."""

    states_reestimated: int
    pairs_reestimated: int
    rollouts: int
    rollouts_per_pair: int
    observed_weight: float
    action_rule: str
    actions: np.ndarray
    agreement_with_command: float
    unexplained_share: float
    seconds: float
    cached: bool = False
    cache_path: Path | None = None
    steps: DemonstratedSteps | None = field(default=None, repr=False)
    domain: RacetrackDomain | None = field(default=None, repr=False)

    def summary(self) -> dict[str, Any]:
        return {"states_reestimated": self.states_reestimated, "pairs_reestimated": self.pairs_reestimated,
                "rollouts": self.rollouts, "rollouts_per_pair": self.rollouts_per_pair,
                "observed_weight": self.observed_weight, "action_rule": self.action_rule,
                "agreement_with_command": self.agreement_with_command, "unexplained_share": self.unexplained_share,
                "seconds": round(self.seconds, 3), "cached": self.cached,
                "cache_path": str(self.cache_path) if self.cache_path else None}


def _digest(steps: DemonstratedSteps) -> str:
    h = hashlib.sha256()
    for a in (steps.states, steps.continuous, steps.outcomes, steps.commands, steps.trajectory):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:20]


def merge_rows(P_uniform: sp.csr_matrix, n_uniform: np.ndarray, visited: sp.csr_matrix,
               observed: sp.csr_matrix) -> sp.csr_matrix:
    """Pooled rows ``(n_u P_u + visited + observed) / (n_u + n_visited + n_observed)`` where
    ``visited`` or ``observed`` has counts, ``P_uniform`` elsewhere (all (S*A, 2S+1))."""
    extra = (sp.csr_matrix(visited) + sp.csr_matrix(observed)).tocsr()
    n_extra = np.asarray(extra.sum(axis=1)).ravel()
    touched = n_extra > 0
    n_u = np.where(touched, np.asarray(n_uniform, dtype=float), 0.0)
    total = n_u + n_extra
    scale = np.where(touched, 1.0 / np.maximum(total, 1e-300), 0.0)
    P = sp.diags((~touched).astype(float)) @ P_uniform + sp.diags(scale) @ (sp.diags(n_u) @ P_uniform + extra)
    P = sp.csr_matrix(P)
    P.eliminate_zeros()
    return P


def _assign(P: sp.csr_matrix, steps: DemonstratedSteps, rule: str) -> InferredActions:
    inferred = infer_actions(P, steps)
    if rule == "inferred":
        return inferred
    return InferredActions(steps.commands.copy(), inferred.explained, 1.0)


def demonstration_model(
    env,
    domain: RacetrackDomain,
    report: ModelReport,
    trajectories: Sequence,
    *,
    rollouts: int = 40,
    observed_weight: float = 1.0,
    actions: str = "inferred",
    seed: int = 0,
    jobs: int | None = None,
    cache_dir: str | Path | None = "default",
) -> tuple[MDP, DemonstrationModelReport]:
    """The demonstration-aware model (see the module docstring) of ``domain`` / ``report``
    (from :func:`abstraction.estimate_model` on ``env``) for ``trajectories``
    (``sim.Trajectory`` list, discrete or continuous commands).

    ``rollouts`` per visited pair (0: no re-estimation, only the observed prior);
    ``observed_weight`` pseudo-counts per demonstrated transition (0: none); ``actions``
    ``"inferred"`` or ``"command"`` (the action each observed transition is counted under).
    Returns ``(mdp, report)``; ``report.domain`` is the new ``RacetrackDomain`` and
    ``report.actions`` the assigned action of every demonstrated step (``report.steps``).
    """
    if rollouts < 0:
        raise ValueError(f"rollouts must be >= 0, got {rollouts}")
    if not observed_weight >= 0:
        raise ValueError(f"observed_weight must be >= 0, got {observed_weight}")
    if actions not in ACTION_RULES:
        raise ValueError(f"actions must be one of {ACTION_RULES}, got {actions!r}")
    t0 = time.perf_counter()
    base = getattr(env, "unwrapped", env)
    resolution = int(report.settings["sampler"].get("resolution", 1))  # the uniform estimate's grid
    disc = Discretizer.for_env(base, resolution=resolution)
    steps = demonstrated_steps(trajectories, disc)
    S, SA = disc.n_states, disc.n_states * N_ACTIONS
    key = {"uniform": report.settings, "demonstrations": _digest(steps), "rollouts": int(rollouts),
           "observed_weight": float(observed_weight), "actions": actions, "seed": int(seed)}
    path = None
    if cache_dir is not None:
        directory = model_cache.default_cache_dir() if cache_dir == "default" else Path(cache_dir)
        path = model_cache.cache_path(directory, f"{report.track}-demonstrations", key)
        cached = _load_cached(path, SA, 2 * S + 1, steps.size)
        if cached is not None:
            P, assigned, meta = cached
            return _finish(domain, P, steps, assigned, meta, time.perf_counter() - t0, True, path)

    P_u = outcome_probabilities(domain.dynamics)
    n_u = np.asarray(report.pair_samples, dtype=float) + np.where(report.pair_samples > 0, report.prior_weight, 0.0)
    visited_states = np.unique(steps.states)
    rows = (visited_states[:, None] * N_ACTIONS + np.arange(N_ACTIONS)).ravel()
    if rollouts:
        rr, codes = visited_rollouts(base, steps, rows, rollouts, np.random.default_rng([seed, 3]), jobs, resolution)
        visited = outcome_matrix(codes, rr, SA, S)
    else:
        visited = sp.csr_matrix((SA, 2 * S + 1))
    P_visited = merge_rows(P_u, n_u, visited, sp.csr_matrix((SA, 2 * S + 1)))
    assigned = _assign(P_visited, steps, actions)
    observed = observed_weight * outcome_matrix(steps.outcomes, steps.states * N_ACTIONS + assigned.actions, SA, S)
    P = merge_rows(P_u, n_u, visited, observed)
    meta = {"states": int(visited_states.size), "pairs": int(rows.size if rollouts else 0),
            "rollouts": int(rows.size * rollouts), "rollouts_per_pair": int(rollouts),
            "observed_weight": float(observed_weight), "action_rule": actions, "agreement": assigned.agreement,
            "key": key}
    if path is not None:
        try:
            model_cache.save_npz(path, {**model_cache.pack_csr("P", P), "actions": assigned.actions,
                                        "explained": assigned.explained}, meta)
        except OSError as exc:  # a full or read-only disk loses the cache entry, not the model in hand
            model_cache.log.warning("notice: could not store the model cache %s (%s); continuing without it",
                                    path, exc.strerror or exc)
            path = None
    return _finish(domain, P, steps, assigned, meta, time.perf_counter() - t0, False, path)


def _load_cached(path: Path, n_rows: int, n_cols: int, n_steps: int):
    """``(P, assigned actions, meta)`` from the cache, or None (missing, another version, or
    corrupt: moved aside with a notice, then recomputed)."""
    loaded = model_cache.load_npz(path)
    if loaded is None:
        return None
    arrays, meta = loaded
    try:
        model_cache.check_csr(arrays, "P", (n_rows, n_cols), stochastic=True)
        actions, explained = arrays["actions"], arrays["explained"]
        if actions.shape != (n_steps,) or explained.shape != (n_steps,) or np.any((actions < 0) | (actions >= N_ACTIONS)):
            raise model_cache.CorruptCache(f"actions/explained are not {n_steps} steps of actions 0..{N_ACTIONS - 1}")
        assigned = InferredActions(actions.astype(np.int64), explained.astype(bool), float(meta["agreement"]))
        for name in ("states", "pairs", "rollouts", "rollouts_per_pair", "observed_weight", "action_rule"):
            meta[name]
    except model_cache.CorruptCache as exc:
        model_cache.quarantine(path, str(exc))
        return None
    except (KeyError, TypeError, ValueError) as exc:
        model_cache.quarantine(path, f"incomplete: {type(exc).__name__} {exc}")
        return None
    return model_cache.unpack_csr(arrays, "P"), assigned, meta


def _finish(domain: RacetrackDomain, P: sp.csr_matrix, steps: DemonstratedSteps, assigned: InferredActions,
            meta: dict, seconds: float, cached: bool, path: Path | None) -> tuple[MDP, DemonstrationModelReport]:
    dynamics = dynamics_from_matrix(P, steps.n_states)
    mdp = build_racetrack_mdp(dynamics, domain.mdp.initial, domain.mdp.gamma, restart=domain.restart)
    new = RacetrackDomain(mdp, domain.weights, domain.coordinates, domain.states, domain.track, dynamics, domain.restart)
    rep = DemonstrationModelReport(
        states_reestimated=int(meta["states"]), pairs_reestimated=int(meta["pairs"]), rollouts=int(meta["rollouts"]),
        rollouts_per_pair=int(meta["rollouts_per_pair"]), observed_weight=float(meta["observed_weight"]),
        action_rule=str(meta["action_rule"]), actions=np.asarray(assigned.actions, dtype=np.int64),
        agreement_with_command=float(assigned.agreement), unexplained_share=float(np.mean(~np.asarray(assigned.explained))),
        seconds=seconds, cached=cached, cache_path=path, steps=steps, domain=new,
    )
    return mdp, rep


__all__ = ["ACTION_RULES", "DemonstrationModelReport", "demonstration_model", "merge_rows"]
