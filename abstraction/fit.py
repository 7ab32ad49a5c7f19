"""How well an estimated model explains given demonstrations, and the actions that explain them.

A demonstration step is a *transition*: the discrete state ``s`` the car decided in, and
its *outcome* in the estimated model's coding (:mod:`abstraction.estimate`): the on-road
next state, the off-road (wall contact) next state, or the finish. The step's *command
action* is the command itself for discrete commands, and the mapping of
:func:`abstraction.continuous_to_discrete` ("towards the commanded level") for
continuous ones.

Fit (:func:`demonstration_fit`)
    Under an assignment of one discrete action per step: the mean log-probability of the
    observed outcomes (over the steps the model gives a positive probability), the share
    of steps whose outcome has probability 0 under the assigned action, and the share
    whose outcome has probability 0 under *every* action (no action of the model can
    produce what the car did). :func:`visited_holdout_tv` adds the held-out total
    variation distance on the visited pairs: fresh rollouts from the continuous states the
    demonstrations visited, against the model's rows.

Inferred actions (:func:`infer_actions`)
    The inverse model: per step, the action under which the model gives the observed
    outcome the highest probability. A tie keeps the command action if it is among the
    best, else the lowest action index. A step no action explains (probability 0 under
    every action) keeps the command action and is counted as unexplained: there is no
    evidence against the command there, and inventing another action would not make the
    transition possible.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import scipy.sparse as sp

from learning.domains.racetrack import N_ACTIONS, RacetrackDynamics
from sim import step_batch

from .demonstrations import continuous_to_discrete
from .discretizer import Discretizer
from .estimate import _sampling_floor, outcome_codes, outcome_matrix, row_tv


@dataclass(frozen=True)
class DemonstratedSteps:
    """The decision steps of a set of trajectories, in the model's coding.

    ``states`` (N,) discrete states decided in; ``continuous`` (N, 4) the continuous states;
    ``outcomes`` (N,) outcome codes (next state, S + next state after a wall contact, 2S for
    a finish); ``commands`` (N,) the command actions; ``trajectory`` (N,) the index of each
    step's trajectory; ``continuous_commands``: whether the commands were continuous.
    """

    states: np.ndarray
    continuous: np.ndarray
    outcomes: np.ndarray
    commands: np.ndarray
    trajectory: np.ndarray
    n_states: int
    continuous_commands: bool

    @property
    def size(self) -> int:
        return int(self.states.size)

    def pairs(self, actions: np.ndarray | None = None) -> list[list[tuple[int, int]]]:
        """``(state, action)`` lists per trajectory (the format of ``learning``); ``actions``
        (N,) default to the command actions."""
        acts = self.commands if actions is None else np.asarray(actions, dtype=np.int64)
        if acts.shape != self.states.shape:
            raise ValueError(f"actions must have shape {self.states.shape}, got {acts.shape}")
        n = int(self.trajectory.max()) + 1 if self.size else 0
        out: list[list[tuple[int, int]]] = [[] for _ in range(n)]
        for t, s, a in zip(self.trajectory.tolist(), self.states.tolist(), acts.tolist()):
            out[t].append((s, a))
        return out


def demonstrated_steps(trajectories: Sequence, discretizer: Discretizer) -> DemonstratedSteps:
    """The steps of ``sim.Trajectory`` objects; ValueError naming an empty trajectory, mixed
    command kinds or a state off the road."""
    S = discretizer.n_states
    parts = []
    kinds = set()
    for i, traj in enumerate(trajectories):
        if traj.steps == 0:
            raise ValueError(f"trajectory {i} has no decision step")
        X = np.asarray(traj.states, dtype=np.float64)
        commands = np.asarray(traj.commands)
        kinds.add(commands.ndim)
        fin = np.asarray(traj.finish, dtype=bool)
        try:
            s = discretizer.states_of(X[:-1])
            nxt = np.zeros(traj.steps, dtype=np.int64)
            nxt[~fin] = discretizer.states_of(X[1:][~fin])  # past the finish line: the restart
        except ValueError as exc:
            raise ValueError(f"trajectory {i}: {exc}") from None
        if commands.ndim == 2:
            acts = continuous_to_discrete(X[:-1], commands)
        else:
            acts = commands.astype(np.int64)
            if np.any((acts < 0) | (acts >= N_ACTIONS)):
                raise ValueError(f"trajectory {i} holds actions outside 0..{N_ACTIONS - 1}")
        codes = outcome_codes(nxt, np.asarray(traj.wall_contact, dtype=bool), fin, S)
        parts.append((s, X[:-1], codes, acts, np.full(traj.steps, i, dtype=np.int64)))
    if not parts:
        raise ValueError("no trajectories")
    if len(kinds) > 1:
        raise ValueError("trajectories mix discrete and continuous commands")
    s, X, codes, acts, traj_idx = (np.concatenate(p) for p in zip(*parts))
    return DemonstratedSteps(s, X, codes, acts, traj_idx, S, kinds == {2})


def outcome_probabilities(dynamics: RacetrackDynamics) -> sp.csr_matrix:
    """The (S*A, 2S+1) outcome probabilities ``[on-road | off-road | finish]`` of a model."""
    finish = sp.csr_matrix(np.asarray(dynamics.finish, dtype=float)[:, None])
    return sp.hstack([dynamics.on_road, dynamics.off_road, finish]).tocsr()


def step_probabilities(P: sp.csr_matrix, steps: DemonstratedSteps) -> np.ndarray:
    """(N, A): the probability of each step's observed outcome under each action."""
    rows = steps.states[:, None] * N_ACTIONS + np.arange(N_ACTIONS)[None, :]
    return np.asarray(sp.csr_matrix(P)[rows.ravel(), np.repeat(steps.outcomes, N_ACTIONS)]).reshape(-1, N_ACTIONS)


