"""Core learners against known answers: hand-solved MDPs, brute force, invariants (issue 2)."""

import itertools
import math

import numpy as np
import pytest
import scipy.sparse as sp

from learning import (
    MDP, average_reward, bootstrapped_lpal, bootstrapped_mmp, feature_expectations, hoeffding_bound,
    lpal, mmp, monte_carlo_average_reward, monte_carlo_feature_expectations, occupancy, plan,
    policy_value, sample_trajectories, solve, solve_many, trajectories_needed,
)
from learning.domains import gridworld


def two_state(gamma=0.9):
    # s0: a0 stays (reward 1), a1 moves to s1 (reward 0); s1 absorbing with reward 2.
    T = np.zeros((2, 2, 2))
    T[0, 0, 0] = 1
    T[0, 1, 1] = 1
    T[1, :, 1] = 1
    R = np.array([[1.0, 0.0], [2.0, 2.0]])
    return MDP(T, R[:, :, None], np.array([1.0, 0.0]), gamma), R


def random_mdp(rng, S=4, A=3, k=3, gamma=0.9, sparse_rows=True):
    T = rng.random((S, A, S))
    if sparse_rows:
        T *= rng.random((S, A, S)) < 0.6
        T[np.arange(S), :, rng.integers(0, S, size=S)] += 0.1
    T /= T.sum(axis=2, keepdims=True)
    F = rng.random((S, A, k))
    alpha = rng.random(S)
    return MDP(T, F, alpha / alpha.sum(), gamma)


def brute_force_best(mdp, r):
    S, A = mdp.n_states, mdp.n_actions
    best, best_v = None, -np.inf
    for acts in itertools.product(range(A), repeat=S):
        pi = np.zeros((S, A))
        pi[np.arange(S), acts] = 1
        v = policy_value(mdp, pi, r)
        if v > best_v + 1e-12:
            best, best_v = pi, v
    return best, best_v


def test_two_state_hand_solved():
    mdp, R = two_state(0.9)
    p = solve(mdp, R)
    # leaving: 0 + 0.9 * 2 / 0.1 = 18 beats staying: 1 / 0.1 = 10
    assert p.actions[0] == 1
    np.testing.assert_allclose(p.V, [18.0, 20.0], atol=1e-10)
    assert p.value == pytest.approx(18.0)
    mu = occupancy(mdp, p.policy)
    # one step in s0 (leaving), then 0.9 / (1 - 0.9) discounted steps in s1 (either action)
    np.testing.assert_allclose(mu[0], [0, 1], atol=1e-10)
    assert mu[1].sum() == pytest.approx(9.0)


def test_three_state_chain_hand_solved():
    # s0 -a-> s1 w.p. 0.5 (else stay), s1 -> s2 surely, s2 absorbing; reward 1 in s2 only.
    gamma = 0.5
    T = np.zeros((3, 1, 3))
    T[0, 0, [0, 1]] = 0.5
    T[1, 0, 2] = 1
    T[2, 0, 2] = 1
    mdp = MDP(T, np.array([[0.0], [0.0], [1.0]]), np.array([1.0, 0, 0]), gamma)
    V2 = 1 / (1 - gamma)            # 2
    V1 = gamma * V2                 # 1
    # V0 = gamma (0.5 V0 + 0.5 V1)  =>  V0 = 0.5 gamma V1 / (1 - 0.5 gamma)
    V0 = 0.5 * gamma * V1 / (1 - 0.5 * gamma)
    p = solve(mdp, np.ones(1))
    np.testing.assert_allclose(p.V, [V0, V1, V2], atol=1e-12)
    assert policy_value(mdp, p.policy, np.ones(1)) == pytest.approx(V0)


