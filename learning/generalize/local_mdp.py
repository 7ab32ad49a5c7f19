"""Restrained local MDPs M^{s,d} (section 6.2) and their canonical signatures.

M^{s,d} lives on s^d, the states reachable from s within d steps; a transition that would
leave s^d is redirected to a self-loop of its source state (the paper's T_s^d: "any action
that leads to a state outside ... has no effect"). Local states are ordered root first, so
index 0 is always s.

Many local MDPs are identical up to a relabelling of their non-root states (every interior
cell of an open grid). ``canonical_form`` orders the states by a colour refinement that
only looks at relabelling-invariant data, so isomorphic local MDPs usually get the same
canonical matrix, and two equal canonical matrices are always isomorphic (the matrix *is*
the MDP under that labelling): equal signatures therefore imply a transfer error of 0.
"""

from __future__ import annotations

import weakref

import numpy as np
import scipy.sparse as sp

from ..mdp import MDP
from ..validate import integer

# Probabilities are compared after rounding to this many decimals, so that the same
# probability reached by different float sums (e.g. redirected mass) compares equal.
DECIMALS = 12


def _gather(indptr: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions in a CSR matrix's ``indices``/``data`` of the entries of ``rows``, and the
    row each belongs to (0..len(rows)-1): scipy's fancy row indexing without its overhead,
    which dominated the per-state work."""
    starts = indptr[rows]
    lens = indptr[rows + 1] - starts
    owner = np.repeat(np.arange(rows.size), lens)
    offsets = np.cumsum(lens) - lens
    return starts[owner] + np.arange(owner.size) - offsets[owner], owner


def local_states(successors: sp.csr_matrix, s: int, distance: int) -> np.ndarray:
    """s^d: the states reachable from ``s`` within ``distance`` steps, root first, then BFS order."""
    order = [int(s)]
    seen = {int(s)}
    frontier = np.array([s], dtype=np.int64)
    for _ in range(distance):
        pos, _ = _gather(successors.indptr, frontier)
        # Python sets beat numpy set routines on these few-element arrays.
        new = sorted(set(successors.indices[pos].tolist()) - seen)
        if not new:
            break
        seen.update(new)
        order += new
        frontier = np.array(new, dtype=np.int64)
    return np.array(order, dtype=np.int64)


def local_transitions(mdp: MDP, states: np.ndarray) -> np.ndarray:
    """T_s^d as a dense (A, n, n) array on ``states`` (root first): T restricted to the local
    set, with the mass that leaves it added to the source state's self-loop."""
    A, n = mdp.n_actions, states.size
    rows = (states[:, None] * A + np.arange(A)[None, :]).reshape(-1)  # (j, a) -> j*A + a
    T = mdp.T
    entries, entry_row = _gather(T.indptr, rows)
    # Position of each entry's column in ``states`` (-1 outside), without an (S,) lookup table.
    order = np.argsort(states)
    targets = T.indices[entries]
    at = np.minimum(np.searchsorted(states[order], targets), n - 1)
    inside = states[order][at] == targets
    cols = np.where(inside, order[at], -1)
    local = np.zeros((n * A, n))
    np.add.at(local, (entry_row[inside], cols[inside]), T.data[entries[inside]])
    leaving = np.maximum(1.0 - local.sum(axis=1), 0.0)
    local[np.arange(n * A), np.repeat(np.arange(n), A)] += leaving
    return local.reshape(n, A, n).transpose(1, 0, 2).copy()


def canonical_form(local: np.ndarray) -> np.ndarray:
    """The local transition array (A, n, n) relabelled into a canonical order (root kept first).

    Colour refinement: a state's colour is refined by the multisets of (colour, transition
    probabilities per action) of its out- and in-edges until the partition is stable; the
    non-root states are then sorted by colour (ties keep their BFS order, which can only
    cost a cache miss, never a wrong equality).

    A state's key is (colour, self-loop probabilities, sorted out-edges, sorted in-edges) and
    the new colours are the keys' ranks in lexicographic order. The edges' probability tuples
    are ranked once, so an edge (colour, probabilities) is one integer, colour * |tuples| +
    the tuple's rank, whose order is the pair's: the colours, and so the canonical matrices,
    of comparing the tuples themselves in every round, at a third of the cost on the
    estimated racetrack's local MDPs (about ten states each).
    """
    q = np.round(local, DECIMALS)
    A, n, _ = q.shape
    tuples = list(map(tuple, q.transpose(1, 2, 0).reshape(n * n, A).tolist()))  # q[:, j, k] at j*n + k
    rank = {t: r for r, t in enumerate(sorted(set(tuples)))}
    edge = [rank[t] for t in tuples]
    n_edges = len(rank)
    out_edges = [[(k, edge[j * n + k]) for k in range(n) if k != j] for j in range(n)]
    in_edges = [[(k, edge[k * n + j]) for k in range(n) if k != j] for j in range(n)]
    self_edge = [edge[j * n + j] for j in range(n)]

    def keys(colour: list) -> list:
        scaled = [c * n_edges for c in colour]
        return [(colour[j], self_edge[j], tuple(sorted([scaled[k] + e for k, e in out_edges[j]])),
                 tuple(sorted([scaled[k] + e for k, e in in_edges[j]]))) for j in range(n)]

    colour = refine_colours(n, keys)
    # The root's key is the only one with colour 0 in the first round, so it stays unique;
    # keep it first explicitly anyway.
    order = [0] + sorted(range(1, n), key=lambda j: (colour[j], j))
    return q[:, order][:, :, order]


def refine_colours(n: int, keys) -> list:
    """Colour refinement of n states from the root's colour 0 and 1 for the rest: ``keys(colour)``
    gives each state's key, and the new colours are the keys' ranks in sorted order, until a
    round splits no colour."""
    colour = [0] + [1] * (n - 1)
    n_colours = len(set(colour))
    for _ in range(n):
        found = keys(colour)
        ranks = {key: r for r, key in enumerate(sorted(set(found)))}
        colour = [ranks[key] for key in found]
        if len(ranks) == n_colours:
            break
        n_colours = len(ranks)
    return colour


def signature(canonical: np.ndarray) -> bytes:
    """A hashable exact key of a canonical local MDP (its shape and rounded probabilities)."""
    A, n, _ = canonical.shape
    return np.array([A, n], dtype=np.int64).tobytes() + np.ascontiguousarray(canonical).tobytes()


def local_models(mdp: MDP, distance: int) -> "LocalModels":
    """``LocalModels(mdp, distance)``, kept while ``mdp`` lives (an MDP never changes)."""
    per_distance = _LOCAL_MODELS.setdefault(mdp, {})
    if int(distance) not in per_distance:
        per_distance[int(distance)] = LocalModels(mdp, distance)
    return per_distance[int(distance)]


def forget_local_models(mdp: MDP) -> None:
    """Drop the local models kept for ``mdp`` (for cold timings)."""
    _LOCAL_MODELS.pop(mdp, None)


# MDP -> {distance: LocalModels}; weak keys, so a model is freed with its MDP.
_LOCAL_MODELS: "weakref.WeakKeyDictionary[MDP, dict[int, LocalModels]]" = weakref.WeakKeyDictionary()


class LocalModels:
    """The canonical local MDP of every state of ``mdp`` at ``distance``, grouped into classes.

    ``classes[s]`` is the class index of state s; ``models[c]`` the canonical (A, n, n)
    transition array of class c. Raw local arrays that coincide byte for byte (the usual
    case, since BFS orders neighbours by index) are canonicalised once.
    """

    def __init__(self, mdp: MDP, distance: int, states: np.ndarray | None = None):
        self.distance = integer("distance", distance, minimum=1)
        states = np.arange(mdp.n_states) if states is None else np.asarray(states, dtype=np.int64)
        succ = mdp.successors
        raw_cache: dict[bytes, int] = {}
        sig_index: dict[bytes, int] = {}
        self.models: list[np.ndarray] = []
        self.keys: list[bytes] = []  # signature of each class
        self.classes = np.full(mdp.n_states, -1, dtype=np.int64)
        for s in states.tolist():
            local = local_transitions(mdp, local_states(succ, s, self.distance))
            raw = signature(local)
            c = raw_cache.get(raw)
            if c is None:
                canon = canonical_form(local)
                key = signature(canon)
                c = sig_index.get(key)
                if c is None:
                    c = len(self.models)
                    sig_index[key] = c
                    self.models.append(canon)
                    self.keys.append(key)
                raw_cache[raw] = c
            self.classes[s] = c
