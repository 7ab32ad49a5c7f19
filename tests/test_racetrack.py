"""The discrete racetrack of section 7.4: hand-checked dynamics, features, metrics, expert."""

import numpy as np
import pytest
import scipy.sparse as sp

import learning
import models
from learning.domains.racetrack import (
    FINISH, RacetrackDynamics, RacetrackStates, build_racetrack_mdp, move_path,
    racetrack, start_distribution,
)
from learning.domains.racetrack_metrics import PAPER_TRIALS, monte_carlo_race_metrics, race_metrics

# y = 3 is the top row; S = (1, 2), a wall at (3, 2), the finish at (7, 1) on the map's edge
SMALL = """\
#########
#S.#....#
#......F#
#########
"""
NOTHING, XPLUS, XMINUS, YPLUS, YMINUS = range(5)


@pytest.fixture(scope="module")
def small():
    return racetrack(models.parse_track(SMALL, "small"))


@pytest.fixture(scope="module")
def track1():
    return racetrack(models.load_track("racetrack-1"), start="fixed")


@pytest.fixture(scope="module")
def track2():
    return racetrack(models.load_track("racetrack-2"), start="random")


def row(d, cell, velocity, action):
    """{(cell, velocity) or 'restart': probability} of T(s, a, .) and the features f(s, a)."""
    st = d.states
    r = st.index(cell, velocity) * 5 + action
    T = d.mdp.T[r]
    out = {}
    for s, p in zip(T.indices, T.data):
        key = "restart" if d.mdp.initial[s] > 0 and d.dynamics.finish[r] > 0 else (st.cell_of(s), st.velocity_of(s))
        out[key] = out.get(key, 0.0) + p
    return out, d.mdp.F[r].toarray().ravel()


def test_state_counts_are_the_papers(track1, track2):
    assert track1.states.n_states == track1.mdp.n_states == 236 * 25 == 5900
    assert track2.states.n_states == track2.mdp.n_states == 204 * 25 == 5100
    assert track1.mdp.n_actions == 5 and track1.mdp.n_features == 3
    assert track1.coordinates.shape == (5900, 4)


def test_index_round_trip(track1):
    st = track1.states
    for s in [0, 1, 24, 25, 777, 5899]:
        assert st.index(st.cell_of(s), st.velocity_of(s)) == s
        assert tuple(st.coordinates[s]) == (*st.cell_of(s), *st.velocity_of(s))
    with pytest.raises(ValueError):
        st.index((0, 0), (0, 0))  # a wall
    with pytest.raises(ValueError):
        st.index(st.cell_of(0), (3, 0))


def test_every_row_of_T_sums_to_one_and_features_are_event_probabilities(track1, track2):
    for d in (track1, track2):
        assert np.allclose(np.asarray(d.mdp.T.sum(axis=1)).ravel(), 1.0)
        F = d.mdp.F.toarray()
        assert np.allclose(F.sum(axis=1), 1.0) and F.min() >= 0
        # features = expected indicators: finish mass of F equals the restart mass of T
        assert np.allclose(F[:, FINISH], d.dynamics.finish)


def test_low_speed_acceleration_succeeds_with_0_9(small):
    T, f = row(small, (1, 2), (0, 0), XPLUS)
    assert T == pytest.approx({((2, 2), (1, 0)): 0.9, ((1, 2), (0, 0)): 0.1})
    assert f == pytest.approx([1, 0, 0])


def test_high_speed_change_succeeds_with_0_5_and_the_other_axis_stays_low(small):
    # at vx = 2 on (1, 1): slowing down in x is a high-speed action (0.5) ...
    T, _ = row(small, (1, 1), (2, 0), XMINUS)
    assert T == pytest.approx({((2, 1), (1, 0)): 0.5, ((3, 1), (2, 0)): 0.5})
    # ... while changing vy (|vy| = 0) succeeds with 0.9: the success (2, 1) clips the wall
    # corner (3, 2) and is off-road; the failure keeps moving at (2, 0)
    T, f = row(small, (1, 1), (2, 0), YPLUS)
    assert T == pytest.approx({((1, 1), (0, 0)): 0.9, ((3, 1), (2, 0)): 0.1})
    assert f == pytest.approx([0.1, 0.9, 0])


def test_clipped_action_is_deterministic(small):
    T, _ = row(small, (1, 1), (2, 0), XPLUS)
    assert T == pytest.approx({((3, 1), (2, 0)): 1.0})


def test_off_road_resets_velocity_and_keeps_position(small):
    T, f = row(small, (2, 2), (1, 0), NOTHING)  # into the wall at (3, 2)
    assert T == pytest.approx({((2, 2), (0, 0)): 1.0})
    assert f == pytest.approx([0, 1, 0])


