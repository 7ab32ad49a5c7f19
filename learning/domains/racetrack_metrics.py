"""The racetrack's figures of merit (section 7.5, Figs. 5 and 7), exactly and by Monte Carlo trials.

Over a trial of ``horizon`` steps from the start distribution (the race restarts after each
finish from ``domain.restart``, as in the MDP of :mod:`learning.domains.racetrack`):

* ``reward_per_step``: total reward / horizon;
* ``offroads_per_step``: number of off-road steps / horizon;
* ``steps_to_finish``: the number of steps up to and including the first finishing step,
  truncated at ``horizon`` (a trial that does not finish counts ``horizon``);
* ``finish_rate``: the probability of finishing at least once within the trial.

The paper averages 1000 trials of length 30 on racetrack 1 and 50 on racetrack 2
(:data:`PAPER_TRIALS`); :func:`race_metrics` gives the expectations those trials estimate,
exactly, by propagating the state distribution; :func:`monte_carlo_race_metrics` runs the trials.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from ..mdp import parse_start
from ..sampling import sample_actions, sample_rows
from ..validate import integer
from .racetrack import FINISH, OFF_ROAD, ON_ROAD, RacetrackDomain

# track name -> (number of trials, trial length) of section 7.5
PAPER_TRIALS = {"racetrack-1": (1000, 30), "racetrack-2": (1000, 50)}
# track name -> length of each demonstration trajectory (section 7.5)
PAPER_DEMO_LENGTH = {"racetrack-1": 20, "racetrack-2": 40}


class RaceMetrics(NamedTuple):
    """Means over trials; the ``*_se`` fields are standard errors (0 when exact)."""

    reward_per_step: float
    steps_to_finish: float
    offroads_per_step: float
    finish_rate: float
    reward_per_step_se: float = 0.0
    steps_to_finish_se: float = 0.0
    offroads_per_step_se: float = 0.0


def _policy_rows(domain: RacetrackDomain, policy: np.ndarray) -> sp.csr_matrix:
    return domain.mdp.policy_matrix(domain.mdp.check_policy(policy))


def race_metrics(domain: RacetrackDomain, policy: np.ndarray, horizon: int, *, start=None) -> RaceMetrics:
    """The exact expectations of the trial metrics for ``policy`` (S, A) over ``horizon`` steps."""
    horizon = integer("horizon", horizon, minimum=1)
    mdp, dyn = domain.mdp, domain.dynamics
    Pi = _policy_rows(domain, policy)
    P = (Pi @ mdp.T).T.tocsr()  # d_{t+1} = P d_t
    stay = (Pi @ (dyn.on_road + dyn.off_road)).T.tocsr()  # unfinished mass, first-passage
    events = np.asarray((Pi @ mdp.F).todense())  # (S, 3) P(event | s) under the policy
    r = events @ np.asarray(domain.weights, dtype=float)
    d = parse_start(mdp, start)
    u = d.copy()
    reward = offroads = steps = 0.0
    for _ in range(horizon):
        reward += float(d @ r)
        offroads += float(d @ events[:, OFF_ROAD])
        steps += float(u.sum())  # P(no finish before this step) = P(the step is taken)
        d = P @ d
        u = stay @ u
    return RaceMetrics(reward / horizon, steps, offroads / horizon, min(1.0, max(0.0, 1.0 - float(u.sum()))))


def monte_carlo_race_metrics(
    domain: RacetrackDomain, policy: np.ndarray, horizon: int, *, trials: int = 1000, seed=0, start=None
) -> RaceMetrics:
    """The paper's estimate: ``trials`` independent trials of ``horizon`` steps (seeded)."""
    horizon, trials = integer("horizon", horizon, minimum=1), integer("trials", trials, minimum=1)
    mdp, dyn = domain.mdp, domain.dynamics
    pi = mdp.check_policy(policy)
    A = mdp.n_actions
    rng = np.random.default_rng(seed)
    d0 = parse_start(mdp, start)
    off_sum = np.asarray(dyn.off_road.sum(axis=1)).ravel()
    w = np.asarray(domain.weights, dtype=float)
    states = rng.choice(mdp.n_states, size=trials, p=d0)
    reward = np.zeros(trials)
    offroads = np.zeros(trials)
    first = np.full(trials, float(horizon))
    finished = np.zeros(trials, dtype=bool)
    for t in range(horizon):
        actions = sample_actions(pi, states, rng)
        rows = states * A + actions
        u = rng.random(trials)
        fin = u < dyn.finish[rows]
        off = ~fin & (u < dyn.finish[rows] + off_sum[rows])
        on = ~fin & ~off
        # the features are the event probabilities, so one uniform draw picks the event
        reward += np.where(fin, w[FINISH], np.where(off, w[OFF_ROAD], w[ON_ROAD]))
        offroads += off
        first = np.where(fin & ~finished, t + 1.0, first)
        finished |= fin
        nxt = np.empty(trials, dtype=np.int64)
        if on.any():
            nxt[on] = sample_rows(dyn.on_road, rows[on], rng)
        if off.any():
            nxt[off] = sample_rows(dyn.off_road, rows[off], rng)
        if fin.any():
            rho = mdp.initial if domain.restart is None else domain.restart
            nxt[fin] = rng.choice(mdp.n_states, size=int(fin.sum()), p=rho)
        states = nxt
    r, o = reward / horizon, offroads / horizon

    def se(x: np.ndarray) -> float:
        return float(x.std(ddof=1) / np.sqrt(trials)) if trials > 1 else 0.0

    return RaceMetrics(
        float(r.mean()), float(first.mean()), float(o.mean()), float(finished.mean()), se(r), se(first), se(o)
    )
