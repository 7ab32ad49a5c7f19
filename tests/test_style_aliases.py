"""Action aliases (learning.MDP.action_aliases), MMP's margin without them, and the styles diagnostic."""

import warnings

import numpy as np

import learning
import models
from experiments.styles.aliases import tied_pairs
from learning.domains.racetrack import racetrack
from learning.mmp import deviation_cost


def _three_action_mdp(feature_tells_apart: bool) -> learning.MDP:
    # state 0: actions 0 and 2 both move to state 1, action 1 stays; state 1 absorbs
    T = np.zeros((2, 3, 2))
    T[0, 0, 1] = T[0, 2, 1] = 1.0
    T[0, 1, 0] = 1.0
    T[1, :, 1] = 1.0
    F = np.zeros((2, 3, 2))
    F[1, :, 0] = 1.0
    if feature_tells_apart:
        F[0, 2, 1] = 1.0
    return learning.MDP(T, F, np.array([1.0, 0.0]), 0.9)


def test_aliases_need_equal_transitions_and_features():
    rep = _three_action_mdp(False).action_aliases
    assert rep[0].tolist() == [0, 1, 0]
    assert rep[1].tolist() == [0, 0, 0]  # every action of the absorbing state is the same
    assert _three_action_mdp(True).action_aliases[0].tolist() == [0, 1, 2]


def test_margin_charges_only_what_is_not_an_alias_of_the_demonstrated_action():
    mdp = _three_action_mdp(False)
    demos = [[(0, 2), (1, 1)]]
    l = deviation_cost(mdp, demos, aliases=True)
    np.testing.assert_array_equal(l[0], [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(l[1], [0.0, 0.0, 0.0])
    # Eq. 9 as written charges both other actions
    np.testing.assert_array_equal(deviation_cost(mdp, demos)[0], [1.0, 1.0, 0.0])
    # a mixed demonstration: half the mass on the alias class {0, 2}
    np.testing.assert_array_equal(deviation_cost(mdp, [[(0, 2)], [(0, 1)]], aliases=True)[0], [0.5, 0.5, 0.5])


def test_without_aliases_the_learners_are_unchanged():
    # a random MDP: every (s, a) has its own transition row, so nothing is an alias
    rng = np.random.default_rng(4)
    S, A, k = 12, 3, 4
    T = rng.dirichlet(np.full(S, 0.3), size=(S, A))
    mdp = learning.MDP(T, rng.random((S, A, k)), np.full(S, 1.0 / S), 0.9)
    assert np.all(mdp.action_aliases == np.arange(A))
    demos = learning.sample_trajectories(mdp, learning.plan(mdp, rng.standard_normal(k)), 3, 10, seed=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", learning.TrustWarning)
        for learner in (learning.mmp, learning.bootstrapped_mmp):
            a, b = learner(mdp, demos), learner(mdp, demos, aliases=True)
            assert np.array_equal(a.weights, b.weights) and b.info["aliases"] and not a.info["aliases"]


def test_an_alias_is_always_tied_and_counted_as_one():
    dom = racetrack(models.load_track("tiny"))
    mdp = dom.mdp
    rep = mdp.action_aliases
    s = int(np.flatnonzero((rep != np.arange(mdp.n_actions)).any(axis=1))[0])
    a = int(np.flatnonzero(rep[s] != np.arange(mdp.n_actions))[0])
    tied, aliased = tied_pairs(mdp, dom.weights, np.array([[s, a]]), rep)
    # under any reward the alias's Q equals the demonstrated action's
    assert aliased >= 1 and tied >= aliased


def test_the_learners_problem_takes_the_alias_free_margin():
    from learning.mmp import margin_problem

    dom = racetrack(models.load_track("tiny"))
    demos = learning.sample_trajectories(dom.mdp, learning.plan(dom.mdp, dom.weights), 1, 8, seed=0)
    trajs = dom.mdp.check_demonstrations(demos)
    with_aliases = margin_problem(dom.mdp, trajs, expert_set="hard", aliases=True).l
    np.testing.assert_array_equal(with_aliases, deviation_cost(dom.mdp, trajs, aliases=True).reshape(-1))
    assert np.any(with_aliases != margin_problem(dom.mdp, trajs, expert_set="hard").l)
