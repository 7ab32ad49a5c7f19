"""The trust checks that judge by what the model can tell apart (learning.trust): the
explained agreement (successor likelihood) and the value agreement (the learned reward's
Q-gap of the demonstrated actions), and reassess(), which apprentice race's trust column uses."""

import warnings

import numpy as np
import pytest

import learning
from experiments import registry
from experiments.mujoco.job import learned_trust
from learning.domains import gridworld
from learning.trust import (AGREEMENT_THRESHOLD, VALUE_AGREEMENT_THRESHOLD, assess, explained_agreement,
                            explained_q_agreement, policy_agreement, reassess, transition_credit, value_agreement)


def _twins(gamma: float = 0.9) -> learning.MDP:
    """Two states; actions 0 and 1 both move 0 -> 1 with probability 0.8 (stay 0.2), action 2
    stays; state 1 is absorbing and pays 1 (state feature). Actions 0 and 1 are two labels of
    one move, as a discretised continuous command can be."""
    T = np.zeros((2, 3, 2))
    T[0, 0] = T[0, 1] = [0.2, 0.8]
    T[0, 2] = [1.0, 0.0]
    T[1, :, 1] = 1.0
    return learning.MDP(T, np.array([[0.0], [1.0]]), np.array([1.0, 0.0]), gamma)


def test_transition_credit_is_the_likelihood_ratio_against_the_best_action():
    mdp = _twins()
    demos = [[(0, 0), (0, 1), (1, 2)]]  # 0 -> 0 (a stay), 0 -> 1, then the last pair
    credit = transition_credit(mdp, demos)
    # step 0: s' = 0 has probability 0.2 under actions 0 and 1, 1.0 under action 2; the label 0 keeps 1
    np.testing.assert_allclose(credit[0], [1.0, 0.2, 1.0])
    # step 1: s' = 1 has 0.8 under actions 0 and 1, 0 under action 2
    np.testing.assert_allclose(credit[1], [1.0, 1.0, 0.0])
    # the last pair has no successor: only its label
    np.testing.assert_allclose(credit[2], [0.0, 0.0, 1.0])


def test_an_equivalent_label_agrees_by_transition_not_by_action():
    mdp = _twins()
    demos = [[(0, 0), (1, 0)], [(0, 0), (1, 0)]]
    takes_1 = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])  # the twin of every demonstrated move at state 0
    assert policy_agreement(mdp, demos, takes_1) == pytest.approx(0.5)
    assert explained_agreement(mdp, demos, takes_1) == pytest.approx(1.0)
    stays = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # action 2 never makes the move the demos made
    assert explained_agreement(mdp, demos, stays) == pytest.approx(0.5)


def test_explained_agreement_is_at_least_the_action_agreement_and_shares_ties_as_q_agreement():
    d = gridworld(8, 4, seed=0)
    expert = learning.plan(d.mdp, d.weights)
    demos = learning.sample_trajectories(d.mdp, np.full_like(expert, 0.25), 5, 30, seed=3)
    uniform = np.full_like(expert, 0.25)
    assert explained_agreement(d.mdp, demos, uniform) > policy_agreement(d.mdp, demos, uniform) == pytest.approx(0.25)
    Q = learning.solve(d.mdp, d.weights).Q
    assert explained_q_agreement(d.mdp, demos, np.zeros_like(Q)) == pytest.approx(
        explained_agreement(d.mdp, demos, uniform))  # w = 0: every action tied, shared evenly
    assert explained_q_agreement(d.mdp, demos, Q) >= learning.trust.q_agreement(d.mdp, demos, Q)[0]


