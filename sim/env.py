"""``RacetrackEnv``: the gymnasium environment of the MuJoCo racetrack car.

Observation: ``(x, y, vx, vy)`` float32 in track units (cells, cells per decision
period; see ``sim.geometry``).  Action: ``Discrete(5)`` (``sim.actions``), or, with
``action_mode="continuous"``, a normalised ``Box(-1, 1, (2,))``: the target velocity
divided by ``CONTINUOUS_SCALE`` (2 cells per period, the high level).  Each action is held for one decision period: the drive servos aim at the
target velocity for ``substeps`` physics steps (``sim.physics``).

Reward per decision step: ``FINISH_REWARD`` (200) on the step that reaches a finish cell
(the episode terminates), else ``WALL_REWARD`` (0) on a step where the car touches a
wall (the off-road event), else ``STEP_REWARD`` (5).  ``max_steps`` decision steps
truncate the episode.

``reset(seed=..., options={"state": (x, y, vx, vy)})`` starts from a given state in
track units (on a road cell); without it the car starts at rest at the centre of a
start cell drawn uniformly (``start="fixed"``, the default) or of a road cell that is not
a finish cell (``start="random"``, racetrack-2's random start in section 7.5).
"""

from __future__ import annotations

import os
from typing import Any, Callable

import gymnasium as gym
import mujoco
import numpy as np

from models import Track

from .actions import CONTINUOUS_SCALE, N_ACTIONS, target_levels, velocity_levels
from .errors import SimulationError
from .physics import CarPhysics, SlipModel
from .rollout import validate_states
from .world import CELL_SIZE, DECISION_PERIOD, FOLLOW_CAMERA, OFFSCREEN_SIZE, SUBSTEPS, World, build_track