def test_multi_cell_move_through_a_wall_is_off_road(small):
    # (2, 2) -> (4, 2) is road at both ends but passes the wall (3, 2)
    T, f = row(small, (2, 2), (2, 0), NOTHING)
    assert T == pytest.approx({((2, 2), (0, 0)): 1.0})
    assert f == pytest.approx([0, 1, 0])
    # a diagonal move that only touches the wall's corner is off-road too (supercover)
    assert [c[:2] for c in move_path(1, 1)] == [(0, 1), (1, 0), (1, 1)]
    T, _ = row(small, (2, 1), (1, 1), NOTHING)
    assert T == pytest.approx({((2, 1), (0, 0)): 1.0})
    T, _ = row(small, (1, 1), (1, 1), NOTHING)  # the same move where the corner is free
    assert T == pytest.approx({((2, 2), (1, 1)): 1.0})


def test_reaching_or_passing_the_finish_restarts_with_the_finish_feature(small):
    T, f = row(small, (6, 1), (1, 0), NOTHING)  # lands on F
    assert T == pytest.approx({"restart": 1.0})
    assert f == pytest.approx([0, 0, 1])
    # passes F at (7, 1) before the outside of the map at (8, 1): the finish comes first
    T, f = row(small, (6, 1), (2, 0), NOTHING)
    assert T == pytest.approx({"restart": 1.0})
    assert f == pytest.approx([0, 0, 1])
    # the restart goes to the start distribution: S at zero velocity
    assert small.mdp.initial[small.states.index((1, 2), (0, 0))] == 1.0
    # mixed: success (vx 1 -> 2) passes F, failure stays on the road
    T, f = row(small, (5, 1), (1, 0), XPLUS)
    assert f == pytest.approx([0.1, 0, 0.9])
    assert T == pytest.approx({"restart": 0.9, ((6, 1), (1, 0)): 0.1})


def test_states_on_the_finish_line_have_finished(small):
    s = small.states.index((7, 1), (0, 0))
    assert np.allclose(small.mdp.F.toarray()[s * 5:(s + 1) * 5, FINISH], 1.0)


def test_start_distributions(track2):
    st = track2.states
    fixed = start_distribution(st, "fixed")
    assert fixed[st.index(models.load_track("racetrack-2").start_cells[0], (0, 0))] == 1.0
    rnd = track2.mdp.initial
    assert np.count_nonzero(rnd) == 204 - len(models.load_track("racetrack-2").finish_cells)
    assert np.all(rnd[st.finish_states()] == 0)
    assert all(st.velocity_of(s) == (0, 0) for s in np.flatnonzero(rnd))
    with pytest.raises(ValueError, match="start"):
        start_distribution(st, "anywhere")


def test_random_start_with_fixed_restart():
    track = models.load_track("racetrack-2")
    d = racetrack(track, start="random", restart="fixed")
    st = d.states
    start = st.index(track.start_cells[0], (0, 0))
    assert np.count_nonzero(d.mdp.initial) > 100  # the first lap starts anywhere
    np.testing.assert_allclose(np.asarray(d.mdp.T.sum(axis=1)).ravel(), 1.0)
    finishing = np.flatnonzero(d.dynamics.finish > 0)
    restart_mass = d.mdp.T[finishing].tocsc()[:, start].toarray().ravel()
    np.testing.assert_allclose(restart_mass - d.dynamics.finish[finishing], 0.0, atol=1e-12)  # all at the start line
    assert d.mdp.T.nnz < racetrack(track, start="random").mdp.T.nnz / 3
    pi = learning.plan(d.mdp, d.weights)
    exact = race_metrics(d, pi, 50)
    mc = monte_carlo_race_metrics(d, pi, 50, trials=2000, seed=1)
    assert abs(mc.reward_per_step - exact.reward_per_step) < 4 * mc.reward_per_step_se + 1e-9
    with pytest.raises(ValueError, match="restart"):
        build_racetrack_mdp(d.dynamics, d.mdp.initial, restart=np.ones(3))


def test_builder_takes_estimated_dynamics(small):
    # A model given as event-split matrices (as issue 6 estimates them) gets the same features.
    dyn = small.dynamics
    mdp = build_racetrack_mdp(RacetrackDynamics(dyn.on_road, dyn.off_road, dyn.finish), small.mdp.initial, 0.99)
    assert (abs(mdp.T - small.mdp.T)).max() < 1e-12
    assert (abs(mdp.F - small.mdp.F)).max() < 1e-12
    half = RacetrackDynamics(dyn.on_road * 0.5, dyn.off_road * 0.5, dyn.finish * 0.5 + 0.5)
    mdp = build_racetrack_mdp(half, small.mdp.initial)
    assert np.allclose(mdp.F.toarray()[:, FINISH], dyn.finish * 0.5 + 0.5)
    with pytest.raises(ValueError, match="sums to"):
        build_racetrack_mdp(RacetrackDynamics(dyn.on_road * 0.5, dyn.off_road, dyn.finish), small.mdp.initial)


