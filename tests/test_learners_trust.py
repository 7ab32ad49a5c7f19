"""MMP's step-free optimiser, the trust report, and sign-free LPAL."""

import warnings

import numpy as np
import pytest

from learning import (MDP, TrustWarning, average_reward, bootstrapped_lpal, bootstrapped_mmp, lpal, mmp, plan,
                      sample_trajectories)
from learning import margin
from learning.domains import gridworld
from learning.mdp import expert_fixed
from learning.mmp import deviation_cost


def _demos(size, regions, seed, n=10, horizon=50, weights=None):
    d = gridworld(size, regions, seed=seed)
    w = d.weights if weights is None else weights(d.weights)
    pE = plan(d.mdp, w)
    return d, w, pE, sample_trajectories(d.mdp, pE, n, horizon, seed=seed + 1000)


def _scaled(mdp, c):
    return MDP(mdp.T, mdp.F * c, mdp.initial, mdp.gamma, n_actions=mdp.n_actions)


def test_dca_bootstrapped_mmp_reaches_the_expert_and_is_scale_free():
    d, w, pE, demos = _demos(8, 4, 0)
    base = bootstrapped_mmp(d.mdp, demos)
    small = bootstrapped_mmp(_scaled(d.mdp, 1e-3), demos)
    np.testing.assert_allclose(small.weights, 1e3 * base.weights, rtol=1e-4, atol=1e-8)
    np.testing.assert_array_equal(small.policy, base.policy)
    e = average_reward(d.mdp, pE, w, 50)
    assert average_reward(d.mdp, base.policy, w, 50) / e >= 0.99
    assert base.info["optimizer"] == "dca" and base.trust.trusted and base.converged
    assert base.trust.expert_set_regret == pytest.approx(0.0, abs=1e-6)


def test_dca_objective_falls_monotonically_at_fixed_rho():
    d, w, pE, demos = _demos(8, 4, 1)
    prob = margin.MarginProblem(mdp=d.mdp, demos=demos, l=deviation_cost(d.mdp, demos).reshape(-1),
                                expert_set="hard", scale=margin.feature_scale(d.mdp),
                                fixed=expert_fixed(d.mdp, demos))
    prob._add_cut(*prob.augmented(np.zeros(4))[1:])
    # start from a poor point: the negated true direction
    u, history, converged = margin.minimise(prob, -5.0 * w, 1e-3)
    assert len(history) >= 2 and converged
    assert np.all(np.diff(history) <= 1e-9)
    J0 = prob.objective(-5.0 * w, 1e-3)[0]
    assert history[-1] < J0


def test_monte_carlo_mmp_never_returns_zero_weights_at_horizon_100():
    d, w, pE, demos = _demos(16, 16, 0, horizon=100)
    res = mmp(d.mdp, demos)
    assert np.linalg.norm(res.weights) > 0 and not res.trust.degenerate
    assert average_reward(d.mdp, res.policy, w, 100) / average_reward(d.mdp, pE, w, 100) >= 0.95


def test_random_demonstrations_raise_a_trust_warning():
    d = gridworld(8, 4, seed=2)
    rng = np.random.default_rng(0)
    demos = [[(int(s), int(rng.integers(4))) for s in rng.integers(0, 64, 30)] for _ in range(5)]
    with pytest.warns(TrustWarning, match="demonstrated actions"):
        res = bootstrapped_mmp(d.mdp, demos)
    assert not res.trust.trusted and res.trust.agreement < 0.5


