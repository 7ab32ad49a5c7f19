"""The exact certificates of transfer_screen never disagree with Eq. 24's LP, and Algorithm 1
decides the same with and without them."""

from __future__ import annotations

import numpy as np
import pytest

import learning
from learning import generalize as G
from learning.generalize import homomorphism
from learning.generalize.local_mdp import local_models
from learning.generalize.transfer_lp import transfer_within
from learning.generalize.transfer_screen import collapse_witness, proves_infeasible, screen_invariants


def _estimated_like_mdp(S: int = 40, A: int = 3, samples: int = 20, seed: int = 0) -> learning.MDP:
    """A chain-like MDP whose rows are empirical frequencies of ``samples`` draws over 1-4
    nearby successors, as in an estimated model (probabilities in steps of 1/samples)."""
    rng = np.random.default_rng(seed)
    T = np.zeros((S, A, S))
    for s in range(S):
        for a in range(A):
            k = rng.integers(1, 5)
            targets = np.clip(s + a + rng.integers(-2, 3, size=k), 0, S - 1)
            counts = rng.multinomial(samples, rng.dirichlet(np.ones(k)))
            np.add.at(T[s, a], targets, counts / samples)
    T[S - 1] = 0.0
    T[S - 1, :, S - 1] = 1.0  # an absorbing end, so collapsing witnesses occur
    initial = np.zeros(S)
    initial[0] = 1.0
    return learning.MDP(T, rng.normal(size=(S, 2)), initial, 0.9)


@pytest.mark.parametrize("epsilon", [0.0, 0.05])
def test_certificates_agree_with_the_lp(epsilon):
    models = local_models(_estimated_like_mdp(), 1).models
    invariants = screen_invariants(models)
    rng = np.random.default_rng(1)
    outcomes = {"infeasible": 0, "witness": 0, "open": 0}
    for _ in range(150):
        u, d = rng.choice(len(models), 2, replace=False)
        feasible = transfer_within(models[u], models[d], epsilon)
        if proves_infeasible(invariants, int(u), screen_invariants([models[d]]), epsilon)[0]:
            assert not feasible, (u, d)
            outcomes["infeasible"] += 1
        elif collapse_witness(models[u], models[d], epsilon):
            assert feasible, (u, d)
            outcomes["witness"] += 1
        else:
            outcomes["open"] += 1
    assert outcomes["infeasible"] > 0 and outcomes["witness"] + outcomes["open"] > 0, outcomes  # both outcomes occur


def test_witness_maps_onto_an_absorbing_outcome():
    # root -> one absorbing state in s'; any s whose root never returns to itself collapses onto it
    other = np.zeros((2, 2, 2))
    other[:, 0, 1] = other[:, 1, 1] = 1.0
    local = np.zeros((2, 3, 3))
    local[0, 0, 1] = local[1, 0, 2] = 1.0
    local[:, 1, 1] = local[:, 2, 2] = 1.0
    assert collapse_witness(local, other, 0.0) and transfer_within(local, other, 0.0)
    local[0, 0, 0], local[0, 0, 1] = 0.5, 0.5  # now the root keeps mass s' cannot keep
    assert not collapse_witness(local, other, 0.0)
    assert proves_infeasible(screen_invariants([local]), 0, screen_invariants([other]), 0.0)[0]
    assert not transfer_within(local, other, 0.0)


def test_algorithm1_decides_the_same_without_the_certificates(monkeypatch):
    mdp = _estimated_like_mdp(S=60, seed=2)
    expert = learning.plan(mdp, np.array([1.0, -0.5]))
    demos = learning.sample_trajectories(mdp, expert, 3, 15, seed=4)
    homomorphism.clear_caches(mdp)
    fast, fast_stats = G.soft_local_homomorphism_with_stats(mdp, demos)
    homomorphism.clear_caches(mdp)
    monkeypatch.setattr(homomorphism, "proves_infeasible",
                        lambda local, i, others, epsilon: np.zeros(others.n.size, dtype=bool))
    monkeypatch.setattr(homomorphism, "collapse_witness", lambda *args: False)
    slow, slow_stats = G.soft_local_homomorphism_with_stats(mdp, demos)
    homomorphism.clear_caches(mdp)
    assert slow_stats.lps_solved > fast_stats.lps_solved  # the certificates settled some pairs
    decided = {k: v <= homomorphism.LP_TOLERANCE for k, v in fast_stats.errors.items()}
    assert decided == {k: v <= homomorphism.LP_TOLERANCE for k, v in slow_stats.errors.items()}
    np.testing.assert_array_equal(fast, slow)

