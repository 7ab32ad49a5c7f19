"""The learning core's contracts: an immutable MDP, options checked by name, one FixedRows,
and the shared Eq. 5 / Eq. 6 / P_pi / sampling primitives agreeing with their definitions."""

import ast
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

import learning
from learning import MDP, bootstrapped_mmp, feature_expectations, hoeffding_bound, maxent_irl, mmp, occupancy, solve
from learning.domains import gridworld
from learning.errors import SolverError
from learning.flow import feature_counts, policy_transitions
from learning.mdp import FixedRows, demonstration_starts, fixed_rows, parse_start, with_initial
from learning.planning import BellmanFactor
from learning.sampling import next_states, sample_rows
from learning.soft import soft_occupancy, soft_solve

LEARNING = Path(learning.__file__).parent


def small():
    d = gridworld(4, 4, seed=0)
    pi = learning.plan(d.mdp, d.weights)
    demos = learning.sample_trajectories(d.mdp, pi, 2, 10, seed=0)
    return d.mdp, d.weights, demos


# ---- immutability ----------------------------------------------------------------------------
def test_assigning_an_mdp_attribute_raises_a_clear_error():
    mdp, _, _ = small()
    with pytest.raises(AttributeError, match="MDP is immutable: cannot set 'gamma'"):
        mdp.gamma = 1.0
    with pytest.raises(AttributeError, match="immutable"):
        del mdp.initial
    assert mdp.gamma == 0.99


@pytest.mark.parametrize("view", ["T", "F", "initial", "T_transposed", "flow", "bellman_rows", "successors",
                                  "transition_cdf", "action_sum"])
def test_stored_arrays_and_derived_views_are_read_only(view):
    mdp, _, _ = small()
    x = getattr(mdp, view)
    arr = x.data if sp.issparse(x) else x
    with pytest.raises(ValueError, match="read-only"):
        arr[0] = 0.5


def test_the_callers_arrays_are_copied_not_frozen():
    T = sp.csr_matrix(np.array([[0.5, 0.5], [0.0, 1.0]]))
    alpha = np.array([1.0, 0.0])
    mdp = MDP(T, np.ones((2, 1)), alpha, 0.9, n_actions=1)
    T.data[0] = 0.25  # still writable, and the MDP does not see it
    alpha[0] = 0.5
    assert mdp.T[0, 0] == 0.5 and mdp.initial[0] == 1.0


def test_derived_views_are_computed_once_and_shared_by_with_initial():
    mdp, _, demos = small()
    flow, rows = mdp.flow, mdp.bellman_rows
    assert mdp.flow is flow
    other = with_initial(mdp, demos, "demonstrations")
    assert other is not mdp and other.flow is flow and other.bellman_rows is rows
    np.testing.assert_array_equal(other.initial, demonstration_starts(mdp, demos))
    assert mdp.initial[0] == 1.0 and mdp.initial.sum() == 1.0  # the original keeps its alpha


@pytest.mark.parametrize("gamma, message", [
    ("0.9", r"gamma must be a real number in \[0, 1\), got '0.9' \(str\)"),
    (True, "gamma must be a real number"),
    (1.0, r"gamma must be a finite number in \[0, 1\)"),
    (float("nan"), "gamma must be a finite number"),
])
def test_gamma_is_checked_by_type_and_range(gamma, message):
    with pytest.raises(ValueError, match=message):
        MDP(np.ones((1, 1, 1)), np.ones((1, 1)), np.ones(1), gamma)


def test_complex_inputs_are_refused():
    T = np.ones((1, 1, 1), dtype=complex)
    with pytest.raises(ValueError, match="transitions must be real numbers"):
        MDP(T, np.ones((1, 1)), np.ones(1), 0.5)
    with pytest.raises(ValueError, match="transitions must be real numbers"):
        MDP(sp.csr_matrix(T.reshape(1, 1)), np.ones((1, 1)), np.ones(1), 0.5)
    with pytest.raises(ValueError, match="features must be real numbers"):
        MDP(np.ones((1, 1, 1)), np.ones((1, 1)) * 1j, np.ones(1), 0.5)