@dataclass(frozen=True)
class InferredActions:
    """The inverse model's actions (see the module docstring)."""

    actions: np.ndarray  # (N,)
    explained: np.ndarray  # (N,) bool: some action gives the outcome a positive probability
    agreement: float  # share of steps whose inferred action is the command action

    def summary(self) -> dict[str, Any]:
        return {"agreement_with_command": self.agreement, "unexplained_share": float(np.mean(~self.explained))}


def infer_actions(P: sp.csr_matrix, steps: DemonstratedSteps) -> InferredActions:
    """The action that best explains each step's outcome in the model ``P`` (S*A, 2S+1)."""
    prob = step_probabilities(P, steps)
    best = prob.max(axis=1)
    explained = best > 0
    command_best = prob[np.arange(steps.size), steps.commands] >= best
    actions = np.where(command_best | ~explained, steps.commands, np.argmax(prob, axis=1)).astype(np.int64)
    agreement = float(np.mean(actions == steps.commands)) if steps.size else float("nan")
    return InferredActions(actions, explained, agreement)


@dataclass(frozen=True)
class DemonstrationFit:
    """How well a model explains demonstrated transitions (see the module docstring)."""

    steps: int
    log_likelihood_per_step: float  # mean log P over the steps with P > 0 (assigned actions)
    zero_share: float  # P = 0 under the assigned action
    zero_share_every_action: float  # P = 0 under every action
    visited_pairs: int
    visited_holdout_tv: float = float("nan")
    visited_holdout_floor: float = float("nan")
    visited_holdout_pairs: int = 0
    visited_holdout_samples: int = 0

    def summary(self) -> dict[str, Any]:
        return {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in self.__dict__.items()}


def demonstration_fit(P: sp.csr_matrix, steps: DemonstratedSteps, actions: np.ndarray | None = None) -> DemonstrationFit:
    """The likelihood figures of ``steps`` in ``P`` with ``actions`` (N,) assigned (default:
    the command actions)."""
    acts = steps.commands if actions is None else np.asarray(actions, dtype=np.int64)
    prob = step_probabilities(P, steps)
    p = prob[np.arange(steps.size), acts]
    ok = p > 0
    return DemonstrationFit(
        steps=steps.size,
        log_likelihood_per_step=float(np.mean(np.log(p[ok]))) if ok.any() else float("nan"),
        zero_share=float(np.mean(~ok)) if steps.size else float("nan"),
        zero_share_every_action=float(np.mean(prob.max(axis=1) <= 0)) if steps.size else float("nan"),
        visited_pairs=int(np.unique(steps.states * N_ACTIONS + acts).size),
    )


