"""The gridworld of section 7.1 (after Abbeel and Ng): regions of reward on an open grid."""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from ..mdp import MDP
from ..validate import integer, real

# Compass actions: (dx, dy)
MOVES = np.array([(0, 1), (1, 0), (0, -1), (-1, 0)])  # north, east, south, west
ACTION_NAMES = ("north", "east", "south", "west")


def gridworld_transitions(size: int, failure: float = 0.3) -> sp.csr_matrix:
    """T (S*A, S) for a ``size`` x ``size`` grid: with probability ``failure`` the move is
    replaced by a uniformly random one (possibly the same); moves into the border wall leave
    the robot in place. State index ``s = y * size + x``."""
    S, A = size * size, len(MOVES)
    xs, ys = np.meshgrid(np.arange(size), np.arange(size))
    xs, ys = xs.reshape(-1), ys.reshape(-1)  # state s = y*size + x
    dest = np.empty((S, A), dtype=np.int64)
    for a, (dx, dy) in enumerate(MOVES):
        nx = np.clip(xs + dx, 0, size - 1)
        ny = np.clip(ys + dy, 0, size - 1)
        dest[:, a] = ny * size + nx
    rows, cols, vals = [], [], []
    for a in range(A):
        for b in range(A):
            p = failure / A + (1.0 - failure if a == b else 0.0)
            rows.append(np.arange(S) * A + a)
            cols.append(dest[:, b])
            vals.append(np.full(S, p))
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(S * A, S))
    T.sum_duplicates()
    return T


def region_features(size: int, regions: int) -> sp.csr_matrix:
    """(S, regions) indicator of the square region each state lies in."""
    side = math.isqrt(regions)
    if side * side != regions:
        raise ValueError(f"regions must be a square number, got {regions}")
    if size % side:
        raise ValueError(f"the region grid side {side} must divide the grid size {size}")
    cell = size // side
    xs, ys = np.meshgrid(np.arange(size), np.arange(size))
    region = (ys.reshape(-1) // cell) * side + xs.reshape(-1) // cell
    S = size * size
    return sp.csr_matrix((np.ones(S), (np.arange(S), region)), shape=(S, regions))


def draw_weights(regions: int, rng: np.random.Generator) -> np.ndarray:
    """Weights 0 with probability 0.9, U(0, 1) otherwise; redrawn if all are 0 (section 7.1)."""
    while True:
        w = np.where(rng.random(regions) < 0.1, rng.random(regions), 0.0)
        if np.any(w > 0):
            return w


def gridworld(size: int, regions: int, *, failure: float = 0.3, gamma: float = 0.99, seed: int = 0):
    """The section 7.1 gridworld: ``size`` x ``size`` states, 4 compass actions, start (0, 0),
    one indicator feature per square region, random weights drawn from ``seed``."""
    from . import Domain

    size = integer("size", size, minimum=1)
    if not 0.0 <= real("failure", failure) <= 1.0:
        raise ValueError(f"failure must be a probability, got {failure}")
    integer("regions", regions, minimum=1)
    S = size * size
    initial = np.zeros(S)
    initial[0] = 1.0
    mdp = MDP(gridworld_transitions(size, failure), region_features(size, regions), initial, gamma)
    weights = draw_weights(regions, np.random.default_rng(seed))
    xs, ys = np.meshgrid(np.arange(size), np.arange(size))
    coords = np.stack([xs.reshape(-1), ys.reshape(-1)], axis=1).astype(float)
    return Domain(mdp, weights, coords)
