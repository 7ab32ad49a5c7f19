"""Which part of the abstraction a prediction error comes from: the sampler or the discretisation.

``estimate_model`` rolls out from continuous states *sampled* inside each discrete state
(uniform position over the reachable part of the cell, velocity in level +- spread). A
policy driven in MuJoCo visits its own continuous states inside those cells. The
*on-policy model* re-estimates the rows of the pairs a set of MuJoCo episodes visited from
the continuous states they actually visited (``rollouts_per_state`` one-period rollouts
from each), keeping the estimate elsewhere. If the on-policy model predicts the measured
value while the sampled model does not, the sampler's in-cell distribution is
responsible; if both miss, the discrete state itself is (the process is not Markov in it:
the position and velocity residue inside a cell carries history the table cannot see).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import scipy.sparse as sp

from learning.domains.racetrack import N_ACTIONS, RacetrackDomain, build_racetrack_mdp
from sim import step_batch

from .discretizer import Discretizer
from .estimate import dynamics_from_matrix, outcome_codes, outcome_matrix


def on_policy_model(env, domain: RacetrackDomain, trajectories: Sequence, *, rollouts_per_state: int = 10,
                    seed: int = 0, jobs: int | None = None, resolution: int = 1) -> tuple[RacetrackDomain, int]:
    """The domain with the visited pairs' rows re-estimated from the visited continuous states.

    Returns ``(domain, number of re-estimated pairs)``. Commands must be discrete.
    """
    if rollouts_per_state < 1:
        raise ValueError(f"rollouts_per_state must be >= 1, got {rollouts_per_state}")
    disc = Discretizer.for_env(env, resolution=resolution)
    S = disc.n_states
    decided = [t for t in trajectories if t.steps]
    if not decided or any(np.asarray(t.commands).ndim != 1 for t in decided):
        raise ValueError("on_policy_model needs episodes with discrete commands")
    X = np.concatenate([t.states[:-1] for t in decided])
    A = np.concatenate([t.commands for t in decided]).astype(np.int64)
    rows = disc.states_of(X) * N_ACTIONS + A
    k = rollouts_per_state
    out = step_batch(env, np.repeat(X, k, axis=0), np.repeat(A, k), seed=seed, nthread=jobs)
    nxt = np.zeros(out.finished.size, dtype=np.int64)
    nxt[~out.finished] = disc.states_of(out.next_states[~out.finished])
    counts = outcome_matrix(outcome_codes(nxt, out.wall_contact, out.finished, S), np.repeat(rows, k), S * N_ACTIONS, S)
    n = np.asarray(counts.sum(axis=1)).ravel()
    visited = n > 0
    dyn = domain.dynamics
    P = sp.hstack([dyn.on_road, dyn.off_road, sp.csr_matrix(np.asarray(dyn.finish, dtype=float)[:, None])]).tocsr()
    P = (sp.diags((~visited).astype(float)) @ P + sp.diags(np.where(visited, 1.0 / np.maximum(n, 1), 0.0)) @ counts).tocsr()
    new = dynamics_from_matrix(P, S)
    mdp = build_racetrack_mdp(new, domain.mdp.initial, domain.mdp.gamma)
    return RacetrackDomain(mdp, domain.weights, domain.coordinates, domain.states, domain.track, new, domain.restart), int(visited.sum())