@pytest.mark.parametrize("seed", range(8))
def test_plan_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    mdp = random_mdp(rng)
    w = rng.normal(size=mdp.n_features)
    _, best_v = brute_force_best(mdp, w)
    assert policy_value(mdp, plan(mdp, w), w) == pytest.approx(best_v, abs=1e-9)
    # warm start from a bad policy reaches the same optimum
    bad = np.zeros(mdp.n_states, dtype=int)
    assert solve(mdp, w, init=bad).value == pytest.approx(best_v, abs=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_fixed_forces_actions_and_is_best_among_consistent(seed):
    rng = np.random.default_rng(100 + seed)
    mdp = random_mdp(rng)
    w = rng.normal(size=mdp.n_features)
    fixed = {0: 2, 2: 1}
    pi = plan(mdp, w, fixed=fixed)
    assert pi[0, 2] == 1 and pi[2, 1] == 1
    S, A = mdp.n_states, mdp.n_actions
    best = -np.inf
    for acts in itertools.product(range(A), repeat=S):
        if acts[0] != 2 or acts[2] != 1:
            continue
        q = np.zeros((S, A))
        q[np.arange(S), acts] = 1
        best = max(best, policy_value(mdp, q, w))
    assert policy_value(mdp, pi, w) == pytest.approx(best, abs=1e-9)


def test_fixed_stochastic_rows_are_kept():
    rng = np.random.default_rng(7)
    mdp = random_mdp(rng)
    dist = np.array([0.2, 0.5, 0.3])
    pi = plan(mdp, np.ones(3), fixed={1: dist})
    np.testing.assert_allclose(pi[1], dist)


@pytest.mark.parametrize("seed", range(4))
def test_occupancy_invariants(seed):
    rng = np.random.default_rng(seed)
    mdp = random_mdp(rng, S=6, A=3, gamma=0.95)
    pi = rng.random((6, 3))
    pi /= pi.sum(axis=1, keepdims=True)
    mu = occupancy(mdp, pi)
    assert mu.sum() == pytest.approx(1 / (1 - mdp.gamma))
    assert np.all(mu >= 0)
    # Eq. 5: mu(s) = alpha(s) + gamma sum_{s',a} mu(s', a) T(s', a, s)
    inflow = mdp.T.T @ mu.reshape(-1)
    np.testing.assert_allclose(mu.sum(axis=1), mdp.initial + mdp.gamma * inflow, atol=1e-10)
    # Eq. 6-7: value is linear in the feature expectations
    w = rng.normal(size=3)
    assert policy_value(mdp, pi, w) == pytest.approx(feature_expectations(mdp, pi) @ w)


def test_solve_many_equals_solve():
    d = gridworld(8, 4, seed=3)
    R = d.mdp.F.toarray()
    fixed = {0: 1, 9: 0}
    actions, V = solve_many(d.mdp, R, fixed=fixed)
    for i in range(R.shape[1]):
        ref = solve(d.mdp, R[:, i], fixed=fixed)
        np.testing.assert_allclose(V[i], ref.V, atol=1e-8)


def test_monte_carlo_feature_expectations_is_eq13():
    mdp, _ = two_state(0.9)
    demos = [[(0, 0), (0, 1), (1, 0)], [(0, 1)]]
    # feature = R(s, a): (1/M) sum_m sum_{t=1}^{H} gamma^t f(s_t, a_t)
    expected = ((0.9 * 1 + 0.81 * 0 + 0.729 * 2) + (0.9 * 0)) / 2
    assert monte_carlo_feature_expectations(mdp, demos)[0] == pytest.approx(expected)


def test_average_reward_exact_matches_monte_carlo():
    d = gridworld(8, 4, seed=1)
    pi = plan(d.mdp, d.weights)
    exact = average_reward(d.mdp, pi, d.weights, 30)
    mc, se = monte_carlo_average_reward(d.mdp, pi, d.weights, 30, trials=4000, seed=0)
    assert abs(mc - exact) < 4 * se + 1e-9


def test_sample_trajectories_reproducible_and_in_range():
    d = gridworld(8, 4, seed=1)
    pi = plan(d.mdp, d.weights)
    a = sample_trajectories(d.mdp, pi, 5, 20, seed=3)
    b = sample_trajectories(d.mdp, pi, 5, 20, seed=3)
    assert a == b and len(a) == 5 and all(len(t) == 20 for t in a)
    assert a[0][0][0] == 0  # start (0, 0)
    for t in a:
        for (s, act), (s2, _) in zip(t, t[1:]):
            assert d.mdp.T[s * 4 + act, s2] > 0
            assert pi[s, act] == 1


def test_lpal_margin_nonnegative_with_exact_expert_counts():
    d = gridworld(8, 4, seed=2)
    pE = plan(d.mdp, d.weights)
    res = lpal(d.mdp, expert_features=feature_expectations(d.mdp, pE))
    assert res.info["margin"] >= -1e-7
    np.testing.assert_allclose(res.policy.sum(axis=1), 1)
    assert res.weights is None


def expert_demos(size, regions, seed, n=10, horizon=50):
    d = gridworld(size, regions, seed=seed)
    pE = plan(d.mdp, d.weights)
    return d, pE, sample_trajectories(d.mdp, pE, n, horizon, seed=seed + 1000)


def test_bootstrapped_mmp_near_expert_on_8x8():
    fracs = []
    for seed in range(3):
        d, pE, demos = expert_demos(8, 4, seed)
        e = average_reward(d.mdp, pE, d.weights, 50)
        res = bootstrapped_mmp(d.mdp, demos)
        fracs.append(average_reward(d.mdp, res.policy, d.weights, 50) / e)
        assert res.weights.shape == (4,) and res.iterations >= 1 and res.seconds > 0
    assert np.mean(fracs) >= 0.95


def test_bootstrapped_mmp_beats_monte_carlo_mmp_on_16x16():
    """The paper's claim, for the paper's algorithms (Eq. 10, Eq. 13 unscaled)."""
    boot, mc = [], []
    for seed in range(2):
        d, pE, demos = expert_demos(16, 16, seed)
        e = average_reward(d.mdp, pE, d.weights, 50)
        boot.append(average_reward(d.mdp, bootstrapped_mmp(d.mdp, demos, optimizer="subgradient").policy,
                                   d.weights, 50) / e)
        mc.append(average_reward(d.mdp, mmp(d.mdp, demos, optimizer="subgradient").policy, d.weights, 50) / e)
    assert np.mean(boot) >= 0.95
    assert np.mean(mc) < np.mean(boot) - 0.2


def test_bootstrapped_lpal_bounds_dominate_expert():
    d, pE, demos = expert_demos(8, 4, 0)
    res = bootstrapped_lpal(d.mdp, demos)
    # v^E_i is a max over a set that contains the expert's own policy
    assert np.all(res.info["expert_features"] >= feature_expectations(d.mdp, pE) - 1e-8)
    np.testing.assert_allclose(res.policy.sum(axis=1), 1)


@pytest.mark.parametrize("seed", range(6))
def test_lpal_column_generation_matches_full_lp(seed):
    from learning.lpal import max_margin_occupancy

    rng = np.random.default_rng(seed)
    mdp = random_mdp(rng, S=6, A=3, k=3)
    vE = rng.random(3) * 3
    mu_lp, nu_lp = max_margin_occupancy(mdp, vE, solver="highs-ipm")
    mu_cg, nu_cg = max_margin_occupancy(mdp, vE, solver="columns")
    assert nu_cg == pytest.approx(nu_lp, abs=1e-7)
    # the column mixture is a valid occupancy (Eq. 5) that attains its margin
    from learning.lpal import flow_constraints

    np.testing.assert_allclose(flow_constraints(mdp) @ mu_cg.reshape(-1), mdp.initial, atol=1e-9)
    assert np.all(mu_cg >= -1e-12)
    assert (np.asarray(mdp.F.T @ mu_cg.reshape(-1)).ravel() - vE).min() == pytest.approx(nu_cg, abs=1e-9)
    # and no deterministic policy does better on its own (the optimum is over mixtures)
    S, A = mdp.n_states, mdp.n_actions
    for acts in itertools.product(range(A), repeat=S):
        pi = np.eye(A)[list(acts)]
        assert (feature_expectations(mdp, pi) - vE).min() <= nu_cg + 1e-9


def test_lpal_auto_rule_follows_the_measured_sizes():
    # experiments.bench --only lpal_solvers: columns win on racetrack-1's rich basis
    # (5900 states, 32 features), the full LP on small grids and from 64 features
    from learning.lpal import _prefer_columns

    assert _prefer_columns(5900, 32) and _prefer_columns(5900, 3) and _prefer_columns(1024, 16)
    assert not _prefer_columns(256, 16) and not _prefer_columns(1024, 32) and not _prefer_columns(5900, 64)


def test_lpal_auto_falls_back_to_columns_when_highs_fails(monkeypatch):
    import importlib

    lp = importlib.import_module("learning.lpal")
    d = gridworld(16, 64, seed=0)  # auto picks the full LP here
    assert not lp._prefer_columns(d.mdp.n_states, d.mdp.n_features)
    vE = feature_expectations(d.mdp, plan(d.mdp, d.weights))
    _, nu_lp = lp.max_margin_occupancy(d.mdp, vE)

    def fail(*args):
        raise lp.SolverError("LPAL linear program failed: HiGHS status 4")

    monkeypatch.setattr(lp, "_max_margin_lp", fail)
    _, nu = lp.max_margin_occupancy(d.mdp, vE)
    assert nu == pytest.approx(nu_lp, abs=1e-7)
    with pytest.raises(lp.SolverError, match="HiGHS status 4"):
        lp.max_margin_occupancy(d.mdp, vE, solver="highs-ipm")


@pytest.mark.parametrize("seed", range(4))
def test_lpal_column_generation_with_many_features_stops_at_the_optimum(seed):
    # k = 12 features: the smoothed prices and the stopping test are exercised over many columns
    from learning.column_generation import max_margin_columns
    from learning.lpal import max_margin_occupancy

    rng = np.random.default_rng(100 + seed)
    mdp = random_mdp(rng, S=30, A=3, k=12)
    pi = rng.dirichlet(np.ones(3), size=30)
    vE = feature_expectations(mdp, pi) * rng.uniform(0.9, 1.1, size=12)
    _, nu_lp = max_margin_occupancy(mdp, vE, solver="highs-ipm")
    res = max_margin_columns(mdp, vE)
    assert res.margin == pytest.approx(nu_lp, abs=1e-6)
    assert res.iterations > 13  # more than the k starting columns and one price


def test_lpal_solver_is_validated():
    d = gridworld(4, 4, seed=0)
    with pytest.raises(ValueError, match="solver"):
        lpal(d.mdp, expert_features=np.zeros(4), solver="simplex?")


def test_learners_can_take_the_demonstrations_start_distribution():
    from learning.mdp import demonstration_starts, with_initial

    d, pE, demos = expert_demos(8, 4, 0, n=4)
    alpha = demonstration_starts(d.mdp, demos)
    assert alpha.sum() == pytest.approx(1.0)
    assert set(np.flatnonzero(alpha)) == {t[0][0] for t in demos}
    m = with_initial(d.mdp, demos, "demonstrations")
    np.testing.assert_array_equal(m.initial, alpha)
    assert m.T is d.mdp.T and with_initial(d.mdp, demos, None) is d.mdp
    with pytest.raises(ValueError, match="initial"):
        with_initial(d.mdp, demos, "the model")
    # with alpha = the demonstrations' starts, v^E of Eq. 19 is each feature's best value from those starts
    res = bootstrapped_lpal(d.mdp, demos, initial="demonstrations")
    assert np.all(res.info["expert_features"] >= feature_expectations(m, pE) - 1e-8)
    boot = bootstrapped_mmp(d.mdp, demos, initial="demonstrations")
    e = average_reward(d.mdp, pE, d.weights, 50)
    assert average_reward(d.mdp, boot.policy, d.weights, 50) / e > 0.9


def test_polyak_schedule_is_invariant_to_the_feature_scale():
    # The loss of Eq. 17 is unchanged by (F, w) -> (c F, w / c); the Polyak step (loss / |g|)
    # follows that scale, so the learned weights scale by 1 / c and the policy is the same.
    # l = 0 off the demonstrations, the margin this check was written with: the step rule is the
    # subject (with the default l = 1 the 50 Polyak steps reach 0.87 of the expert on this draw).
    d, pE, demos = expert_demos(8, 4, 0)
    base = bootstrapped_mmp(d.mdp, demos, optimizer="subgradient", schedule="polyak", unvisited_cost=0.0)
    small = bootstrapped_mmp(_scaled(d.mdp, 1e-3), demos, optimizer="subgradient", schedule="polyak",
                             unvisited_cost=0.0)
    np.testing.assert_allclose(small.weights, 1e3 * base.weights, rtol=1e-6)
    np.testing.assert_array_equal(small.policy, base.policy)
    e = average_reward(d.mdp, pE, d.weights, 50)
    assert average_reward(d.mdp, base.policy, d.weights, 50) / e >= 0.95
    # a fixed step is not scale-free: its weights stay within the radius its steps can reach
    fixed = bootstrapped_mmp(_scaled(d.mdp, 1e-3), demos, optimizer="subgradient")
    assert np.linalg.norm(fixed.weights) < 10 * 2 * np.sqrt(50) < np.linalg.norm(small.weights)


def _scaled(mdp, c):
    return MDP(mdp.T, mdp.F * c, mdp.initial, mdp.gamma, n_actions=mdp.n_actions)


def test_hoeffding_bound_and_inverse_agree():
    kw = dict(gamma=0.9, f_min=0.0, f_max=1.0)
    m = trajectories_needed(50, 0.5, 0.05, **kw)
    assert hoeffding_bound(m, 50, 0.5, **kw) <= 0.05
    assert hoeffding_bound(m - 1, 50, 0.5, **kw) > 0.05
    assert trajectories_needed(5, 0.01, 0.05, **kw) == math.inf  # tail gamma^H f+ alone exceeds eps
    assert hoeffding_bound(10, 5, 0.01, **kw) == 1.0


# ---- bad input -----------------------------------------------------------------------------

def test_rows_not_summing_to_one_name_the_pair():
    T = np.zeros((2, 2, 2))
    T[:, :, 0] = 1
    T[1, 0, 0] = 0.7
    with pytest.raises(ValueError, match=r"T\(s=1, a=0, \.\) sums to 0.7"):
        MDP(T, np.ones((2, 1)), np.array([1.0, 0]), 0.9)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda T, F, a, g: (T.__setitem__((0, 1, 0), np.nan), (T, F, a, g))[1], "NaN"),
        (lambda T, F, a, g: (T.__setitem__((0, 1, slice(None)), [1.5, -0.5]), (T, F, a, g))[1], "negative"),
        (lambda T, F, a, g: (T, F, a, 1.0), "gamma"),
        (lambda T, F, a, g: (T, F, a, float("nan")), "gamma"),
        (lambda T, F, a, g: (T, F[:1], a, g), "features"),
        (lambda T, F, a, g: (T, F, np.array([0.5, 0.6]), g), "initial"),
        (lambda T, F, a, g: (T, F, np.array([1.0]), g), "initial"),
        (lambda T, F, a, g: (T[:, :, :1], F, a, g), "transitions"),
        (lambda T, F, a, g: (T, np.full((2, 1), np.inf), a, g), "features"),
    ],
)
def test_invalid_mdps_raise(mutate, message):
    T = np.zeros((2, 2, 2))
    T[:, :, 0] = 1
    args = mutate(T, np.ones((2, 1)), np.array([1.0, 0.0]), 0.9)
    with pytest.raises(ValueError, match=message):
        MDP(*args)


