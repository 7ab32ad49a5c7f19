"""Tests of learning.generalize (section 6, Algorithm 1, section 7.2 generalisers)."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
import scipy.sparse as sp

import learning
from learning import generalize as G
from learning.domains import gridworld
from learning.generalize.local_mdp import canonical_form, local_states, local_transitions, signature
from learning.generalize.nearest import distances_to, nearest_votes
from learning.generalize.transfer_lp import transfer_error, transfer_within


def _grid_case(size=8, regions=4, n=10, horizon=30, seed=0):
    dom = gridworld(size, regions, seed=seed)
    expert = learning.plan(dom.mdp, dom.weights)
    demos = learning.sample_trajectories(dom.mdp, expert, n, horizon, seed=seed + 100)
    return dom, expert, demos


def _chain_mdp(T: np.ndarray) -> learning.MDP:
    S = T.shape[0]
    initial = np.zeros(S)
    initial[0] = 1.0
    return learning.MDP(T, np.eye(S), initial, 0.9)


# ---- local similarity (Eq. 24) ------------------------------------------------------------

def test_identical_local_mdps_have_zero_error_and_interior_vs_corner_positive():
    mdp = gridworld(8, 4).mdp
    interior_a, interior_b, corner = 3 * 8 + 3, 5 * 8 + 4, 0
    assert G.local_similarity(mdp, interior_a, interior_b, 1) == 0.0
    # The same pair through the LP itself (not the signature shortcut): also 0.
    a = local_transitions(mdp, local_states(mdp.successors, interior_a, 1))
    b = local_transitions(mdp, local_states(mdp.successors, interior_b, 1))
    perm = [0, 4, 3, 2, 1]  # b with its non-root states in another order
    assert transfer_error(a, b[:, perm][:, :, perm]) < 1e-9
    assert G.local_similarity(mdp, interior_a, corner, 1) > 0.1
    assert G.local_similarity(mdp, corner, interior_a, 1) > 0.1


def test_relabelled_local_mdps_share_a_signature():
    mdp = gridworld(6, 4).mdp
    local = local_transitions(mdp, local_states(mdp.successors, 2 * 6 + 2, 1))
    perm = np.array([0, 3, 1, 4, 2])
    relabelled = local[:, perm][:, :, perm]
    assert signature(canonical_form(local)) == signature(canonical_form(relabelled))


def _canonical_by_tuples(local: np.ndarray) -> np.ndarray:
    """canonical_form's refinement with the keys' tuples themselves compared (the first
    implementation): the reference the ranked-integer keys must reproduce exactly."""
    from learning.generalize.local_mdp import DECIMALS, refine_colours

    q = np.round(local, DECIMALS)
    n = q.shape[1]

    def keys(colour):
        out = [tuple(sorted((colour[k], tuple(q[:, j, k].tolist())) for k in range(n) if k != j)) for j in range(n)]
        inc = [tuple(sorted((colour[k], tuple(q[:, k, j].tolist())) for k in range(n) if k != j)) for j in range(n)]
        return [(colour[j], tuple(q[:, j, j].tolist()), out[j], inc[j]) for j in range(n)]

    colour = refine_colours(n, keys)
    order = [0] + sorted(range(1, n), key=lambda j: (colour[j], j))
    return q[:, order][:, :, order]


@pytest.mark.parametrize("seed", range(6))
def test_canonical_form_is_the_tuple_refinement(seed):
    # random local MDPs whose few probability levels repeat, so colours tie and refine over rounds
    rng = np.random.default_rng(seed)
    A, n = int(rng.integers(1, 5)), int(rng.integers(1, 14))
    levels = np.array([0.0, 0.0, 0.0, 0.25, 0.5, 1.0 / 3.0])
    local = rng.choice(levels, size=(A, n, n))
    local /= np.maximum(local.sum(axis=2, keepdims=True), 1e-12)
    assert np.array_equal(canonical_form(local), _canonical_by_tuples(local))
    # and on the local MDPs of a gridworld with slip, every state at distance 1 and 2
    mdp = gridworld(6, 4).mdp
    for s in range(seed, mdp.n_states, 6):
        for d in (1, 2):
            local = local_transitions(mdp, local_states(mdp.successors, s, d))
            assert np.array_equal(canonical_form(local), _canonical_by_tuples(local))


def test_root_constraint_defeats_the_absorbing_leaf_trap():
    # States 0 -> 1 (absorbing leaf) for s'; states 2 <-> 3 (a two-cycle) for s.
    T = np.zeros((4, 2, 4))
    T[0, :, 1] = 1.0            # s' = 0 moves into the absorbing leaf 1
    T[1, :, 1] = 1.0
    T[2, 0, 3] = 1.0            # s = 2 moves to 3 or stays
    T[2, 1, 2] = 1.0
    T[3, :, 2] = 1.0
    mdp = _chain_mdp(T)
    s, s_prime = 2, 0
    local = local_transitions(mdp, local_states(mdp.successors, s, 1))
    other = local_transitions(mdp, local_states(mdp.successors, s_prime, 1))
    assert other.shape[1] == 2 and np.allclose(other[:, 1, 1], 1.0)  # the leaf is absorbing
    # The trap: f maps everything onto the leaf (index 1) and satisfies Eq. 24 with e = 0.
    f = np.zeros((local.shape[1], other.shape[1]))
    f[:, 1] = 1.0
    residual = max(np.abs(local[a] @ f - f @ other[a]).max() for a in range(2))
    assert residual == 0.0
    # With f(s, s') = 1 the LP cannot use it.
    assert G.local_similarity(mdp, s, s_prime, 1) > 0.1


# ---- Algorithm 1 -------------------------------------------------------------------------

def test_algorithm1_is_uniform_where_no_demonstrated_state_is_reachable():
    # 0 <-> 1 are demonstrated; 2 -> 3 (absorbing) can reach neither.
    T = np.zeros((4, 2, 4))
    T[0, 0, 1] = T[0, 1, 0] = 1.0
    T[1, 0, 0] = T[1, 1, 1] = 1.0
    T[2, :, 3] = 1.0
    T[3, :, 3] = 1.0
    mdp = _chain_mdp(T)
    demos = [[(0, 0), (1, 0), (0, 0), (1, 1)]]
    for policy in (G.soft_local_homomorphism(mdp, demos), G.knn(mdp, demos, metric="manhattan")):
        assert np.allclose(policy[2], 0.5) and np.allclose(policy[3], 0.5)
        assert np.allclose(policy[0], [1.0, 0.0]) and np.allclose(policy[1], [0.5, 0.5])


def _algorithm1_reference(mdp, demos, distance=1, epsilon=0.0):
    """Algorithm 1 as written: per state, grow s^t and solve Eq. 24 for every s' met."""
    expert, visited = learning.empirical_policy(mdp, demos)
    S, A = mdp.n_states, mdp.n_actions
    out = expert.copy()
    succ = mdp.successors
    for s in sorted(set(range(S)) - set(visited.tolist())):
        reach, votes = {s}, np.zeros(A)
        while True:
            grown = reach | set(np.unique(succ[sorted(reach)].indices).tolist())
            if grown == reach:
                votes[:] = 1.0
                break
            reach = grown
            for sp_ in sorted(reach & set(visited.tolist())):
                if G.local_similarity(mdp, s, sp_, distance) <= epsilon + 1e-7:
                    votes += expert[sp_]
            if votes.sum() > 0:
                break
        out[s] = votes / votes.sum()
    return out


