"""A style's demonstrator on a model, its continuous MuJoCo episodes, and the style's scores.

* :func:`style_domain`: the model (analytic or estimated from MuJoCo) with the rich basis
  and the style's weights, and :func:`style_plan` its optimal policy (exact policy iteration);
* :func:`drive_style`: the plan driven in MuJoCo by ``sim.controllers.PlanTracker`` with
  continuous commands (a continuous-action env of the same world);
* :func:`style_scores`: any MuJoCo episodes scored under the style's true reward, from the
  features each step realised (outcome indicators, state and action columns): the race
  value ``g / (1 - e)`` (``g`` the mean discounted episode return, ``e`` the mean
  ``gamma^T``; the MDP's restart after a finish, as ``abstraction.evaluation``) and the
  feature expectations normalised the same way, whose distance to the demonstrator's is
  the apprenticeship criterion of the paper (Eq. 3 bounds the value gap by it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

import learning
import sim
from learning.domains.racetrack import RacetrackDomain
from learning.domains.racetrack_features import realised_features, state_action_features, with_basis
from learning.domains.racetrack_styles import Style
from sim.controllers import PlanServo, PlanTracker


def style_domain(domain: RacetrackDomain, style: Style) -> RacetrackDomain:
    """``domain`` on the rich basis with ``style``'s weights as its true reward."""
    return with_basis(domain, style.vector(), "rich")


def style_plan(domain: RacetrackDomain) -> np.ndarray:
    """The (S, A) optimal policy of ``domain`` under its true weights."""
    return learning.plan(domain.mdp, domain.weights)


def continuous_env(env) -> "sim.RacetrackEnv":
    """A continuous-action env on ``env``'s world, start and horizon."""
    base = getattr(env, "unwrapped", env)
    return sim.RacetrackEnv(world=base.world, action_mode="continuous", max_steps=base.max_steps, start=base.start)


def drive_style(env, discretizer, plan: np.ndarray, *, episodes: int, seed: int, recorder=None,
                label: str = "demonstrator", controller=None) -> list:
    """``episodes`` continuous MuJoCo episodes of ``plan`` tracked by ``PlanTracker`` (``env`` continuous)."""
    ctl = PlanTracker(plan, discretizer) if controller is None else controller
    return sim.drive(env, ctl, episodes=episodes, seed=seed, recorder=recorder, label=label, discretizer=discretizer)


@dataclass(frozen=True)
class StyleScores:
    """A set of episodes under a style: ``value`` the race value of the true style reward,
    ``mu`` (k,) the normalised feature expectations, ``episode_values`` (n,) per episode."""

    value: float
    value_se: float
    mu: np.ndarray
    episode_values: np.ndarray
    finish_rate: float
    steps: float

    def distance(self, other: "StyleScores") -> float:
        """L2 distance of the feature expectations."""
        return float(np.linalg.norm(self.mu - other.mu))


def episode_features(trajectories: Sequence, discretizer, states, *, gamma: float,
                     sa_features: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(mu (n, k), end (n,))``: discounted realised rich features and ``gamma^T`` per episode."""
    from abstraction.demonstrations import continuous_to_discrete

    table = state_action_features(states) if sa_features is None else sa_features
    mus, ends = [], []
    for t in trajectories:
        decided = np.asarray(t.states[:-1], dtype=np.float64)
        s = discretizer.states_of(decided)
        commands = np.asarray(t.commands)
        a = continuous_to_discrete(decided, commands) if commands.ndim == 2 else commands.astype(np.int64)
        phi = realised_features(states, s, a, t.wall_contact, t.finish, sa_features=table)
        mus.append((gamma ** np.arange(t.steps)) @ phi)
        ends.append(gamma ** t.steps)
    return np.array(mus), np.array(ends)


def style_scores(trajectories: Sequence, discretizer, domain: RacetrackDomain, *, gamma: float | None = None,
                 sa_features: np.ndarray | None = None) -> StyleScores:
    """Score MuJoCo episodes under ``domain``'s true (style) weights (module docstring)."""
    if not trajectories:
        raise ValueError("no episodes to score")
    gamma = domain.mdp.gamma if gamma is None else gamma
    mu, end = episode_features(trajectories, discretizer, domain.states, gamma=gamma, sa_features=sa_features)
    g = mu @ domain.weights
    e = float(end.mean())
    n = len(trajectories)
    value = float(g.mean()) / (1.0 - e)
    if n > 1:
        grad = np.array([1.0 / (1.0 - e), float(g.mean()) / (1.0 - e) ** 2])
        se = float(np.sqrt(grad @ np.cov(np.stack([g, end])) @ grad / n))
    else:
        se = 0.0
    return StyleScores(value, se, mu.mean(axis=0) / (1.0 - e), g, float(np.mean([t.finished for t in trajectories])),
                       float(np.mean([t.steps for t in trajectories])))


COMMAND_RATES = ("period", "physics")


def style_controller(env, style_name: str, *, samples: int = 20, seed: int = 0, cache_dir="default",
                     rate: str = "period"):
    """``(continuous env, controller, metadata)``: ``style_name``'s demonstrator on ``env``'s
    estimated model (``abstraction.estimate_model``, cached), for ``apprentice drive``:
    ``PlanTracker`` (one command per decision period, ``rate="period"``) or ``PlanServo``
    (a command at every physics step, ``rate="physics"``)."""
    import abstraction
    from learning.domains.racetrack_styles import load_style

    style = load_style(style_name)
    if rate not in COMMAND_RATES:
        raise ValueError(f"the command rate must be one of {', '.join(COMMAND_RATES)}, got {rate!r}")
    if samples < 1:
        raise ValueError(f"--samples must be >= 1, got {samples}")
    _, report = abstraction.estimate_model(env, samples=samples, seed=seed, jobs=1, cache_dir=cache_dir)
    plan = style_plan(style_domain(report.domain, style))
    disc = abstraction.Discretizer.for_env(env)
    cenv = continuous_env(env)
    env.close()
    kind = PlanTracker if rate == "period" else PlanServo
    meta = {"controller": f"{kind.__name__} of style {style.name!r}", "style": style.name,
            "style_weights": style.weights, "action_mode": "continuous", "command_rate": rate,
            "model_samples": samples, "model_seed": seed}
    return cenv, kind(plan, disc), meta
