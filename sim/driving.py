"""Run a controller in the env, collect continuous trajectories, save/load them (.npz).

A *controller* is a callable ``controller(obs) -> action``; if it has a ``reset(seed)``
method, ``drive`` calls it at the start of every episode.

Demonstration file layout (``save_demonstrations`` / ``load_demonstrations``), one
``.npz`` holding ``n`` trajectories concatenated, with offset arrays to split them:

    format            "apprentice.demonstrations/1"
    metadata          JSON text: track, simulator settings, anything the caller adds
    labels, episodes, seeds, terminated, truncated     (n,) one entry per trajectory
    state_offsets     (n+1,) trajectory i's decision-boundary rows are
                      state_offsets[i]:state_offsets[i+1] (its steps + 1 rows)
    time              (S,) simulated time, seconds
    states            (S, 4) x, y, vx, vy in track units (cells, cells per period)
    cells             (S, 2) map cell (x, y) of the car centre
    discrete_states   (S,) discrete state index, -1 when unknown
    step_offsets      (n+1,) trajectory i's step rows are step_offsets[i]:step_offsets[i+1]
    commands          (T,) discrete action per step, or (T, 2) continuous targets
    discrete_actions  (T,) discrete action index, -1 when unknown
    rewards           (T,)
    wall_contact      (T,) bool, finish (T,) bool: the events of each step
    grip              (T,) grip factor of each step (1 = no slip event)
    frame_offsets     (n+1,) into the physics frames
    frame_time        (F,) and frame_states (F, 4): the state after every physics step

Every file is written atomically (temporary file, then rename).
"""

from __future__ import annotations

import io
import json
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .files import atomic_write_bytes

FORMAT = "apprentice.demonstrations/1"

Controller = Callable[[np.ndarray], Any]


@dataclass
class Trajectory:
    """One episode.  ``states`` has one row more than the per-step arrays."""

    label: str
    episode: int
    seed: int
    time: np.ndarray  # (T+1,)
    states: np.ndarray  # (T+1, 4) track units
    cells: np.ndarray  # (T+1, 2)
    commands: np.ndarray  # (T,) int or (T, 2) float
    rewards: np.ndarray  # (T,)
    wall_contact: np.ndarray  # (T,) bool
    finish: np.ndarray  # (T,) bool
    grip: np.ndarray  # (T,)
    frame_time: np.ndarray  # (F,)
    frame_states: np.ndarray  # (F, 4)
    terminated: bool = False
    truncated: bool = False
    discrete_states: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))  # (T+1,) or empty
    discrete_actions: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))  # (T,) or empty

    def __post_init__(self) -> None:
        t = len(self.rewards)
        if not self.discrete_states.size:
            self.discrete_states = np.full(t + 1, -1, dtype=np.int64)
        if not self.discrete_actions.size:
            self.discrete_actions = np.full(t, -1, dtype=np.int64)

    @property
    def steps(self) -> int:
        return int(len(self.rewards))

    @property
    def positions(self) -> np.ndarray:
        return self.states[:, :2]

    @property
    def velocities(self) -> np.ndarray:
        return self.states[:, 2:]

    @property
    def total_reward(self) -> float:
        return float(np.sum(self.rewards))

    @property
    def reward_per_step(self) -> float:
        return self.total_reward / max(self.steps, 1)

    @property
    def wall_contacts(self) -> int:
        return int(np.sum(self.wall_contact))

    @property
    def finished(self) -> bool:
        return bool(np.any(self.finish))

    def events(self) -> list[tuple[str, ...]]:
        """The events of each step, as the env reports them in ``info["events"]``."""
        return [tuple(e for e, on in (("wall_contact", w), ("finish", f)) if on) for w, f in zip(self.wall_contact, self.finish)]


