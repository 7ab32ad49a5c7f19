"""Whether a learner's output can be trusted: agreement with the demonstrations, degeneracy.

A learned reward is only as good as the demonstrations it explains. Two checks need no true
reward: the share of demonstrated (state, action) pairs the learned policy takes (the
*action agreement*), and whether the learned weights single out a policy at all (w = 0, or
any w under which the demonstrated states' actions tie, makes every policy optimal).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .mdp import MDP
from .planning import Plan, solve

# Below this action agreement a learner warns: a policy that takes fewer than half of the
# demonstrated actions does not reproduce the demonstrator. Agreement below 1 is normal where
# the demonstrator broke ties between equally good actions (an 8x8 gridworld with 4 reward
# regions: 0.74 for a policy worth the expert's reward), so the threshold sits well below it;
# a uniformly random choice among A actions agrees on 1 / A.
AGREEMENT_THRESHOLD = 0.5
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
    why the result is not to be trusted (empty if it is).
    """

    objective: float
    converged: bool
    agreement: float
    expert_set_regret: float | None = None
    degenerate: bool = False
    reasons: tuple[str, ...] = ()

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
           ties: float = 0.0, weights: np.ndarray | None = None, threshold: float = AGREEMENT_THRESHOLD) -> Trust:
    """Build a :class:`Trust` and list the reasons it fails (agreement below ``threshold``,
    zero weights, ties on more than half the demonstrated pairs). Convergence is reported, not
    warned about: the paper's subgradient method has no convergence test."""
    reasons = []
    degenerate = False
    if weights is not None and not np.any(np.asarray(weights) != 0):
        degenerate = True
        reasons.append("the learned weights are zero, so every policy is optimal for them")
    elif ties > 0.5:
        degenerate = True
        reasons.append(f"the learned reward ties the best actions on {ties:.0%} of the demonstrated pairs")
    if agreement < threshold:
        reasons.append(f"the learned policy takes only {agreement:.0%} of the demonstrated actions "
                       f"(threshold {threshold:.0%}): the model does not explain the demonstrations under "
                       "any reward the learner found")
    return Trust(float(objective), bool(converged), float(agreement), expert_set_regret, degenerate, tuple(reasons))


def policy_trust(mdp: MDP, demos, policy: np.ndarray, learner: str, *, objective: float = float("nan"),
                 converged: bool = True, stacklevel: int = 3) -> Trust:
    """The trust report of a learner that returns a policy and no reward (LPAL on a
    generaliser's counts, a generaliser alone): the expected share of demonstrated actions
    ``policy`` takes against :data:`AGREEMENT_THRESHOLD`; warns (:class:`TrustWarning`) below it."""
    trust = assess(objective, converged, policy_agreement(mdp, demos, policy))
    warn_if_untrusted(trust, learner, stacklevel=stacklevel + 1)
    return trust


def warn_if_untrusted(trust: Trust, learner: str, *, stacklevel: int = 3) -> None:
    """Emit a :class:`TrustWarning` naming the learner and every reason, if there is one."""
    if trust.reasons:
        warnings.warn(f"{learner}: result not to be trusted: " + "; ".join(trust.reasons),
                      TrustWarning, stacklevel=stacklevel)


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
