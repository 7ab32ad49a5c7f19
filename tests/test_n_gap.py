"""experiments.mujoco.n_gap: the race's features as MuJoCo measured them, and the section's
paired decomposition (learned = expert + learned-minus-expert, per seed)."""

from types import SimpleNamespace

import numpy as np
import pytest

from experiments.mujoco.n_gap import mujoco_features, report


def test_mujoco_features_are_discounted_counts_averaged_over_episodes():
    a = SimpleNamespace(steps=3, wall_contact=[False, True, False], finish=[False, False, True])
    b = SimpleNamespace(steps=1, wall_contact=[True], finish=[False])
    g = 0.5
    expected = (np.array([1 + g ** 2, g, g ** 2]) + np.array([0.0, 1.0, 0.0])) / 2
    np.testing.assert_allclose(mujoco_features([a, b], gamma=g), expected)


def _row(seed, n, learned, expert):
    fig = lambda rps: {"reward_per_step": rps, "steps_to_finish": 24.0, "wall_contacts_per_step": 0.1,  # noqa: E731
                       "finish_rate": 1.0, "mujoco_features": [rps, 0.0, 0.0], "model_features": [rps, 0.0, 0.0]}
    return {"seed": seed, "n": n, "learned": fig(learned), "expert": fig(expert), "differs_from_expert": 0.0}


def test_the_section_splits_the_n_gap_into_episode_seeds_and_policy():
    rows = [_row(0, 1, 12.5, 12.4), _row(1, 1, 12.6, 12.5), _row(0, 10, 12.3, 12.3), _row(1, 10, 12.4, 12.4)]
    text = report(rows, "cmd", 20)
    assert text.startswith("## n = 10 against n = 1")
    assert "learned reward per step -0.20 " in text  # n = 10 minus n = 1, both seeds -0.2
    assert "the expert table itself on the two n's episodes -0.10 " in text
    assert "learned minus expert on the same episodes -0.10 " in text
    with pytest.raises(ValueError):
        report([_row(0, 1, 1.0, 1.0), _row(1, 10, 1.0, 1.0)], "cmd", 20)  # no seed common to both n
