"""Exact certificates that settle Eq. 24's feasibility (error <= epsilon?) without an LP.

Both certificates are proofs, so they never change a decision of the LP; pairs they do not
settle go to ``transfer_lp.transfer_within``.

Infeasibility, from invariants of each local MDP alone (computed once per class). A
feasible f is a row-stochastic matrix with f(s, s') = 1 and, per action,
T_a F = F T'_a within epsilon. Let p_w = e_0^T T_w be the root's distribution after the
action word w (lengths 1 and 2 here) and q_w = e_0^T T'_w. Then p_w F = q_w up to an L1
error of at most 2 m delta (m states in M^{s',d}, delta = epsilon plus the LP's
tolerance), and since a stochastic F can only merge outcomes:

- total variation contracts: TV(q_w, q_v) <= TV(p_w, p_v) + 2 m delta for every pair of
  words (two actions cannot lead further apart in s' than they do in s);
- the root keeps its mass: q_w(s') >= p_w(s) - 2 m delta (f(s, s') = 1).

A violated inequality proves the LP infeasible.

Feasibility, by a witness: a local MDP whose transitions are preserved by collapsing every
non-root state of M^{s,d} onto one state of M^{s',d} (the usual case of a demonstrated
state whose local MDP is "root, then one absorbing outcome") is checked directly: its
residual within epsilon proves the LP feasible.
"""

from __future__ import annotations

import numpy as np

# Slack for the LP's own tolerances (HiGHS: 1e-7 on rows and bounds) in the invariants.
TOLERANCE = 1e-6
# A witness's rounding error allowed above epsilon: far below HiGHS's 1e-7, so the LP
# would accept the witness too.
WITNESS_ROUNDING = 1e-9


def root_words(model: np.ndarray) -> np.ndarray:
    """(A + A^2, n): the root's distribution after each action word of length 1 and 2."""
    one = model[:, 0, :]
    two = np.einsum("ak,bkl->abl", one, model).reshape(-1, model.shape[1])
    return np.vstack([one, two])


def screen_invariants(models: list[np.ndarray]) -> "ScreenInvariants":
    """``ScreenInvariants`` of each local MDP in ``models`` (each (A, n, n), one A)."""
    tv, mass, sizes = [], [], []
    for model in models:
        words = root_words(np.asarray(model, dtype=float))
        upper = np.triu_indices(words.shape[0], 1)
        pairwise = 0.5 * np.abs(words[:, None, :] - words[None, :, :]).sum(axis=2)
        tv.append(pairwise[upper])
        mass.append(words[:, 0])
        sizes.append(words.shape[1])
    return ScreenInvariants(np.array(tv), np.array(mass), np.array(sizes))


class ScreenInvariants:
    """Per local MDP (rows): the pairwise TV of its root word distributions (``tv``), their
    mass on the root (``root_mass``) and its state count (``n``), used by ``proves_infeasible``."""

    __slots__ = ("tv", "root_mass", "n")

    def __init__(self, tv: np.ndarray, root_mass: np.ndarray, n: np.ndarray):
        self.tv, self.root_mass, self.n = tv, root_mass, n


def proves_infeasible(local: ScreenInvariants, i: int, others: ScreenInvariants, epsilon: float) -> np.ndarray:
    """For each row of ``others`` (M^{s',d}), whether the invariants prove Eq. 24 from row ``i``
    of ``local`` (M^{s,d}) infeasible within ``epsilon`` (see the module docstring)."""
    # n + m: the LP's tolerance also lets f dip below 0 and its row sums drift
    slack = 2.0 * (others.n + local.n[i]) * (float(epsilon) + TOLERANCE)
    too_far = np.any(others.tv > local.tv[i][None, :] + slack[:, None], axis=1)
    root_lost = np.any(local.root_mass[i][None, :] > others.root_mass + slack[:, None], axis=1)
    return too_far | root_lost


def collapse_witness(local: np.ndarray, other: np.ndarray, epsilon: float) -> bool:
    """Whether some f mapping every non-root state of ``local`` onto one state k of ``other``
    (and the root onto the root) meets Eq. 24 within ``epsilon``: a proof of feasibility."""
    local = np.asarray(local, dtype=float)
    other = np.asarray(other, dtype=float)
    n, m = local.shape[1], other.shape[1]
    for k in range(m):
        f = np.zeros((n, m))
        f[0, 0] = 1.0
        f[1:, k] = 1.0
        residual = local @ f - f @ other  # (A, n, m) by broadcasting over actions
        if float(np.max(np.abs(residual))) <= epsilon + WITNESS_ROUNDING:
            return True
    return False