def visited_rollouts(env, steps: DemonstratedSteps, rows: np.ndarray, n: int, rng: np.random.Generator,
                     jobs: int | None, resolution: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``n`` one-period rollouts of each pair in ``rows`` (S*A indices), each started from a
    continuous state the demonstrations visited in the pair's state (drawn uniformly among
    the visits). Returns the rollouts' pair rows and outcome codes. ``resolution``: that of
    the discretiser the steps were taken with (default: the one whose state count they have)."""
    disc = Discretizer.for_env(env)
    if resolution is None:
        resolution = int(round(np.sqrt(steps.n_states / disc.n_states)))
    if resolution != 1:
        disc = Discretizer.for_env(env, resolution=resolution)
    if disc.n_states != steps.n_states:
        raise ValueError(f"visited_rollouts: the steps have {steps.n_states} states, the discretiser {disc.n_states}")
    order = np.argsort(steps.states, kind="stable")
    sorted_states = steps.states[order]
    s = rows // N_ACTIONS
    lo, hi = np.searchsorted(sorted_states, s, "left"), np.searchsorted(sorted_states, s, "right")
    if np.any(hi <= lo):
        raise ValueError("visited_rollouts: a pair's state is not visited by the demonstrations")
    rr = np.repeat(rows, n)
    pick = np.repeat(lo, n) + (rng.random(rr.size) * np.repeat(hi - lo, n)).astype(np.int64)
    starts = steps.continuous[order[pick]]
    out = step_batch(env, starts, rr % N_ACTIONS, seed=rng, nthread=jobs)
    nxt = np.zeros(rr.size, dtype=np.int64)
    nxt[~out.finished] = disc.states_of(out.next_states[~out.finished])
    return rr, outcome_codes(nxt, out.wall_contact, out.finished, steps.n_states)


def visited_holdout_tv(env, P: sp.csr_matrix, steps: DemonstratedSteps, actions: np.ndarray | None = None, *,
                       samples: int = 50, max_pairs: int = 1000, seed: int = 0,
                       jobs: int | None = None) -> tuple[float, float, int]:
    """Mean TV distance between the model's rows of the visited pairs (with ``actions``) and
    ``samples`` fresh rollouts from the visited continuous states; with the distance an
    exact model would show against as many rollouts. Returns ``(tv, floor, pairs)``."""
    if samples < 1 or max_pairs < 1:
        raise ValueError("need samples >= 1 and max_pairs >= 1")
    acts = steps.commands if actions is None else np.asarray(actions, dtype=np.int64)
    rows = np.unique(steps.states * N_ACTIONS + acts)
    rng = np.random.default_rng([seed, 2])
    if rows.size > max_pairs:
        rows = np.sort(rng.choice(rows, size=max_pairs, replace=False))
    rr, codes = visited_rollouts(env, steps, rows, samples, rng, jobs)
    fresh = outcome_matrix(codes, np.searchsorted(rows, rr), rows.size, steps.n_states) / samples
    P = sp.csr_matrix(P)
    tv = row_tv(P[rows], fresh)
    floor = _sampling_floor(P, rows, samples, rng)
    return float(tv.mean()), float(floor.mean()), int(rows.size)


def full_fit(env, P: sp.csr_matrix, steps: DemonstratedSteps, actions: np.ndarray | None = None, *,
             holdout_samples: int = 50, seed: int = 0, jobs: int | None = None) -> DemonstrationFit:
    """:func:`demonstration_fit` with the held-out TV on the visited pairs (``holdout_samples``
    = 0 skips the rollouts)."""
    fit = demonstration_fit(P, steps, actions)
    if holdout_samples <= 0 or not steps.size:
        return fit
    tv, floor, pairs = visited_holdout_tv(env, P, steps, actions, samples=holdout_samples, seed=seed, jobs=jobs)
    return DemonstrationFit(**{**fit.__dict__, "visited_holdout_tv": tv, "visited_holdout_floor": floor,
                               "visited_holdout_pairs": pairs, "visited_holdout_samples": holdout_samples})
