"""Feature bases of the racetrack: the paper's three and a rich basis for driving styles (Eq. 1).

The paper never states its racetrack features. :mod:`learning.domains.racetrack` keeps the
three that contain its reward exactly (``on-road step``, ``off-road step``, ``finish``); they
stay the default of the paper's reproductions. The *rich* basis adds what a driving style
cares about, so that a demonstrator's reward is a weight vector the three cannot express.
Every feature lies in [0, 1]; all are functions of a discrete state ``(cell, vx, vy)``, the
action, and the step's outcome probabilities, so they are computed the same way on the
analytic model and on a model estimated from MuJoCo (same states, same
:class:`~learning.domains.racetrack.RacetrackDynamics`).

Geometry of a cell (from the map only; :func:`track_geometry`)
    * ``distance``: road distance to the nearest finish cell (8-connected, diagonals sqrt 2);
    * ``heading``: minus the gradient of ``distance`` (central differences), averaged over
      the road cells of the 3x3 window around the cell, as a unit vector (0 on finish cells);
    * ``corner``: the heading at the cell ``LOOKAHEAD`` cells further along the heading
      differs by more than ``CORNER_DEGREES``, or that point is off-road (the road turns);
    * ``segment``: progress along the race in ``segments`` equal bins of
      ``1 - distance / distance(start)`` (cells behind the start count as segment 1);
    * ``wall``: Chebyshev distance to the nearest off-road cell (1 = touching a wall);
    * ``offset``: where the cell sits across the road, ``(room right - room left) /
      (room right + room left)`` in [-1, 1], the rooms measured along the normals of the
      heading (left = heading turned +90 degrees, ``+y`` up as in ``models.Track``); > 0 is
      the left part of the road.

Rich features (names in :func:`rich_feature_names`, in this order)
    * ``on-road step``, ``off-road step``, ``finish``: the paper's three, as probabilities
      of the step's outcome (see :mod:`learning.domains.racetrack`);
    * ``speed stop|low|high on straights`` and ``... in corners``: the state's speed level
      ``max(|vx|, |vy|)`` (0, 1, 2) on a straight / corner cell;
    * ``speed stop|low|high in segment j``: the speed level per progress segment j;
    * ``next to a wall``, ``one cell from a wall``, ``two+ cells from a wall``: the wall band
      (Chebyshev distance 1, 2, >= 3);
    * ``left of the road``, ``middle of the road``, ``right of the road``: ``offset`` > 1/3,
      in [-1/3, 1/3], < -1/3;
    * ``accelerate``, ``brake``: the command raises / lowers the |level| of the axis it acts
      on (the command, not its outcome; a change the clip voids is neither).
"""

from __future__ import annotations

import heapq
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from ..mdp import MDP
from .racetrack import (
    ACTION_AXIS, ACTION_DELTA, FEATURE_NAMES, N_ACTIONS, N_VELOCITIES, RacetrackDomain, RacetrackDynamics,
    RacetrackStates, racetrack_features,
)

LOOKAHEAD = 3  # cells ahead along the heading where a corner is looked for
HEADING_WINDOW = 1  # the heading averages the gradient over (2r+1)^2 cells
SQRT2 = float(np.sqrt(2.0))
CORNER_DEGREES = 35.0
SEGMENTS = 5
SPEEDS = ("stop", "low", "high")
WALL_BANDS = ("next to a wall", "one cell from a wall", "two+ cells from a wall")
LANES = ("left of the road", "middle of the road", "right of the road")
ACTION_FEATURES = ("accelerate", "brake")
BASES = ("paper", "rich")


class TrackGeometry(NamedTuple):
    """Per road cell (the order of ``RacetrackStates.cells``); see the module docstring."""

    distance: np.ndarray  # (n_cells,) road distance to the finish, cells
    heading: np.ndarray  # (n_cells, 2) unit vectors (0 on finish cells)
    corner: np.ndarray  # (n_cells,) bool
    segment: np.ndarray  # (n_cells,) int in 0..segments-1
    wall: np.ndarray  # (n_cells,) int >= 1
    offset: np.ndarray  # (n_cells,) float in [-1, 1]


