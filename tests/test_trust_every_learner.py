"""Every method of the registry reports whether it can be trusted, and warns under the rule
of learning.trust: MaxEnt IRL (Monte Carlo and bootstrapped), LPAL on generalised counts,
the generalisers alone."""

import warnings

import numpy as np
import pytest

import learning
from experiments import registry
from learning import AGREEMENT_THRESHOLD, TrustWarning
from learning.domains import gridworld


def _clean():
    d = gridworld(8, 4, seed=0)
    expert = learning.plan(d.mdp, d.weights)
    return d, expert, learning.sample_trajectories(d.mdp, expert, 10, 50, seed=1000)


def _random_actions():
    """Demonstrations whose actions are drawn at random: no reward explains them."""
    d = gridworld(8, 4, seed=2)
    rng = np.random.default_rng(0)
    demos = [[(int(s), int(rng.integers(4))) for s in rng.integers(0, 64, 30)] for _ in range(5)]
    return d, learning.plan(d.mdp, d.weights), demos


@pytest.mark.parametrize("name", sorted(registry.METHODS))
def test_every_method_reports_trust_and_stays_quiet_on_expert_demonstrations(name):
    d, expert, demos = _clean()
    with warnings.catch_warnings():
        warnings.simplefilter("error", TrustWarning)
        out = registry.method(name).learn(d.mdp, demos, registry.Context(expert, d.coordinates))
    assert out.trust is not None and out.trust.trusted
    assert out.trust.agreement >= AGREEMENT_THRESHOLD


@pytest.mark.parametrize("name", ["maxent-irl", "bootstrapped-maxent-irl", "lpal+knn", "lpal+regression",
                                  "lpal+soft-local-homomorphism", "lpal+complete-policy"])
def test_a_method_whose_policy_disagrees_with_the_demonstrations_warns(name):
    d, expert, demos = _random_actions()
    with pytest.warns(TrustWarning, match=name.replace('+', '.').replace('-', '[-_]') + '.*demonstrated actions'):
        out = registry.method(name).learn(d.mdp, demos, registry.Context(expert, d.coordinates))
    assert not out.trust.trusted and out.trust.agreement < AGREEMENT_THRESHOLD


def test_a_generaliser_alone_is_judged_by_the_actions_it_copies():
    """k-NN reproduces the demonstrated states' empirical action mixture, so even on random
    actions it takes as many of them as a policy can (no reward is claimed to explain them)."""
    d, expert, demos = _random_actions()
    out = registry.KNN.learn(d.mdp, demos, registry.Context(expert, d.coordinates))
    pi, visited = learning.empirical_policy(d.mdp, demos)
    assert out.trust.agreement == pytest.approx(learning.trust.policy_agreement(d.mdp, demos, pi))
    assert np.isnan(out.trust.objective)


@pytest.mark.parametrize("policy", ["soft", "greedy"])
def test_maxent_trust_fields(policy):
    d, expert, demos = _clean()
    plain = learning.maxent_irl(d.mdp, demos, policy=policy)
    boot = learning.bootstrapped_maxent_irl(d.mdp, demos, policy=policy)
    for res in (plain, boot):
        assert res.trust.objective == res.objective[-1]
        assert res.converged == res.info["converged"] is True
        assert 0.0 < res.info["expected_agreement"] <= 1.0
    assert plain.trust.expert_set_regret is None
    # the best policy in G_piE loses little under the learned reward: the demonstrations are optimal
    assert 0.0 <= boot.trust.expert_set_regret < 0.05
    if policy == "soft":  # judged by its most probable action, which it takes with probability < 1
        assert plain.trust.agreement > plain.info["expected_agreement"]


def test_maxent_without_demonstrations_makes_no_trust_report():
    d, expert, demos = _clean()
    res = learning.maxent_irl(d.mdp, expert_features=learning.feature_expectations(d.mdp, expert))
    assert res.trust is None


def test_the_trust_report_does_not_change_what_maxent_learns():
    d, expert, demos = _random_actions()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TrustWarning)
        a = learning.bootstrapped_maxent_irl(d.mdp, demos)
    from learning import maxent

    def no_trust(*args, **kwargs):
        return learning.Trust(0.0, True, 1.0), 1.0

    mp = pytest.MonkeyPatch()
    mp.setattr(maxent, "_trust", no_trust)
    try:
        b = learning.bootstrapped_maxent_irl(d.mdp, demos)
    finally:
        mp.undo()
    np.testing.assert_array_equal(a.weights, b.weights)
    np.testing.assert_array_equal(a.policy, b.policy)