def drive(
    env,
    controller: Controller,
    *,
    episodes: int,
    seed: int = 0,
    recorder=None,
    label: str = "run",
    discretizer: Callable[[np.ndarray], int] | None = None,
    options: dict | None = None,
) -> list[Trajectory]:
    """Run ``episodes`` episodes of ``controller`` in ``env``; episode ``i`` is seeded ``seed + i``.

    ``recorder`` (a ``sim.recording.Recorder``) logs every episode as the run
    ``/runs/<label>/<i>``.  ``discretizer`` maps an observation to a discrete state index
    (stored per decision step and recorded); the discrete action is the command itself
    when the action space is discrete.  ``options`` go to every ``env.reset``.  A controller
    with a ``substep(k, state)`` method also commands every physics step k >= 1 of a
    decision step (``RacetrackEnv.substep_controller``; continuous envs only); the command
    recorded per step is the one it gave at the decision time.
    """
    if episodes < 0:
        raise ValueError(f"episodes must be >= 0, got {episodes}")
    base = getattr(env, "unwrapped", env)
    discrete = getattr(base, "action_mode", "discrete") == "discrete"
    substep = getattr(controller, "substep", None)
    if substep is not None and discrete:
        raise ValueError(f"{type(controller).__name__} commands at the physics rate: it needs a continuous-action env")
    previous = getattr(base, "substep_controller", None)
    if substep is not None:
        base.substep_controller = substep
    try:
        return _drive(env, base, discrete, controller, episodes=episodes, seed=seed, recorder=recorder, label=label,
                      discretizer=discretizer, options=options)
    finally:
        if substep is not None:
            base.substep_controller = previous


def _drive(env, base, discrete: bool, controller: Controller, *, episodes: int, seed: int, recorder, label: str,
           discretizer, options) -> list[Trajectory]:
    out = []
    for i in range(episodes):
        episode_seed = seed + i
        obs, info = env.reset(seed=episode_seed, options=options)
        if hasattr(controller, "reset"):
            controller.reset(episode_seed)
        run = recorder.begin_run(label, i) if recorder is not None else None
        times, states, cells = [info["sim_time"]], [base.state], [info["cell"]]
        dstates = [discretizer(obs) if discretizer else -1]
        commands, rewards, walls, finishes, grips = [], [], [], [], []
        frame_time, frame_states = [], []
        if run is not None:
            run.log_state(step=0, sim_time=info["sim_time"], state=base.state, cell=info["cell"], discrete_state=dstates[0])
        terminated = truncated = False
        dt = base.world.timestep
        while not (terminated or truncated):
            action = controller(obs)
            t0 = base.sim_time
            obs, reward, terminated, truncated, info = env.step(action)
            frames = base.last_frames
            frame_time.extend(t0 + dt * (k + 1) for k in range(len(frames)))
            frame_states.append(frames)
            commands.append(int(action) if discrete else np.asarray(action, dtype=np.float64))
            rewards.append(reward)
            walls.append(info["wall_contact"])
            finishes.append(info["finish"])
            grips.append(info["grip"])
            times.append(info["sim_time"])
            states.append(base.state)
            cells.append(info["cell"])
            dstates.append(discretizer(obs) if discretizer else -1)
            if run is not None:
                run.log_step(
                    step=info["step"], sim_time=info["sim_time"], state=base.state, frames=frames,
                    frame_times=np.asarray(frame_time[-len(frames):]), reward=reward, events=info["events"],
                    cell=info["cell"], action=commands[-1] if discrete else None,
                    discrete_state=dstates[-1],
                )
        traj = Trajectory(
            label=label, episode=i, seed=episode_seed,
            time=np.asarray(times, dtype=np.float64), states=np.asarray(states, dtype=np.float64),
            cells=np.asarray(cells, dtype=np.int64).reshape(-1, 2),
            commands=np.asarray(commands, dtype=np.int64 if discrete else np.float64).reshape((-1,) if discrete else (-1, 2)),
            rewards=np.asarray(rewards, dtype=np.float64), wall_contact=np.asarray(walls, dtype=bool),
            finish=np.asarray(finishes, dtype=bool), grip=np.asarray(grips, dtype=np.float64),
            frame_time=np.asarray(frame_time, dtype=np.float64),
            frame_states=np.concatenate(frame_states) if frame_states else np.empty((0, 4)),
            terminated=bool(terminated), truncated=bool(truncated),
            discrete_states=np.asarray(dstates, dtype=np.int64),
            discrete_actions=np.asarray(commands, dtype=np.int64) if discrete else np.full(len(commands), -1, dtype=np.int64),
        )
        if run is not None:
            run.end(traj)
        out.append(traj)
    return out


