"""The one registry of methods: every learner and generaliser the experiments run, by name.

A :class:`Method` is a learner (MMP, LPAL, MaxEnt IRL, each Monte Carlo or bootstrapped),
a policy generaliser of section 6 alone, or LPAL on the exact Eq. 5-6 feature counts of a
generalised policy (section 7.2, ``lpal+<generaliser>``). ``apprentice race --method``
accepts every :data:`METHODS` name.

Each results file runs a fixed list of methods and spells them its own way (the keys and
labels of the committed CSV/JSON files, the columns of the paper's tables): those lists are
the :class:`Entry` tuples at the end of this module (:data:`FIG5`, :data:`FIG7`,
:data:`TABLE1`, :data:`TABLE2`, :data:`MUJOCO_FIG7`, :data:`PEERS`,
:data:`BENCH_GENERALISERS`). No other module spells a method.

Options
    The learners run with ``learning``'s defaults except where an entry's ``options`` say
    otherwise; the only non-default option is :data:`BOOTSTRAP_INITIAL` below.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Callable, Mapping

import numpy as np

import learning
from learning import MDP
from learning.trust import policy_trust

# ---- options ---------------------------------------------------------------------------

# MMP runs with learning's defaults everywhere: its optimiser needs no step constant and
# chooses its regulariser from the demonstrations (learning.margin), so no domain has options.
# The analytically bootstrapped learners of Fig. 7 take alpha from the demonstrations' first
# states (learning.mdp.with_initial): on racetrack 2's random start, the model's alpha puts
# almost all occupancy on states one demonstration never saw, and Eqs. 17/19 then barely
# constrain the learner. On racetrack 1 (fixed start) both are the same distribution. The
# model-alpha variants are :data:`FIG7_DIAGNOSTIC`.
BOOTSTRAP_INITIAL = "demonstrations"


# ---- methods ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Context:
    """What some methods need beyond the MDP and the demonstrations."""

    expert_policy: np.ndarray | None = None  # the complete expert table (for ``complete-policy``)
    coordinates: np.ndarray | None = None  # (S, d) state coordinates (Euclidean k-NN, regression)


@dataclass(frozen=True)
class Learned:
    """One method's output on one demonstration set."""

    policy: np.ndarray  # (S, A)
    weights: np.ndarray | None  # learned reward weights (IRL learners), else None
    generalise_seconds: float  # the generalised policy and its feature counts (0 for the IRL learners)
    learn_seconds: float  # the learner proper (LPAL on the generalised Eq. 5-6 counts, or the IRL learner)
    trust: learning.Trust | None = None  # the trust report (learning.trust): every method makes one

    @property
    def seconds(self) -> float:
        return self.generalise_seconds + self.learn_seconds


@dataclass(frozen=True)
class Generaliser:
    """A section 6 generaliser: ``function(**inputs, **options) -> (S, A)`` policy.

    ``inputs`` names what it takes among ``mdp``, ``demos``, ``coordinates`` and
    ``expert_policy`` (passed by keyword), so every generaliser is called the same way.
    """

    name: str
    label: str
    function: Callable[..., np.ndarray]
    inputs: tuple[str, ...] = ("mdp", "demos")
    options: Mapping[str, Any] = field(default_factory=dict)

    def __call__(self, mdp: MDP, demos, context: Context) -> np.ndarray:
        given = {"mdp": mdp, "demos": demos, "coordinates": context.coordinates,
                 "expert_policy": context.expert_policy}
        missing = [k for k in self.inputs if given[k] is None]
        if missing:
            raise ValueError(f"generaliser {self.name!r} needs {', '.join(missing)} in its Context")
        return self.function(**{k: given[k] for k in self.inputs}, **self.options)


_G = learning.generalize
GENERALISERS: dict[str, Generaliser] = {g.name: g for g in (
    Generaliser("knn", "Manhattan k-NN", _G.knn, options={"metric": "manhattan"}),
    Generaliser("knn-euclidean", "Euclidean k-NN", _G.knn, ("mdp", "demos", "coordinates"), {"metric": "euclidean"}),
    Generaliser("soft-local-homomorphism", "soft local homomorphism", _G.soft_local_homomorphism),
    Generaliser("maximum-entropy", "maximum-entropy completion", _G.maximum_entropy),
    Generaliser("regression", "polynomial regression", _G.regression, ("mdp", "demos", "coordinates")),
    Generaliser("complete-policy", "the complete expert policy", _G.complete_policy, ("expert_policy", "mdp")),
)}


