"""Krylov policy evaluation along a chain of soft policies (learning.chain_solver) against the LU."""

from __future__ import annotations

import numpy as np
import pytest

from learning import bootstrapped_maxent_irl, maxent_irl, plan, sample_trajectories
from learning.chain_solver import ChainFactor, ChainSolver
from learning.domains import gridworld
from learning.mdp import expert_fixed
from learning.planning import BellmanFactor
from learning.soft import soft_occupancy, soft_solve


@pytest.fixture(scope="module")
def grid():
    domain = gridworld(16, 16, seed=0)
    demos = sample_trajectories(domain.mdp, plan(domain.mdp, domain.weights), 5, 40, seed=2)
    return domain, demos


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b))))


def test_krylov_soft_values_and_occupancy_equal_the_direct_solve(grid):
    domain, demos = grid
    mdp = domain.mdp
    chain = ChainSolver(min_states=0)
    V = None
    for scale in (1.0, 1.3, 0.7, 2.0):  # a chain of nearby rewards, as an optimiser's steps
        w = scale * domain.weights
        direct = soft_solve(mdp, w, init=V)
        krylov = soft_solve(mdp, w, init=V, chain=chain)
        assert isinstance(krylov.factor, ChainFactor) and isinstance(direct.factor, BellmanFactor)
        assert _rel(krylov.V, direct.V) < 1e-10
        assert np.max(np.abs(krylov.policy - direct.policy)) < 1e-10
        assert _rel(soft_occupancy(mdp, krylov), soft_occupancy(mdp, direct)) < 1e-10
        V = direct.V
    assert chain.krylov_solves > 0 and chain.factorisations == 0


def test_krylov_path_with_fixed_expert_rows(grid):
    domain, demos = grid
    mdp = domain.mdp
    fixed = expert_fixed(mdp, demos)
    direct = soft_solve(mdp, domain.weights, fixed=fixed, fixed_entropy="max")
    krylov = soft_solve(mdp, domain.weights, fixed=fixed, fixed_entropy="max", chain=ChainSolver(min_states=0))
    assert _rel(krylov.V, direct.V) < 1e-10
    np.testing.assert_array_equal(krylov.policy[fixed.states], direct.policy[fixed.states])


def test_a_solve_that_does_not_converge_falls_back_to_the_lu(grid):
    domain, _ = grid
    mdp = domain.mdp
    chain = ChainSolver(min_states=0, max_iter=1)  # one BiCGSTAB step cannot reach 1e-14
    direct = soft_solve(mdp, domain.weights)
    fallback = soft_solve(mdp, domain.weights, chain=chain)
    assert chain.factorisations == fallback.iterations and chain.krylov_solves == 0
    np.testing.assert_allclose(fallback.V, direct.V, rtol=0, atol=1e-12 * np.max(np.abs(direct.V)))
    np.testing.assert_allclose(soft_occupancy(mdp, fallback), soft_occupancy(mdp, direct), atol=1e-10)


def test_small_models_keep_the_lu():
    domain = gridworld(8, 4, seed=3)
    assert isinstance(ChainSolver().factor(domain.mdp.bellman_rows[::domain.mdp.n_actions]), BellmanFactor)


@pytest.mark.parametrize("learner", [maxent_irl, bootstrapped_maxent_irl])
def test_maxent_learners_reach_the_same_optimum_with_either_linear_solver(grid, learner):
    domain, demos = grid
    lu = learner(domain.mdp, demos, linear_solver="lu")
    krylov = learner(domain.mdp, demos, linear_solver="krylov")
    assert lu.info["converged"] and krylov.info["converged"]
    assert abs(lu.objective[-1] - krylov.objective[-1]) < 1e-10
    np.testing.assert_allclose(krylov.weights, lu.weights, rtol=0, atol=1e-7 * np.max(np.abs(lu.weights)))
    np.testing.assert_allclose(krylov.policy, lu.policy, atol=1e-7)


def test_unknown_linear_solver_is_refused(grid):
    domain, demos = grid
    with pytest.raises(ValueError, match="linear_solver"):
        maxent_irl(domain.mdp, demos, linear_solver="cg")


def _same_csr(a, b) -> bool:
    return (np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
            and np.array_equal(a.data, b.data))


def test_soft_policy_matrices_filled_into_a_kept_pattern_are_the_product_entry_for_entry(grid):
    from learning import flow

    mdp = grid[0].mdp
    rng = np.random.default_rng(3)
    fixed = rng.random(mdp.n_states) < 0.2
    onehot = np.eye(mdp.n_actions)[rng.integers(0, mdp.n_actions, int(fixed.sum()))]
    for power in (1, 1, 8, 8):  # the first builds the pattern, the others fill it
        pi = rng.random((mdp.n_states, mdp.n_actions)) ** power
        pi /= pi.sum(axis=1, keepdims=True)
        pi[fixed] = onehot
        assert _same_csr(flow.bellman_matrix(mdp, pi), flow._bellman_product(mdp, pi))
    patterns = flow._PATTERNS[mdp]
    pattern = patterns[np.packbits(pi > 0).tobytes()]
    assert pattern.matrix(pi) is not None  # the filled path was the one taken


def test_an_entry_that_underflows_falls_back_to_the_product():
    from learning import MDP, flow

    # two actions: 0 moves on w.p. 0.25, 1 stays; pi(s, 0) = 5e-324 makes 0.25 pi underflow to 0
    S = 3
    T = np.zeros((S, 2, S))
    for s in range(S):
        T[s, 0, (s + 1) % S], T[s, 0, s] = 0.25, 0.75
        T[s, 1, s] = 1.0
    mdp = MDP(T, np.eye(S), np.full(S, 1 / S), 0.9)
    normal = np.full((S, 2), 0.5)
    tiny = np.column_stack([np.full(S, 5e-324), np.ones(S)])
    flow.bellman_matrix(mdp, normal)  # keeps the pattern of this support
    kept = flow._PATTERNS[mdp][np.packbits(tiny > 0).tobytes()]
    assert kept.matrix(tiny) is None
    M = flow.bellman_matrix(mdp, tiny)
    assert _same_csr(M, flow._bellman_product(mdp, tiny))
    assert M.nnz == S  # only the self-loops: the moves' entries underflowed out