def _distance_field(states: RacetrackStates) -> np.ndarray:
    """Road distance to the finish (Dijkstra, 8-connected, a diagonal step only between two
    road cells so it cannot cut a wall corner; length sqrt(2))."""
    lookup = {(int(x), int(y)): i for i, (x, y) in enumerate(states.cells)}
    dist = np.full(states.n_cells, np.inf)
    heap = [(0.0, int(i)) for i in np.flatnonzero(states.is_finish_cell)]
    if not heap:
        raise ValueError("the track has no finish cell")
    for _, i in heap:
        dist[i] = 0.0
    heapq.heapify(heap)
    while heap:
        d, i = heapq.heappop(heap)
        if d > dist[i]:
            continue
        x, y = (int(v) for v in states.cells[i])
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                j = lookup.get((x + dx, y + dy))
                if j is None or (dx == 0 and dy == 0):
                    continue
                if dx and dy and ((x + dx, y) not in lookup or (x, y + dy) not in lookup):
                    continue
                nd = d + (SQRT2 if dx and dy else 1.0)
                if nd < dist[j]:
                    dist[j] = nd
                    heapq.heappush(heap, (nd, j))
    if np.any(~np.isfinite(dist)):
        x, y = states.cells[int(np.flatnonzero(~np.isfinite(dist))[0])]
        raise ValueError(f"road cell ({x}, {y}) has no road path to the finish")
    return dist


def track_geometry(states: RacetrackStates, *, segments: int = SEGMENTS) -> TrackGeometry:
    """The per-cell geometry the rich features read (module docstring)."""
    if segments < 1:
        raise ValueError(f"segments must be >= 1, got {segments}")
    cells = states.cells
    n = states.n_cells
    dist = _distance_field(states)
    xs, ys = cells[:, 0], cells[:, 1]
    pad = 4
    w, h = int(xs.max()) + 2 * pad + 1, int(ys.max()) + 2 * pad + 1
    road = np.zeros((h, w), dtype=bool)
    road[ys + pad, xs + pad] = True
    field = np.full((h, w), np.nan)
    field[ys + pad, xs + pad] = dist
    # heading: minus the distance gradient, averaged over the road cells of a window
    grad = np.zeros((n, 2))
    for axis, (dx, dy) in enumerate(((1, 0), (0, 1))):
        fwd = field[ys + pad + dy, xs + pad + dx]
        bwd = field[ys + pad - dy, xs + pad - dx]
        both = ~np.isnan(fwd) & ~np.isnan(bwd)
        grad[:, axis] = np.where(both, (fwd - bwd) / 2, np.where(~np.isnan(fwd), fwd - dist,
                                                               np.where(~np.isnan(bwd), dist - bwd, 0.0)))
    gx = np.zeros((h, w))
    gy = np.zeros((h, w))
    gx[ys + pad, xs + pad], gy[ys + pad, xs + pad] = -grad[:, 0], -grad[:, 1]
    sx, sy = np.zeros(n), np.zeros(n)
    r = HEADING_WINDOW
    for dx in range(-r, r + 1):
        for dy in range(-r, r + 1):
            sx += gx[ys + pad + dy, xs + pad + dx]
            sy += gy[ys + pad + dy, xs + pad + dx]
    heading = np.stack([sx, sy], axis=1)
    norm = np.linalg.norm(heading, axis=1, keepdims=True)
    heading = np.where(norm > 1e-9, heading / np.where(norm > 1e-9, norm, 1.0), 0.0)
    heading[states.is_finish_cell] = 0.0

    # corner: the heading LOOKAHEAD cells further along it turns by more than CORNER_DEGREES
    index = np.full((h, w), -1, dtype=np.int64)
    index[ys + pad, xs + pad] = np.arange(n)
    probe = np.floor(cells + 0.5 + heading * LOOKAHEAD).astype(np.int64)
    px = np.clip(probe[:, 0] + pad, 0, w - 1)
    py = np.clip(probe[:, 1] + pad, 0, h - 1)
    j = index[py, px]
    ahead = np.where(j[:, None] >= 0, heading[np.maximum(j, 0)], 0.0)
    turning = (np.linalg.norm(ahead, axis=1) > 0) & (np.sum(heading * ahead, axis=1) < np.cos(np.radians(CORNER_DEGREES)))
    turning |= (j < 0) & ~states.is_finish_cell  # a wall straight ahead: the road turns

    start = [states.cell_index(c) for c in states.track.start_cells] or [int(np.argmax(dist))]
    d0 = max(float(np.max(dist[start])), 1.0)
    progress = np.clip(1.0 - dist / d0, 0.0, 1.0 - 1e-12)
    segment = np.floor(progress * segments).astype(np.int64)

    wall = _wall_distance(road, xs + pad, ys + pad)
    left_normal = np.stack([-heading[:, 1], heading[:, 0]], axis=1)
    left, right = _room(road, cells, pad, left_normal), _room(road, cells, pad, -left_normal)
    total = left + right
    offset = np.where(total > 0, (right - left) / np.where(total > 0, total, 1.0), 0.0)
    return TrackGeometry(dist, heading, turning, segment, wall, offset)


