"""One run of the section 7.2 experiment (Tables 1 and 3): one gridworld, one reward draw.

Draw the reward, plan the expert (value iteration's optimal deterministic policy), sample
10 demonstrations, generalise them with each method, hand the Eq. 5 feature counts of the
generalised policy to LPAL (Monte Carlo: the Eq. 13 counts of the demonstrations), and
score every learned policy by its average reward per step over the demonstration length
from (0, 0): exactly, and with the paper's 1000 Monte Carlo trials.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

import learning
from learning import generalize as G
from experiments.gridworld.records import RunSpec
from learning.domains import gridworld

N_TRAJECTORIES = 10
METHODS = (
    "expert", "complete policy", "soft local homomorphism", "Monte Carlo", "maximum entropy",
    "Euclidean k-NN", "regression", "Manhattan k-NN",
)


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


def _lpal() -> Callable:
    # Imported here so that this module loads (and --help works) while LPAL is in flux.
    from learning.lpal import lpal

    return lpal


def _generalisers(domain, expert: np.ndarray, demos) -> dict[str, Callable[[], np.ndarray]]:
    mdp, coords = domain.mdp, domain.coordinates
    return {
        "complete policy": lambda: G.complete_policy(expert, mdp),
        "soft local homomorphism": lambda: G.soft_local_homomorphism(mdp, demos, distance=1, epsilon=0.0),
        "maximum entropy": lambda: G.maximum_entropy(mdp, demos),
        "Euclidean k-NN": lambda: G.knn(mdp, demos, metric="euclidean", coordinates=coords),
        "regression": lambda: G.regression(mdp, demos, coordinates=coords, degree=2),
        "Manhattan k-NN": lambda: G.knn(mdp, demos, metric="manhattan"),
    }


def run(spec: RunSpec) -> list[dict]:
    """All methods on one (size, regions, seed); returns one ``Record`` dict per method."""
    lpal = _lpal()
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

    records = [score("expert", expert, float("nan"), float("nan"))]
    generalisers = _generalisers(domain, expert, demos)
    for method in METHODS[1:]:
        t0 = time.perf_counter()
        if method == "Monte Carlo":
            gen_s = 0.0
            result = lpal(mdp, demos)  # Eq. 13 counts
        else:
            policy = generalisers[method]()
            features = learning.feature_expectations(mdp, policy)  # Eq. 5-6 counts
            gen_s = time.perf_counter() - t0
            result = lpal(mdp, expert_features=features)
        total = time.perf_counter() - t0
        records.append(score(method, result.policy, gen_s, total - gen_s))
    return records