def test_feasibility_form_agrees_with_the_lp_optimum():
    # transfer_within(u, v, eps) is "optimal e of Eq. 24 <= eps", on real local MDPs of a racetrack
    import models
    from learning.domains.racetrack import racetrack
    from learning.generalize.local_mdp import local_models

    d = racetrack(models.parse_track("#########\n#S.#....#\n#......F#\n#########\n", "small"))
    local = local_models(d.mdp, 1).models
    rng = np.random.default_rng(0)
    checked = zero = 0
    for _ in range(60):
        a, b = rng.choice(len(local), 2, replace=False)
        err = transfer_error(local[a], local[b])
        for eps in (0.0, err * 0.9, err + 1e-4):
            assert transfer_within(local[a], local[b], eps) == (err <= eps + 1e-7)
        checked += 1
        zero += err <= 1e-7
    assert checked == 60 and 0 < zero < 60  # both outcomes occur


def test_algorithm1_matches_the_per_state_reference():
    dom, expert, demos = _grid_case(size=5, regions=1, n=3, horizon=12, seed=3)
    fast, stats = G.soft_local_homomorphism_with_stats(dom.mdp, demos)
    assert stats.n_classes == 9  # interior, 4 edges, 4 corners
    np.testing.assert_allclose(fast, _algorithm1_reference(dom.mdp, demos), atol=1e-12)


# ---- nearest sources ---------------------------------------------------------------------