def _offsets(lengths: list[int]) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)


def save_demonstrations(path: str | Path, trajectories: list[Trajectory], *, metadata: dict | None = None) -> Path:
    """Write trajectories to ``path`` (.npz, layout in the module docstring), atomically."""
    path = Path(path)
    trajs = list(trajectories)
    continuous = any(t.commands.ndim == 2 for t in trajs)
    if continuous and not all(t.commands.ndim == 2 for t in trajs):
        raise ValueError("cannot save discrete and continuous trajectories in one file")
    cmd_shape = (0, 2) if continuous else (0,)

    def cat(name, empty_shape, dtype):
        parts = [np.asarray(getattr(t, name)) for t in trajs]
        return np.concatenate(parts).astype(dtype) if parts else np.empty(empty_shape, dtype=dtype)

    arrays = {
        "format": np.array(FORMAT),
        "metadata": np.array(json.dumps(metadata or {}, sort_keys=True)),
        "labels": np.array([t.label for t in trajs], dtype=str),
        "episodes": np.array([t.episode for t in trajs], dtype=np.int64),
        "seeds": np.array([t.seed for t in trajs], dtype=np.int64),
        "terminated": np.array([t.terminated for t in trajs], dtype=bool),
        "truncated": np.array([t.truncated for t in trajs], dtype=bool),
        "state_offsets": _offsets([len(t.time) for t in trajs]),
        "time": cat("time", (0,), np.float64),
        "states": cat("states", (0, 4), np.float64),
        "cells": cat("cells", (0, 2), np.int64),
        "discrete_states": cat("discrete_states", (0,), np.int64),
        "step_offsets": _offsets([t.steps for t in trajs]),
        "commands": cat("commands", cmd_shape, np.float64 if continuous else np.int64),
        "discrete_actions": cat("discrete_actions", (0,), np.int64),
        "rewards": cat("rewards", (0,), np.float64),
        "wall_contact": cat("wall_contact", (0,), bool),
        "finish": cat("finish", (0,), bool),
        "grip": cat("grip", (0,), np.float64),
        "frame_offsets": _offsets([len(t.frame_time) for t in trajs]),
        "frame_time": cat("frame_time", (0,), np.float64),
        "frame_states": cat("frame_states", (0, 4), np.float64),
    }
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return atomic_write_bytes(path, buffer.getvalue())


# array name -> (trailing shape, dtype kind, which offsets index it)
_DEMO_ARRAYS = {
    "labels": ((), "U", None), "episodes": ((), "i", None), "seeds": ((), "i", None),
    "terminated": ((), "b", None), "truncated": ((), "b", None),
    "time": ((), "f", "state_offsets"), "states": ((4,), "f", "state_offsets"), "cells": ((2,), "i", "state_offsets"),
    "discrete_states": ((), "i", "state_offsets"),
    "discrete_actions": ((), "i", "step_offsets"), "rewards": ((), "f", "step_offsets"),
    "wall_contact": ((), "b", "step_offsets"), "finish": ((), "b", "step_offsets"), "grip": ((), "f", "step_offsets"),
    "frame_time": ((), "f", "frame_offsets"), "frame_states": ((4,), "f", "frame_offsets"),
}