def _wall_distance(road: np.ndarray, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """Chebyshev distance (1, 2 or 3 = farther) of grid cells ``(gx, gy)`` to off-road."""
    wall = np.full(gx.size, 3, dtype=np.int64)
    for r in (2, 1):
        touches = np.zeros(gx.size, dtype=bool)
        for dx in range(-r, r + 1):
            for dy in range(-r, r + 1):
                touches |= ~road[gy + dy, gx + dx]
        wall[touches] = r
    return wall


def _room(road: np.ndarray, cells: np.ndarray, pad: int, normal: np.ndarray) -> np.ndarray:
    """Road length (cells, half-cell steps) from each cell centre along ``normal`` (n, 2)."""
    h, w = road.shape
    n = cells.shape[0]
    out = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    centre = cells + 0.5
    for k in range(1, 41):
        p = np.floor(centre + normal * 0.5 * k).astype(np.int64) + pad
        inside = (p[:, 0] >= 0) & (p[:, 1] >= 0) & (p[:, 0] < w) & (p[:, 1] < h)
        ok = np.zeros(n, dtype=bool)
        ok[inside] = road[p[inside, 1], p[inside, 0]]
        alive &= ok
        out += 0.5 * alive
    return out


def rich_feature_names(segments: int = SEGMENTS) -> tuple[str, ...]:
    """The rich basis' feature names, in column order (module docstring)."""
    return (
        *FEATURE_NAMES,
        *(f"speed {s} on straights" for s in SPEEDS), *(f"speed {s} in corners" for s in SPEEDS),
        *(f"speed {s} in segment {j + 1}" for j in range(segments) for s in SPEEDS),
        *WALL_BANDS, *LANES, *ACTION_FEATURES,
    )


def state_action_features(states: RacetrackStates, geometry: TrackGeometry | None = None, *,
                          segments: int = SEGMENTS) -> np.ndarray:
    """(S*A, k-3) dense: the rich columns after the outcome ones (they do not depend on dynamics)."""
    geo = track_geometry(states, segments=segments) if geometry is None else geometry
    S, A = states.n_states, N_ACTIONS
    cell = np.repeat(np.arange(states.n_cells), N_VELOCITIES)
    vel = np.tile(states.velocities, (states.n_cells, 1))
    speed = np.abs(vel).max(axis=1)  # (S,) 0, 1, 2
    corner = geo.corner[cell]
    cols = []
    for flag in (~corner, corner):
        cols += [flag & (speed == lv) for lv in range(3)]
    seg = geo.segment[cell]
    for j in range(segments):
        cols += [(seg == j) & (speed == lv) for lv in range(3)]
    band = np.minimum(geo.wall[cell], 3)
    cols += [band == b for b in (1, 2, 3)]
    off = geo.offset[cell]
    cols += [off > 1 / 3, np.abs(off) <= 1 / 3, off < -1 / 3]
    state_part = np.repeat(np.stack(cols, axis=1).astype(float), A, axis=0)  # (S*A, .)
    a = np.tile(np.arange(A), S)
    vel_sa = np.repeat(vel, A, axis=0)
    axis = ACTION_AXIS[a]
    level = np.where(axis >= 0, vel_sa[np.arange(S * A), np.maximum(axis, 0)], 0)
    new = np.clip(level + ACTION_DELTA[a], -2, 2)
    accelerate = (axis >= 0) & (np.abs(new) > np.abs(level))
    brake = (axis >= 0) & (np.abs(new) < np.abs(level))
    return np.concatenate([state_part, np.stack([accelerate, brake], axis=1).astype(float)], axis=1)


def rich_features(states: RacetrackStates, dynamics: RacetrackDynamics, *, segments: int = SEGMENTS) -> sp.csr_matrix:
    """(S*A, k) the rich basis: the outcome probabilities, then :func:`state_action_features`."""
    outcome = racetrack_features(dynamics)
    return sp.hstack([outcome, sp.csr_matrix(state_action_features(states, segments=segments))]).tocsr()


def feature_basis(domain: RacetrackDomain, basis: str = "rich") -> tuple[sp.csr_matrix, tuple[str, ...]]:
    """``(F (S*A, k), names)`` of ``basis`` ("paper" or "rich") on ``domain``'s states and dynamics."""
    if basis == "paper":
        return racetrack_features(domain.dynamics), tuple(FEATURE_NAMES)
    if basis == "rich":
        return rich_features(domain.states, domain.dynamics), rich_feature_names()
    raise ValueError(f"basis must be one of {', '.join(BASES)}, got {basis!r}")


def with_basis(domain: RacetrackDomain, weights: np.ndarray, basis: str = "rich") -> RacetrackDomain:
    """``domain`` with its MDP's features replaced by ``basis`` and true ``weights`` on it."""
    F, names = feature_basis(domain, basis)
    w = np.asarray(weights, dtype=float)
    if w.shape != (len(names),):
        raise ValueError(f"weights must have {len(names)} entries for the {basis} basis, got shape {w.shape}")
    mdp = domain.mdp
    new = MDP(mdp.T, F, mdp.initial, mdp.gamma, n_actions=mdp.n_actions)
    return domain._replace(mdp=new, weights=w)


def realised_features(states: RacetrackStates, visited: np.ndarray, actions: np.ndarray, wall: np.ndarray,
                      finish: np.ndarray, *, basis: str = "rich", sa_features: np.ndarray | None = None) -> np.ndarray:
    """(T, k) the features one driven episode realised: outcome indicators (finish beats a
    wall contact, as in the estimated model) and the state-action columns of each step."""
    visited = np.asarray(visited, dtype=np.int64)
    actions = np.asarray(actions, dtype=np.int64)
    fin = np.asarray(finish, dtype=bool)
    off = np.asarray(wall, dtype=bool) & ~fin
    outcome = np.stack([~off & ~fin, off, fin], axis=1).astype(float)
    if basis == "paper":
        return outcome
    if basis != "rich":
        raise ValueError(f"basis must be one of {', '.join(BASES)}, got {basis!r}")
    table = state_action_features(states) if sa_features is None else sa_features
    return np.concatenate([outcome, table[visited * N_ACTIONS + actions]], axis=1)


__all__ = ["BASES", "TrackGeometry", "feature_basis", "realised_features", "rich_feature_names", "rich_features",
           "state_action_features", "track_geometry", "with_basis"]
