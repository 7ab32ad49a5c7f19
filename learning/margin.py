"""MMP's loss (Eqs. 8 and 17) made well-posed and minimised with no step constant.

In normalised weights u_i = s_i w_i (s_i the largest per-step frequency of feature i any
policy reaches, :func:`feature_scale`) and per-step units (values divided by H = 1 / (1 - gamma), the occupancy's
mass) the learners minimise

    J(u) = rho/2 |u|^2 + [ max_{mu in G} (u F' + l) mu / H  -  V_E(u) / H ]^+        (Eqs. 8, 17)

with the margin l of Eq. 9 (1 per deviating action on a demonstrated state) and the
expert's value V_E(u):

* ``"monte-carlo"``: u . v_hat (Eq. 13). J is convex.
* ``"hard"``: max_{mu in G_piE} u F' mu, the best policy taking the demonstrated actions
  (Eqs. 17-18).

(A soft expert set, max_{mu in G} (u F' - beta l) mu, was tried and dropped: its loss is
smallest for rewards that lead both policies away from the demonstrated states, where l is
zero; with 30% of the demonstrated actions replaced at random on 16x16 gridworlds it learned
rewards worth 0.001-0.011 of the expert's, against 0.0-0.997 for the hard set.)

Without rho the loss has no finite minimiser (it keeps falling as |u| grows along a
separating direction), which is why the subgradient method of Eq. 10 needs a step scale.
Here the convex part, max_mu (u F' + l) mu, is the maximum of the linear functions given by
deterministic policies, handled by cutting planes (one exact plan adds the most violated
policy; the restricted problem is a (k+1)-variable QP solved by Clarabel). The expert side
of Eq. 17 is convex too, so J is a difference of convex functions; DCA linearises it at the
current u (its gradient is the counts of the current best expert-consistent policy),
minimises the convex majoriser and repeats, so J falls monotonically.

rho is not a scale guess left to the user: :func:`fit` follows the path rho = 1, 1e-2,
1e-4, 1e-6 (warm-started, cutting planes shared, DCA run from several starts, see
:func:`_starts`) and keeps the rho whose greedy policy agrees best with the demonstrated
actions (never one whose reward ties the demonstrated actions, such as w = 0, while
another rho gives a non-degenerate one), preferring the larger rho on ties; it stops early
once every demonstrated action is reproduced or the hinge is zero.
"""

from __future__ import annotations

import hashlib
import weakref
from collections import OrderedDict
from dataclasses import dataclass, field, replace

import clarabel
import numpy as np
import scipy.sparse as sp

from .errors import SolverError
from .mdp import MDP, FixedRows
from .planning import Plan, solve
from .trust import AGREEMENT_THRESHOLD, q_agreement

EXPERT_SETS = ("monte-carlo", "hard")
RHO_PATH = tuple(10.0 ** -np.arange(0, 7, 2))
MAX_DCA = 20  # DCA steps per rho
_MULTI_START_FEATURES = 8