@dataclass(frozen=True)
class Method:
    """A named way from (MDP, demonstrations) to a policy.

    ``learner`` is the ``learning`` function taking ``(mdp, demos, **options)`` (IRL) or
    ``(mdp, expert_features=...)`` (LPAL on a generaliser's counts); ``generaliser`` is set
    for the generaliser-based methods (``learner`` None: the generalised policy alone).
    """

    name: str  # the --method spelling
    key: str  # the results.json key
    label: str
    learner: Callable[..., Any] | None = None
    generaliser: Generaliser | None = None

    def learn(self, mdp: MDP, demos, context: Context, options: Mapping[str, Any] | None = None,
              cache: dict | None = None) -> Learned:
        """Run on ``demos``; ``cache`` shares one generalised policy (and its time) between the
        methods of one demonstration set, as the paper's Table 5 counts it.

        Every method reports its trust (``.trust``): the IRL learners their own; a generaliser,
        alone or under LPAL (whose counts come from it, not from the demonstrations), the
        agreement of the returned policy with the demonstrated actions, with a
        :class:`learning.TrustWarning` below :data:`learning.AGREEMENT_THRESHOLD`."""
        generalise_s = 0.0
        if self.generaliser is not None:
            generalised, generalise_s = _generalised(self.generaliser, mdp, demos, context, cache)
            if self.learner is None:
                trust = policy_trust(mdp, demos, generalised, self.name)
                return Learned(generalised, None, generalise_s, 0.0, trust)
        t0 = time.perf_counter()
        if self.generaliser is None:
            result = self.learner(mdp, demos, **(options or {}))
            return Learned(result.policy, result.weights, 0.0, time.perf_counter() - t0, result.trust)
        # Section 7.2: LPAL against the exact Eq. 5-6 feature counts of the generalised policy
        # (the counts are part of generalising, as Table 3 times it)
        features = learning.feature_expectations(mdp, generalised)
        t1 = time.perf_counter()
        result = self.learner(mdp, expert_features=features, **(options or {}))
        learn_s = time.perf_counter() - t1
        trust = policy_trust(mdp, demos, result.policy, self.name, objective=result.objective[-1])
        return Learned(result.policy, result.weights, generalise_s + t1 - t0, learn_s, trust)

    def run(self, mdp: MDP, demos, context: Context, options: Mapping[str, Any] | None = None
            ) -> tuple[np.ndarray, np.ndarray | None]:
        """``(policy (S, A), weights or None)`` with the ``apprentice race`` options."""
        out = self.learn(mdp, demos, context, options or {})
        return out.policy, out.weights


def _generalised(g: Generaliser, mdp: MDP, demos, context: Context, cache: dict | None):
    if cache is not None and g.name in cache:
        return cache[g.name]
    t0 = time.perf_counter()
    out = (g(mdp, demos, context), time.perf_counter() - t0)
    if cache is not None:
        cache[g.name] = out
    return out


def _methods() -> dict[str, Method]:
    out = [
        Method("bootstrapped-mmp", "bootstrapped_mmp", "bootstrapped MMP", learning.bootstrapped_mmp),
        Method("mmp", "monte_carlo_mmp", "Monte Carlo MMP", learning.mmp),
        Method("lpal", "monte_carlo_lpal", "Monte Carlo LPAL", learning.lpal),
        Method("bootstrapped-lpal", "bootstrapped_lpal", "bootstrapped LPAL", learning.bootstrapped_lpal),
        Method("maxent-irl", "maxent_irl", "MaxEnt IRL", learning.maxent_irl),
        Method("bootstrapped-maxent-irl", "bootstrapped_maxent_irl", "bootstrapped MaxEnt IRL",
               learning.bootstrapped_maxent_irl),
    ]
    for g in GENERALISERS.values():
        key = g.name.replace("-", "_")
        out.append(Method(g.name, key, g.label, generaliser=g))
        out.append(Method(f"lpal+{g.name}", f"lpal_{key}", f"LPAL with {g.label}", learning.lpal, g))
    return {m.name: m for m in out}


