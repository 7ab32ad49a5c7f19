"""MuJoCo racetrack: track builder, the car env, batched rollouts, driving and recording.

``sim`` depends on ``models`` only.  Importing it registers ``apprentice/Racetrack-v0``
with gymnasium (keyword arguments of ``gym.make`` go to ``RacetrackEnv``).
See docs/sim.md for units, the physics and the file formats.
"""

import os as _os

# Off-screen rendering needs an OpenGL platform; without a display MuJoCo's default
# (GLFW) cannot make a context, EGL can.  An explicit MUJOCO_GL wins.
if not (_os.environ.get("DISPLAY") or _os.environ.get("WAYLAND_DISPLAY")):
    _os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as _gym

from .actions import ACTION_NAMES, N_ACTIONS, velocity_levels
from .driving import Trajectory, drive, load_demonstrations, save_demonstrations
from .env import FINISH_REWARD, MAX_STEPS, STEP_REWARD, WALL_REWARD, RacetrackEnv
from .errors import SimulationError
from .geometry import TrackGeometry
from .physics import CarPhysics, SlipModel
from .rollout import StepBatch, step_batch
from .world import World, build_track

ENV_ID = "apprentice/Racetrack-v0"
if ENV_ID not in _gym.registry:
    # TimeLimit truncates (gymnasium's convention); the env keeps no limit of its own.
    _gym.register(id=ENV_ID, entry_point="sim.env:RacetrackEnv", max_episode_steps=MAX_STEPS,
                  kwargs={"max_steps": None})



def __getattr__(name: str):
    # The recorder pulls in rerun (~0.5 s to import): load it on first use only.
    if name == "Recorder":
        from .recording import Recorder

        return Recorder
    raise AttributeError(f"module 'sim' has no attribute {name!r}")


__all__ = [
    "ACTION_NAMES", "CarPhysics", "ENV_ID", "FINISH_REWARD", "N_ACTIONS", "RacetrackEnv", "Recorder",
    "STEP_REWARD", "SimulationError", "SlipModel", "StepBatch", "TrackGeometry", "Trajectory", "WALL_REWARD",
    "World", "build_track", "drive", "load_demonstrations", "save_demonstrations", "step_batch",
    "velocity_levels",
]