def test_sparse_transitions_accepted_and_checked():
    T = sp.csr_matrix(np.array([[1.0, 0], [0, 1], [0.5, 0.5], [0, 1]]))
    mdp = MDP(T, np.ones((2, 1)), np.array([1.0, 0]), 0.5)
    assert (mdp.n_states, mdp.n_actions) == (2, 2)
    with pytest.raises(ValueError, match=r"s=1, a=0"):
        MDP(sp.csr_matrix(np.array([[1.0, 0], [0, 1], [0.5, 0.4], [0, 1]])), np.ones((2, 1)), np.array([1.0, 0]), 0.5)


@pytest.mark.parametrize(
    "demos, message",
    [
        ([], "no demonstrations"),
        ([[]], "empty"),
        ([[(0, 0), (5, 0)]], "state 5 out of range"),
        ([[(0, 3)]], "action 3 out of range"),
        ([[(0.5, 0)]], "non-integer"),
    ],
)
@pytest.mark.parametrize("learner", [mmp, bootstrapped_mmp, lpal, bootstrapped_lpal])
def test_learners_validate_demonstrations(learner, demos, message):
    mdp, _ = two_state()
    with pytest.raises(ValueError, match=message):
        learner(mdp, demos)


def test_plan_rejects_bad_reward_and_fixed():
    mdp, _ = two_state()
    with pytest.raises(ValueError, match="reward"):
        plan(mdp, np.ones(5))
    with pytest.raises(ValueError, match="NaN"):
        plan(mdp, np.array([np.nan]))
    with pytest.raises(ValueError, match="fixed state 7"):
        plan(mdp, np.ones(1), fixed={7: 0})
    with pytest.raises(ValueError, match="fixed action 4"):
        plan(mdp, np.ones(1), fixed={0: 4})


def test_policy_validation():
    mdp, _ = two_state()
    with pytest.raises(ValueError, match="sums to"):
        occupancy(mdp, np.array([[0.5, 0.4], [1, 0]]))
    with pytest.raises(ValueError, match="shape"):
        occupancy(mdp, np.ones((3, 2)) / 2)