def test_expert_reaches_the_finish(track1, track2):
    for d, name in ((track1, "racetrack-1"), (track2, "racetrack-2")):
        pi = learning.plan(d.mdp, d.weights)
        m = race_metrics(d, pi, PAPER_TRIALS[name][1])
        assert m.finish_rate > 0.99
        assert m.steps_to_finish < 25
        assert m.reward_per_step > 10
        uniform = race_metrics(d, np.full((d.mdp.n_states, 5), 0.2), PAPER_TRIALS[name][1])
        assert uniform.reward_per_step < m.reward_per_step / 2
        assert uniform.offroads_per_step > 5 * m.offroads_per_step


def test_exact_metrics_match_monte_carlo_and_average_reward(track1):
    pi = learning.plan(track1.mdp, track1.weights)
    exact = race_metrics(track1, pi, 30)
    assert exact.reward_per_step == pytest.approx(learning.average_reward(track1.mdp, pi, track1.weights, 30))
    mc = monte_carlo_race_metrics(track1, pi, 30, trials=2000, seed=3)
    assert abs(mc.reward_per_step - exact.reward_per_step) < 4 * mc.reward_per_step_se + 1e-9
    assert abs(mc.steps_to_finish - exact.steps_to_finish) < 4 * mc.steps_to_finish_se + 0.05
    assert abs(mc.offroads_per_step - exact.offroads_per_step) < 4 * mc.offroads_per_step_se + 1e-9
    assert mc == monte_carlo_race_metrics(track1, pi, 30, trials=2000, seed=3)  # seeded


def test_metrics_count_offroads_and_truncate_steps(small):
    # always "nothing" at zero velocity: never moves, never finishes, never off-road
    still = np.zeros((small.mdp.n_states, 5))
    still[:, NOTHING] = 1.0
    m = race_metrics(small, still, 10)
    assert m == (5.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # always vx+1 from S: step 1 on-road (to (2, 2) w.p. 0.9, else stays); step 2 from (2, 2)
    # hits the wall at (3, 2) whatever the outcome, from S it is on-road again
    push = np.zeros((small.mdp.n_states, 5))
    push[:, XPLUS] = 1.0
    m = race_metrics(small, push, 2)
    assert m.offroads_per_step == pytest.approx(0.9 / 2)
    assert m.reward_per_step == pytest.approx((5 + 0.1 * 5) / 2)
    assert m.steps_to_finish == 2 and m.finish_rate == 0


def test_racetrack_is_fast_to_build(track1):
    import time

    t0 = time.perf_counter()
    racetrack(models.load_track("racetrack-1"))
    assert time.perf_counter() - t0 < 1.0


def test_learning_takes_a_duck_typed_track():
    class Grid:
        road_cells = [(0, 0), (1, 0), (2, 0)]
        start_cells = [(0, 0)]
        finish_cells = [(2, 0)]

        def is_road(self, x, y):
            return (x, y) in self.road_cells

        def is_finish(self, x, y):
            return (x, y) == (2, 0)

    d = racetrack(Grid())
    assert d.mdp.n_states == 75
    assert isinstance(d.states, RacetrackStates) and sp.issparse(d.mdp.T)


def test_track_show_prints_the_map_and_draws_an_expert_run(tmp_path, capsys):
    from experiments.cli import main

    png = tmp_path / "expert.png"
    assert main(["track", "show", "racetrack-1", "--expert-png", str(png)]) == 0
    out = capsys.readouterr().out
    assert "5900 states" in out and str(models.load_track("racetrack-1")) in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_expert_run_on_the_map_finishes(track1):
    from experiments.racetrack.track_map import race_once

    steps = race_once(track1, learning.plan(track1.mdp, track1.weights), seed=0)
    assert steps[-1][2] == FINISH and len(steps) < 30
    assert track1.states.cell_of(steps[0][0]) == models.load_track("racetrack-1").start_cells[0]


def test_track_show_rejects_a_bad_map(tmp_path, capsys):
    from experiments.cli import main

    bad = tmp_path / "bad.txt"
    bad.write_text("#S.x#\n")
    assert main(["track", "show", str(bad)]) == 2
    assert "unknown character 'x'" in capsys.readouterr().err