METHODS = _methods()
# Every method by a Python name, for code that means one of them in particular
BOOTSTRAPPED_MMP, MMP, LPAL, BOOTSTRAPPED_LPAL, MAXENT_IRL, BOOTSTRAPPED_MAXENT_IRL = (METHODS[name] for name in (
    "bootstrapped-mmp", "mmp", "lpal", "bootstrapped-lpal", "maxent-irl", "bootstrapped-maxent-irl"))
KNN, KNN_EUCLIDEAN, SOFT_LOCAL_HOMOMORPHISM, MAXIMUM_ENTROPY, REGRESSION, COMPLETE_POLICY = (METHODS[name] for name in (
    "knn", "knn-euclidean", "soft-local-homomorphism", "maximum-entropy", "regression", "complete-policy"))
(LPAL_KNN, LPAL_KNN_EUCLIDEAN, LPAL_SOFT_LOCAL_HOMOMORPHISM, LPAL_MAXIMUM_ENTROPY, LPAL_REGRESSION,
 LPAL_COMPLETE_POLICY) = (METHODS[f"lpal+{g.name}"] for g in (
    KNN, KNN_EUCLIDEAN, SOFT_LOCAL_HOMOMORPHISM, MAXIMUM_ENTROPY, REGRESSION, COMPLETE_POLICY))


def learner_options(method: str, unvisited_cost: str | None) -> dict:
    """The options a reproduction's ``--unvisited-cost`` gives ``method``: only the MMP learners
    take one (Eq. 9's margin off the demonstrated states); None leaves learning's default."""
    if unvisited_cost is None or METHODS[method].learner not in (learning.mmp, learning.bootstrapped_mmp):
        return {}
    return {"unvisited_cost": unvisited_cost if unvisited_cost == "auto" else float(unvisited_cost)}


DEFAULT_METHOD = BOOTSTRAPPED_MMP  # ``apprentice race``'s learner
COMPARED = MMP  # raced beside it (``results.json`` key: its ``key``)
ALIASES = {"monte-carlo-mmp": "mmp", "monte-carlo-lpal": "lpal", "boot-mmp": "bootstrapped-mmp",
           "boot-lpal": "bootstrapped-lpal"}


def method(name: str) -> Method:
    """The method called ``name`` (or an alias, underscores accepted); ValueError listing the choices."""
    canonical = name.strip().lower().replace("_", "-")
    canonical = ALIASES.get(canonical, canonical)
    if canonical not in METHODS:
        raise ValueError(f"unknown method {name!r}; choose one of: {', '.join(sorted(METHODS))}")
    return METHODS[canonical]


# ---- the methods of each results file ------------------------------------------------------

@dataclass(frozen=True)
class Entry:
    """One method as one results file runs it: its key and label there, and its options."""

    method: Method
    key: str
    label: str
    options: Mapping[str, Any] = field(default_factory=dict)
    paper_seconds: tuple[float, float] | None = None  # the paper's learning time (Tables 5-6: racetrack 1, 2)

    def learn(self, mdp: MDP, demos, context: Context, cache: dict | None = None) -> Learned:
        return self.method.learn(mdp, demos, context, self.options, cache)


def keys(entries) -> dict[str, str]:
    """Method name -> its results key in ``entries`` (one results file's list)."""
    out: dict[str, str] = {}
    for e in entries:
        out.setdefault(e.method.name, e.key)
    return out


def _entry(name: str, key: str | None = None, label: str | None = None, *,
           paper_seconds: tuple[float, float] | None = None, **options) -> Entry:
    m = METHODS[name]
    return Entry(m, key or m.key, label or m.label, MappingProxyType(options), paper_seconds)


