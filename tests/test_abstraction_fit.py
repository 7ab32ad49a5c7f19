"""abstraction.fit and abstraction.demonstration_model: the fit figures, the inverse model's rule,
the pooled rows and the observed prior, on hand-made models and on the tiny track."""

import numpy as np
import pytest
import scipy.sparse as sp

import abstraction
import sim
from abstraction.demonstration_model import demonstration_model, merge_rows
from abstraction.fit import (
    DemonstratedSteps, demonstrated_steps, demonstration_fit, full_fit, infer_actions, outcome_probabilities,
)
from sim.controllers import CenterlineDriver


def _steps(states, outcomes, commands, n_states=2):
    n = len(states)
    return DemonstratedSteps(np.array(states), np.zeros((n, 4)), np.array(outcomes), np.array(commands),
                             np.zeros(n, dtype=np.int64), n_states, True)


def _model():
    """Two states, five actions, outcomes coded over 2S+1 = 5 columns."""
    P = np.zeros((10, 5))
    P[0:5, 0] = 1.0  # state 0: every action stays on road in state 0 ...
    P[1] = [0.0, 1.0, 0.0, 0.0, 0.0]  # ... except action 1, which moves to state 1
    P[2] = [0.5, 0.5, 0.0, 0.0, 0.0]  # action 2: either
    P[5:10, 4] = 1.0  # state 1: every action finishes
    return sp.csr_matrix(P)


def test_inverse_model_picks_the_best_action_keeps_the_command_on_ties_and_when_nothing_explains():
    P = _model()
    # step 0: 0 -> 1 commanded 0: action 1 explains it (P = 1), action 2 half
    # step 1: 0 -> 0 commanded 3: actions 0, 3, 4 tie at 1; the command is among them
    # step 2: 0 -> 0 commanded 1: action 1 gives 0; actions 0/3/4 tie, lowest index wins
    # step 3: 1 -> wall contact in state 0 (code S + 0 = 2): no action explains it
    steps = _steps([0, 0, 0, 1], [1, 0, 0, 2], [0, 3, 1, 4])
    inf = infer_actions(P, steps)
    assert inf.actions.tolist() == [1, 3, 0, 4]
    assert inf.explained.tolist() == [True, True, True, False]
    assert inf.agreement == pytest.approx(0.5)
    assert inf.summary()["unexplained_share"] == pytest.approx(0.25)


def test_fit_figures_are_the_likelihood_of_the_assigned_actions():
    P = _model()
    steps = _steps([0, 0, 1], [1, 0, 4], [2, 1, 0])
    fit = demonstration_fit(P, steps)  # command actions: P = 0.5, 0, 1
    assert fit.zero_share == pytest.approx(1 / 3)
    assert fit.zero_share_every_action == 0.0
    assert fit.log_likelihood_per_step == pytest.approx(np.log(0.5) / 2)
    best = demonstration_fit(P, steps, infer_actions(P, steps).actions)
    assert best.zero_share == 0.0 and best.log_likelihood_per_step == 0.0


