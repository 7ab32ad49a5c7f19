"""The map between the MuJoCo car's continuous state and the discrete racetrack state.

Continuous -> discrete
    A track-unit state ``(x, y, vx, vy)`` (``sim.RacetrackEnv`` observations) maps to the
    state index of :class:`learning.domains.racetrack.RacetrackStates`: the road cell
    ``(floor(x), floor(y))`` and the velocity levels ``sim.velocity_levels(vx, vy)``
    (nearest level per axis, ties away from zero, clipped to [-2, 2]). The rounding is the
    env's own, so the level the discrete state names is the level the env's commands
    change: a discrete action taken in state ``s`` is the same command in MuJoCo.

Discrete -> continuous (the sampler of the model estimation)
    A discrete state covers a square of positions and a box of velocities. ``sample``
    draws, per axis and independently:

    * the position uniformly over the part of the cell the car centre can occupy: the car
      centre cannot come closer than the bumper radius (``wall_margin`` cells, 0.25 by
      default: 1 m bumper / 4 m cells) to a wall face, and every road/off-road border has a
      wall, so the strip of that width along a border with an off-road neighbour is cut
      off (a start there would begin with the bumper inside the wall);
    * the velocity uniformly in ``level +- velocity_spread`` (0.25 by default, less than
      the 0.5 rounding half-width, so every sample maps back to its level). The car's
      velocity at a decision boundary sits at the level after a period with full grip
      (the servo reaches it in half a period) and in between after a slip or a contact;
      the spread covers the usual residue without mixing neighbouring levels.

Resolution
    ``resolution`` r > 1 splits every map cell into r x r discrete cells (the road cells of
    ``models.Track.refined``, indexed as ``RacetrackStates`` of that map) and keeps the velocity
    levels and the actions of the paper: positions are r times finer, a velocity level is
    still one map cell per decision period. The walls are the map's, so the bumper strip is
    ``r * wall_margin`` fine cells wide and must stay under one (r < 1 / wall_margin: a fine
    cell along a wall the car centre can never reach would have no sample). Observations in
    and samples out stay in map (track) units.
"""

from __future__ import annotations

import numpy as np

from learning.domains.racetrack import N_VELOCITIES, RacetrackStates, velocity_index
from sim.actions import velocity_levels

WALL_MARGIN = 0.25  # cells: sim's 1 m bumper radius on 4 m cells
VELOCITY_SPREAD = 0.25  # cells per period, half-width of the velocity box around a level