def _bfs_distances(succ: sp.csr_matrix, s: int) -> np.ndarray:
    dist = np.full(succ.shape[0], -1)
    dist[s], frontier, level = 0, [s], 0
    while frontier:
        level += 1
        nxt = [u for u in np.unique(succ[frontier].indices).tolist() if dist[u] < 0]
        dist[nxt] = level
        frontier = nxt
    return dist


@pytest.mark.parametrize("seed", range(5))
def test_nearest_votes_match_brute_force_on_random_graphs(seed):
    rng = np.random.default_rng(seed)
    S = 30
    succ = sp.csr_matrix((rng.random((S, S)) < 0.08).astype(float))
    sources = rng.choice(S, size=5, replace=False)
    source_votes = rng.random((5, 3))
    votes = nearest_votes(succ, sources, source_votes)
    dist_to = distances_to(succ, sources)
    for s in range(S):
        d = _bfs_distances(succ, s)[sources]
        reachable = d >= 0
        if not reachable.any():
            assert dist_to[s] == -1 and np.all(votes[s] == 0)
            continue
        nearest = reachable & (d == d[reachable].min())
        assert dist_to[s] == d[reachable].min()
        np.testing.assert_allclose(votes[s], source_votes[nearest].sum(axis=0))


def test_euclidean_knn_votes_all_tied_nearest_states():
    dom = gridworld(5, 1)
    mdp = dom.mdp
    # Demonstrated states (1, 2) and (3, 2) with different actions; (2, 2) is equidistant.
    demos = [[(2 * 5 + 1, 0)], [(2 * 5 + 3, 1)]]
    policy = G.knn(mdp, demos, coordinates=dom.coordinates)
    np.testing.assert_allclose(policy[2 * 5 + 2], [0.5, 0.5, 0.0, 0.0])
    np.testing.assert_allclose(policy[2 * 5 + 0], [1.0, 0.0, 0.0, 0.0])


# ---- every generaliser ---------------------------------------------------------------------

def _all_generalisers(dom, demos):
    mdp, coords = dom.mdp, dom.coordinates
    return {
        "maximum entropy": G.maximum_entropy(mdp, demos),
        "soft local homomorphism": G.soft_local_homomorphism(mdp, demos),
        "euclidean k-NN": G.knn(mdp, demos, metric="euclidean", coordinates=coords),
        "manhattan k-NN": G.knn(mdp, demos, metric="manhattan"),
        "regression": G.regression(mdp, demos, coordinates=coords),
    }


def test_generalisers_agree_with_the_expert_on_demonstrated_states():
    dom = gridworld(8, 4, seed=1)
    rng = np.random.default_rng(0)
    stochastic = rng.dirichlet(np.ones(4), size=dom.mdp.n_states)  # several actions per state
    demos = learning.sample_trajectories(dom.mdp, stochastic, 4, 25, seed=5)
    empirical, visited = learning.empirical_policy(dom.mdp, demos)
    assert np.any(np.count_nonzero(empirical[visited], axis=1) > 1)
    for name, policy in _all_generalisers(dom, demos).items():
        dom.mdp.check_policy(policy)
        np.testing.assert_allclose(policy.sum(axis=1), 1.0, err_msg=name)
        np.testing.assert_allclose(policy[visited], empirical[visited], err_msg=name)
    full = G.complete_policy(stochastic, dom.mdp)
    np.testing.assert_array_equal(full, stochastic)


def test_regression_lp_follows_the_expert_and_is_a_flow():
    from learning.generalize.regression import polynomial_features, regression_occupancy

    dom = gridworld(8, 4, seed=2)
    mdp = dom.mdp
    stochastic = np.random.default_rng(1).dirichlet(np.ones(4), size=mdp.n_states)
    demos = learning.sample_trajectories(mdp, stochastic, 4, 25, seed=6)
    empirical, visited = learning.empirical_policy(mdp, demos)
    mu, alpha = regression_occupancy(mdp, demos, coordinates=dom.coordinates)
    mu_s = mu.sum(axis=1)
    # Eq. 5 holds: mu_s - gamma P^T mu = alpha (the start distribution).
    inflow = mdp.T_transposed @ mu.reshape(-1)
    np.testing.assert_allclose(mu_s - mdp.gamma * inflow, mdp.initial, atol=1e-7)
    # On S^E the occupancy follows the expert's action frequencies.
    reached = visited[mu_s[visited] > 1e-6]
    assert reached.size > 0
    np.testing.assert_allclose(mu[reached] / mu_s[reached, None], empirical[reached], atol=1e-6)
    # The objective is the L1 misfit of the polynomial surface, at most that of alpha = 0 ...
    misfit = np.abs(mu_s - polynomial_features(dom.coordinates, 2) @ alpha).sum()
    assert misfit <= mu_s.sum() + 1e-6
    # ... and the policy is Eq. 12 of mu where mu(s) > 0.
    policy = G.regression(mdp, demos, coordinates=dom.coordinates)
    free = np.setdiff1d(np.flatnonzero(mu_s > 1e-6), visited)
    np.testing.assert_allclose(policy[free], mu[free] / mu_s[free, None], atol=1e-9)


