"""Batched one-decision-period rollouts, the hot loop of the model estimation (``abstraction.estimate_model``).

``step_batch(source, states, actions, seed=...)`` simulates, from each of N start states
(track units) and its action, one decision period and returns the next states, whether
the car touched a wall and whether it reached the finish.  It runs the same physics as
``RacetrackEnv.step`` (same grip variant models, same ``mj_step`` sequence, same wall
sensor and finish test; tests/test_sim_rollout.py checks equality), in parallel with
``mujoco.rollout`` on a persistent thread pool.  The servo targets are constant over a
period, so the closed-loop velocity controller (it lives inside MuJoCo's actuators) is
an open-loop control sequence for the rollout.
"""

from __future__ import annotations

import os
import weakref
from typing import NamedTuple

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from .actions import CONTINUOUS_SCALE, N_ACTIONS
from .errors import SimulationError
from .physics import CarPhysics, touching
from .world import World

CHUNK = 8192  # rollouts per mujoco.rollout call: bounds the (chunk, substeps, nstate) buffer


class StepBatch(NamedTuple):
    """Outcome of N one-period rollouts."""

    next_states: np.ndarray  # (N, 4) float64, track units
    wall_contact: np.ndarray  # (N,) bool: the bumper touched a wall during the period
    finished: np.ndarray  # (N,) bool: the car centre entered a finish cell during the period


class BatchStepper:
    """A thread pool and one MjData per thread, bound to one ``CarPhysics``."""

    def __init__(self, physics: CarPhysics, nthread: int | None = None) -> None:
        self.physics = physics
        self.nthread = max(1, nthread if nthread is not None else (os.cpu_count() or 1))
        self._pool = mj_rollout.Rollout(nthread=self.nthread if self.nthread > 1 else 0)
        # Release the pool's threads with the stepper (and at interpreter exit).
        self._finalizer = weakref.finalize(self, self._pool.close)
        model = physics.model
        self._datas = [mujoco.MjData(model) for _ in range(self.nthread)]
        self.nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
        self._nsensordata = model.nsensordata
        spec_time = mujoco.mjtState.mjSTATE_TIME.value
        self._qpos = mujoco.mj_stateSize(model, spec_time)
        self._qvel = mujoco.mj_stateSize(model, spec_time | mujoco.mjtState.mjSTATE_QPOS.value)

    def close(self) -> None:
        self._finalizer()

    def run(self, states: np.ndarray, targets_mps: np.ndarray, grip_index: np.ndarray) -> StepBatch:
        """Roll out metric servo targets ``(N, 2)`` from track-unit states ``(N, 4)``."""
        physics, world = self.physics, self.physics.world
        geo = world.geometry
        n = states.shape[0]
        substeps = world.substeps
        next_states = np.empty((n, 4))
        wall = np.empty(n, dtype=bool)
        finished = np.empty(n, dtype=bool)
        metric = geo.state_to_metres(states)
        for lo in range(0, n, CHUNK):
            hi = min(n, lo + CHUNK)
            m = hi - lo
            init = np.zeros((m, self.nstate))
            init[:, self._qpos:self._qpos + 2] = metric[lo:hi, :2]
            init[:, self._qvel:self._qvel + 2] = metric[lo:hi, 2:]
            control = np.ascontiguousarray(np.repeat(targets_mps[lo:hi, None, :], substeps, axis=1))
            models = [physics.models[g] for g in grip_index[lo:hi]]
            state = np.empty((m, substeps, self.nstate))
            sensor = np.empty((m, substeps, self._nsensordata))
            # skip_checks: the shapes are right by construction and the models are
            # variants of one model; the wrapper's per-model size checks cost ~5%.
            self._pool.rollout(models, self._datas, init, control, nstep=substeps, state=state,
                               sensordata=sensor, skip_checks=True)
            frames = np.concatenate([state[:, :, self._qpos:self._qpos + 2], state[:, :, self._qvel:self._qvel + 2]], axis=2)
            physics.check_frames(frames, states[lo:hi], " in a batched rollout")
            wall[lo:hi] = touching(sensor[:, :, world.wall_sensor:world.wall_sensor + 3]).any(axis=1)
            finished[lo:hi] = geo.in_finish_track(frames[:, :, :2] / geo.cell_size).any(axis=1)
            next_states[lo:hi] = geo.state_to_track(frames[:, -1])
        return StepBatch(next_states, wall, finished)


