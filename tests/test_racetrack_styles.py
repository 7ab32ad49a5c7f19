"""Rich racetrack features, driving styles and their optimal policies."""

import numpy as np
import pytest

import learning
import models
from learning.domains.racetrack import racetrack
from learning.domains.racetrack_features import (
    feature_basis, realised_features, rich_feature_names, state_action_features, track_geometry, with_basis,
)
from learning.domains.racetrack_styles import load_style, parse_style, style_names


@pytest.fixture(scope="module")
def track1():
    return racetrack(models.load_track("racetrack-1"))


def test_rich_basis_shape_and_range(track1):
    F, names = feature_basis(track1, "rich")
    assert F.shape == (track1.mdp.n_states * 5, len(names)) and len(names) == 32
    assert names == rich_feature_names()
    dense = F.toarray()
    assert dense.min() >= 0 and dense.max() <= 1 + 1e-12
    # the paper's three come first and sum to 1; each one-hot group sums to 1 per pair
    np.testing.assert_allclose(dense[:, :3].sum(axis=1), 1.0)
    np.testing.assert_allclose(dense[:, 3:9].sum(axis=1), 1.0)  # speed x straight/corner
    np.testing.assert_allclose(dense[:, 9:24].sum(axis=1), 1.0)  # speed x segment
    np.testing.assert_allclose(dense[:, 24:27].sum(axis=1), 1.0)  # wall bands
    np.testing.assert_allclose(dense[:, 27:30].sum(axis=1), 1.0)  # lanes


def test_geometry_known_cells(track1):
    geo = track_geometry(track1.states)
    st = track1.states
    start = st.cell_index(models.load_track("racetrack-1").start_cells[0])
    assert geo.segment[start] == 0
    finish = np.flatnonzero(st.is_finish_cell)
    assert np.all(geo.distance[finish] == 0) and np.all(geo.segment[finish] == 4)
    # the bottom straight runs +x: its bottom row (y = 1) is the right of the road, row y = 4 the left
    bottom = st.cell_index((4, 1))
    top = st.cell_index((4, 4))
    assert geo.heading[bottom][0] > 0.95
    assert geo.offset[bottom] < -1 / 3 and geo.offset[top] > 1 / 3
    assert geo.wall[bottom] == 1 and geo.wall[st.cell_index((3, 3))] == 3


def test_action_features(track1):
    sa = state_action_features(track1.states)
    s = track1.states.index((4, 2), (1, 0))
    accel, brake = sa[:, -2], sa[:, -1]
    assert accel[s * 5 + 1] == 1 and brake[s * 5 + 1] == 0  # vx 1 -> 2
    assert brake[s * 5 + 2] == 1  # vx 1 -> 0
    assert accel[s * 5 + 0] == 0 and brake[s * 5 + 0] == 0
    s2 = track1.states.index((4, 2), (2, 0))
    assert accel[s2 * 5 + 1] == 0  # the clip voids it


def test_realised_features_expectation(track1):
    """One step's realised features average to the model's expected features."""
    F = feature_basis(track1, "rich")[0].toarray()
    s, a = track1.states.index((4, 2), (1, 0)), 1
    row = F[s * 5 + a]
    on = realised_features(track1.states, [s], [a], [False], [False])[0]
    np.testing.assert_allclose(on[3:], row[3:])
    assert on[0] == 1 and on[1] == 0
    wall_fin = realised_features(track1.states, [s], [a], [True], [True])[0]
    assert wall_fin[2] == 1 and wall_fin[1] == 0  # a finish beats a wall contact


def test_styles_load_and_errors(tmp_path):
    assert set(style_names()) >= {"cautious", "racer", "keep-right"}
    st = load_style("cautious")
    assert st.vector().shape == (32,) and st.vector()[rich_feature_names().index("finish")] == 200
    with pytest.raises(ValueError, match="unknown style"):
        load_style("nascar")
    with pytest.raises(ValueError, match="unknown feature 'speed'"):
        parse_style({"name": "x", "weights": {"speed": 1}})
    with pytest.raises(ValueError, match="weights"):
        parse_style({"name": "x"})
    p = tmp_path / "mine.json"
    p.write_text('{"name": "mine", "weights": {"brake": -1}}')
    assert load_style(p).weights == {"brake": -1.0}


def test_style_policies_differ(track1):
    """Each style's optimal policy loses value under every other style, and the paper's expert
    is not optimal for any style."""
    names = rich_feature_names()
    paper = np.zeros(len(names))
    paper[0], paper[2] = 5.0, 200.0
    weights = {"paper": paper, **{n: load_style(n).vector() for n in ("cautious", "racer", "keep-right")}}
    doms = {n: with_basis(track1, w) for n, w in weights.items()}
    plans = {n: learning.plan(d.mdp, d.weights) for n, d in doms.items()}
    for n, d in doms.items():
        best = learning.policy_value(d.mdp, plans[n], d.weights)
        for m, p in plans.items():
            if m != n:
                assert learning.policy_value(d.mdp, p, d.weights) < 0.99 * best, (n, m)
    # on the paper's weights the rich basis changes nothing: same optimum as the three features
    three = learning.plan(track1.mdp, track1.weights)
    np.testing.assert_allclose(learning.policy_value(track1.mdp, three, track1.weights),
                               learning.policy_value(doms["paper"].mdp, plans["paper"], paper), rtol=1e-9)


def test_with_basis_checks(track1):
    with pytest.raises(ValueError, match="32 entries"):
        with_basis(track1, np.ones(3))
    with pytest.raises(ValueError, match="basis must be"):
        feature_basis(track1, "fancy")