# ---- learner options ---------------------------------------------------------------------------
@pytest.mark.parametrize("learner", [mmp, bootstrapped_mmp])
@pytest.mark.parametrize("option, value, message", [
    ("tol", float("nan"), "tol must be finite"),
    ("step", float("nan"), "step must be finite"),
    ("step", 0.0, "step must be > 0"),
    ("lam", -1.0, "lam must be >= 0"),
    ("iterations", 2.5, "iterations must be an integer, got 2.5"),
    ("iterations", 0, "iterations must be an integer >= 1"),
    ("w0", np.zeros(3), r"w0 must have shape \(4,\), got \(3,\)"),
    ("w0", np.array([0.0, np.nan, 0.0, 0.0]), "w0 contains NaN"),
    ("q", 3, "q must be 1 or 2"),
    ("schedule", "fast", "schedule must be one of"),
])
def test_mmp_options_are_checked_by_name(learner, option, value, message):
    mdp, _, demos = small()
    with pytest.raises(ValueError, match=message):
        learner(mdp, demos, **{option: value})


def test_mmp_accepts_integral_floats():
    mdp, _, demos = small()
    assert mmp(mdp, demos, optimizer="subgradient", iterations=3.0).iterations <= 3


@pytest.mark.parametrize("option, value, message", [
    ("tol", float("nan"), "tol must be finite"),
    ("iterations", 2.5, "iterations must be an integer"),
    ("init", np.zeros(2), r"init must have shape \(4,\)"),
    ("temperature", "1", "temperature must be a real number"),
])
def test_maxent_options_are_checked_by_name(option, value, message):
    mdp, _, demos = small()
    with pytest.raises(ValueError, match=message):
        maxent_irl(mdp, demos, **{option: value})


@pytest.mark.parametrize("kwargs, message", [
    (dict(epsilon=-0.1), "epsilon must be > 0"),
    (dict(epsilon=float("nan")), "epsilon must be finite"),
    (dict(epsilon=0.1, n_trajectories=2.5), "n_trajectories must be an integer"),
    (dict(epsilon=0.1, horizon=0), "horizon must be an integer >= 1"),
])
def test_hoeffding_bound_checks_its_arguments(kwargs, message):
    args = dict(n_trajectories=10, horizon=50, gamma=0.9, f_min=0.0, f_max=1.0) | kwargs
    with pytest.raises(ValueError, match=message):
        hoeffding_bound(**args)


def test_sampling_and_planning_check_integer_options():
    mdp, w, _ = small()
    pi = learning.plan(mdp, w)
    with pytest.raises(ValueError, match="horizon must be an integer"):
        learning.sample_trajectories(mdp, pi, 2, 2.5, seed=0)
    with pytest.raises(ValueError, match="max_iter must be an integer"):
        solve(mdp, w, max_iter=2.5)
    with pytest.raises(ValueError, match="trials must be an integer"):
        learning.monte_carlo_average_reward(mdp, pi, w, 5, trials=1.5)


# ---- one FixedRows ---------------------------------------------------------------------------
def test_one_fixed_rows_serves_solve_and_soft_solve():
    import learning.soft

    mdp, w, _ = small()
    assert learning.soft.FixedRows is FixedRows
    fixed = FixedRows.of(mdp, {0: 1, 5: [0.5, 0.5, 0.0, 0.0]})
    assert isinstance(fixed, FixedRows) and fixed_rows(mdp, fixed) is fixed
    by_rows, by_dict = solve(mdp, w, fixed=fixed), solve(mdp, w, fixed={0: 1, 5: [0.5, 0.5, 0.0, 0.0]})
    np.testing.assert_array_equal(by_rows.policy, by_dict.policy)
    np.testing.assert_array_equal(by_rows.policy[5], [0.5, 0.5, 0.0, 0.0])
    soft = soft_solve(mdp, w, fixed=fixed)
    np.testing.assert_array_equal(soft.policy[0], [0, 1, 0, 0])
    assert isinstance(fixed_rows(mdp, None), FixedRows)