@pytest.mark.parametrize("solver", ["clarabel", "highs"])
def test_regression_lp_optimum_matches_a_direct_cvxpy_model(solver):
    """Both solvers reach the optimum of section 7.2's LP written out on mu (S, A) directly."""
    import cvxpy as cp

    from learning.generalize.regression import polynomial_features, regression_occupancy

    dom = gridworld(6, 4, seed=3)
    mdp = dom.mdp
    stochastic = np.random.default_rng(2).dirichlet(np.ones(4), size=mdp.n_states)
    demos = learning.sample_trajectories(mdp, stochastic, 3, 15, seed=7)
    empirical, visited = learning.empirical_policy(mdp, demos)
    S, A = mdp.n_states, mdp.n_actions
    phi = polynomial_features(dom.coordinates, 2)
    mu, theta = cp.Variable((S, A), nonneg=True), cp.Variable(phi.shape[1])
    d = cp.sum(mu, axis=1)
    inflow = mdp.T_transposed.toarray() @ cp.reshape(mu, (S * A,), order="C")
    constraints = [d - mdp.gamma * inflow == mdp.initial]
    constraints += [mu[s, :] == empirical[s] * d[s] for s in visited]
    best = cp.Problem(cp.Minimize(cp.norm1(d - phi @ theta)), constraints).solve(solver=cp.CLARABEL)
    ours, coefficients = regression_occupancy(mdp, demos, coordinates=dom.coordinates, solver=solver)
    misfit = np.abs(ours.sum(axis=1) - phi @ coefficients).sum()
    assert misfit == pytest.approx(best, rel=1e-6)
    inflow_ours = mdp.T_transposed @ ours.reshape(-1)
    np.testing.assert_allclose(ours.sum(axis=1) - mdp.gamma * inflow_ours, mdp.initial, atol=1e-7)


def test_regression_lp_without_the_unreachable_states_has_the_full_lps_optimum():
    """States no flow reaches get no columns; the optimum is that of the LP on every (s, a)."""
    import cvxpy as cp

    from learning.generalize.regression import _regression_lp, polynomial_features, regression_occupancy

    dom = gridworld(6, 4, seed=3)
    one = dom.mdp
    S, A = one.n_states, one.n_actions
    # Two copies of the grid side by side; the start is in the first, so the second is unreachable.
    T = sp.block_diag([one.T] * 2).tocsr()  # row (S + s) * A + a: state s of the second copy
    mdp = learning.MDP(T, sp.vstack([one.F, one.F]).tocsr(), np.concatenate([one.initial, np.zeros(S)]), one.gamma,
                       n_actions=A)
    coordinates = np.vstack([dom.coordinates, dom.coordinates + [6.0, 0.0]])
    stochastic = np.random.default_rng(2).dirichlet(np.ones(A), size=2 * S)
    demos = learning.sample_trajectories(mdp, stochastic, 3, 15, seed=7)
    phi = polynomial_features(coordinates, 2)
    lp = _regression_lp(mdp, demos, phi)
    assert lp.flow.shape[0] == S and lp.states.shape[0] == 2 * S  # flow rows of the first copy only

    empirical, visited = learning.empirical_policy(mdp, demos)
    mu, theta = cp.Variable((2 * S, A), nonneg=True), cp.Variable(phi.shape[1])
    d = cp.sum(mu, axis=1)
    inflow = mdp.T_transposed.toarray() @ cp.reshape(mu, (2 * S * A,), order="C")
    constraints = [d - mdp.gamma * inflow == mdp.initial] + [mu[s, :] == empirical[s] * d[s] for s in visited]
    best = cp.Problem(cp.Minimize(cp.norm1(d - phi @ theta)), constraints).solve(solver=cp.CLARABEL)
    for solver in ("clarabel", "highs"):
        ours, coefficients = regression_occupancy(mdp, demos, coordinates=coordinates, solver=solver)
        assert np.abs(ours.sum(axis=1) - phi @ coefficients).sum() == pytest.approx(best, rel=1e-6)
        assert np.all(ours[S:] == 0.0)


