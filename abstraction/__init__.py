"""The abstraction bridge: the MuJoCo car <-> the paper's discrete racetrack MDP.

* :class:`Discretizer`: continuous ``(x, y, vx, vy)`` -> the state index of
  ``learning.domains.racetrack.RacetrackStates``, and a seeded sampler of continuous
  states inside a discrete state;
* :func:`estimate_model`: the discrete MDP estimated from one-period MuJoCo rollouts
  (cached on disk), with a :class:`ModelReport`;
* :func:`discretize_demonstrations`: ``sim`` trajectories -> ``(state, action)`` lists;
* :func:`demonstrated_steps`, :func:`demonstration_fit`, :func:`infer_actions`
  (:mod:`abstraction.fit`): how well a model explains demonstrated transitions, and the
  discrete actions that explain them best (the inverse model);
* :func:`demonstration_model`: the model with the rows the demonstrations visit
  re-estimated from the continuous states they visited (cached like the estimate);
* :class:`TablePolicy`: an (S, A) table as a controller for ``sim.drive``.

``abstraction`` imports ``sim`` and ``learning`` (never ``experiments``). See docs/race.md.
"""

from .discretizer import Discretizer
from .demonstrations import continuous_to_discrete, discretize_demonstrations
from .estimate import ModelReport, estimate_model
from .fit import DemonstratedSteps, DemonstrationFit, demonstrated_steps, demonstration_fit, infer_actions
from .demonstration_model import DemonstrationModelReport, demonstration_model
from .policy import TablePolicy

__all__ = ["DemonstratedSteps", "DemonstrationFit", "DemonstrationModelReport", "Discretizer", "ModelReport",
           "TablePolicy", "continuous_to_discrete", "demonstrated_steps", "demonstration_fit", "demonstration_model",
           "discretize_demonstrations", "estimate_model", "infer_actions"]
