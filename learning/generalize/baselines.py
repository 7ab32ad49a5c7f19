"""The two reference generalisers of section 7.2: the complete policy and maximum entropy."""

from __future__ import annotations

import numpy as np

from ..mdp import MDP, check_policy_matrix, empirical_policy


def complete_policy(expert_policy: np.ndarray, mdp: MDP | None = None) -> np.ndarray:
    """The baseline that knows pi^E everywhere (section 7.2, "Complete policy"): a validated copy.

    Kept so that every column of Table 1 is "generaliser -> Eq. 5 feature counts -> LPAL".
    With ``mdp`` the shape is checked against it as well.
    """
    shape = None if mdp is None else (mdp.n_states, mdp.n_actions)
    return check_policy_matrix(np.array(expert_policy, dtype=float), name="expert_policy", shape=shape)


def maximum_entropy(mdp: MDP, demos) -> np.ndarray:
    """Section 7.2, "Maximum entropy": the empirical pi^E on S^E, uniform actions elsewhere."""
    policy, _ = empirical_policy(mdp, demos)
    return policy
