"""experiments.styles.segment_ablation: the segment-free basis keeps the style's reward."""

import numpy as np
import pytest

import learning
import models
from experiments.styles.demonstrator import style_domain
from experiments.styles.segment_ablation import _segment_free
from learning.domains.racetrack import racetrack
from learning.domains.racetrack_features import rich_feature_names
from learning.domains.racetrack_styles import load_style


def test_segment_free_basis_drops_the_segment_columns_and_keeps_the_reward():
    full = style_domain(racetrack(models.load_track("tiny")), load_style("cautious"))
    cut = _segment_free(full)
    segment_columns = [n for n in rich_feature_names() if " in segment " in n]
    assert cut.mdp.n_features == full.mdp.n_features - len(segment_columns) == 17
    r_full = np.asarray(full.mdp.F @ full.weights).ravel()
    r_cut = np.asarray(cut.mdp.F @ cut.weights).ravel()
    np.testing.assert_allclose(r_cut, r_full)  # the same true reward on every (s, a)
    weighted = full._replace(weights=np.where([" in segment " in n for n in rich_feature_names()], 1.0, full.weights))
    with pytest.raises(ValueError, match="segment"):
        _segment_free(weighted)