def test_expert_demonstrations_raise_no_warning():
    d, w, pE, demos = _demos(8, 4, 0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", TrustWarning)
        for fn in (bootstrapped_mmp, mmp, bootstrapped_lpal):
            assert fn(d.mdp, demos).trust.agreement >= 0.5


def test_monte_carlo_mmp_zero_reward_under_eq9_as_written_is_refitted_without_the_margin_off_the_demos():
    """On this draw Eq. 13's counts cannot pay Eq. 9's margin of 1 on the states the 50-step
    demonstrations never reach, so Monte Carlo MMP with l = 1 there fits the zero reward: asked
    for explicitly it is flagged; the default then fits l = 0 there and says so. Bootstrapped
    MMP, whose expert value follows w off the demonstrations, keeps l = 1."""
    d, w, pE, demos = _demos(8, 4, 0)
    with pytest.warns(TrustWarning, match="ties the best actions"):
        literal = mmp(d.mdp, demos, unvisited_cost=1.0)
    assert not literal.trust.trusted and np.max(np.abs(literal.weights)) < 1e-6
    default = mmp(d.mdp, demos)
    assert default.info["unvisited_cost"] == 0.0 and set(default.info["unvisited_agreement"]) == {0.0, 1.0}
    np.testing.assert_array_equal(default.weights, mmp(d.mdp, demos, unvisited_cost=0.0).weights)
    assert default.trust.trusted
    boot = bootstrapped_mmp(d.mdp, demos)
    assert boot.info["unvisited_cost"] == 1.0 and "unvisited_agreement" not in boot.info and boot.trust.trusted


def test_subgradient_option_is_the_papers_method():
    d, w, pE, demos = _demos(8, 4, 0)
    res = bootstrapped_mmp(d.mdp, demos, optimizer="subgradient", iterations=7)
    assert res.info["optimizer"] == "subgradient" and res.iterations == 7 and len(res.objective) == 7
    with pytest.raises(ValueError, match="optimizer"):
        mmp(d.mdp, demos, optimizer="adam")
    with pytest.raises(ValueError, match="rho"):
        bootstrapped_mmp(d.mdp, demos, rho=-1.0)


def _negate_largest(weights):
    w = weights.copy()
    w[np.argmax(w)] *= -1
    w[0] = -abs(w[0])
    return w


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sign_free_lpal_learns_a_negative_true_weight(seed):
    d, w, pE, demos = _demos(8, 4, seed, weights=_negate_largest)
    assert np.any(w < 0)
    uniform = np.full((d.mdp.n_states, 4), 0.25)
    e, rnd = average_reward(d.mdp, pE, w, 50), average_reward(d.mdp, uniform, w, 50)

    def score(res):  # 0 = a uniformly random policy, 1 = the expert
        return (average_reward(d.mdp, res.policy, w, 50) - rnd) / (e - rnd)

    assert score(lpal(d.mdp, demos, signs="free")) >= 0.9
    # the simplex game chases the penalised feature as well
    assert score(lpal(d.mdp, demos)) < 0.5
    with pytest.raises(ValueError, match="signs"):
        lpal(d.mdp, demos, signs="positive")


def test_lpal_spread_choice_is_the_same_for_every_solver():
    d, w, pE, demos = _demos(8, 4, 3)
    a = bootstrapped_lpal(d.mdp, demos, solver="columns", select="spread")
    b = bootstrapped_lpal(d.mdp, demos, solver="clarabel", select="spread")
    assert a.objective[-1] == pytest.approx(b.objective[-1], rel=1e-6)
    ra, rb = (average_reward(d.mdp, r.policy, w, 50) for r in (a, b))
    assert ra == pytest.approx(rb, rel=1e-4)


def test_clarabel_full_lp_reaches_the_column_generation_margin():
    from learning.lpal import max_margin_occupancy
    from learning.lpal import bootstrapped_feature_bounds

    d, w, pE, demos = _demos(16, 16, 0)
    vE = bootstrapped_feature_bounds(d.mdp, demos)
    _, nu_c = max_margin_occupancy(d.mdp, vE, solver="clarabel")
    _, nu_g = max_margin_occupancy(d.mdp, vE, solver="columns")
    assert nu_c == pytest.approx(nu_g, rel=1e-6, abs=1e-7)


def test_race_check_flags_a_table_that_does_not_finish():
    from experiments.mujoco.job import race_check

    expert = {"finish_rate": 1.0, "reward_per_step": 12.2}
    assert race_check({"finish_rate": 1.0, "reward_per_step": 12.0}, expert) == []
    reasons = race_check({"finish_rate": 0.0, "reward_per_step": 0.27}, expert)
    assert len(reasons) == 2 and "finishes 0%" in reasons[0] and "0.27" in reasons[1]


def test_dca_restarts_never_lower_the_agreement_of_the_single_start(monkeypatch):
    """The feature-direction starts can only replace the uniform start's fit by one that
    agrees better with the demonstrations (or equally, at a lower J)."""
    from learning.trust import q_agreement
    from learning.planning import solve

    for seed in range(4):
        d, w, pE, demos = _demos(8, 4, seed, n=2, horizon=10)
        multi = bootstrapped_mmp(d.mdp, demos)
        with monkeypatch.context() as m:
            m.setattr(margin, "_MULTI_START_FEATURES", 0)
            single = bootstrapped_mmp(d.mdp, demos)
        agree_multi, _ = q_agreement(d.mdp, demos, solve(d.mdp, multi.weights).Q)
        agree_single, _ = q_agreement(d.mdp, demos, solve(d.mdp, single.weights).Q)
        assert agree_multi >= agree_single - 1e-12
        assert np.any(multi.weights)


def test_dca_starts_cover_each_feature_direction():
    d, w, pE, demos = _demos(8, 4, 0, n=2, horizon=10)
    prob = margin.MarginProblem(mdp=d.mdp, demos=demos, l=deviation_cost(d.mdp, demos).reshape(-1),
                                expert_set="hard", scale=margin.feature_scale(d.mdp),
                                fixed=expert_fixed(d.mdp, demos))
    starts = margin._starts(prob)
    assert 2 <= len(starts) <= 1 + 2 * d.mdp.n_features
    # every start is a subgradient of V_E at 0: the counts of a policy following the demonstrations
    for v, c in starts:
        assert v.shape == (d.mdp.n_features,) and c == 0.0 and np.all(v >= -1e-12)


def test_demonstration_check_flags_a_table_below_its_demonstrations():
    from types import SimpleNamespace as T

    from experiments.mujoco.job import demonstration_check

    demos = [T(finished=True, total_reward=5 * 39 + 200, steps=40)]  # 9.875 per step
    fast = [T(finished=True, total_reward=5 * 24 + 200, steps=25 + i % 2) for i in range(20)]
    slow = [T(finished=True, total_reward=5 * 79 + 200, steps=80 + i % 3) for i in range(20)]
    assert demonstration_check(fast, demos) == []
    (reason,) = demonstration_check(slow, demos)
    assert "below the 9.88 of its 1 demonstration(s)" in reason
    # within the episode noise: no warning
    noisy = [T(finished=True, total_reward=5 * (s - 1) + 200, steps=s) for s in (32, 50) * 10]  # 9.76 per step
    assert demonstration_check(noisy, [T(finished=True, total_reward=5 * 39 + 200, steps=40)]) == []
    # demonstrations that did not finish are no demonstrator's figures
    assert demonstration_check(slow, [T(finished=False, total_reward=1000, steps=200)]) == []
    # one episode against one demonstration: no spread to judge by, so no warning
    assert demonstration_check(slow[:1], demos) == []
    assert demonstration_check(slow[:2], demos) != []


def test_lpal_auto_falls_back_to_highs_when_clarabel_and_columns_fail(monkeypatch):
    """A numerically hard LP (Clarabel stalls, column generation does not close its gap)
    is still solved: 'auto' ends at HiGHS's interior point, with the same margin."""
    import learning
    import importlib
    lp = importlib.import_module("learning.lpal")
    from learning.domains import gridworld
    from learning.errors import SolverError

    d = gridworld(8, 4, seed=0)
    vE = learning.feature_expectations(d.mdp, learning.plan(d.mdp, d.weights)) * 0.9
    _, want = lp.max_margin_occupancy(d.mdp, vE, solver="highs-ipm")

    def stalls(*a, **k):
        raise SolverError("Clarabel status AlmostSolved")

    def no_convergence(*a, **k):
        raise SolverError("LPAL column generation did not converge in 500 iterations (gap 1.2e-05)")

    monkeypatch.setattr(lp, "max_margin_clarabel", stalls)
    monkeypatch.setattr(lp, "max_margin_columns", no_convergence)
    monkeypatch.setattr(lp, "_prefer_columns", lambda S, k: False)
    mu, got = lp.max_margin_occupancy(d.mdp, vE, solver="auto")
    assert got == pytest.approx(want, rel=1e-7)
    assert mu.sum() == pytest.approx(1.0 / (1.0 - d.mdp.gamma), rel=1e-6)


def test_lpal_auto_falls_back_to_clarabel_when_columns_do_not_converge(monkeypatch):
    """Where 'auto' starts with column generation (large models, up to 32 features), a column
    generation that tails off past its cap hands over to Clarabel; if every route fails, the
    error names each one."""
    import importlib
    import learning
    lp = importlib.import_module("learning.lpal")
    from learning.domains import gridworld
    from learning.errors import SolverError

    d = gridworld(8, 4, seed=0)
    vE = learning.feature_expectations(d.mdp, learning.plan(d.mdp, d.weights)) * 0.9
    _, want = lp.max_margin_occupancy(d.mdp, vE, solver="clarabel")
    called = []

    def no_convergence(*a, **k):
        called.append("columns")
        raise SolverError("LPAL column generation did not converge in 500 iterations (gap 1.7e-06)")

    monkeypatch.setattr(lp, "max_margin_columns", no_convergence)
    monkeypatch.setattr(lp, "_prefer_columns", lambda S, k: True)
    mu, got = lp.max_margin_occupancy(d.mdp, vE, solver="auto")
    assert called == ["columns"] and got == pytest.approx(want, rel=1e-7)
    assert mu.sum() == pytest.approx(1.0 / (1.0 - d.mdp.gamma), rel=1e-6)
    with pytest.raises(SolverError, match="did not converge"):  # asked for by name: no fallback
        lp.max_margin_occupancy(d.mdp, vE, solver="columns")

    def fails(*a, **k):
        raise SolverError("status 4")

    monkeypatch.setattr(lp, "max_margin_clarabel", fails)
    monkeypatch.setattr(lp, "_max_margin_lp", fails)
    with pytest.raises(SolverError, match=r"every route \(columns: .*; clarabel: status 4; highs-ipm: status 4\)"):
        lp.max_margin_occupancy(d.mdp, vE, solver="auto")


def test_solve_many_per_block_equals_the_joint_factorisation():
    """Factoring each reward's system alone gives the same optimal values as the block-diagonal
    whole (to rounding) and the same policies on a problem without ties."""
    from learning.planning import solve_many

    d = gridworld(8, 16, seed=3)
    rng = np.random.default_rng(0)
    R = rng.random((d.mdp.n_states * d.mdp.n_actions, 5))
    a1, V1 = solve_many(d.mdp, R)
    a2, V2 = solve_many(d.mdp, R, per_block=True)
    np.testing.assert_allclose(V2, V1, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(a2, a1)