@dataclass
class MarginProblem:
    """The data of J: the normalised model pieces and the expert side."""

    mdp: MDP
    demos: list
    l: np.ndarray  # (S*A,) margin of Eq. 9
    expert_set: str
    scale: np.ndarray  # s (k,), see feature_scale
    fixed: FixedRows | None = None  # hard set
    v_hat: np.ndarray | None = None  # Monte Carlo counts (per step, normalised features)
    tol: float = 1e-6  # per step, in units of the margin
    plans: int = 0
    # cutting planes: per-step feature counts and margins of deterministic policies
    phis: list = field(default_factory=list)
    margins: list = field(default_factory=list)
    idle: list = field(default_factory=list)
    _aug: Plan | None = None
    _exp: Plan | None = None
    _aug_at: tuple | None = None

    @property
    def horizon(self) -> float:
        return 1.0 / (1.0 - self.mdp.gamma)

    def reward(self, u: np.ndarray) -> np.ndarray:
        """u F' as a reward vector (S*A,)."""
        return np.asarray(self.mdp.F @ (u / self.scale)).ravel()

    def counts(self, plan: Plan) -> tuple[np.ndarray, np.ndarray]:
        """(per-step normalised feature counts, occupancy (S*A,)) of a plan's policy."""
        mu = plan.occupancy(self.mdp).reshape(-1)
        phi = np.asarray(self.mdp.F.T @ mu).ravel() / (self.scale * self.horizon)
        return phi, mu

    def augmented(self, u: np.ndarray) -> tuple[float, np.ndarray, float]:
        """max_mu (u F' + l) mu / H: (value, counts, margin) of the loss-augmented plan."""
        if self._aug_at is not None and np.array_equal(self._aug_at[0], u):
            return self._aug_at[1]  # the cutting-plane loop's last point is DCA's next one
        self._aug = solve(self.mdp, self.reward(u) + self.l, init=self._aug)
        self.plans += 1
        phi, mu = self.counts(self._aug)
        out = (self._aug.value / self.horizon, phi, float(self.l @ mu) / self.horizon)
        self._aug_at = (np.array(u, dtype=float), out)
        return out

    def expert(self, u: np.ndarray) -> tuple[float, np.ndarray, float]:
        """V_E(u) / H and its linearisation: (value, gradient v, offset c) with V_E >= u.v + c."""
        if self.expert_set == "monte-carlo":
            return float(u @ self.v_hat), self.v_hat, 0.0
        self._exp = solve(self.mdp, self.reward(u), fixed=self.fixed, init=self._exp)
        self.plans += 1
        phi, _ = self.counts(self._exp)
        return self._exp.value / self.horizon, phi, 0.0

    def objective(self, u: np.ndarray, rho: float) -> tuple[float, float, tuple]:
        """(J(u), hinge, expert linearisation) exactly, adding the augmented plan as a cut."""
        f, phi, m = self.augmented(u)
        self._add_cut(phi, m)
        vE, v, c = self.expert(u)
        hinge = max(f - vE, 0.0)
        return 0.5 * rho * float(u @ u) + hinge, hinge, (v, c)

    def _add_cut(self, phi: np.ndarray, margin: float) -> None:
        for p, m in zip(self.phis, self.margins):
            if abs(m - margin) <= 1e-12 and np.allclose(p, phi, rtol=0.0, atol=1e-12):
                return
        self.phis.append(phi)
        self.margins.append(margin)
        self.idle.append(0)

    def prune(self, z: np.ndarray) -> None:
        """Count the QPs each cut sat idle in and drop the long-idle ones."""
        active = z > _PRUNE_SHARE * max(float(z.sum()), 1e-300)
        self.idle = [0 if a else n + 1 for n, a in zip(self.idle, active)]
        keep = [i for i, n in enumerate(self.idle) if n < _PRUNE_AFTER]
        if len(keep) < len(self.idle):
            self.phis = [self.phis[i] for i in keep]
            self.margins = [self.margins[i] for i in keep]
            self.idle = [self.idle[i] for i in keep]


def _clarabel(P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, b: np.ndarray) -> tuple:
    """Clarabel on min 1/2 x'Px + q'x subject to A x <= b: (solution, whether it solved)."""
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    sol = clarabel.DefaultSolver(P, q, A, b, [clarabel.NonnegativeConeT(A.shape[0])], settings).solve()
    return sol, str(sol.status) in ("Solved", "AlmostSolved")