STEP_REWARD = 5.0
WALL_REWARD = 0.0
FINISH_REWARD = 200.0
MAX_STEPS = 200
# Observation bound on |velocity| (cells per period).  The servos never aim beyond 2;
# a state beyond 4 can only come from an instability and raises SimulationError.
VELOCITY_BOUND = 4.0
RESET_OPTIONS = frozenset({"state"})


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class RacetrackEnv(gym.Env):
    """A car on a racetrack map, simulated by MuJoCo (see the module docstring)."""

    # "human" (MuJoCo's passive viewer) only where there is a display to open it on.
    metadata = {"render_modes": ["rgb_array", *(["human"] if _has_display() else [])],
                "render_fps": round(1.0 / DECISION_PERIOD)}

    def __init__(
        self,
        track: Track | str = "racetrack-1",
        *,
        action_mode: str = "discrete",
        max_steps: int | None = MAX_STEPS,
        cell_size: float = CELL_SIZE,
        decision_period: float = DECISION_PERIOD,
        substeps: int = SUBSTEPS,
        slip: SlipModel | None = None,
        world: World | None = None,
        start: str = "fixed",
        render_mode: str | None = None,
        camera: str = FOLLOW_CAMERA,
        width: int = 640,
        height: int = 480,
    ) -> None:
        super().__init__()
        if render_mode == "human" and not _has_display():
            raise ValueError("render_mode='human' needs a display (DISPLAY is not set); use 'rgb_array' "
                             "(e.g. with gymnasium's RecordVideo) instead")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        if start not in ("fixed", "random"):
            raise ValueError(f"start must be 'fixed' or 'random', got {start!r}")
        self.start = start
        if world is None:
            world = build_track(track, cell_size=cell_size, decision_period=decision_period, substeps=substeps)
        self.world = world
        self.track = world.track
        self.geometry = world.geometry
        self.physics = CarPhysics(world, slip or SlipModel())
        if action_mode not in ("discrete", "continuous"):
            raise ValueError(f"action_mode must be 'discrete' or 'continuous', got {action_mode!r}")
        self.action_mode = action_mode
        if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer))
                                      or max_steps < 1):
            raise ValueError(f"max_steps must be an integer >= 1 or None (no limit of its own), got {max_steps!r}")
        self.max_steps = None if max_steps is None else int(max_steps)
        if action_mode == "discrete":
            self.action_space = gym.spaces.Discrete(N_ACTIONS)
        else:
            self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        t = self.track
        self.observation_space = gym.spaces.Box(
            low=np.array([0.0, 0.0, -VELOCITY_BOUND, -VELOCITY_BOUND], dtype=np.float32),
            high=np.array([t.width, t.height, VELOCITY_BOUND, VELOCITY_BOUND], dtype=np.float32),
            dtype=np.float32,
        )
        self._random_starts = tuple(c for c in self.track.road_cells if not self.track.is_finish(*c))
        self.data = mujoco.MjData(self.physics.model)
        self.steps = 0
        # continuous mode: ``f(k, state)`` (track units) -> the command for physics step k >= 1 of
        # a decision step (a controller at the physics rate; ``sim.drive`` sets it from a
        # controller's ``substep``); None holds the step's command for the whole period
        self.substep_controller: Callable[[int, np.ndarray], np.ndarray] | None = None
        self.last_frames = np.empty((0, 4))  # physics frames of the last step, track units
        self._ended = True  # no episode yet: step() needs a reset first
        # Per instance: the decision period sets the frame rate.
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / world.decision_period))}
        self.render_mode = render_mode
        model = self.world.model  # the one rendered (the physics model drops the scenery)
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise ValueError(f"camera {camera!r} is not in the world; it has {names}")
        if not (0 < width <= OFFSCREEN_SIZE[0] and 0 < height <= OFFSCREEN_SIZE[1]):
            raise ValueError(f"render size must be within {OFFSCREEN_SIZE[0]}x{OFFSCREEN_SIZE[1]}, got {width}x{height}")
        self.camera, self.width, self.height = camera, int(width), int(height)
        self._renderer = None
        self._viewer = None

    # -- state -------------------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """The car state ``(x, y, vx, vy)`` in track units (float64)."""
        return self.geometry.state_to_track(np.concatenate([self.data.qpos, self.data.qvel]))

    def settings(self) -> dict[str, Any]:
        """The simulator settings (a cache key for estimated models): physics + episode."""
        return {**self.physics.settings(), "action_mode": self.action_mode, "max_steps": self.max_steps,
                "start": self.start}

    @property
    def sim_time(self) -> float:
        return float(self.data.time)

    def _obs(self) -> np.ndarray:
        return self.state.astype(np.float32)

    def _info(self, events: tuple[str, ...] = (), *, target_level=None, grip_index: int = 0) -> dict[str, Any]:
        """The same keys after reset and after every step (at reset: no event, the
        current level as the target, full grip)."""
        s = self.state
        cell = self.geometry.cells_of_track(s[:2])
        level = velocity_levels(s[2:])
        target = level if target_level is None else target_level
        return {
            "events": events,
            "wall_contact": "wall_contact" in events,
            "finish": "finish" in events,
            "cell": (int(cell[0]), int(cell[1])),
            "velocity_level": (int(level[0]), int(level[1])),
            "step": self.steps,
            "sim_time": self.sim_time,
            "target_level": (int(target[0]), int(target[1])),
            "grip_index": int(grip_index),
            "grip": self.physics.grip(int(grip_index)),
            "slip": int(grip_index) != 0,
        }

    # -- gymnasium API -----------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        unknown = sorted(set(options) - RESET_OPTIONS)
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; the env knows {sorted(RESET_OPTIONS)}")
        if options.get("state") is not None:
            state = np.asarray(options["state"], dtype=np.float64)
            if state.shape != (4,):
                raise ValueError(f"options['state'] must be (x, y, vx, vy), got shape {state.shape}")
            validate_states(self.physics, state[None])
            if np.any(np.abs(state[2:]) > VELOCITY_BOUND):
                raise ValueError(f"start state {state} has a speed above {VELOCITY_BOUND} cells per period")
        else:
            starts = self.track.start_cells if self.start == "fixed" else self._random_starts
            cell = starts[int(self.np_random.integers(len(starts)))] if len(starts) > 1 else starts[0]
            state = np.array([cell[0] + 0.5, cell[1] + 0.5, 0.0, 0.0])
        mujoco.mj_resetData(self.physics.model, self.data)
        metric = self.geometry.state_to_metres(state)
        # Reset is the one place that sets the state; steps only integrate physics.
        self.data.qpos[:] = metric[:2]
        self.data.qvel[:] = metric[2:]
        mujoco.mj_forward(self.physics.model, self.data)
        self.steps = 0
        self.last_frames = state[None].copy()
        self._ended = False
        if self.render_mode == "human":
            self.render()
        return self._obs(), self._info()

    def step(self, action):
        if self._ended:
            raise gym.error.ResetNeeded("the episode has ended (or never started): call reset() before step()")
        start = self.state
        if self.action_mode == "discrete":
            try:
                index = int(action)
            except (TypeError, ValueError):
                index = -1
            if index != action or not 0 <= index < N_ACTIONS:
                raise ValueError(f"action must be an integer in 0..{N_ACTIONS - 1}, got {action!r}")
            action = index
            level = velocity_levels(start[2:])
            target_level = target_levels(level, action)
            target = self.physics.discrete_targets(start[None], np.array([action]))[0]
        else:
            # checked before any physics so a bad command leaves the car where it was
            try:
                command = np.asarray(action, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"a continuous action must be 2 numbers in [-1, 1], got {action!r}") from None
            if command.size != 2 or not np.all(np.isfinite(command)):
                raise ValueError(f"a continuous action must be 2 finite numbers in [-1, 1], got {action!r}")
            command = np.clip(command.reshape(1, 2), -1.0, 1.0) * CONTINUOUS_SCALE
            target = self.physics.continuous_targets(command)[0]
            target_level = velocity_levels(target / self.geometry.speed_unit)
        grip_index = int(self.physics.slip.draw(self.np_random, np.linalg.norm(start[2:]))[0])
        control = self._substep_targets if self.action_mode == "continuous" and self.substep_controller else None
        result = self.physics.simulate_period(self.data, target, grip_index, start, control=control)
        self.steps += 1
        self.last_frames = self.geometry.state_to_track(result.frames)
        obs = self._obs()
        if not self.observation_space.contains(obs):
            raise SimulationError(f"the car left the observation space: {obs}", start)
        events = tuple(e for e, on in (("wall_contact", result.wall_contact), ("finish", result.finished)) if on)
        if result.finished:
            reward = FINISH_REWARD
        elif result.wall_contact:
            reward = WALL_REWARD
        else:
            reward = STEP_REWARD
        terminated = result.finished
        truncated = (not terminated) and self.max_steps is not None and self.steps >= self.max_steps
        self._ended = bool(terminated or truncated)
        info = self._info(events, target_level=target_level, grip_index=grip_index)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), bool(terminated), bool(truncated), info

    def _substep_targets(self, k: int, state_m: np.ndarray) -> np.ndarray:
        """Servo targets (m/s) of ``substep_controller``'s command, checked like ``step``'s."""
        command = np.asarray(self.substep_controller(k, self.geometry.state_to_track(state_m)), dtype=np.float64)
        if command.size != 2 or not np.all(np.isfinite(command)):
            raise ValueError(f"a physics-rate command must be 2 finite numbers in [-1, 1], got {command!r}")
        return self.physics.continuous_targets(np.clip(command.reshape(1, 2), -1.0, 1.0) * CONTINUOUS_SCALE)[0]

    # -- rendering ---------------------------------------------------------------------
    def _image(self, qpos: np.ndarray) -> np.ndarray:
        # The physics model drops the road and the ground; the world model has them
        # (same joints, so the same qpos).
        model = self.world.model
        if self._renderer is None:
            self._renderer = mujoco.Renderer(model, height=self.height, width=self.width)
            self._render_data = mujoco.MjData(model)
        self._render_data.qpos[:] = qpos
        mujoco.mj_kinematics(model, self._render_data)
        mujoco.mj_camlight(model, self._render_data)
        self._renderer.update_scene(self._render_data, camera=self.camera)
        return self._renderer.render()

    def render(self):
        """An ``(height, width, 3)`` uint8 image (``rgb_array``), or the viewer refreshed (``human``)."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array' to gym.make or the env")
            return None
        if self.render_mode == "rgb_array":
            return self._image(self.data.qpos)
        if self._viewer is None:
            import mujoco.viewer

            self._viewer_data = mujoco.MjData(self.world.model)
            self._viewer = mujoco.viewer.launch_passive(self.world.model, self._viewer_data)
        with self._viewer.lock():
            self._viewer_data.qpos[:] = self.data.qpos
            self._viewer_data.qvel[:] = self.data.qvel
            mujoco.mj_forward(self.world.model, self._viewer_data)
        self._viewer.sync()
        return None

    def render_frames(self) -> list[np.ndarray]:
        """Images of the car at every physics step of the last decision step (a smooth video)."""
        return [self._image(self.geometry.state_to_metres(frame)[:2]) for frame in self.last_frames]

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        stepper = getattr(self.physics, "_stepper", None)
        if stepper is not None:
            stepper.close()
            self.physics._stepper = None
