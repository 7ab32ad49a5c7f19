"""experiments.styles.aliases: actions with identical transition and feature rows, and the margin without them."""

import numpy as np

import learning
import models
from experiments.styles.aliases import alias_classes, alias_free_margin, tied_pairs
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
    rep = alias_classes(_three_action_mdp(False))
    assert rep[0].tolist() == [0, 1, 0]
    assert rep[1].tolist() == [0, 0, 0]  # every action of the absorbing state is the same
    assert alias_classes(_three_action_mdp(True))[0].tolist() == [0, 1, 2]


def test_margin_charges_only_what_is_not_an_alias_of_the_demonstrated_action():
    mdp = _three_action_mdp(False)
    demos = [[(0, 2), (1, 1)]]
    l = alias_free_margin(mdp, demos, alias_classes(mdp)).reshape(2, 3)
    np.testing.assert_array_equal(l[0], [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(l[1], [0.0, 0.0, 0.0])
    # Eq. 9 as the learners have it charges both other actions
    np.testing.assert_array_equal(deviation_cost(mdp, demos)[0], [1.0, 1.0, 0.0])


def test_an_alias_is_always_tied_and_counted_as_one():
    dom = racetrack(models.load_track("tiny"))
    mdp = dom.mdp
    rep = alias_classes(mdp)
    s = int(np.flatnonzero((rep != np.arange(mdp.n_actions)).any(axis=1))[0])
    a = int(np.flatnonzero(rep[s] != np.arange(mdp.n_actions))[0])
    tied, aliased = tied_pairs(mdp, dom.weights, np.array([[s, a]]), rep)
    # under any reward the alias's Q equals the demonstrated action's
    assert aliased >= 1 and tied >= aliased