def _qp(phis: np.ndarray, margins: np.ndarray, v: np.ndarray, c: float, rho: float) -> tuple[np.ndarray, np.ndarray]:
    """argmin_u rho/2 |u|^2 + max(0, max_j u.(phi_j - v) + L_j - c), through its dual.

    With a_j = phi_j - v and b_j = L_j - c the dual is the m-variable QP
    max_z b.z - |A'z|^2 / (2 rho) over z >= 0, sum z <= 1, and u = -A'z / rho: its size is
    the number of cuts, not of features, so many features cost one Gram matrix. Solved by
    Clarabel; returns (u, the cuts' dual weights z)."""
    a = phis - v
    m = a.shape[0]
    G = (a @ a.T) / rho
    P = sp.csc_matrix(np.triu(0.5 * (G + G.T)))
    q = -(margins - c)
    # z >= 0 and sum z <= 1 as A z + s = b, s >= 0
    A = sp.csc_matrix(np.vstack([-np.eye(m), np.ones((1, m))]))
    b = np.r_[np.zeros(m), 1.0]
    sol, solved = _clarabel(P, q, A, b)
    if not solved:
        # at small rho the dual's Gram matrix / rho can be too ill-conditioned for the
        # interior point (InsufficientProgress on racetrack Monte Carlo counts); the primal
        # keeps rho on the diagonal and solves those
        return _qp_primal(phis, margins, v, c, rho, dual_status=str(sol.status))
    z = np.clip(np.asarray(sol.x), 0.0, None)
    return -(a.T @ z) / rho, z


def _qp_primal(phis: np.ndarray, margins: np.ndarray, v: np.ndarray, c: float, rho: float, *,
               dual_status: str) -> tuple[np.ndarray, np.ndarray]:
    """The QP of :func:`_qp` in its primal (u, xi) form, for the cases its dual does not solve."""
    m, k = phis.shape
    # x = (u, xi): minimise 1/2 x'Px + q'x subject to A x <= b
    P = sp.csc_matrix(sp.diags(np.r_[np.full(k, rho), 0.0]))
    q = np.r_[np.zeros(k), 1.0]
    A = sp.csc_matrix(np.vstack([np.hstack([phis - v, -np.ones((m, 1))]), np.r_[np.zeros(k), -1.0][None, :]]))
    b = np.r_[c - margins, 0.0]
    sol, solved = _clarabel(P, q, A, b)
    if not solved:
        raise SolverError(f"MMP cutting-plane QP failed: Clarabel status {dual_status} (dual), "
                          f"{sol.status} (primal)")
    return np.asarray(sol.x[:k]), np.clip(np.asarray(sol.z[:m]), 0.0, None)


# Cuts whose dual weight stays below this share for _PRUNE_AFTER QPs in a row are dropped:
# the restricted QP stays small (its cost grows with the cuts times k) and a dropped cut
# comes back from the plan if it is needed again.
_PRUNE_SHARE = 1e-6
_INNER_REL = 1e-4

_DCA_REL = 1e-3
_PRUNE_AFTER = 5


def _convex_step(prob: MarginProblem, u: np.ndarray, rho: float, lin: tuple, max_cuts: int) -> tuple[np.ndarray, bool]:
    """Minimise the convex majoriser (expert side linearised as u.v + c) by cutting planes."""
    v, c = lin
    for _ in range(max_cuts):
        phis, margins = np.array(prob.phis), np.array(prob.margins)
        u_new, z = _qp(phis, margins, v, c, rho)
        prob.prune(z)
        model = float(np.max(phis @ u_new + margins))
        f, phi, m = prob.augmented(u_new)
        u = u_new
        # the cut model's gap bounds the majoriser's error; a relative test keeps DCA's
        # descent (checked on the exact J by the caller) at a fraction of the cost
        if f <= model + max(prob.tol, _INNER_REL * abs(model)):
            return u, True
        prob._add_cut(phi, m)
    return u, False