def test_regression_falls_back_to_highs_when_clarabel_stops_short(monkeypatch):
    module = importlib.import_module("learning.generalize.regression")

    dom, expert, demos = _grid_case(size=6, regions=4, n=3, horizon=15, seed=5)
    vertex, _ = module.regression_occupancy(dom.mdp, demos, coordinates=dom.coordinates, solver="highs")
    settings = module.clarabel.DefaultSettings

    def one_iteration():
        s = settings()
        s.max_iter = 1
        return s

    monkeypatch.setattr(module.clarabel, "DefaultSettings", one_iteration)
    fallback, _ = module.regression_occupancy(dom.mdp, demos, coordinates=dom.coordinates)
    np.testing.assert_allclose(fallback, vertex, atol=1e-9)


def _lpal():
    module = importlib.import_module("learning.lpal")
    return module.lpal


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_knn_and_homomorphism_with_lpal_reach_the_expert(seed):
    lpal = _lpal()
    dom, expert, demos = _grid_case(size=8, regions=4, n=10, horizon=30, seed=seed)
    mdp = dom.mdp
    target = learning.average_reward(mdp, expert, dom.weights, 30)
    assert target > 0
    for name, policy in [
        ("soft local homomorphism", G.soft_local_homomorphism(mdp, demos)),
        ("euclidean k-NN", G.knn(mdp, demos, coordinates=dom.coordinates)),
        ("manhattan k-NN", G.knn(mdp, demos, metric="manhattan")),
    ]:
        learned = lpal(mdp, expert_features=learning.feature_expectations(mdp, policy)).policy
        got = learning.average_reward(mdp, learned, dom.weights, 30)
        assert got >= 0.95 * target, f"{name}: {got:.4f} < 0.95 * {target:.4f}"


# ---- bad input -----------------------------------------------------------------------------

def test_bad_input_raises_value_error():
    dom, expert, demos = _grid_case(size=4, regions=1, n=2, horizon=5)
    mdp, coords = dom.mdp, dom.coordinates
    bad_calls = [
        lambda: G.knn(mdp, demos, metric="chebyshev", coordinates=coords),
        lambda: G.knn(mdp, demos, metric="euclidean"),
        lambda: G.knn(mdp, demos, coordinates=coords[:3]),
        lambda: G.knn(mdp, [], metric="manhattan"),
        lambda: G.maximum_entropy(mdp, [[(99, 0)]]),
        lambda: G.soft_local_homomorphism(mdp, demos, epsilon=-1.0),
        lambda: G.soft_local_homomorphism(mdp, demos, distance=0),
        lambda: G.local_similarity(mdp, 0, mdp.n_states, 1),
        lambda: G.local_similarity(mdp, 0, 1, 0),
        lambda: G.regression(mdp, demos, coordinates=coords, degree=-1),
        lambda: G.regression(mdp, demos, coordinates=np.full_like(coords, np.nan)),
        lambda: G.regression(mdp, demos, coordinates=coords, solver="gurobi"),
        lambda: G.complete_policy(np.full((mdp.n_states, 4), 0.5)),
        lambda: G.complete_policy(np.full((3, 4), 0.25), mdp),
    ]
    for i, call in enumerate(bad_calls):
        with pytest.raises(ValueError):
            call()
            pytest.fail(f"bad call {i} did not raise")


def test_lpal_margin_facts_used_in_the_table1_report():
    """With region indicators (a partition of the states) LPAL's margin is forced:
    0 for the exact counts of any complete policy, (1/(1-gamma) - sum v^E)/k for Eq. 13's."""
    lpal = _lpal()
    dom, expert, demos = _grid_case(size=8, regions=16, n=10, horizon=20, seed=4)
    mdp = dom.mdp
    exact = lpal(mdp, expert_features=learning.feature_expectations(mdp, G.knn(mdp, demos, metric="manhattan")))
    assert abs(exact.info["margin"]) < 1e-6
    v_mc = learning.monte_carlo_feature_expectations(mdp, demos)
    mc = lpal(mdp, demos)
    bound = (1 / (1 - mdp.gamma) - v_mc.sum()) / mdp.n_features
    assert mc.info["margin"] == pytest.approx(bound, rel=1e-6)
    np.testing.assert_allclose(learning.feature_expectations(mdp, mc.policy), v_mc + bound, atol=1e-5)
