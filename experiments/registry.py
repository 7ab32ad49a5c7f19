"""The learners ``apprentice race --method`` accepts, by name.

Every entry maps ``(mdp, demos, context)`` to an (S, A) policy and, for the IRL methods,
the learned reward weights: the IRL learners of issues 2 and 7 (MMP, LPAL, MaxEnt IRL,
each Monte Carlo or bootstrapped), the policy generalisers of issue 3 alone, and LPAL on
the exact feature counts of a generalised policy (section 7.2, ``lpal+<generaliser>``).

MMP options on the MuJoCo model (:data:`MMP_OPTIONS`)
    MMP's loss (Eqs. 8, 17) compares values in reward units with a margin of 1 per
    deviating action, so its minimiser has a scale: on the estimated racetrack the value
    differences between actions are small next to that margin unless the weights are
    large (the loss at ``c (5, 0, 200)`` keeps falling up to ``|w|`` ~ 1000), while the
    learners' default steps (10 / sqrt(t), normalised, 50 iterations) cannot leave a ball of
    radius ~140 and stop in a local minimum that rewards wall contacts. A constant
    normalised step of 1000 explores the scale the loss needs; the best iterate is kept.
    20 iterations instead of 50: on three racetrack-1 demonstrations the learned policy's
    reward per step in the model moved by at most 0.09 (12.14 -> 12.05; the expert's is
    12.14), at 40% of the cost (bootstrapped MMP plans twice per iteration, ~0.3 s CPU each).
    The same options go to Monte Carlo and bootstrapped MMP, so the comparison stays fair.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

import learning
from learning import MDP

MMP_OPTIONS: dict = {"step": 1000.0, "schedule": "constant", "iterations": 20}


@dataclass(frozen=True)
class Context:
    """What some methods need beyond the MDP and the demonstrations."""

    expert_policy: np.ndarray  # the complete expert table (for ``complete-policy``)
    coordinates: np.ndarray  # (S, 4) state coordinates (Euclidean k-NN, regression)


@dataclass(frozen=True)
class Method:
    name: str  # the --method spelling
    key: str  # the results.json key
    label: str
    run: Callable[[MDP, list, Context], tuple[np.ndarray, np.ndarray | None]]


def _irl(fn_name: str, **options) -> Callable:
    def run(mdp: MDP, demos, ctx: Context):
        result = getattr(learning, fn_name)(mdp, demos, **options)
        return result.policy, result.weights
    return run


GENERALISERS: dict[str, tuple[str, Callable]] = {
    "knn": ("Manhattan k-NN", lambda mdp, demos, ctx: learning.generalize.knn(mdp, demos, metric="manhattan")),
    "knn-euclidean": ("Euclidean k-NN", lambda mdp, demos, ctx: learning.generalize.knn(
        mdp, demos, metric="euclidean", coordinates=ctx.coordinates)),
    "soft-local-homomorphism": ("soft local homomorphism",
                                lambda mdp, demos, ctx: learning.generalize.soft_local_homomorphism(mdp, demos)),
    "maximum-entropy": ("maximum-entropy completion", lambda mdp, demos, ctx: learning.generalize.maximum_entropy(mdp, demos)),
    "regression": ("polynomial regression", lambda mdp, demos, ctx: learning.generalize.regression(
        mdp, demos, coordinates=ctx.coordinates)),
    "complete-policy": ("the complete expert policy", lambda mdp, demos, ctx: learning.generalize.complete_policy(
        ctx.expert_policy, mdp)),
}


def _alone(generalise: Callable) -> Callable:
    def run(mdp: MDP, demos, ctx: Context):
        return generalise(mdp, demos, ctx), None
    return run


def _lpal_on(generalise: Callable) -> Callable:
    def run(mdp: MDP, demos, ctx: Context):
        v = learning.feature_expectations(mdp, generalise(mdp, demos, ctx))
        return learning.lpal(mdp, expert_features=v).policy, None
    return run


def _methods() -> dict[str, Method]:
    out = [
        Method("bootstrapped-mmp", "bootstrapped_mmp", "bootstrapped MMP", _irl("bootstrapped_mmp", **MMP_OPTIONS)),
        Method("mmp", "monte_carlo_mmp", "Monte Carlo MMP", _irl("mmp", **MMP_OPTIONS)),
        Method("lpal", "monte_carlo_lpal", "Monte Carlo LPAL", _irl("lpal")),
        Method("bootstrapped-lpal", "bootstrapped_lpal", "bootstrapped LPAL", _irl("bootstrapped_lpal")),
        Method("maxent-irl", "maxent_irl", "MaxEnt IRL", _irl("maxent_irl")),
        Method("bootstrapped-maxent-irl", "bootstrapped_maxent_irl", "bootstrapped MaxEnt IRL",
               _irl("bootstrapped_maxent_irl")),
    ]
    for name, (label, fn) in GENERALISERS.items():
        key = name.replace("-", "_")
        out.append(Method(name, key, label, _alone(fn)))
        out.append(Method(f"lpal+{name}", f"lpal_{key}", f"LPAL with {label}", _lpal_on(fn)))
    return {m.name: m for m in out}


METHODS = _methods()
ALIASES = {"monte-carlo-mmp": "mmp", "monte-carlo-lpal": "lpal", "boot-mmp": "bootstrapped-mmp",
           "boot-lpal": "bootstrapped-lpal"}


def method(name: str) -> Method:
    """The method called ``name`` (or an alias, underscores accepted); ValueError listing the choices."""
    canonical = name.strip().lower().replace("_", "-")
    canonical = ALIASES.get(canonical, canonical)
    if canonical not in METHODS:
        raise ValueError(f"unknown method {name!r}; choose one of: {', '.join(sorted(METHODS))}")
    return METHODS[canonical]
