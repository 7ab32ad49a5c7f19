"""One run of the section 7.2 experiment (Tables 1 and 3): one gridworld, one reward draw.

Draw the reward, plan the expert (value iteration's optimal deterministic policy), sample
10 demonstrations, generalise them with each method, hand the Eq. 5 feature counts of the
generalised policy to LPAL (Monte Carlo: the Eq. 13 counts of the demonstrations), and
score every learned policy by its average reward per step over the demonstration length
from (0, 0): exactly, and with the paper's 1000 Monte Carlo trials.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

import learning
from experiments import registry
from experiments.gridworld.records import RunSpec
from learning import generalize as G
from learning.domains import gridworld

N_TRAJECTORIES = 10
EXPERT = "expert"  # the reference row of every run
METHODS = (EXPERT, *(e.key for e in registry.TABLE1))


@dataclass
class Record:
    """One (run, method) cell: the learned policy's scores and the learning times."""

    size: int
    regions: int
    horizon: int
    seed: int
    method: str
    exact: float
    monte_carlo: float
    monte_carlo_se: float
    generalise_seconds: float
    lpal_seconds: float
    seconds: float


def run(spec: RunSpec) -> list[dict]:
    """All methods on one (size, regions, seed); returns one ``Record`` dict per method."""
    G.clear_caches()  # every run pays for its own Eq. 24 LPs, as in the paper's Table 3
    domain = gridworld(spec.size, spec.regions, seed=spec.seed)
    mdp, weights = domain.mdp, domain.weights
    expert = learning.plan(mdp, weights)
    demos = learning.sample_trajectories(mdp, expert, N_TRAJECTORIES, spec.horizon, seed=10_000 + spec.seed)
    eval_seed = 20_000 + spec.seed  # common random numbers across the methods of a run

    def score(method: str, policy: np.ndarray, gen_s: float, lpal_s: float) -> dict:
        exact = learning.average_reward(mdp, policy, weights, spec.horizon)
        mc, se = learning.monte_carlo_average_reward(mdp, policy, weights, spec.horizon, trials=spec.trials, seed=eval_seed)
        return asdict(Record(spec.size, spec.regions, spec.horizon, spec.seed, method, exact, mc, se,
                             gen_s, lpal_s, gen_s + lpal_s))

    records = [score(EXPERT, expert, float("nan"), float("nan"))]
    context = registry.Context(expert_policy=expert, coordinates=domain.coordinates)
    for entry in registry.TABLE1:
        learned = entry.learn(mdp, demos, context)
        records.append(score(entry.key, learned.policy, learned.generalise_seconds, learned.learn_seconds))
    return records
