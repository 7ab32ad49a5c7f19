"""Soft local homomorphisms (section 6.2, Eq. 24, Algorithm 1).

Algorithm 1 grows, for each unvisited state s, the reachable set s^t (t = 1, 2, ...) until
it holds a demonstrated state s' that is locally similar to s (the LP of Eq. 24 between
M^{s,d} and M^{s',d} has error <= epsilon); the similar states of that s^t vote with their
action distributions; s^t stopping to grow without a similar state gives uniform votes.

Exact shortcuts, none of which changes the result:
- the LP error only depends on the two local MDPs up to relabelling, so it is computed
  once per pair of canonical local-MDP classes (0 without an LP when the classes are equal);
- the first t at which s^t meets a similar demonstrated state is the shortest-path distance
  from s to the set of demonstrated states similar to s's class, and the voters are all the
  similar states at that distance: one multi-source search per distinct similar set
  (``nearest.nearest_votes``) instead of a growing search per state;
- only "error <= epsilon?" matters, so a pair is settled by the root self-loop bound, by
  per-class invariants that any feasible mapping preserves or a collapsing witness
  mapping (``transfer_screen``), by Eq. 24's linear equalities alone (a least-squares miss larger than epsilon proves the LP
  infeasible) or by its feasibility form with e fixed to epsilon
  (``transfer_lp.transfer_within``), not by minimising e.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

from ..mdp import MDP, empirical_policy
from .knn import votes_to_policy
from ..validate import integer, non_negative
from .local_mdp import canonical_form, forget_local_models, local_models, local_states, local_transitions, signature
from .nearest import nearest_votes
from .transfer_lp import transfer_error, transfer_within
from .transfer_screen import collapse_witness, proves_infeasible, screen_invariants

# HiGHS's default primal feasibility tolerance: an LP optimum below it is a zero error.
LP_TOLERANCE = 1e-7
# Eq. 24 errors by the digest of the (signature, signature) pair, shared by all calls in a
# process: experiments re-run Algorithm 1 on one MDP with different demonstrations, and
# the pair of canonical local MDPs fully determines the LP. Cleared when it grows too big.
_ERRORS: dict[bytes, float] = {}
_ERRORS_MAX = 500_000


def clear_caches(mdp: MDP | None = None) -> None:
    """Forget the cached Eq. 24 errors (and ``mdp``'s cached local MDPs): for cold timings."""
    _ERRORS.clear()
    if mdp is not None:
        forget_local_models(mdp)


def _pair_error(key_u: bytes, key_d: bytes, model_u: np.ndarray, model_d: np.ndarray, epsilon: float) -> tuple[float, bool]:
    """(what decides the pair, whether an LP was solved): 0 for equal classes; the root
    self-loop gap (a lower bound of the error) when it exceeds epsilon; otherwise the
    feasibility form of Eq. 24 with e = epsilon, which gives ``epsilon`` (the error is at
    most that) or ``inf`` (it is above). Algorithm 1 only compares the error with epsilon;
    ``local_similarity`` gives the error itself. Before the LP, ``collapse_witness`` may prove
    the pair feasible; the caller has already applied ``transfer_screen.proves_infeasible``."""
    if key_u == key_d:
        return 0.0, False
    digest = hashlib.blake2b(key_u + b"|" + key_d + repr(float(epsilon)).encode(), digest_size=20).digest()
    if digest in _ERRORS:
        return _ERRORS[digest], False
    # Root rows of Eq. 24 with f(s, s') = 1 and s_k = s': the left side is at least
    # T_s(s, a, s), the right side is T_s'(s', a, s'); a gap above epsilon settles it.
    bound = float(np.max(np.diagonal(model_u[:, :1, :1], axis1=1, axis2=2) - np.diagonal(model_d[:, :1, :1], axis1=1, axis2=2)))
    if bound > epsilon + LP_TOLERANCE:
        return bound, False
    if collapse_witness(model_u, model_d, float(epsilon)):
        return float(epsilon), False
    # HiGHS's feasibility tolerance (1e-7 = LP_TOLERANCE) plays the role of the tolerance on e
    err = float(epsilon) if transfer_within(model_u, model_d, float(epsilon)) else np.inf
    if len(_ERRORS) >= _ERRORS_MAX:
        _ERRORS.clear()
    _ERRORS[digest] = err
    return err, True


def local_similarity(mdp: MDP, s: int, s_prime: int, distance: int = 1) -> float:
    """The transfer error of Eq. 24 from M^{s,d} to M^{s',d} (0 when locally homomorphic).

    The root s is constrained to map onto the root s' (f(s, s') = 1). Local MDPs that are
    identical up to relabelling return exactly 0 without solving the LP.
    """
    for name, state in (("s", s), ("s_prime", s_prime)):
        if not 0 <= integer(name, state) < mdp.n_states:
            raise ValueError(f"{name} = {state!r} is not a state of the MDP (0..{mdp.n_states - 1})")
    distance = integer("distance", distance, minimum=1)
    a = canonical_form(local_transitions(mdp, local_states(mdp.successors, int(s), int(distance))))
    b = canonical_form(local_transitions(mdp, local_states(mdp.successors, int(s_prime), int(distance))))
    if signature(a) == signature(b):
        return 0.0
    return transfer_error(a, b)


@dataclass
class HomomorphismStats:
    """Diagnostics of one Algorithm 1 run: classes of local MDPs, pairs that went to Eq. 24
    (``lps_solved``: its equality test or its LP; the others came from equal classes, the
    process-wide cache or the root self-loop bound), voters."""

    n_classes: int = 0
    lps_solved: int = 0
    pairs_checked: int = 0
    uniform_states: int = 0
    # (class of s, class of s') -> what decided the pair (see _pair_error): 0, a lower bound
    # above epsilon, epsilon (similar) or inf (not similar)
    errors: dict = field(default_factory=dict)


def soft_local_homomorphism(mdp: MDP, demos, *, distance: int = 1, epsilon: float = 0.0) -> np.ndarray:
    """Algorithm 1: generalise pi^E to S \\ S^E by votes of the nearest locally similar states.

    ``distance`` is d of M^{s,d}; ``epsilon`` the error threshold (the paper uses d = 1,
    epsilon = 0). Returns (S, A), the empirical pi^E on S^E.
    """
    return soft_local_homomorphism_with_stats(mdp, demos, distance=distance, epsilon=epsilon)[0]


def soft_local_homomorphism_with_stats(
    mdp: MDP, demos, *, distance: int = 1, epsilon: float = 0.0
) -> tuple[np.ndarray, HomomorphismStats]:
    """``soft_local_homomorphism`` plus its ``HomomorphismStats`` (for benchmarks and tests)."""
    epsilon = non_negative("epsilon", epsilon)
    distance = integer("distance", distance, minimum=1)
    policy, visited = empirical_policy(mdp, demos)
    models = local_models(mdp, int(distance))
    stats = HomomorphismStats(n_classes=len(models.models))
    unvisited = np.setdiff1d(np.arange(mdp.n_states), visited)
    demo_classes = np.unique(models.classes[visited])
    # Which demonstrated states each unvisited class may copy from (Algorithm 1 step 14).
    similar_sets: dict[tuple[int, ...], list[int]] = {}
    unvisited_classes = np.unique(models.classes[unvisited])
    demo_list = demo_classes.tolist()
    demo_models = [models.models[d] for d in demo_list]
    demo_invariants = screen_invariants(demo_models)
    unvisited_invariants = screen_invariants([models.models[u] for u in unvisited_classes.tolist()])
    demo_root = np.stack([m[:, 0, 0] for m in demo_models]) if demo_list else np.zeros((0, mdp.n_actions))
    for i, u in enumerate(unvisited_classes.tolist()):
        similar = []
        # what _pair_error would find first, for all demonstrated classes at once: the root
        # self-loop bound, then the invariants (classes with equal keys are the same class)
        bound = np.max(models.models[u][:, 0, 0][None, :] - demo_root, axis=1)
        screened_out = proves_infeasible(unvisited_invariants, i, demo_invariants, epsilon)
        for j, d in enumerate(demo_list):
            stats.pairs_checked += 1
            if d != u and bound[j] > epsilon + LP_TOLERANCE:
                stats.errors[(u, d)] = float(bound[j])
                continue
            if d != u and screened_out[j]:
                stats.errors[(u, d)] = np.inf
                continue
            err, solved = _pair_error(models.keys[u], models.keys[d], models.models[u], models.models[d], epsilon)
            stats.lps_solved += int(solved)
            stats.errors[(u, d)] = err
            if err <= epsilon + LP_TOLERANCE:
                similar.append(d)
        similar_sets.setdefault(tuple(similar), []).append(u)
    votes = np.zeros_like(policy)
    for similar, classes in similar_sets.items():
        targets = unvisited[np.isin(models.classes[unvisited], classes)]
        if not similar:
            continue  # s^t exhausts the reachable set without a similar state: uniform (step 9)
        sources = visited[np.isin(models.classes[visited], similar)]
        votes[targets] = nearest_votes(mdp.successors, sources, policy[sources])[targets]
    stats.uniform_states = int(np.count_nonzero(votes[unvisited].sum(axis=1) <= 0))
    return votes_to_policy(votes, policy, visited), stats