def _physics_of(source) -> CarPhysics:
    """The CarPhysics of an env (wrapped or not), a CarPhysics, or a World."""
    if isinstance(source, CarPhysics):
        return source
    unwrapped = getattr(source, "unwrapped", source)
    physics = getattr(unwrapped, "physics", None)
    if isinstance(physics, CarPhysics):
        return physics
    if isinstance(source, World):
        # A World alone gets the default slip model, built once and kept on the world.
        cached = getattr(source, "_default_physics", None)
        if cached is None:
            cached = CarPhysics(source)
            source._default_physics = cached
        return cached
    raise TypeError(f"step_batch needs a RacetrackEnv, CarPhysics or World, got {type(source).__name__}")


def stepper_for(physics: CarPhysics, nthread: int | None = None) -> BatchStepper:
    """The BatchStepper of a CarPhysics, kept on it (one thread pool per physics)."""
    stepper = getattr(physics, "_stepper", None)
    if stepper is None or (nthread is not None and stepper.nthread != max(1, nthread)):
        if stepper is not None:
            stepper.close()
        stepper = BatchStepper(physics, nthread)
        physics._stepper = stepper
    return stepper


def validate_states(physics: CarPhysics, states: np.ndarray) -> np.ndarray:
    """``(N, 4)`` float64 track-unit states; ValueError naming the first bad one."""
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 2 or states.shape[1] != 4:
        raise ValueError(f"states must have shape (N, 4) (x, y, vx, vy in track units), got {states.shape}")
    geo = physics.world.geometry
    finite = np.isfinite(states).all(axis=1)
    on_road = geo.on_road_track(np.nan_to_num(states[:, :2], nan=-1.0))
    bad = ~(finite & on_road)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        why = "is not finite" if not finite[i] else "is not on a road cell"
        raise ValueError(f"start state {i} {np.array2string(states[i], precision=4, separator=', ')} {why}")
    return states


def _discrete_actions(actions: np.ndarray) -> np.ndarray:
    """Integer actions in 0..N_ACTIONS-1 (a float is accepted only when it is a whole number, as env.step)."""
    if actions.dtype.kind == "b" or actions.dtype.kind not in "iuf":
        raise ValueError(f"discrete actions must be integers in 0..{N_ACTIONS - 1}, got dtype {actions.dtype}")
    bad = ~np.isfinite(actions) if actions.dtype.kind == "f" else np.zeros(actions.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        bad |= (actions != np.round(actions)) | (actions < 0) | (actions >= N_ACTIONS)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"discrete actions must be integers in 0..{N_ACTIONS - 1}; action {i} is {actions[i]!r}")
    return actions.astype(np.int64)


def step_batch(
    source,
    states: np.ndarray,
    actions: np.ndarray,
    *,
    seed: int | np.random.Generator | None = None,
    grip_index: np.ndarray | None = None,
    nthread: int | None = None,
) -> StepBatch:
    """One decision period from each of N start states; see the module docstring.

    ``source``: a ``RacetrackEnv`` (wrapped or not; its physics settings are used), a
    ``CarPhysics`` or a ``World``.  ``states``: ``(N, 4)`` track units.  ``actions``:
    ``(N,)`` discrete actions, or ``(N, 2)`` continuous actions normalised as the env's
    (target velocity / ``CONTINUOUS_SCALE`` cells per period, in [-1, 1]).
    The slip events are drawn from ``seed`` (an int or a Generator) exactly as the env
    draws them, unless ``grip_index`` (``(N,)``, see ``SlipModel.grips``) fixes them.
    """
    physics = _physics_of(source)
    states = validate_states(physics, states)
    n = states.shape[0]
    actions = np.asarray(actions)
    if actions.ndim == 2 and actions.shape == (n, 2):
        if actions.dtype.kind not in "biuf" or not np.all(np.isfinite(actions)):
            raise ValueError("continuous actions must be finite numbers in [-1, 1]")
        targets = physics.continuous_targets(np.clip(actions, -1.0, 1.0) * CONTINUOUS_SCALE)
    elif actions.shape == (n,):
        targets = physics.discrete_targets(states, _discrete_actions(actions))
    else:
        raise ValueError(f"actions must have shape ({n},) (discrete) or ({n}, 2) (continuous), got {actions.shape}")
    if grip_index is None:
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        grip_index = physics.slip.draw(rng, np.linalg.norm(states[:, 2:4], axis=1))
    grip_index = np.asarray(grip_index, dtype=np.int64)
    if grip_index.shape != (n,) or grip_index.min(initial=0) < 0 or grip_index.max(initial=0) >= len(physics.models):
        raise ValueError(f"grip_index must be {n} integers in 0..{len(physics.models) - 1}")
    if n == 0:
        return StepBatch(np.empty((0, 4)), np.empty(0, dtype=bool), np.empty(0, dtype=bool))
    return stepper_for(physics, nthread).run(states, targets, grip_index)


__all__ = ["BatchStepper", "SimulationError", "StepBatch", "step_batch", "stepper_for", "validate_states"]