def test_merge_rows_pools_counts_and_leaves_untouched_rows():
    P_u = sp.csr_matrix(np.array([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0]]))
    visited = sp.csr_matrix(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]]))
    observed = sp.csr_matrix(np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]]))
    P = merge_rows(P_u, np.array([4.0, 4.0]), visited, observed).toarray()
    np.testing.assert_allclose(P[0], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(P[1], [(2 + 2) / 8, 2 / 8, 2 / 8])


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    env = sim.RacetrackEnv("tiny")
    _, report = abstraction.estimate_model(env, samples=10, seed=0, cache_dir=None, holdout_pairs=0)
    cont = sim.RacetrackEnv("tiny", action_mode="continuous")
    trajs = sim.drive(cont, CenterlineDriver(cont.track, continuous=True), episodes=3, seed=5)
    yield env, report, trajs, tmp_path_factory.mktemp("cache")
    env.close()
    cont.close()


def test_demonstrated_steps_code_the_outcomes(tiny):
    env, _, trajs, _ = tiny
    disc = abstraction.Discretizer.for_env(env)
    steps = demonstrated_steps(trajs, disc)
    assert steps.size == sum(t.steps for t in trajs) and steps.continuous_commands
    S = disc.n_states
    first = trajs[0]
    assert steps.states[0] == disc(first.states[0])
    assert steps.outcomes[first.steps - 1] == (2 * S if first.finish[-1] else disc(first.states[-1]))
    pairs = steps.pairs()
    assert pairs == abstraction.discretize_demonstrations(trajs, disc)


def test_demonstration_model_explains_every_demonstrated_transition(tiny):
    env, report, trajs, cache = tiny
    disc = abstraction.Discretizer.for_env(env)
    steps = demonstrated_steps(trajs, disc)
    mdp, rep = demonstration_model(env, report.domain, report, trajs, rollouts=10, seed=1, cache_dir=cache)
    P = outcome_probabilities(rep.domain.dynamics)
    np.testing.assert_allclose(np.asarray(P.sum(axis=1)).ravel(), 1.0)
    assert demonstration_fit(P, steps, rep.actions).zero_share == 0.0
    # only the rows of visited states change
    P_u = outcome_probabilities(report.domain.dynamics)
    changed = np.flatnonzero(abs(P - P_u).sum(axis=1).A.ravel() > 1e-12)
    assert set(changed // 5) <= set(np.unique(steps.states).tolist())
    again, rep2 = demonstration_model(env, report.domain, report, trajs, rollouts=10, seed=1, cache_dir=cache)
    assert rep2.cached and not rep.cached
    assert abs(again.T - mdp.T).max() == 0
    np.testing.assert_array_equal(rep2.actions, rep.actions)


def test_without_rollouts_or_prior_the_model_is_the_uniform_estimate(tiny):
    env, report, trajs, _ = tiny
    mdp, rep = demonstration_model(env, report.domain, report, trajs, rollouts=0, observed_weight=0, cache_dir=None)
    assert abs(mdp.T - report.domain.mdp.T).max() == 0
    assert rep.rollouts == 0


def test_visited_holdout_tv_is_measured(tiny):
    env, report, trajs, _ = tiny
    steps = demonstrated_steps(trajs, abstraction.Discretizer.for_env(env))
    fit = full_fit(env, outcome_probabilities(report.domain.dynamics), steps, holdout_samples=20, seed=0)
    assert fit.visited_holdout_pairs == fit.visited_pairs and 0.0 <= fit.visited_holdout_floor <= fit.visited_holdout_tv <= 1.0


def test_demonstration_model_rejects_bad_options(tiny):
    env, report, trajs, _ = tiny
    with pytest.raises(ValueError, match="actions must be one of"):
        demonstration_model(env, report.domain, report, trajs, actions="guess", cache_dir=None)
    with pytest.raises(ValueError, match="rollouts"):
        demonstration_model(env, report.domain, report, trajs, rollouts=-1, cache_dir=None)
    with pytest.raises(ValueError, match="no decision step"):
        demonstrated_steps([trajs[0].__class__(**{**trajs[0].__dict__, "states": trajs[0].states[:1],
                                                   "commands": trajs[0].commands[:0], "rewards": trajs[0].rewards[:0]})],
                           abstraction.Discretizer.for_env(env))


def test_a_corrupt_demonstration_model_cache_is_recomputed(tiny, tmp_path):
    env, report, trajs, _ = tiny
    _, rep = demonstration_model(env, report.domain, report, trajs, rollouts=5, cache_dir=tmp_path)
    rep.cache_path.write_bytes(rep.cache_path.read_bytes()[:100])  # truncated
    again, rep2 = demonstration_model(env, report.domain, report, trajs, rollouts=5, cache_dir=tmp_path)
    assert not rep2.cached and rep2.cache_path.is_file()
    np.testing.assert_array_equal(rep2.actions, rep.actions)
    assert list(tmp_path.glob("*.corrupt"))
