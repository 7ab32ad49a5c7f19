"""abstraction: discretiser round trips, the estimate against brute-force env rollouts, the cache,
demonstrations, the table policy and the episode predictions."""

import numpy as np
import pytest

import abstraction
import learning
import models
import sim
from abstraction.cache import load_npz
from abstraction.estimate import outcome_codes
from abstraction.evaluation import greedy, measure_episodes, predict_episode
from learning.domains.racetrack import TRUE_WEIGHTS, racetrack
from learning.domains.racetrack_metrics import race_metrics


@pytest.fixture(scope="module")
def env():
    e = sim.RacetrackEnv("tiny")
    yield e
    e.close()


@pytest.fixture(scope="module")
def disc(env):
    return abstraction.Discretizer.for_env(env)


@pytest.fixture(scope="module")
def estimate(env, tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    mdp, report = abstraction.estimate_model(env, samples=60, seed=3, cache_dir=cache, holdout_pairs=50)
    return mdp, report, cache


# ---- discretiser -----------------------------------------------------------------------------

@pytest.mark.parametrize("track", ["tiny", "racetrack-1"])
def test_sampled_states_map_back_to_their_discrete_state(track):
    d = abstraction.Discretizer(models.load_track(track))
    rng = np.random.default_rng(0)
    states = np.repeat(np.arange(d.n_states), 4)
    samples = d.sample(states, rng)
    np.testing.assert_array_equal(d.states_of(samples), states)
    np.testing.assert_array_equal(d.states_of(d.centre(np.arange(d.n_states))), np.arange(d.n_states))
    # the velocity box stays inside the level's rounding interval, as the env rounds
    levels = sim.velocity_levels(samples[:, 2:])
    np.testing.assert_array_equal(levels, d.states.velocities[states % 25])


def test_sampled_positions_keep_the_bumper_off_the_walls(disc):
    # tiny's start cell (1, 3) has walls left, above and below, road to the right
    s = disc.states.index((1, 3), (0, 0))
    xy = disc.sample(np.full(2000, s), np.random.default_rng(1))[:, :2]
    m = disc.wall_margin
    assert m == pytest.approx(0.25)
    assert xy[:, 0].min() >= 1 + m and xy[:, 1].min() >= 3 + m and xy[:, 1].max() <= 4 - m
    assert xy[:, 0].max() > 1.95  # no wall on the right: the sampler reaches the border


def test_discretizer_is_the_envs_own_rounding(env, disc):
    obs, info = env.reset(seed=0, options={"state": (2.3, 3.6, 1.5, -0.49)})
    s = disc(obs)
    assert disc.states.cell_of(s) == info["cell"] and disc.states.velocity_of(s) == info["velocity_level"]


def test_discretizer_rejects_bad_input(disc):
    with pytest.raises(ValueError, match="not on a road cell"):
        disc((0.5, 0.5, 0.0, 0.0))  # a wall cell of tiny
    with pytest.raises(ValueError, match="not on a road cell"):
        disc.states_of(np.array([[np.nan, 3.5, 0, 0]]))
    with pytest.raises(ValueError, match="shape"):
        disc.states_of(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="velocity_spread"):
        abstraction.Discretizer(models.load_track("tiny"), velocity_spread=0.5)
    with pytest.raises(ValueError, match="states must be"):
        disc.sample(np.array([disc.n_states]), np.random.default_rng(0))


# ---- the estimate ----------------------------------------------------------------------------

def _brute_force_row(env, disc, row, n, rng):
    """Outcome frequencies of ``n`` env.reset(state) + env.step(a) from sampled starts."""
    s, a = divmod(row, 5)
    S = disc.n_states
    codes = []
    for i, start in enumerate(disc.sample(np.full(n, s), rng)):
        env.reset(seed=10_000 + i, options={"state": start})
        _, _, _, _, info = env.step(a)
        nxt = 0 if info["finish"] else disc(env.state)
        codes.append(outcome_codes(np.array([nxt]), np.array([info["wall_contact"]]), np.array([info["finish"]]), S)[0])
    return np.bincount(codes, minlength=2 * S + 1) / n


def test_estimate_converges_to_brute_force_rollouts(env, disc, estimate):
    _, report, _ = estimate
    _, coarse = abstraction.estimate_model(env, samples=4, seed=3, cache_dir=None, holdout_pairs=0)
    idx = disc.states.index
    rows = [idx((1, 3), (0, 0)) * 5 + 1,  # from rest, accelerate right
            idx((3, 3), (2, 0)) * 5 + 0,  # fast towards the corner wall
            idx((4, 2), (0, -1)) * 5 + 4,  # down the corridor, faster
            idx((4, 1), (1, 0)) * 5 + 1]  # towards the finish
    rng = np.random.default_rng(11)
    fine_tv, coarse_tv = [], []
    for row in rows:
        q = _brute_force_row(env, disc, row, 300, rng)
        fine_tv.append(0.5 * np.abs(_outcome_row(report, row) - q).sum())
        coarse_tv.append(0.5 * np.abs(_outcome_row(coarse, row) - q).sum())
    assert max(fine_tv) < 0.2, fine_tv
    assert np.mean(fine_tv) < np.mean(coarse_tv) - 0.05, (fine_tv, coarse_tv)


def _outcome_row(report, row):
    """The (2S+1) outcome distribution of a pair, from the estimated model's event split."""
    dyn = report.domain.dynamics
    return np.concatenate([dyn.on_road[row].toarray().ravel(), dyn.off_road[row].toarray().ravel(), [dyn.finish[row]]])


def test_estimate_rows_are_distributions_and_features_are_the_racetracks(estimate, disc):
    mdp, report, _ = estimate
    S = disc.n_states
    np.testing.assert_allclose(np.asarray(mdp.T.sum(axis=1)).ravel(), 1.0, atol=1e-12)
    F = mdp.F.toarray()
    np.testing.assert_allclose(F.sum(axis=1), 1.0, atol=1e-12)  # on-road + off-road + finish
    assert mdp.n_features == 3 and np.all(F >= 0)
    # finish cells keep the analytic convention; every other pair was rolled out 60 times
    fin = disc.states.finish_states()
    rows = (fin[:, None] * 5 + np.arange(5)).ravel()
    np.testing.assert_allclose(F[rows, 2], 1.0)
    assert np.all(report.pair_samples[rows] == 0)
    others = np.setdiff1d(np.arange(S * 5), rows)
    assert np.all(report.pair_samples[others] == 60)
    np.testing.assert_array_equal(np.asarray(report.counts[others].sum(axis=1)).ravel(), 60)
    # the start distribution is the start cell at rest
    assert mdp.initial[disc.states.index((1, 3), (0, 0))] == 1.0


def test_report_measures_holdout_and_distance_to_the_paper(estimate):
    _, report, _ = estimate
    s = report.summary()
    assert s["holdout_pairs"] == 50 and 0 < s["holdout_tv_floor_mean"] < s["holdout_tv_mean"] < 0.5
    # the estimate is as good as its 60 samples allow: near a perfect 60-sample estimate's distance
    assert s["holdout_tv_floor_mean"] < s["holdout_tv_floor_estimate_mean"]
    assert abs(s["holdout_tv_mean"] - s["holdout_tv_floor_estimate_mean"]) < 0.05
    assert 0 < s["analytic_tv_mean"] <= 1
    for speed in ("low", "high"):
        assert s["success"][speed]["rollouts"] > 0 and 0 < s["success"][speed]["success"] < 1


def test_cached_reload_equals_the_fresh_estimate(env, estimate):
    mdp, report, cache = estimate
    again, rep2 = abstraction.estimate_model(env, samples=60, seed=3, cache_dir=cache, holdout_pairs=50)
    assert rep2.cached and not report.cached and rep2.cache_path == report.cache_path
    assert (abs(again.T - mdp.T)).max() == 0 and (abs(again.F - mdp.F)).max() == 0
    np.testing.assert_array_equal(again.initial, mdp.initial)
    assert (abs(rep2.counts - report.counts)).max() == 0
    np.testing.assert_array_equal(rep2.holdout_tv, report.holdout_tv)
    assert rep2.summary()["success"] == report.summary()["success"]
    # the key covers the seed: another seed is another file
    _, rep3 = abstraction.estimate_model(env, samples=60, seed=4, cache_dir=cache, holdout_pairs=0)
    assert not rep3.cached and rep3.cache_path != report.cache_path


def test_a_corrupt_cache_file_is_recomputed(env, tmp_path):
    _, rep = abstraction.estimate_model(env, samples=2, seed=0, cache_dir=tmp_path, holdout_pairs=0)
    rep.cache_path.write_bytes(b"not an npz")
    assert load_npz(rep.cache_path) is None
    _, again = abstraction.estimate_model(env, samples=2, seed=0, cache_dir=tmp_path, holdout_pairs=0)
    assert not again.cached and load_npz(rep.cache_path) is not None


def test_estimate_is_seeded(env):
    a, _ = abstraction.estimate_model(env, samples=3, seed=7, cache_dir=None, holdout_pairs=0)
    b, _ = abstraction.estimate_model(env, samples=3, seed=7, cache_dir=None, holdout_pairs=0, jobs=1)
    c, _ = abstraction.estimate_model(env, samples=3, seed=8, cache_dir=None, holdout_pairs=0)
    assert (abs(a.T - b.T)).max() == 0 and (abs(a.T - c.T)).max() > 0


def test_estimate_rejects_bad_input(env):
    with pytest.raises(ValueError, match="samples"):
        abstraction.estimate_model(env, samples=0, cache_dir=None)
    with pytest.raises(ValueError, match="prior_weight"):
        abstraction.estimate_model(env, prior_weight=-1, cache_dir=None)
    cont = sim.RacetrackEnv("tiny", action_mode="continuous")
    with pytest.raises(ValueError, match="discrete-action"):
        abstraction.estimate_model(cont, cache_dir=None)


def test_prior_weight_mixes_in_the_analytic_model(env, disc):
    pure, rp = abstraction.estimate_model(env, samples=2, seed=0, cache_dir=None, holdout_pairs=0)
    mixed, rm = abstraction.estimate_model(env, samples=2, seed=0, cache_dir=None, holdout_pairs=0, prior_weight=2.0)
    analytic = racetrack(models.load_track("tiny"))
    # with as many pseudo-rollouts as rollouts, every row is the average of both
    expected = 0.5 * (rp.domain.dynamics.off_road + analytic.dynamics.off_road)
    rows = np.flatnonzero(rp.pair_samples)
    assert abs(rm.domain.dynamics.off_road[rows] - expected[rows]).max() < 1e-12


# ---- demonstrations and the table policy --------------------------------------------------------

def test_discretized_demonstrations_take_the_decision_states(env, disc):
    expert = np.zeros((disc.n_states, 5))
    expert[:, 1] = 1.0
    trajs = sim.drive(env, abstraction.TablePolicy(expert, disc), episodes=2, seed=0, discretizer=disc)
    demos = abstraction.discretize_demonstrations(trajs, disc)
    for t, d in zip(trajs, demos):
        assert len(d) == t.steps  # the state after the last step is dropped
        assert [s for s, _ in d] == list(t.discrete_states[:-1]) and all(a == 1 for _, a in d)


def test_continuous_commands_map_to_the_discrete_action():
    states = np.array([[0, 0, 0.0, 0.0], [0, 0, 1.0, 0.0], [0, 0, 1.0, 1.0], [0, 0, 0.0, 2.0], [0, 0, 0.0, 0.0]])
    commands = np.array([[0.5, 0.0], [0.5, 0.0], [0.5, 0.0], [0.0, 0.5], [1.0, -0.5]])
    # +x from rest; keep level 1; vx stays, so slow down y? no: (1,1) -> target (1,0) -> vy-1;
    # (0,2) -> target (0,1) -> vy-1; both axes asked: the larger change (x +2) wins
    np.testing.assert_array_equal(abstraction.continuous_to_discrete(states, commands), [1, 0, 4, 4, 1])


def test_discretize_demonstrations_rejects_empty_trajectories(env, disc):
    t = sim.drive(env, lambda obs: 0, episodes=1, seed=0)[0]
    t.rewards = t.rewards[:0]
    with pytest.raises(ValueError, match="no decision step"):
        abstraction.discretize_demonstrations([t], disc)


def test_table_policy_greedy_and_sampled(disc):
    pi = np.zeros((disc.n_states, 5))
    pi[:, 2] = 0.6
    pi[:, 3] = 0.4
    obs = np.array([2.5, 3.5, 0.0, 0.0])
    assert abstraction.TablePolicy(pi, disc)(obs) == 2
    sampled = abstraction.TablePolicy(pi, disc, mode="sample", seed=0)
    draws = [sampled(obs) for _ in range(2000)]
    assert set(draws) == {2, 3} and abs(np.mean(np.array(draws) == 2) - 0.6) < 0.05
    sampled.reset(5)
    first = [sampled(obs) for _ in range(20)]
    sampled.reset(5)
    assert first == [sampled(obs) for _ in range(20)]
    with pytest.raises(ValueError, match="shape"):
        abstraction.TablePolicy(pi[:-1], disc)
    with pytest.raises(ValueError, match="probability"):
        abstraction.TablePolicy(pi * 2, disc)
    with pytest.raises(ValueError, match="mode"):
        abstraction.TablePolicy(pi, disc, mode="best")


# ---- predictions ---------------------------------------------------------------------------------

def test_episode_prediction_agrees_with_the_race_metrics():
    d = racetrack(models.load_track("tiny"))
    policy = learning.plan(d.mdp, TRUE_WEIGHTS)
    for horizon in (3, 12):
        pred = predict_episode(d, policy, horizon=horizon)
        exact = race_metrics(d, policy, horizon)
        assert pred.steps == pytest.approx(exact.steps_to_finish)
        assert pred.finish_rate == pytest.approx(exact.finish_rate)
    # a policy that always finishes: the renewal value is the MDP's value
    pred = predict_episode(d, policy, horizon=400)
    assert pred.finish_rate == pytest.approx(1.0)
    assert pred.race_value == pytest.approx(learning.policy_value(d.mdp, policy, TRUE_WEIGHTS), rel=1e-6)


def test_prediction_matches_mujoco_on_tiny(env, disc, estimate):
    mdp, report, _ = estimate
    expert = learning.plan(mdp, TRUE_WEIGHTS)
    trajs = sim.drive(env, abstraction.TablePolicy(expert, disc), episodes=40, seed=0)
    meas = measure_episodes(trajs, gamma=mdp.gamma)
    pred = predict_episode(report.domain, greedy(expert), horizon=env.max_steps)
    assert meas.finish_rate == 1.0 and pred.finish_rate == pytest.approx(1.0)
    assert abs(pred.steps - meas.steps) < 1.0
    assert abs(pred.race_value - meas.race_value) < 4 * meas.race_value_se + 0.05 * meas.race_value


def test_on_policy_model_replaces_only_the_visited_pairs(env, disc, estimate):
    from abstraction.diagnosis import on_policy_model

    mdp, report, _ = estimate
    expert = learning.plan(mdp, TRUE_WEIGHTS)
    trajs = sim.drive(env, abstraction.TablePolicy(expert, disc), episodes=5, seed=0)
    domain, n_pairs = on_policy_model(env, report.domain, trajs, rollouts_per_state=4)
    visited = np.unique(np.concatenate([disc.states_of(t.states[:-1]) * 5 + t.commands for t in trajs]))
    assert n_pairs == visited.size
    np.testing.assert_allclose(np.asarray(domain.mdp.T.sum(axis=1)).ravel(), 1.0, atol=1e-12)
    changed = np.flatnonzero(np.asarray(abs(domain.mdp.T - mdp.T).sum(axis=1)).ravel() > 1e-12)
    assert set(changed) <= set(visited) and changed.size > 0
    with pytest.raises(ValueError, match="rollouts_per_state"):
        on_policy_model(env, report.domain, trajs, rollouts_per_state=0)


def test_an_empty_cache_variable_means_the_default_cache(monkeypatch):
    from pathlib import Path

    from abstraction.cache import default_cache_dir

    monkeypatch.setenv("APPRENTICE_CACHE_DIR", "")
    assert default_cache_dir() == Path("runs/cache")  # not the working directory
    monkeypatch.setenv("APPRENTICE_CACHE_DIR", "/tmp/models")
    assert default_cache_dir() == Path("/tmp/models")