def test_value_agreement_counts_gaps_within_one_step_of_reward():
    mdp = _twins(gamma=0.9)
    # Q(0, stay) = 0.9 V(0), Q(0, go) = 0.9 (0.2 V(0) + 0.8 V(1)), V(1) = 10: the stay loses 0.8 * 0.9 * (10 - V(0))
    V0 = 0.9 * 0.8 * 10 / (1 - 0.9 * 0.2)
    gap = 0.9 * 0.8 * (10 - V0)
    assert 0.5 < gap < 1.0  # less than one step's reward (max |r| = 1), more than half of one
    demos = [[(0, 2), (0, 0), (1, 0)]]
    assert value_agreement(mdp, demos, np.array([1.0])) == pytest.approx(1.0)
    assert value_agreement(mdp, demos, np.array([1.0]), tolerance=0.5) == pytest.approx(2 / 3)
    assert value_agreement(mdp, demos, np.array([3.0]), tolerance=0.5) == pytest.approx(2 / 3)  # scale-free
    with pytest.raises(ValueError, match="not zero"):
        value_agreement(mdp, demos, np.array([0.0]))


def test_reassess_replaces_the_agreement_reason_and_keeps_degeneracy():
    mdp = _twins()
    demos = [[(0, 0), (1, 0)]] * 3
    takes_1 = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    low = assess(1.0, True, 0.0)
    assert not low.trusted
    judged = reassess(low, mdp, demos, takes_1, np.array([1.0]))
    assert judged.trusted and judged.value_agreement == pytest.approx(1.0)
    assert judged.explained_agreement == pytest.approx(1.0) and judged.agreement == low.agreement
    zero = assess(1.0, True, 0.0, weights=np.zeros(1))
    judged = reassess(zero, mdp, demos, takes_1, np.zeros(1))
    assert judged.degenerate and len(judged.reasons) == 1 and "zero" in judged.reasons[0]
    stays = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])  # neither the move nor the last label
    judged = reassess(assess(1.0, True, 0.0), mdp, demos, stays)  # no reward: by the transitions
    assert not judged.trusted and judged.value_agreement is None
    assert judged.explained_agreement == 0.0 and "reproduces only 0%" in judged.reasons[0]


def _noisy_demonstrator(seed: int):
    """A 16x16 gridworld demonstrator that takes a uniformly random action 30 % of the time."""
    d = gridworld(16, 16, seed=0)
    expert = learning.plan(d.mdp, d.weights)
    clean = learning.sample_trajectories(d.mdp, expert, 10, 50, seed=seed)
    noisy = learning.sample_trajectories(d.mdp, 0.7 * expert + 0.3 / 4, 10, 50, seed=seed)
    return d, expert, clean, noisy


def test_race_trust_warns_on_a_demonstrator_random_30_percent_of_the_time_and_not_on_the_clean_one():
    """With l = 0 off the demonstrations bootstrapped MMP learns a poor reward from the noisy
    demonstrator (0.63 of the expert): the check must flag it. With the default l = 1 it learns a
    good one from the same demonstrations (0.985): no flag, and none on the clean ones."""
    d, expert, clean, noisy = _noisy_demonstrator(seed=1)
    method = registry.method("bootstrapped-mmp")
    ctx = registry.Context(expert, d.coordinates)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", learning.TrustWarning)
        good, bad = method.learn(d.mdp, clean, ctx), method.learn(d.mdp, noisy, ctx, {"unvisited_cost": 0.0})
        default = method.learn(d.mdp, noisy, ctx)
    e = learning.average_reward(d.mdp, expert, d.weights, 50)
    assert learning.average_reward(d.mdp, bad.policy, d.weights, 50) / e < 0.8
    assert learning.average_reward(d.mdp, default.policy, d.weights, 50) / e >= 0.95
    assert learned_trust(default, d.mdp, noisy, method.key)[1] == []
    trust, messages = learned_trust(good, d.mdp, clean, method.key)
    assert trust.trusted and messages == [] and trust.value_agreement >= VALUE_AGREEMENT_THRESHOLD
    trust, messages = learned_trust(bad, d.mdp, noisy, method.key)
    assert trust.value_agreement < VALUE_AGREEMENT_THRESHOLD
    assert len(messages) == 1 and messages[0].startswith("bootstrapped_mmp: result not to be trusted: the learned reward")
    # the bare action agreement cannot tell them apart so sharply: both near or above one half
    assert bad.trust.agreement >= AGREEMENT_THRESHOLD - 0.05