# Fig. 5 (racetracks): LPAL on generalised counts and the generalisers alone
FIG5 = (
    _entry("lpal+complete-policy", "lpal_complete", "LPAL with complete policy", paper_seconds=(3.98, 2.3)),
    _entry("lpal+soft-local-homomorphism", "lpal_homomorphism", paper_seconds=(163.2, 188.05)),
    _entry("lpal+knn", "lpal_knn", paper_seconds=(4.09, 2.33)),
    _entry("soft-local-homomorphism", "homomorphism", paper_seconds=(161.61, 183.45)),
    _entry("knn", paper_seconds=(0.79, 1.21)),
)
# Fig. 7 (racetracks): Monte Carlo and analytically bootstrapped MMP and LPAL
FIG7 = (
    _entry("mmp", paper_seconds=(356.51, 306.27)),
    _entry("bootstrapped-mmp", label="analytically bootstrapped MMP", paper_seconds=(694.73, 698.4),
           initial=BOOTSTRAP_INITIAL),
    _entry("lpal", paper_seconds=(4.04, 2.47)),
    _entry("bootstrapped-lpal", label="analytically bootstrapped LPAL", paper_seconds=(59.57, 62.81),
           initial=BOOTSTRAP_INITIAL),
)
FIG7_DIAGNOSTIC = (
    _entry("bootstrapped-mmp", "bootstrapped_mmp_model_start", "bootstrapped MMP, alpha = the model's (diagnostic)"),
    _entry("bootstrapped-lpal", "bootstrapped_lpal_model_start", "bootstrapped LPAL, alpha = the model's (diagnostic)"),
)
# Fig. 7 in MuJoCo (``apprentice reproduce mujoco``)
MUJOCO_FIG7 = (
    _entry("mmp"),
    _entry("bootstrapped-mmp"),
    _entry("lpal"),
    _entry("bootstrapped-lpal"),
)
# Tables 1 and 3 (gridworlds): LPAL on each generaliser's counts, keyed by the paper's column
# names; the paper's "Monte Carlo" column is LPAL on the demonstrations' Eq. 13 counts.
TABLE1 = (
    _entry("lpal+complete-policy", "complete policy"),
    _entry("lpal+soft-local-homomorphism", "soft local homomorphism"),
    _entry("lpal", "Monte Carlo"),
    _entry("lpal+maximum-entropy", "maximum entropy"),
    _entry("lpal+knn-euclidean", "Euclidean k-NN"),
    _entry("lpal+regression", "regression"),
    _entry("lpal+knn", "Manhattan k-NN"),
)
TABLE1_SHORT = {
    "expert": "expert", "complete policy": "complete", "soft local homomorphism": "soft hom.",
    "Monte Carlo": "MC", "maximum entropy": "max. ent.", "Euclidean k-NN": "Eucl. k-NN",
    "regression": "regression", "Manhattan k-NN": "Manh. k-NN",
}
# Table 2 (and Table 4's times, ``python -m experiments.bench --only learners``): the learners
# with ``learning``'s defaults, beside LPAL on Euclidean k-NN counts
TABLE2 = (
    _entry("lpal+knn-euclidean", "Euclidean k-NN"),
    *(_entry(name, METHODS[name].label) for name in ("mmp", "bootstrapped-mmp", "lpal", "bootstrapped-lpal")),
)
# The generalisers timed alone by ``python -m experiments.bench --only generalizers``
# (keys: Table 3's columns)
BENCH_GENERALISERS = {e.key: _entry(e.method.generaliser.name, e.key) for e in TABLE1
                      if e.method.generaliser is not None and e.method.generaliser.name != "complete-policy"}
# The side-by-side comparison with imitation's MCE-IRL (docs/peers.md)
PEERS = (
    _entry("maxent-irl", "maxent_irl (soft policy)"),
    _entry("maxent-irl", "maxent_irl (greedy on learned reward)", policy="greedy"),
    _entry("bootstrapped-maxent-irl", "bootstrapped_maxent_irl (soft policy)"),
    _entry("bootstrapped-maxent-irl", "bootstrapped_maxent_irl (greedy on learned reward)", policy="greedy"),
    _entry("bootstrapped-mmp", "bootstrapped_mmp"),
    _entry("lpal+knn-euclidean", "LPAL + Euclidean k-NN"),
    _entry("lpal+knn", "LPAL + Manhattan k-NN"),
    _entry("lpal+regression", "LPAL + regression"),
)
