"""MuJoCo racetrack: track builder, the car env, batched rollouts, driving and recording.

``sim`` depends on ``models`` only.  Importing it registers ``apprentice/Racetrack-v0``
with gymnasium (keyword arguments of ``gym.make`` go to ``RacetrackEnv``).
See docs/sim.md for units, the physics and the file formats.

The public names load their module on first use, so that ``sim.files`` (the atomic
writes every package uses) does not pull in MuJoCo or rerun.
"""

from __future__ import annotations

import importlib
import os as _os

# Off-screen rendering needs an OpenGL platform; without a display MuJoCo's default
# (GLFW) cannot make a context, EGL can.  An explicit MUJOCO_GL wins.  Set before any
# submodule imports mujoco, which reads it once.
if not (_os.environ.get("DISPLAY") or _os.environ.get("WAYLAND_DISPLAY")):
    _os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as _gym  # noqa: E402

ENV_ID = "apprentice/Racetrack-v0"
if ENV_ID not in _gym.registry:
    # TimeLimit truncates (gymnasium's convention); the env keeps no limit of its own.
    # sim.env.MAX_STEPS (not imported here: it would load MuJoCo; a test pins the two equal)
    _gym.register(id=ENV_ID, entry_point="sim.env:RacetrackEnv", max_episode_steps=200,
                  kwargs={"max_steps": None})

# public name -> the submodule that defines it
_HOMES = {
    "ACTION_NAMES": "actions", "N_ACTIONS": "actions", "velocity_levels": "actions",
    "Trajectory": "driving", "drive": "driving", "load_demonstrations": "driving", "save_demonstrations": "driving",
    "FINISH_REWARD": "env", "MAX_STEPS": "env", "STEP_REWARD": "env", "WALL_REWARD": "env", "RacetrackEnv": "env",
    "SimulationError": "errors",
    "TrackGeometry": "geometry",
    "CarPhysics": "physics", "SlipModel": "physics",
    "StepBatch": "rollout", "step_batch": "rollout",
    "World": "world", "build_track": "world",
    "Recorder": "recording",
}


def __getattr__(name: str):
    if name in _HOMES:
        value = getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_HOMES])


__all__ = ["ENV_ID", *sorted(_HOMES)]
