"""experiments.styles.basins: its default row is bootstrapped MMP's own fit."""

import warnings

import numpy as np

import learning
import models
from experiments.styles.basins import _path_from, _problem
from experiments.styles.demonstrator import style_domain, style_plan
from learning import margin
from learning.domains.racetrack import racetrack
from learning.domains.racetrack_styles import load_style


def test_default_start_path_is_the_learners_fit_and_the_true_start_is_a_valid_linearisation():
    dom = style_domain(racetrack(models.load_track("tiny")), load_style("cautious"))
    plan = style_plan(dom)
    demos = learning.sample_trajectories(dom.mdp, plan, 1, 8, seed=3)
    trajs = dom.mdp.check_demonstrations(demos)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", learning.TrustWarning)
        learned = learning.bootstrapped_mmp(dom.mdp, demos)
    prob = _problem(dom.mdp, trajs)
    fit = _path_from(prob, margin._start(prob))
    # with more features than margin._MULTI_START_FEATURES the learner's fit has this one start
    assert dom.mdp.n_features > margin._MULTI_START_FEATURES
    np.testing.assert_allclose(fit.w, learned.weights, rtol=0, atol=1e-9)
    assert fit.rho == learned.info["rho"]
    u = dom.weights * prob.scale
    value, v, c = prob.expert(u)
    # the expert side's linearisation at u touches V_E there: V_E(u) = u.v + c
    assert abs(value - (u @ v + c)) <= 1e-9 * max(1.0, abs(value))


def test_tied_steps_counts_demonstrated_actions_the_reward_does_not_strictly_prefer():
    from experiments.styles.ties import tied_steps

    # state 1 is the rewarding one; in state 0 only action 0 gets there, in state 1 actions 0 and
    # 1 stay there (a tie) and action 2 leaves
    T = np.zeros((2, 3, 2))
    T[0, 0, 1] = T[0, 1, 0] = T[0, 2, 0] = 1.0
    T[1, 0, 1] = T[1, 1, 1] = T[1, 2, 0] = 1.0
    mdp = learning.MDP(T, np.array([[0.0], [1.0]]), np.array([1.0, 0.0]), 0.9)
    w = np.array([1.0])
    assert tied_steps(mdp, w, np.array([[0, 0]])) == 0  # the unique best action
    assert tied_steps(mdp, w, np.array([[0, 0], [1, 0], [1, 1]])) == 2  # 0 and 1 do the same in state 1
    assert tied_steps(mdp, w, np.array([[0, 1]])) == 1  # a worse action is not preferred either
