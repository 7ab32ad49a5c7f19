"""Properties of the learning core on random small MDPs (hypothesis draws sizes, gamma, seeds)."""

import numpy as np
from hypothesis import given, settings, strategies as st

from learning import MDP, evaluate, feature_expectations, occupancy, sample_trajectories, solve
from learning.lpal import bootstrapped_feature_bounds

PROPERTY_SETTINGS = settings(max_examples=40, deadline=None, derandomize=True)


@st.composite
def small_mdps(draw, max_states=6, max_actions=3, max_features=3):
    """A random MDP with sparse-ish rows and its numpy generator (for policies and rewards)."""
    S = draw(st.integers(1, max_states))
    A = draw(st.integers(1, max_actions))
    k = draw(st.integers(1, max_features))
    gamma = draw(st.floats(0.0, 0.98))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    T = rng.random((S, A, S)) * (rng.random((S, A, S)) < 0.5)
    T[np.arange(S)[:, None], np.arange(A)[None, :], rng.integers(0, S, size=(S, A))] += 0.1
    T /= T.sum(axis=2, keepdims=True)
    alpha = rng.random(S) + 1e-3
    return MDP(T, rng.random((S, A, k)), alpha / alpha.sum(), gamma), rng


def random_policy(rng, S, A, deterministic=False):
    if deterministic:
        return np.eye(A)[rng.integers(0, A, size=S)]
    pi = rng.random((S, A)) * (rng.random((S, A)) < 0.7) + 1e-12
    return pi / pi.sum(axis=1, keepdims=True)


def value_iteration(mdp, r, sweeps=None):
    """The Bellman optimality fixed point by plain value iteration (the reference planner)."""
    S, A = mdp.n_states, mdp.n_actions
    V = np.zeros(S)
    bound = np.abs(r).max() / (1 - mdp.gamma) + 1.0
    for _ in range(sweeps or 100_000):
        V_new = (r + mdp.gamma * (mdp.T @ V)).reshape(S, A).max(axis=1)
        if np.max(np.abs(V_new - V)) <= 1e-13 * bound:
            return V_new
        V = V_new
    return V


@PROPERTY_SETTINGS
@given(small_mdps())
def test_occupancy_sums_to_the_discounted_horizon_and_satisfies_eq5(case):
    mdp, rng = case
    mu = occupancy(mdp, random_policy(rng, mdp.n_states, mdp.n_actions))
    assert np.all(mu >= 0)
    np.testing.assert_allclose(mu.sum(), 1.0 / (1.0 - mdp.gamma), rtol=1e-9)
    np.testing.assert_allclose(mdp.flow @ mu.reshape(-1), mdp.initial, atol=1e-9 / (1.0 - mdp.gamma))


@PROPERTY_SETTINGS
@given(small_mdps())
def test_plan_value_is_never_below_value_iteration(case):
    mdp, rng = case
    r = rng.normal(size=mdp.n_states * mdp.n_actions)
    table = r.reshape(mdp.n_states, mdp.n_actions)  # a flat (1,) reward would read as weights
    plan = solve(mdp, table)
    scale = np.abs(r).max() / (1 - mdp.gamma) + 1.0
    V_vi = value_iteration(mdp, r)
    assert np.all(plan.V >= V_vi - 1e-9 * scale)
    # and the greedy policy of value iteration is worth no more than the plan
    greedy = np.eye(mdp.n_actions)[(r + mdp.gamma * (mdp.T @ V_vi)).reshape(-1, mdp.n_actions).argmax(axis=1)]
    assert np.all(plan.V >= evaluate(mdp, greedy, table) - 1e-9 * scale)
    np.testing.assert_allclose(plan.V, evaluate(mdp, plan.policy, table), atol=1e-9 * scale)


@PROPERTY_SETTINGS
@given(small_mdps(), st.integers(1, 4), st.integers(1, 8))
def test_bootstrapped_feature_bounds_are_never_below_the_experts_exact_counts(case, n_demos, horizon):
    # A deterministic expert agrees with its own empirical policy on S^E, so it belongs to the
    # set G_piE of Eq. 18 that each bound of Eq. 19 maximises over.
    mdp, rng = case
    expert = random_policy(rng, mdp.n_states, mdp.n_actions, deterministic=True)
    demos = sample_trajectories(mdp, expert, n_demos, horizon, seed=rng)
    bounds = bootstrapped_feature_bounds(mdp, demos)
    exact = feature_expectations(mdp, expert)
    assert np.all(bounds >= exact - 1e-9 * (1.0 + np.abs(exact)))
    # and no bound exceeds the unconstrained optimum of its feature
    best = np.array([solve(mdp, np.eye(mdp.n_features)[i]).value for i in range(mdp.n_features)])
    assert np.all(bounds <= best + 1e-9 * (1.0 + np.abs(best)))