def minimise(prob: MarginProblem, u0: np.ndarray, rho: float, *, max_dca: int = 20, max_cuts: int = 50
             ) -> tuple[np.ndarray, list[float], bool]:
    """DCA on J at one rho from u0: returns (u, objective history, converged). J never rises:
    each step minimises a majoriser that touches J at the current point."""
    u = np.asarray(u0, dtype=float)
    J, _, lin = prob.objective(u, rho)
    history = [J]
    converged = False
    for _ in range(max_dca):
        u_new, inner_ok = _convex_step(prob, u, rho, lin, max_cuts)
        J_new, _, lin_new = prob.objective(u_new, rho)
        if J_new > J - max(prob.tol, _DCA_REL * abs(J)):
            # no further descent worth a step: DCA's steps shrink geometrically near a
            # stationary point, so a step gaining under _DCA_REL of J ends the descent
            if J_new < J:
                u, J = u_new, J_new
                history.append(J)
            converged = inner_ok
            break
        u, J, lin = u_new, J_new, lin_new
        history.append(J)
        if prob.expert_set == "monte-carlo":  # convex: one exact step is the optimum
            converged = inner_ok
            break
    return u, history, converged


@dataclass
class Fit:
    """What :func:`fit` found: weights ``w`` (original units), chosen ``rho``, the objective
    history along the path, convergence at the chosen rho, the agreement of each rho tried."""

    w: np.ndarray
    u: np.ndarray
    rho: float
    history: list
    converged: bool
    path: list
    plans: int

    @property
    def chosen(self) -> dict:
        """The path's entry for the chosen rho (its objective, agreement, ties, convergence)."""
        return next(p for p in self.path if p["rho"] == self.rho)


def _start(prob: MarginProblem) -> tuple:
    """The expert side's linearisation at u = 0 with no tie-breaking bias: every policy that
    follows the demonstrations on S^E is optimal there, so the one uniform elsewhere (whose
    counts are a valid subgradient) is used rather than whichever action index wins a tie."""
    if prob.v_hat is not None:
        return prob.v_hat, 0.0
    mdp = prob.mdp
    from .mdp import expert_fixed
    from .planning import occupancy

    pi = np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)
    fx = expert_fixed(mdp, prob.demos)
    pi[fx.states] = fx.rows
    mu = occupancy(mdp, pi).reshape(-1)
    phi = np.asarray(mdp.F.T @ mu).ravel() / (prob.scale * prob.horizon)
    return phi, 0.0


def _starts(prob: MarginProblem) -> list[tuple]:
    """DCA's starting linearisations of the expert side at u = 0.

    J is not convex for the hard set, and DCA stops at the stationary point of the basin it
    starts in. At u = 0 every expert-consistent policy is optimal, so V_E's subgradients
    there are the counts of all of them; a single one (the uniform continuation) can leave
    a rarely reached feature (a finish line past the demonstrated steps) with no gradient.
    Besides it, the best expert-consistent policy for each reward +-e_i (each feature's
    extreme continuation) is a start, for up to ``_MULTI_START_FEATURES`` features; the fit
    keeps whichever agrees best with the demonstrations. The other starts are only tried when
    the first one's policy takes fewer of the demonstrated actions than the trust report's
    threshold (:data:`learning.trust.AGREEMENT_THRESHOLD`).
    """
    starts = [_start(prob)]
    k = prob.mdp.n_features
    if prob.expert_set == "monte-carlo" or k > _MULTI_START_FEATURES:
        return starts
    for i in range(k):
        for sign in (1.0, -1.0):
            e = np.zeros(k)
            e[i] = sign
            _, v, c = prob.expert(e)
            if not any(np.allclose(v, w, rtol=0.0, atol=1e-9) for w, _ in starts):
                starts.append((v, c))
    return starts


def first_point(prob: MarginProblem, lin: tuple, rho: float) -> tuple[MarginProblem, np.ndarray]:
    """A fresh run of ``prob`` (its own cutting planes and warm starts) and the first point of
    its path: the convex step at ``rho`` from u = 0 with the expert side linearised as ``lin``."""
    run = replace(prob, plans=0, phis=[], margins=[], idle=[], _aug=None, _exp=None, _aug_at=None)
    if hasattr(prob, "_max_agree"):
        run._max_agree = prob._max_agree
    k = prob.mdp.n_features
    _, phi0, m0 = run.augmented(np.zeros(k))
    run._add_cut(phi0, m0)
    u0, _ = _convex_step(run, np.zeros(k), rho, lin, 50)
    return run, u0