class Discretizer:
    """Continuous track-unit states <-> discrete racetrack states (see the module docstring).

    ``Discretizer(track)`` with ``track`` a ``models.Track``; ``Discretizer.for_env(env)``
    takes the wall margin from the env's world. Calling the object on one observation
    returns its state index (an int), which makes it the ``discretizer`` of ``sim.drive``.
    """

    def __init__(self, track, *, wall_margin: float = WALL_MARGIN, velocity_spread: float = VELOCITY_SPREAD,
                 resolution: int = 1) -> None:
        if not 0.0 <= wall_margin < 0.5:
            raise ValueError(f"wall_margin must be in [0, 0.5) cells, got {wall_margin}")
        if not 0.0 <= velocity_spread < 0.5:
            raise ValueError(f"velocity_spread must be in [0, 0.5) (the rounding half-width), got {velocity_spread}")
        grid = track.refined(resolution)
        if resolution * wall_margin >= 1.0:
            raise ValueError(f"resolution {resolution} with a wall margin of {wall_margin} map cells leaves fine cells "
                             f"along the walls that the car centre cannot reach; use a resolution below "
                             f"{1.0 / wall_margin:g}")
        self.map = track  # the map of the world (observations are in its units)
        self.resolution = int(resolution)
        self.track = grid  # the map of the discrete cells (the map itself at resolution 1)
        self.states = RacetrackStates(grid)
        self.n_states = self.states.n_states
        self.wall_margin = float(wall_margin)
        self.velocity_spread = float(velocity_spread)
        h, w = grid.height, grid.width
        # cell index per map cell, -1 off-road; the lookup of every conversion
        self._index = np.full((h, w), -1, dtype=np.int64)
        cells = self.states.cells
        self._index[cells[:, 1], cells[:, 0]] = np.arange(self.states.n_cells)
        road = np.zeros((h + 2, w + 2), dtype=bool)  # padded: outside the map is off-road
        road[1:-1, 1:-1] = self._index >= 0
        x, y = cells[:, 0] + 1, cells[:, 1] + 1
        # (n_cells, 4): lower and upper bounds of the reachable square, x then y
        m = self.wall_margin * self.resolution  # in fine cells
        self._box = np.stack([
            np.where(road[y, x - 1], 0.0, m), np.where(road[y, x + 1], 1.0, 1.0 - m),
            np.where(road[y - 1, x], 0.0, m), np.where(road[y + 1, x], 1.0, 1.0 - m),
        ], axis=1)

    @classmethod
    def for_env(cls, env, *, velocity_spread: float = VELOCITY_SPREAD, resolution: int = 1) -> "Discretizer":
        """The discretiser of a ``sim.RacetrackEnv`` (wrapped or not): its map and bumper margin."""
        world = getattr(env, "unwrapped", env).world
        return cls(world.track, wall_margin=world.bumper_radius / world.cell_size, velocity_spread=velocity_spread,
                   resolution=resolution)

    # -- continuous -> discrete ------------------------------------------------------------
    def states_of(self, observations: np.ndarray) -> np.ndarray:
        """State indices ``(N,)`` of track-unit states ``(N, 4)``; ValueError naming the first
        state whose position is not on a road cell."""
        obs = np.asarray(observations, dtype=np.float64)
        if obs.ndim != 2 or obs.shape[1] != 4:
            raise ValueError(f"observations must have shape (N, 4) (x, y, vx, vy), got {obs.shape}")
        finite = np.isfinite(obs).all(axis=1)
        r = self.resolution
        cx = np.floor(np.where(finite, obs[:, 0] * r, -1.0)).astype(np.int64)
        cy = np.floor(np.where(finite, obs[:, 1] * r, -1.0)).astype(np.int64)
        inside = finite & (cx >= 0) & (cy >= 0) & (cx < self.track.width) & (cy < self.track.height)
        cell = np.full(obs.shape[0], -1, dtype=np.int64)
        cell[inside] = self._index[cy[inside], cx[inside]]
        if np.any(cell < 0):
            i = int(np.flatnonzero(cell < 0)[0])
            raise ValueError(f"state {i} {np.array2string(obs[i], precision=3, separator=', ')} is not on a road cell")
        levels = velocity_levels(np.where(finite[:, None], obs[:, 2:4], 0.0))
        return cell * N_VELOCITIES + velocity_index(levels[:, 0], levels[:, 1])

    def state_of(self, observation) -> int:
        """State index of one track-unit state ``(x, y, vx, vy)``."""
        return int(self.states_of(np.asarray(observation, dtype=np.float64).reshape(1, 4))[0])

    __call__ = state_of

    # -- discrete -> continuous ------------------------------------------------------------
    def sample(self, states: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One continuous state ``(N, 4)`` inside each discrete state of ``states`` (N,)."""
        s = np.asarray(states, dtype=np.int64).reshape(-1)
        if s.size and (s.min() < 0 or s.max() >= self.n_states):
            raise ValueError(f"states must be in [0, {self.n_states})")
        cell = s // N_VELOCITIES
        box = self._box[cell]
        u = rng.random((s.size, 4))
        xy = self.states.cells[cell].astype(np.float64)
        x = (xy[:, 0] + box[:, 0] + u[:, 0] * (box[:, 1] - box[:, 0])) / self.resolution
        y = (xy[:, 1] + box[:, 2] + u[:, 1] * (box[:, 3] - box[:, 2])) / self.resolution
        level = self.states.velocities[s % N_VELOCITIES].astype(np.float64)
        v = level + (2.0 * u[:, 2:4] - 1.0) * self.velocity_spread
        return np.column_stack([x, y, v])

    def centre(self, states: np.ndarray) -> np.ndarray:
        """The representative continuous state ``(N, 4)``: cell centre at the exact level."""
        s = np.asarray(states, dtype=np.int64).reshape(-1)
        centre = (self.states.cells[s // N_VELOCITIES] + 0.5) / self.resolution
        return np.column_stack([centre, self.states.velocities[s % N_VELOCITIES]]).astype(float)

    def settings(self) -> dict[str, float]:
        """The sampler parameters (part of the model cache key)."""
        return {"wall_margin": self.wall_margin, "velocity_spread": self.velocity_spread, "resolution": self.resolution}

    def __repr__(self) -> str:
        return (f"Discretizer({self.map.name!r}, n_states={self.n_states}, wall_margin={self.wall_margin}, "
                f"velocity_spread={self.velocity_spread}, resolution={self.resolution})")