def _read_demonstration_arrays(path: Path) -> dict[str, np.ndarray]:
    if not path.exists():
        raise ValueError(f"{path}: no such demonstrations file")
    if not path.is_file():
        raise ValueError(f"{path}: not a regular file")
    try:
        z = np.load(path, allow_pickle=False)
        if not hasattr(z, "files"):
            raise ValueError(f"{path}: a single .npy array, not an apprentice demonstrations file (.npz)")
        with z:
            if "format" not in z.files or str(z["format"]) != FORMAT:
                raise ValueError(f"{path}: not an apprentice demonstrations file (expected format {FORMAT!r})")
            return {k: z[k] for k in z.files}
    except ValueError as exc:
        if str(exc).startswith(str(path)):
            raise
        # numpy says "pickled data" for any file that is neither .npy nor .npz
        raise ValueError(f"{path}: not an apprentice demonstrations file (not a NumPy .npz archive)") from None
    except (OSError, EOFError, KeyError, zipfile.BadZipFile, zlib.error, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: damaged or truncated demonstrations file ({type(exc).__name__}: {exc})") from None


def _check_demonstration_arrays(path: Path, d: dict[str, np.ndarray]) -> None:
    """Every array present, of the right kind, and every offset inside its array."""
    need = [*_DEMO_ARRAYS, "commands", "state_offsets", "step_offsets", "frame_offsets", "metadata"]
    missing = [k for k in need if k not in d]
    if missing:
        raise ValueError(f"{path}: damaged demonstrations file, missing arrays {missing}")
    n = len(d["labels"])
    for name in ("state_offsets", "step_offsets", "frame_offsets"):
        off = d[name]
        if off.dtype.kind not in "iu" or off.shape != (n + 1,) or off[0] != 0 or np.any(np.diff(off) < 0):
            raise ValueError(f"{path}: damaged demonstrations file, {name} is not {n + 1} increasing offsets from 0")
    for name, (tail, kind, offsets) in _DEMO_ARRAYS.items():
        a = d[name]
        rows = n if offsets is None else int(d[offsets][-1])
        if a.shape != (rows, *tail) or (a.dtype.kind != kind and not (kind == "f" and a.dtype.kind in "iu")):
            raise ValueError(f"{path}: damaged demonstrations file, {name} has shape {a.shape} and dtype {a.dtype}, "
                             f"expected {(rows, *tail)} of kind {kind!r}")
        if kind == "f" and not np.all(np.isfinite(a)):
            raise ValueError(f"{path}: damaged demonstrations file, {name} holds NaN or infinite values")
    commands, steps = d["commands"], int(d["step_offsets"][-1])
    if commands.shape not in ((steps,), (steps, 2)) or commands.dtype.kind not in "iuf":
        raise ValueError(f"{path}: damaged demonstrations file, commands has shape {commands.shape}, "
                         f"expected ({steps},) or ({steps}, 2)")
    if np.any(np.diff(d["state_offsets"]) != np.diff(d["step_offsets"]) + 1):
        raise ValueError(f"{path}: damaged demonstrations file, a trajectory's states are not its steps + 1")
    try:
        json.loads(str(d["metadata"]))
    except ValueError:
        raise ValueError(f"{path}: damaged demonstrations file, its metadata is not JSON") from None


def load_demonstrations(path: str | Path) -> list[Trajectory]:
    """Read a file written by ``save_demonstrations``; ValueError naming the file and what is wrong."""
    path = Path(path)
    d = _read_demonstration_arrays(path)
    _check_demonstration_arrays(path, d)
    so, to, fo = d["state_offsets"], d["step_offsets"], d["frame_offsets"]
    out = []
    for i in range(len(d["labels"])):
        s, t, f = slice(so[i], so[i + 1]), slice(to[i], to[i + 1]), slice(fo[i], fo[i + 1])
        out.append(Trajectory(
            label=str(d["labels"][i]), episode=int(d["episodes"][i]), seed=int(d["seeds"][i]),
            time=d["time"][s], states=d["states"][s], cells=d["cells"][s], commands=d["commands"][t],
            rewards=d["rewards"][t], wall_contact=d["wall_contact"][t], finish=d["finish"][t], grip=d["grip"][t],
            frame_time=d["frame_time"][f], frame_states=d["frame_states"][f],
            terminated=bool(d["terminated"][i]), truncated=bool(d["truncated"][i]),
            discrete_states=d["discrete_states"][s], discrete_actions=d["discrete_actions"][t],
        ))
    return out


def demonstrations_metadata(path: str | Path) -> dict:
    """The metadata dictionary stored with ``save_demonstrations`` (ValueError if the file is not one)."""
    path = Path(path)
    d = _read_demonstration_arrays(path)
    try:
        meta = json.loads(str(d["metadata"])) if "metadata" in d else {}
    except ValueError:
        raise ValueError(f"{path}: damaged demonstrations file, its metadata is not JSON") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: damaged demonstrations file, its metadata is not a JSON object")
    return meta