def fit(prob: MarginProblem, *, rhos=RHO_PATH, rho: float | None = None, max_dca: int = MAX_DCA) -> Fit:
    """Minimise J along the rho path (or at the given ``rho``) and pick rho by action agreement.

    The path is followed once from each of :func:`_starts`, each with its own cutting planes
    and warm starts (policy iteration keeps the incumbent action on ties, so shared state
    would carry one basin's tie-breaking into another), and the fit whose greedy policy
    agrees best with the demonstrated actions (then the lower J) is returned. J alone is no
    guide across basins: a reward that steers both policies off the demonstrated states,
    where the margin is zero, can reach a lower J.
    """
    path_rhos = (float(rho),) if rho is not None else tuple(float(r) for r in rhos)
    if any(r <= 0 for r in path_rhos):
        raise ValueError(f"rho must be > 0, got {path_rhos}")
    best, plans, firsts = None, 0, []
    for lin in _starts(prob):
        run, u0 = first_point(prob, lin, path_rhos[0])
        if any(np.allclose(u0, v, rtol=1e-6, atol=1e-9) for v in firsts):
            plans += run.plans  # the same first point as an earlier start: the same path
            continue
        firsts.append(u0)
        one = _fit_path(run, u0, path_rhos, max_dca)
        plans += one.plans
        chosen = one.chosen
        # agreement already shares tied actions evenly; only w = 0 is ruled out here
        key = (not np.any(one.u), -round(chosen["agreement"], 12), chosen["objective"])
        if best is None or key < best[0]:
            best = (key, one)
        # the restarts are a fallback for a fit the trust report would reject: a trusted first
        # fit is kept as it is
        if not key[0] and (chosen["agreement"] >= _max_agreement(run) - 1e-12
                           or len(firsts) == 1 and chosen["agreement"] >= AGREEMENT_THRESHOLD):
            prob._max_agree = run._max_agree
            break
        prob._max_agree = run._max_agree
    out = best[1]
    prob.plans += plans
    out.plans = prob.plans
    return out


def _fit_path(prob: MarginProblem, u: np.ndarray, path_rhos: tuple, max_dca: int) -> Fit:
    """One DCA path from the first point ``u``; stops early once the hinge is zero
    (the demonstrated actions win by their margin: a smaller rho only rescales u) or every
    demonstrated action is reproduced."""
    best = None
    path = []
    history: list[float] = []
    for r in path_rhos:
        u, hist, ok = minimise(prob, u, r, max_dca=max_dca)
        history.extend(hist)
        greedy = solve(prob.mdp, prob.reward(u))
        prob.plans += 1
        agree, ties = q_agreement(prob.mdp, prob.demos, greedy.Q)
        hinge = hist[-1] - 0.5 * r * float(u @ u)
        path.append({"rho": r, "objective": hist[-1], "agreement": agree, "ties": ties, "converged": ok})
        # a reward that ties the demonstrated states' actions (w = 0 the extreme) singles out no
        # policy: it is only kept if every rho gives one
        tied = ties > 0.5 or not np.any(u)
        if best is None or (best[4] and not tied) or (best[4] == tied and agree > best[0] + 1e-12):
            best = (agree, r, u.copy(), ok, tied)
        if agree >= _max_agreement(prob) - 1e-12 or (hinge <= prob.tol and not tied):
            break
    agree, r, u, ok, _ = best
    return Fit(w=u / prob.scale, u=u, rho=r, history=history, converged=ok, path=path, plans=prob.plans)


