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
