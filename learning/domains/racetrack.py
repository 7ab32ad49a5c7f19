"""The racetrack of section 7.4: position x velocity states, 5 actions, stochastic accelerations.

State space
    A state is a road cell of the map and a velocity ``(vx, vy)`` in ``{-2, ..., 2}^2``
    (0 = stop, 1 = low, 2 = high, signed per axis): 25 velocities, so
    ``n_states = 25 * len(track.road_cells)`` = 5900 on racetrack-1 (236 cells) and 5100 on
    racetrack-2 (204 cells), the paper's counts. The index is
    ``s = cell_index * 25 + (vx + 2) * 5 + (vy + 2)``, with ``cell_index`` the position in
    ``track.road_cells`` (sorted by ``(y, x)``). There is no extra absorbing state: see
    "Finishing" below.

Actions (shared with the MuJoCo car of ``sim``)
    0 = nothing, 1 = vx += 1, 2 = vx -= 1, 3 = vy += 1, 4 = vy -= 1 (never both axes);
    levels are clipped to [-2, 2].

Dynamics (section 7.4)
    * An acceleration / deceleration succeeds with probability 0.9 when the current |level|
      of the axis it changes is <= 1 (stopped or low) and 0.5 when it is 2 (high); the paper
      says "when the velocity is low / high", and the axis being changed is the one whose
      speed the action acts on. A failure leaves the velocity unchanged. "Nothing" is
      deterministic. An action that the clip makes void (vx += 1 at vx = 2) keeps the
      velocity with probability 1.
    * The car then moves by its (new) velocity in cells. Every cell the straight segment
      from the cell's centre to the destination's centre touches (a supercover line, corner
      touches included, so a diagonal move cannot slip between two diagonal walls) is
      checked in the order the segment reaches it: if an off-road cell (or the outside of the
      map) comes first, the move is an *off-road step*: the car stays where it was and its
      velocity is reset to zero. If a finish cell comes first, the step *finishes*. Cells the
      segment reaches at the same time (a corner) count as off-road if any of them is.
    * Rewards: 5 per on-road step, 0 per off-road step, 200 for the finishing step.

Finishing
    Reaching or passing a finish cell ends the episode and the race restarts: the next
    state is drawn from the start distribution ``alpha`` (the single start cell at zero
    velocity on racetrack-1; a random road cell at zero velocity with ``start="random"``).
    We do not use an absorbing zero-reward finish state because, with 5 per step and
    gamma = 0.99, it makes finishing *worse* than never finishing: the value of finishing
    after T steps would be 5 (1 - gamma^T) / (1 - gamma) + 200 gamma^T = 500 - 300 gamma^T
    < 500, the value of standing still on the road forever, so the optimal "expert" would
    never leave the start. With the restart, a lap of T steps is worth
    ~ 500 + 200 gamma^T / (1 - gamma^T) and shorter laps are better, which is what the paper
    describes ("a discount factor of 0.99 is used in order to favor shorter trajectories").
    States located on a finish cell are never entered (the restart replaces them); any action
    there counts as finishing, so a car that is on the line (e.g. in MuJoCo) has finished.

Features (Eq. 1)
    ``[on-road step, off-road step, finish]``: the probability of each outcome of the step
    taken in ``(s, a)``, i.e. the expected indicator
    ``f(s, a) = sum_s' T(s, a, s') 1[outcome]``; the three sum to 1 per pair. The true
    weights are ``(5, 0, 200)``, so ``R(s, a) = 5 P(on-road) + 200 P(finish)`` is exactly the
    expected reward of the step. :func:`build_racetrack_mdp` builds the MDP from on-road and
    off-road next-state matrices and the finish probabilities, so a model estimated from
    the physics (``abstraction``) gets the very same feature definition.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, Sequence

import numpy as np
import scipy.sparse as sp

from ..mdp import MDP

LEVELS = np.arange(-2, 3)  # velocity levels per axis
N_LEVELS = LEVELS.size  # 5
N_VELOCITIES = N_LEVELS * N_LEVELS  # 25
N_ACTIONS = 5
ACTION_NAMES = ("nothing", "vx+1", "vx-1", "vy+1", "vy-1")
# (axis, delta) per action; axis -1 = no change
ACTION_AXIS = np.array([-1, 0, 0, 1, 1])
ACTION_DELTA = np.array([0, 1, -1, 1, -1])

FEATURE_NAMES = ("on-road step", "off-road step", "finish")
ON_ROAD, OFF_ROAD, FINISH = 0, 1, 2
TRUE_WEIGHTS = np.array([5.0, 0.0, 200.0])

SUCCESS_LOW = 0.9  # |level| of the changed axis <= 1 (section 7.4)
SUCCESS_HIGH = 0.5  # |level| of the changed axis == 2


class TrackLike(Protocol):
    """What the racetrack needs of a map (``models.Track`` satisfies it)."""

    road_cells: Sequence[tuple[int, int]]
    start_cells: Sequence[tuple[int, int]]
    finish_cells: Sequence[tuple[int, int]]

    def is_road(self, x: int, y: int) -> bool: ...

    def is_finish(self, x: int, y: int) -> bool: ...


def velocity_index(vx, vy):
    """Index in 0..24 of velocity levels ``(vx, vy)`` in [-2, 2]^2."""
    return (np.asarray(vx) + 2) * N_LEVELS + (np.asarray(vy) + 2)


class RacetrackStates:
    """The discrete state space: road cell x velocity, ``s = cell_index * 25 + velocity_index``.

    ``coordinates`` (S, 4) holds ``(x, y, vx, vy)`` per state (for k-NN and regression).
    """

    def __init__(self, track: TrackLike):
        cells = np.asarray(track.road_cells, dtype=np.int64).reshape(-1, 2)
        if cells.shape[0] == 0:
            raise ValueError("the track has no road cells")
        self.track = track
        self.cells = cells  # (n_cells, 2) of (x, y)
        self.n_cells = int(cells.shape[0])
        self.n_states = self.n_cells * N_VELOCITIES
        self._lookup = {(int(x), int(y)): i for i, (x, y) in enumerate(cells)}
        vx, vy = np.meshgrid(LEVELS, LEVELS, indexing="ij")  # velocity index = (vx+2)*5 + (vy+2)
        self.velocities = np.stack([vx.ravel(), vy.ravel()], axis=1)  # (25, 2)
        self.coordinates = np.concatenate(
            [np.repeat(cells, N_VELOCITIES, axis=0), np.tile(self.velocities, (self.n_cells, 1))], axis=1
        ).astype(float)
        self.is_finish_cell = np.array([bool(track.is_finish(int(x), int(y))) for x, y in cells])

    def cell_index(self, cell: tuple[int, int]) -> int:
        try:
            return self._lookup[(int(cell[0]), int(cell[1]))]
        except KeyError:
            raise ValueError(f"cell {tuple(cell)} is not a road cell of the track") from None

    def index(self, cell: tuple[int, int], velocity: tuple[int, int]) -> int:
        """State index of road cell ``(x, y)`` at velocity levels ``(vx, vy)``."""
        vx, vy = int(velocity[0]), int(velocity[1])
        if not (-2 <= vx <= 2 and -2 <= vy <= 2):
            raise ValueError(f"velocity {tuple(velocity)} outside [-2, 2]^2")
        return self.cell_index(cell) * N_VELOCITIES + int(velocity_index(vx, vy))

    def _check(self, s: int) -> int:
        s = int(s)
        if not 0 <= s < self.n_states:
            raise ValueError(f"state {s} out of range [0, {self.n_states})")
        return s

    def cell_of(self, s: int) -> tuple[int, int]:
        x, y = self.cells[self._check(s) // N_VELOCITIES]
        return int(x), int(y)

    def velocity_of(self, s: int) -> tuple[int, int]:
        vx, vy = self.velocities[self._check(s) % N_VELOCITIES]
        return int(vx), int(vy)

    def finish_states(self) -> np.ndarray:
        """Indices of the states on a finish cell."""
        cells = np.flatnonzero(self.is_finish_cell)
        return (cells[:, None] * N_VELOCITIES + np.arange(N_VELOCITIES)).ravel()

    def __repr__(self) -> str:
        return f"RacetrackStates(n_cells={self.n_cells}, n_states={self.n_states})"


# ---- geometry: the cells a move passes through ------------------------------------------------

def move_path(vx: int, vy: int) -> list[tuple[int, int, float]]:
    """Cells ``(dx, dy, t)`` touched by the segment from the centre of cell (0, 0) to the
    centre of ``(vx, vy)``, excluding the origin, with ``t`` in (0, 1] the first time the
    segment touches the cell (closed unit squares, so corner touches count), sorted by t."""
    out = []
    for dx in range(min(0, vx), max(0, vx) + 1):
        for dy in range(min(0, vy), max(0, vy) + 1):
            if dx == 0 and dy == 0:
                continue
            lo, hi = 0.0, 1.0  # Liang-Barsky clip of p(t) = t (vx, vy) to [d - 1/2, d + 1/2]^2
            for v, d in ((vx, dx), (vy, dy)):
                if v == 0:
                    if abs(d) > 0.5:
                        lo, hi = 1.0, 0.0
                    continue
                t0, t1 = sorted(((d - 0.5) / v, (d + 0.5) / v))
                lo, hi = max(lo, t0), min(hi, t1)
            if lo <= hi + 1e-12:
                out.append((dx, dy, round(lo, 12)))
    return sorted(out, key=lambda c: (c[2], c[0], c[1]))


class MoveTable(NamedTuple):
    """For every road cell and velocity: the outcome of moving by that velocity.

    ``event`` (n_cells, 25) in {ON_ROAD, OFF_ROAD, FINISH}; ``dest`` (n_cells, 25) the
    destination cell index of an on-road move (the own cell otherwise)."""

    event: np.ndarray
    dest: np.ndarray


def move_table(states: RacetrackStates) -> MoveTable:
    """Vectorised over cells: one pass per velocity over the (at most 8) cells of its path."""
    track = states.track
    xs, ys = states.cells[:, 0], states.cells[:, 1]
    n = states.n_cells
    # Padded lookup grids so that cells outside the map read as off-road.
    pad = 3
    x0, y0 = int(xs.min()) - pad, int(ys.min()) - pad
    w, h = int(xs.max()) - x0 + pad + 1, int(ys.max()) - y0 + pad + 1
    road = np.zeros((h, w), dtype=bool)
    finish = np.zeros((h, w), dtype=bool)
    road[ys - y0, xs - x0] = True
    finish[ys - y0, xs - x0] = states.is_finish_cell
    index = np.full((h, w), -1, dtype=np.int64)
    index[ys - y0, xs - x0] = np.arange(n)
    event = np.empty((n, N_VELOCITIES), dtype=np.int8)
    dest = np.empty((n, N_VELOCITIES), dtype=np.int64)
    for v, (vx, vy) in enumerate(states.velocities):
        path = move_path(int(vx), int(vy))
        ev = np.full(n, ON_ROAD, dtype=np.int8)
        decided = np.zeros(n, dtype=bool)
        # Walk the path in order of arrival; cells reached at the same t form one group.
        times = sorted({t for _, _, t in path})
        for t in times:
            group = [(dx, dy) for dx, dy, tt in path if tt == t]
            off = np.zeros(n, dtype=bool)
            fin = np.zeros(n, dtype=bool)
            for dx, dy in group:
                cx, cy = xs + dx - x0, ys + dy - y0
                off |= ~road[cy, cx]
                fin |= finish[cy, cx]
            ev = np.where(~decided & off, OFF_ROAD, np.where(~decided & fin, FINISH, ev)).astype(np.int8)
            decided |= off | fin
        d = index[ys + vy - y0, xs + vx - x0]
        dest[:, v] = np.where(ev == ON_ROAD, d, np.arange(n))
        event[:, v] = ev
    # A car standing on a finish cell has finished, whatever it does.
    event[states.is_finish_cell] = FINISH
    dest[states.is_finish_cell] = np.flatnonzero(states.is_finish_cell)[:, None]
    return MoveTable(event, dest)


# ---- outcomes of every (state, action) ----------------------------------------------------------

class Outcomes(NamedTuple):
    """The (at most two) outcomes of each pair ``row = s * 5 + a``: success and failure.

    ``prob`` (S*A, 2); ``event`` (S*A, 2) in {ON_ROAD, OFF_ROAD, FINISH}; ``next_state``
    (S*A, 2) the next state of an on-road or off-road outcome (-1 for a finish, whose next
    state is drawn from the start distribution). Outcome 1 has probability 0 when the action
    cannot fail (nothing, or a change the clip voids)."""

    prob: np.ndarray
    event: np.ndarray
    next_state: np.ndarray


def racetrack_outcomes(
    states: RacetrackStates, *, success_low: float = SUCCESS_LOW, success_high: float = SUCCESS_HIGH,
    moves: MoveTable | None = None,
) -> Outcomes:
    """Section 7.4's dynamics as outcome tables (vectorised over states and actions)."""
    if moves is None:
        moves = move_table(states)
    S, A = states.n_states, N_ACTIONS
    cell = np.repeat(np.arange(states.n_cells), N_VELOCITIES)  # (S,)
    vel = np.tile(states.velocities, (states.n_cells, 1))  # (S, 2)
    cell_sa = np.repeat(cell, A)
    vel_sa = np.repeat(vel, A, axis=0)  # (S*A, 2)
    a = np.tile(np.arange(A), S)
    axis, delta = ACTION_AXIS[a], ACTION_DELTA[a]
    new_vel = vel_sa.copy()
    changes = axis >= 0
    ax = np.where(changes, axis, 0)
    rows = np.arange(S * A)
    new_vel[rows[changes], ax[changes]] = np.clip(vel_sa[rows[changes], ax[changes]] + delta[changes], -2, 2)
    effective = np.any(new_vel != vel_sa, axis=1)
    current = np.abs(vel_sa[rows, ax])
    p = np.where(current <= 1, success_low, success_high)
    p = np.where(effective, p, 1.0)

    def outcome(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        vi = velocity_index(v[:, 0], v[:, 1])
        ev = moves.event[cell_sa, vi]
        nxt = np.where(
            ev == ON_ROAD, moves.dest[cell_sa, vi] * N_VELOCITIES + vi,
            np.where(ev == OFF_ROAD, cell_sa * N_VELOCITIES + int(velocity_index(0, 0)), -1),
        )
        return ev, nxt

    ev1, nx1 = outcome(new_vel)
    ev0, nx0 = outcome(vel_sa)
    prob = np.stack([p, 1.0 - p], axis=1)
    return Outcomes(prob, np.stack([ev1, ev0], axis=1).astype(np.int8), np.stack([nx1, nx0], axis=1))


class RacetrackDynamics(NamedTuple):
    """The transition model split by event: ``on_road`` and ``off_road`` (S*A, S) sparse
    sub-stochastic next-state matrices and ``finish`` (S*A,) the probability of finishing;
    ``on_road + off_road`` rows sum to ``1 - finish``."""

    on_road: sp.csr_matrix
    off_road: sp.csr_matrix
    finish: np.ndarray


def dynamics_from_outcomes(outcomes: Outcomes, n_states: int) -> RacetrackDynamics:
    SA = outcomes.prob.shape[0]
    rows = np.repeat(np.arange(SA), 2)
    prob, event, nxt = outcomes.prob.ravel(), outcomes.event.ravel(), outcomes.next_state.ravel()

    def matrix(kind: int) -> sp.csr_matrix:
        keep = (event == kind) & (prob > 0)
        m = sp.csr_matrix((prob[keep], (rows[keep], nxt[keep])), shape=(SA, n_states))
        m.sum_duplicates()
        return m

    finish = np.zeros(SA)
    np.add.at(finish, rows, np.where(event == FINISH, prob, 0.0))
    return RacetrackDynamics(matrix(ON_ROAD), matrix(OFF_ROAD), finish)


def racetrack_features(dynamics: RacetrackDynamics) -> sp.csr_matrix:
    """(S*A, 3) expected features ``[P(on-road), P(off-road), P(finish)]`` of each pair."""
    on = np.asarray(dynamics.on_road.sum(axis=1)).ravel()
    off = np.asarray(dynamics.off_road.sum(axis=1)).ravel()
    return sp.csr_matrix(np.stack([on, off, np.asarray(dynamics.finish, dtype=float)], axis=1))


def build_racetrack_mdp(
    dynamics: RacetrackDynamics, initial: np.ndarray, gamma: float = 0.99, *, restart: np.ndarray | None = None
) -> MDP:
    """The MDP ``T = on_road + off_road + finish rho^T`` (finishing restarts the race from
    ``restart`` = rho, by default the start distribution ``initial``) with the racetrack
    features; for the analytic model and for models estimated from the physics alike."""
    initial = np.asarray(initial, dtype=float)
    rho = initial if restart is None else np.asarray(restart, dtype=float)
    if rho.shape != initial.shape or np.any(rho < 0) or abs(rho.sum() - 1.0) > 1e-9:
        raise ValueError(f"restart must be a distribution over the {initial.size} states")
    finish = np.asarray(dynamics.finish, dtype=float)
    restart_rows = sp.csr_matrix(finish[:, None]) @ sp.csr_matrix(rho[None, :])
    T = (dynamics.on_road + dynamics.off_road + restart_rows).tocsr()
    return MDP(T, racetrack_features(dynamics), initial, gamma, n_actions=N_ACTIONS)


def start_distribution(states: RacetrackStates, start: str = "fixed") -> np.ndarray:
    """``"fixed"``: uniform over the map's start cells (one on racetrack-1); ``"random"``:
    uniform over the road cells that are not finish cells; always at zero velocity."""
    if start == "fixed":
        cells = [states.cell_index(c) for c in states.track.start_cells]
    elif start == "random":
        cells = np.flatnonzero(~states.is_finish_cell).tolist()
    else:
        raise ValueError(f"start must be 'fixed' or 'random', got {start!r}")
    if not cells:
        raise ValueError("no start cell to start from")
    alpha = np.zeros(states.n_states)
    alpha[np.asarray(cells) * N_VELOCITIES + int(velocity_index(0, 0))] = 1.0 / len(cells)
    return alpha


class RacetrackDomain(NamedTuple):
    """The ``Domain`` fields (mdp, weights, coordinates) plus the state space, the map and
    the dynamics split by event (for the metrics and the Monte Carlo trials)."""

    mdp: MDP
    weights: np.ndarray
    coordinates: np.ndarray
    states: RacetrackStates
    track: TrackLike
    dynamics: RacetrackDynamics
    restart: np.ndarray | None = None  # where a finish restarts the race (None: mdp.initial)


def racetrack(
    track: TrackLike, *, gamma: float = 0.99, start: str = "fixed", restart: str | None = None
) -> RacetrackDomain:
    """The racetrack MDP of section 7.4 on ``track`` (e.g. ``models.load_track("racetrack-1")``).

    Racetrack-1 starts from its fixed start cell (``start="fixed"``), racetrack-2 from a
    random road cell (``start="random"``), as in section 7.5. ``restart`` ("fixed" or
    "random", default: as ``start``) is where the race restarts after a finish: with
    ``start="random", restart="fixed"`` the first lap starts anywhere and later laps at the
    start line, which keeps each finishing row of T to the start cells instead of spreading
    it over every road cell (what the local MDPs of soft local homomorphism need, section 6).
    """
    states = RacetrackStates(track)
    dynamics = dynamics_from_outcomes(racetrack_outcomes(states), states.n_states)
    alpha = start_distribution(states, start)
    rho = None if restart is None or restart == start else start_distribution(states, restart)
    mdp = build_racetrack_mdp(dynamics, alpha, gamma, restart=rho)
    return RacetrackDomain(mdp, TRUE_WEIGHTS.copy(), states.coordinates, states, track, dynamics, rho)