def _max_agreement(prob: MarginProblem) -> float:
    """The best agreement any deterministic policy can reach: the most frequent action's
    share in every demonstrated state."""
    if not hasattr(prob, "_max_agree"):
        from .mdp import empirical_policy

        pi, visited = empirical_policy(prob.mdp, prob.demos)
        trajs = prob.mdp.check_demonstrations(prob.demos)
        counts = np.zeros(prob.mdp.n_states)
        for arr in trajs:
            np.add.at(counts, arr[:, 0], 1.0)
        prob._max_agree = float((pi.max(axis=1) * counts).sum() / counts.sum())
    return prob._max_agree


# From this many states the k plans are factored one at a time: on the 128x128 gridworld
# (64 features) that took 18 s against 34 s for the block-diagonal whole, whose ordering
# fills far more; on the racetracks (5,000-6,000 states, 3 features) it made no difference.
_PER_BLOCK_STATES = 10_000

_SCALES: "weakref.WeakKeyDictionary[MDP, np.ndarray]" = weakref.WeakKeyDictionary()
# The same model is often rebuilt as a new object (a reproduction's reward draws, a model
# loaded again): scales are also kept by the model's content, for the last few models.
_SCALES_BY_CONTENT: "OrderedDict[bytes, np.ndarray]" = OrderedDict()
_CONTENT_ENTRIES = 16


def _content_key(mdp: MDP) -> bytes:
    """A digest of everything feature_scale reads: T, F, alpha, gamma."""
    h = hashlib.blake2b(digest_size=20)
    for m in (mdp.T, mdp.F):
        for part in (m.indptr, m.indices, m.data):
            h.update(np.ascontiguousarray(part).tobytes())
        h.update(np.asarray(m.shape, dtype=np.int64).tobytes())
    h.update(np.ascontiguousarray(mdp.initial, dtype=float).tobytes())
    h.update(np.float64(mdp.gamma).tobytes())
    return h.digest()


def feature_scale(mdp: MDP) -> np.ndarray:
    """s (k,): the largest per-step frequency |F_i mu| / H any policy reaches, per feature.

    Dividing feature i by s_i puts every feature on the scale of what a policy can do with
    it: a rare event (a finish line reached once per lap) then weighs like a frequent one, so
    one regulariser rho suits them all. Found by k (or 2k, for features of both signs) exact
    plans. A feature no policy can reach falls back to max |f_i|; ValueError if every
    feature is zero (no reward to learn).
    """
    # an MDP is immutable, so its scale is kept for the runs that share it (the seeds and
    # demonstration counts of a reproduction)
    cached = _SCALES.get(mdp)
    if cached is not None:
        return cached.copy()
    key = _content_key(mdp)
    if key in _SCALES_BY_CONTENT:
        _SCALES_BY_CONTENT.move_to_end(key)
        _SCALES[mdp] = _SCALES_BY_CONTENT[key]
        return _SCALES[mdp].copy()
    from .planning import solve_many

    F = mdp.F.toarray() if mdp.n_states * mdp.n_actions * mdp.n_features <= 5e7 else None
    if F is None:
        raise ValueError("too many features for feature_scale")
    peak = np.abs(F).max(axis=0)
    if not np.any(peak > 0):
        raise ValueError("every feature is zero: no reward direction can be learned")
    signs = [F] + ([-F] if np.any(F < 0) else [])
    best = np.zeros(mdp.n_features)
    for G in signs:
        _, V = solve_many(mdp, G, per_block=mdp.n_states >= _PER_BLOCK_STATES)
        best = np.maximum(best, np.abs(V @ mdp.initial) * (1.0 - mdp.gamma))
    out = np.where(best > 1e-12 * np.maximum(peak, 1e-300), best, np.where(peak > 0, peak, 1.0))
    _SCALES[mdp] = out
    _SCALES_BY_CONTENT[key] = out
    while len(_SCALES_BY_CONTENT) > _CONTENT_ENTRIES:
        _SCALES_BY_CONTENT.popitem(last=False)
    return out.copy()