# ---- SolverError without an import cycle ------------------------------------------------------
def _imports(module: str) -> set[str]:
    tree = ast.parse((LEARNING / f"{module}.py").read_text())
    return {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}


def test_solver_error_lives_where_both_lp_modules_import_it():
    import importlib

    lpal, column_generation = (importlib.import_module(f"learning.{m}") for m in ("lpal", "column_generation"))
    assert lpal.SolverError is SolverError is column_generation.SolverError is learning.SolverError
    assert "lpal" not in _imports("column_generation")
    assert "errors" in _imports("lpal") and "errors" in _imports("column_generation")


def test_no_module_of_learning_reads_a_string_keyed_cache():
    offenders = [p.name for p in LEARNING.rglob("*.py") if "._cache" in p.read_text()]
    assert offenders == []


# ---- the shared primitives against their definitions -------------------------------------------
def test_flow_occupancy_and_feature_counts_agree_with_their_definitions():
    mdp, w, _ = small()
    pi = learning.plan(mdp, w)
    mu = occupancy(mdp, pi)
    np.testing.assert_allclose(mdp.flow @ mu.reshape(-1), mdp.initial, atol=1e-10)
    np.testing.assert_allclose(feature_counts(mdp, mu), mdp.features.reshape(-1, 4).T @ mu.reshape(-1))
    np.testing.assert_allclose(feature_expectations(mdp, pi), feature_counts(mdp, mu))
    dense_T = mdp.T.toarray().reshape(16, 4, 16)
    np.testing.assert_allclose(policy_transitions(mdp, pi).toarray(), np.einsum("sa,sat->st", pi, dense_T))
    # mu(s) = sum_t gamma^t (alpha P^t)(s), truncated where gamma^t is negligible
    P, d, total = np.einsum("sa,sat->st", pi, dense_T), mdp.initial.copy(), np.zeros(16)
    for t in range(4000):
        total += mdp.gamma**t * d
        d = d @ P
    np.testing.assert_allclose(mu.sum(axis=1), total, atol=1e-6)


def test_soft_solve_uses_the_shared_bellman_factor():
    mdp, w, _ = small()
    p = soft_solve(mdp, w)
    assert isinstance(p.factor, BellmanFactor)
    mu = soft_occupancy(mdp, p)
    np.testing.assert_allclose(mu, occupancy(mdp, p.policy), atol=1e-10)
    np.testing.assert_allclose(mu.sum(), 1 / (1 - mdp.gamma))


def test_the_row_sampler_draws_each_row_in_proportion():
    M = sp.csr_matrix(np.array([[0.2, 0.0, 0.8], [0.0, 3.0, 1.0]]))  # rows need not be normalised
    rng = np.random.default_rng(0)
    n = 40_000
    draws = sample_rows(M, np.repeat([0, 1], n), rng)
    f0 = np.bincount(draws[:n], minlength=3) / n
    f1 = np.bincount(draws[n:], minlength=3) / n
    np.testing.assert_allclose(f0, [0.2, 0.0, 0.8], atol=0.01)
    np.testing.assert_allclose(f1, [0.0, 0.75, 0.25], atol=0.01)
    mdp, _, _ = small()
    rows = np.full(n, 5 * 4 + 1)
    freq = np.bincount(next_states(mdp, rows, np.random.default_rng(1)), minlength=16) / n
    np.testing.assert_allclose(freq, mdp.T[5 * 4 + 1].toarray().ravel(), atol=0.01)


def test_parse_start():
    mdp, _, _ = small()
    np.testing.assert_array_equal(parse_start(mdp, None), mdp.initial)
    assert parse_start(mdp, 3)[3] == 1.0
    with pytest.raises(ValueError, match=r"start state 16 out of range \[0, 16\)"):
        parse_start(mdp, 16)
    with pytest.raises(ValueError, match="distribution over the states"):
        parse_start(mdp, np.ones(16))
    assert math.isclose(parse_start(mdp, np.full(16, 1 / 16)).sum(), 1.0)
