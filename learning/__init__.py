"""Apprenticeship learning on finite MDPs: planning, MMP, LPAL and their bootstrapped variants.

``learning`` imports none of the project's other packages and never imports mujoco.
"""

from .bounds import hoeffding_bound, trajectories_needed
from .policy_fit import PolicyFit, policy_fit
from .evaluation import average_reward, monte_carlo_average_reward
from .lpal import SolverError, bootstrapped_lpal, lpal
from .mdp import MDP, empirical_policy
from .mmp import bootstrapped_mmp, mmp
from .planning import Plan, evaluate, feature_expectations, occupancy, plan, policy_value, solve, solve_many
from .result import LearnerResult
from .trust import AGREEMENT_THRESHOLD, Trust, TrustWarning
from .sampling import monte_carlo_feature_expectations, sample_trajectories
from .maxent import bootstrapped_maxent_irl, maxent_irl
from . import generalize  # noqa: E402,F401  (the policy generalisers of section 6)

__all__ = [
    "MDP", "LearnerResult", "PolicyFit", "Plan", "SolverError", "average_reward", "bootstrapped_lpal",
    "bootstrapped_mmp", "empirical_policy", "evaluate", "feature_expectations",
    "hoeffding_bound", "lpal", "mmp", "policy_fit", "monte_carlo_average_reward",
    "monte_carlo_feature_expectations", "occupancy", "plan", "policy_value",
    "sample_trajectories", "solve", "solve_many", "trajectories_needed",
    "bootstrapped_maxent_irl", "maxent_irl", "AGREEMENT_THRESHOLD", "Trust", "TrustWarning",
]
