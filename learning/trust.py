"""Whether a learner's output can be trusted: agreement with the demonstrations, degeneracy.

A learned reward is only as good as the demonstrations it explains. Two checks need no true
reward: the share of demonstrated (state, action) pairs the learned policy takes (the
*action agreement*), and whether the learned weights single out a policy at all (w = 0, or
any w under which the demonstrated states' actions tie, makes every policy optimal).

Where demonstrated actions are labels the model cannot tell apart (a continuous command
discretised to one of several actions with nearly the same successors), the action agreement
counts a learned action that drives exactly as the demonstrator did as a disagreement. The
*explained agreement* (:func:`explained_agreement`) judges a learned action by the observed
transition instead: by how well it explains the demonstrated successor state, relative to the
action that explains it best. A learned reward is judged by the *value agreement*
(:func:`value_agreement`): the share of demonstrated actions it rates within one step's reward
of its best action, i.e. actions it cannot tell from optimal. Both use the demonstrations and
the model only; :func:`reassess` judges a learner's report by them.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np

from .mdp import MDP
from .planning import Plan, solve

# Below this action agreement a learner warns: a policy that takes fewer than half of the
# demonstrated actions does not reproduce the demonstrator. Agreement below 1 is normal where
# the demonstrator broke ties between equally good actions (an 8x8 gridworld with 4 reward
# regions: 0.74 for a policy worth the expert's reward), so the threshold sits well below it;
# a uniformly random choice among A actions agrees on 1 / A.
AGREEMENT_THRESHOLD = 0.5
# The explained agreement (see explained_agreement) is held to the same threshold: it credits
# an action by the likelihood it gives the observed successor relative to the best action's,
# so a policy that drives as the demonstrator did scores near 1 whichever label it picks, and
# one that takes transitions the demonstrator never made scores as low as the label check.
# A learned reward is trusted when it rates at least this share of the demonstrated actions
# within VALUE_TOLERANCE steps of its own reward of the best action: a demonstrator optimal for
# the reward scores 1 (ties and equivalent actions included, whatever label the discretisation
# gave), and the threshold tolerates one demonstrated step in ten that the reward calls a
# mistake of more than one step's reward. One step is the natural unit of a reward's
# differences: less than it, out of the 1 / (1 - gamma) steps a value sums, is a difference
# the demonstrations cannot show.
VALUE_AGREEMENT_THRESHOLD = 0.9
VALUE_TOLERANCE = 1.0
# Q-values closer than this (relative to max |Q|) count as a tie.
TIE_TOL = 1e-9


class TrustWarning(UserWarning):
    """A learner's result should not be trusted: its policy disagrees with the
    demonstrations or its weights are degenerate. The message says which and by how much."""


@dataclass(frozen=True)
class Trust:
    """A learner's self-check.

    ``objective`` the value of the objective reached (NaN for a generaliser alone, which
    optimises none); ``converged`` whether the optimiser met its stopping test (not just its
    iteration cap); ``agreement`` the share of demonstrated (s, a) pairs the learned policy
    takes: for MMP and greedy MaxEnt IRL that of the greedy policy (ties shared evenly among
    the tied actions), for LPAL and the generalisers the expected share of the returned
    (stochastic) policy, for soft MaxEnt IRL that of the soft policy's most probable action
    (a temperature-1 policy takes the demonstrated action with probability well below 1
    even where it ranks it first; its expected share is in ``info["expected_agreement"]``);
    ``expert_set_regret`` (bootstrapped learners with weights) the per-step value the best
    expert-consistent policy (Eq. 18) loses
    against the learned policy under the learned reward, relative to the reward's scale (0:
    the learned reward makes a policy that agrees with every demonstration optimal);
    ``degenerate`` whether the weights are zero or tie every demonstrated action; ``reasons``
    why the result is not to be trusted (empty if it is); ``explained_agreement`` (None
    where not measured) the share of demonstrated transitions the policy explains
    (:func:`explained_agreement`); ``value_agreement`` (None where not measured) the share of
    demonstrated actions the learned reward rates near its best (:func:`value_agreement`).
    The threshold test uses the value agreement where it is measured, else the explained
    agreement where it is measured, else ``agreement``.
    """

    objective: float
    converged: bool
    agreement: float
    expert_set_regret: float | None = None
    degenerate: bool = False
    reasons: tuple[str, ...] = ()
    explained_agreement: float | None = None
    value_agreement: float | None = None

    @property
    def trusted(self) -> bool:
        return not self.reasons


def demonstrated_pairs(mdp: MDP, demos) -> tuple[np.ndarray, np.ndarray]:
    """All demonstrated (state, action) pairs as two int arrays."""
    trajs = mdp.check_demonstrations(demos)
    arr = np.concatenate(trajs, axis=0)
    return arr[:, 0], arr[:, 1]


def policy_agreement(mdp: MDP, demos, policy: np.ndarray) -> float:
    """Mean over demonstrated pairs of pi(s, a_demo): the expected share of demonstrated
    actions the (possibly stochastic) policy takes."""
    s, a = demonstrated_pairs(mdp, demos)
    return float(np.mean(np.asarray(policy)[s, a]))


def q_agreement(mdp: MDP, demos, Q: np.ndarray) -> tuple[float, float]:
    """(agreement, tie share) of the greedy policy of Q on the demonstrated pairs.

    A demonstrated action among t tied best actions counts 1/t (a greedy policy breaks the tie
    arbitrarily); the tie share is the fraction of demonstrated pairs whose state has tied
    best actions, 1 for w = 0.
    """
    s, a = demonstrated_pairs(mdp, demos)
    Qs = np.asarray(Q)[s]
    tol = TIE_TOL * max(1.0, float(np.abs(Qs).max()) if Qs.size else 1.0)
    best = Qs >= Qs.max(axis=1, keepdims=True) - tol
    n_best = best.sum(axis=1)
    agree = best[np.arange(s.size), a] / n_best
    return float(agree.mean()), float(np.mean(n_best > 1))


def assess(objective: float, converged: bool, agreement: float, *, expert_set_regret: float | None = None,
           ties: float = 0.0, weights: np.ndarray | None = None, threshold: float = AGREEMENT_THRESHOLD,
           explained: float | None = None, value: float | None = None) -> Trust:
    """Build a :class:`Trust` and list the reasons it fails (agreement below ``threshold``,
    zero weights, ties on more than half the demonstrated pairs). With ``value`` (the
    :func:`value_agreement`) the test is that against :data:`VALUE_AGREEMENT_THRESHOLD`; else
    with ``explained`` (the :func:`explained_agreement`) that against ``threshold``.
    Convergence is reported, not warned about: the paper's subgradient method has no
    convergence test."""
    reasons = []
    degenerate = False
    if weights is not None and not np.any(np.asarray(weights) != 0):
        degenerate = True
        reasons.append("the learned weights are zero, so every policy is optimal for them")
    elif ties > 0.5:
        degenerate = True
        reasons.append(f"the learned reward ties the best actions on {ties:.0%} of the demonstrated pairs")
    reasons += _agreement_reasons(agreement, explained, value, threshold)
    return Trust(float(objective), bool(converged), float(agreement), expert_set_regret, degenerate, tuple(reasons),
                 None if explained is None else float(explained), None if value is None else float(value))


_AGREEMENT_REASON = "the learned policy"
_VALUE_REASON = "the learned reward rates"


def _agreement_reasons(agreement: float, explained: float | None, value: float | None, threshold: float) -> list[str]:
    if value is not None:
        if value >= VALUE_AGREEMENT_THRESHOLD:
            return []
        return [f"{_VALUE_REASON} only {value:.0%} of the demonstrated actions within "
                f"{VALUE_TOLERANCE:g} step's reward of its best action (threshold {VALUE_AGREEMENT_THRESHOLD:.0%}; "
                f"the policy takes {agreement:.0%} of them): the reward does not explain the demonstrations"]
    if explained is None:
        if agreement >= threshold:
            return []
        return [f"{_AGREEMENT_REASON} takes only {agreement:.0%} of the demonstrated actions "
                f"(threshold {threshold:.0%}): the model does not explain the demonstrations under "
                "any reward the learner found"]
    if explained >= threshold:
        return []
    return [f"{_AGREEMENT_REASON} reproduces only {explained:.0%} of the demonstrated transitions "
            f"(threshold {threshold:.0%}; it takes {agreement:.0%} of the demonstrated actions): it does not "
            "drive as the demonstrator did"]


def reassess(trust: Trust, mdp: MDP, demos, policy: np.ndarray, weights: np.ndarray | None = None,
             threshold: float = AGREEMENT_THRESHOLD) -> Trust:
    """``trust`` judged by what the model can tell apart: by the :func:`value_agreement` of
    ``weights`` (a reward learner's, nonzero) or else by the :func:`explained_agreement` of
    ``policy``, instead of the action agreement. The same report, its agreement reason (if
    any) replaced; the degeneracy reasons kept."""
    explained = explained_agreement(mdp, demos, policy)
    value = value_agreement(mdp, demos, weights) if weights is not None and np.any(weights) else None
    kept = tuple(r for r in trust.reasons if not r.startswith((_AGREEMENT_REASON, _VALUE_REASON)))
    return replace(trust, reasons=kept + tuple(_agreement_reasons(trust.agreement, explained, value, threshold)),
                   explained_agreement=explained, value_agreement=value)


def value_agreement(mdp: MDP, demos, w: np.ndarray, plan: Plan | None = None,
                    tolerance: float = VALUE_TOLERANCE) -> float:
    """Share of demonstrated pairs (s, a) whose action the reward ``w`` rates within
    ``tolerance`` steps of its reward of the best action: max_b Q(s, b) - Q(s, a) <=
    tolerance * max |r| (Eq. 1's Q of the exact optimum, ``plan`` if already solved).

    1 when every demonstrated action is optimal for ``w``, also where the greedy policy breaks
    ties or picks an equivalent action; scale-free. ValueError for w = 0, which rates every
    action equal (see :func:`assess`'s degeneracy test)."""
    w = np.asarray(w, dtype=float)
    r_scale = float(np.abs(mdp.F @ w).max()) if np.any(w) else 0.0
    if r_scale == 0.0:
        raise ValueError("value_agreement needs a reward that is not zero everywhere")
    Q = np.asarray((solve(mdp, w) if plan is None else plan).Q)
    s, a = demonstrated_pairs(mdp, demos)
    gap = Q[s].max(axis=1) - Q[s, a]
    return float(np.mean(gap <= tolerance * r_scale))


def transition_credit(mdp: MDP, demos) -> np.ndarray:
    """(N, A) credit of each action at each demonstrated pair (the pairs in order, as
    :func:`demonstrated_pairs`): how well it explains the observed transition.

    A pair (s, a) followed in its trajectory by state s' gives action b the credit
    T(s, b, s') / max_c T(s, c, s'): 1 for the actions that make the observed successor most
    likely, the likelihood ratio against them for the others. The demonstrated action always
    gets 1 (its label is evidence too, and in a noisy model an observed slip must not count
    against it). A trajectory's last pair, and a transition the model gives probability 0
    under every action, show nothing beyond the label: only the demonstrated action gets 1.
    """
    trajs = mdp.check_demonstrations(demos)
    A = mdp.n_actions
    arr = np.concatenate(trajs, axis=0)
    s, a = arr[:, 0], arr[:, 1]
    credit = np.zeros((s.size, A))
    has_next = np.concatenate([np.r_[np.ones(len(t) - 1, dtype=bool), False] for t in trajs])
    nxt = np.concatenate([np.r_[t[1:, 0], -1] for t in trajs])
    idx = np.flatnonzero(has_next)
    if idx.size:
        rows = (s[idx, None] * A + np.arange(A)[None, :]).ravel()
        p = np.asarray(mdp.T[rows, np.repeat(nxt[idx], A)]).reshape(idx.size, A)
        best = p.max(axis=1, keepdims=True)
        seen = best[:, 0] > 0
        credit[idx[seen]] = p[seen] / best[seen]
    credit[np.arange(s.size), a] = 1.0
    return credit


def explained_agreement(mdp: MDP, demos, policy: np.ndarray) -> float:
    """Mean over demonstrated pairs of sum_b pi(s, b) credit(b) (:func:`transition_credit`):
    the share of demonstrated transitions the (possibly stochastic) policy explains as well
    as the action that explains it best, using the model and the demonstrations only.

    Equal to :func:`policy_agreement` where every action leads to its own successors
    (deterministic moves); above it where several actions explain the same step, as when a
    continuous command is discretised to one of several actions with the same outcome."""
    s, _ = demonstrated_pairs(mdp, demos)
    return float(np.mean(np.sum(np.asarray(policy)[s] * transition_credit(mdp, demos), axis=1)))


def explained_q_agreement(mdp: MDP, demos, Q: np.ndarray) -> float:
    """:func:`explained_agreement` of the greedy policy of ``Q`` (S, A), tied best actions
    sharing the state evenly as in :func:`q_agreement`."""
    s, _ = demonstrated_pairs(mdp, demos)
    Qs = np.asarray(Q)[s]
    tol = TIE_TOL * max(1.0, float(np.abs(Qs).max()) if Qs.size else 1.0)
    best = Qs >= Qs.max(axis=1, keepdims=True) - tol
    shares = best / best.sum(axis=1, keepdims=True)
    return float(np.mean(np.sum(shares * transition_credit(mdp, demos), axis=1)))


def policy_trust(mdp: MDP, demos, policy: np.ndarray, learner: str, *, objective: float = float("nan"),
                 converged: bool = True, stacklevel: int = 3) -> Trust:
    """The trust report of a learner that returns a policy and no reward (LPAL on a
    generaliser's counts, a generaliser alone): the share of demonstrated transitions
    ``policy`` reproduces (:func:`explained_agreement`) against :data:`AGREEMENT_THRESHOLD`;
    warns (:class:`TrustWarning`) below it."""
    trust = assess(objective, converged, policy_agreement(mdp, demos, policy),
                   explained=explained_agreement(mdp, demos, policy))
    warn_if_untrusted(trust, learner, stacklevel=stacklevel + 1)
    return trust


def warn_if_untrusted(trust: Trust, learner: str, *, stacklevel: int = 3) -> None:
    """Emit a :class:`TrustWarning` naming the learner and every reason, if there is one."""
    if trust.reasons:
        warnings.warn(untrusted_message(trust, learner), TrustWarning, stacklevel=stacklevel)


def untrusted_message(trust: Trust, learner: str) -> str:
    """The warning text of an untrusted report: the learner and every reason."""
    return f"{learner}: result not to be trusted: " + "; ".join(trust.reasons)


def expert_set_regret(mdp: MDP, w: np.ndarray, fixed, free: Plan | None = None) -> float | None:
    """Per-step value the best policy in G_piE (Eq. 18, the states of ``fixed`` forced) loses
    against the optimum under the learned reward ``w``, over the reward's scale; None for
    w = 0. Exact plans (``free``: the optimum if already solved), also for MaxEnt IRL, whose
    soft values would credit the fixed rows an entropy bonus no free row earns."""
    r_scale = float(np.abs(mdp.F @ w).max()) if np.any(w) else 0.0
    if r_scale == 0.0:
        return None
    free = solve(mdp, w) if free is None else free
    consistent = solve(mdp, w, fixed=fixed, init=free)
    return (free.value - consistent.value) * (1.0 - mdp.gamma) / r_scale
