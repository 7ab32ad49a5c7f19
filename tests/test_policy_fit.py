"""learning.policy_fit: the goodness-of-fit test of demonstrations under a policy in the model."""

import numpy as np
import pytest

import learning
from learning import MDP, policy_fit
from learning.policy_fit import FIT_ALPHA, FIT_SAMPLES

S, LEFT, STAY, RIGHT = 6, 0, 1, 2


def chain(slip: float = 0.2) -> MDP:
    """A 6-state chain: left / stay / right move one state, but slip to staying with ``slip``."""
    T = np.zeros((S, 3, S))
    for s in range(S):
        for a, step in ((LEFT, -1), (STAY, 0), (RIGHT, 1)):
            t = min(max(s + step, 0), S - 1)
            T[s, a, t] += 1.0 - slip
            T[s, a, s] += slip
    return MDP(T, np.eye(S), np.eye(S)[0], 0.9)


def always(action: int, probs=None) -> np.ndarray:
    pi = np.zeros((S, 3))
    pi[:, action] = 1.0
    return pi if probs is None else np.tile(probs, (S, 1))


def test_a_policy_is_rejected_about_alpha_of_the_time_on_its_own_demonstrations():
    mdp = chain()
    pi = always(RIGHT, [0.2, 0.2, 0.6])  # stochastic, so its records spread
    flagged = []
    for seed in range(100):
        demos = learning.sample_trajectories(mdp, pi, 1, 12, seed=seed)
        flagged.append(not policy_fit(mdp, demos, pi, samples=400, seed=1000 + seed).fits)
    # under the null the p-value is uniform: about FIT_ALPHA of the runs (5 of 100) are flagged
    assert 0 <= sum(flagged) <= 12


def test_a_policy_that_stands_still_does_not_explain_demonstrations_that_drive():
    mdp = chain()
    demos = learning.sample_trajectories(mdp, always(RIGHT), 2, 12, seed=3)
    fit = policy_fit(mdp, demos, always(STAY), samples=300)
    assert not fit.fits
    assert fit.p_value == pytest.approx(1.0 / 301)  # no draw is as far from the mean as the demonstrations
    assert "does not drive like the demonstrations" in fit.reason("stand-still")
    assert policy_fit(mdp, demos, always(RIGHT), samples=300).fits  # the policy that drove them fits
    assert policy_fit(mdp, demos, always(RIGHT), samples=300).reason() == ""


def test_the_test_is_reproducible_by_its_seed_and_uses_each_demonstrations_start_and_length():
    mdp = chain()
    pi = always(RIGHT, [0.3, 0.2, 0.5])
    demos = [[(2, RIGHT), (3, RIGHT), (4, STAY)], [(0, RIGHT)] * 2 + [(1, RIGHT)] * 5]
    a, b = policy_fit(mdp, demos, pi, seed=7), policy_fit(mdp, demos, pi, seed=7)
    assert a == b
    assert 0.0 < a.p_value <= 1.0 and a.samples == FIT_SAMPLES
    # a demonstration that starts elsewhere is compared with draws from its own start
    moved = [[(4, RIGHT), (5, RIGHT), (5, STAY)], demos[1]]
    assert policy_fit(mdp, moved, pi, seed=7).p_value != a.p_value


@pytest.mark.parametrize("kwargs, message", [
    ({"samples": 0}, "samples must be an integer >= 1"),
    ({"samples": 10 ** 9}, "samples must be at most"),
    ({"alpha": 1.5}, "alpha must lie in (0, 1)"),
    ({"alpha": 0.0}, "alpha must lie in (0, 1)"),
])
def test_bad_options_are_named(kwargs, message):
    mdp = chain()
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        policy_fit(mdp, [[(0, RIGHT)]], always(RIGHT), **kwargs)


def test_bad_policies_and_demonstrations_are_named():
    mdp = chain()
    with pytest.raises(ValueError, match="policy must have shape"):
        policy_fit(mdp, [[(0, RIGHT)]], np.ones((S, 2)) / 2)
    with pytest.raises(ValueError, match="no demonstrations"):
        policy_fit(mdp, [], always(RIGHT))
    with pytest.raises(ValueError, match="demonstration 0"):
        policy_fit(mdp, [[(S + 3, RIGHT)]], always(RIGHT))
    assert FIT_ALPHA == 0.05
