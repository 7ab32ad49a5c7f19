"""Maximum margin planning (MMP, section 3.2) and its analytical bootstrapping (section 5.2).

Both minimise a loss of the form (Eqs. 8 and 17)

    c_q(w) = (max_{mu in G} (w^T F + l) mu - V_E(w))^q + lambda/2 ||w||^2

by default as a regularised, scale-free problem solved by cutting planes and DCA
(:mod:`learning.margin`), or by the paper's subgradient method (Eq. 10,
``optimizer="subgradient"``). Monte Carlo MMP uses V_E(w) = w^T v_hat (Eq. 13);
bootstrapped MMP uses V_E(w) = max_{mu' in G_piE} w^T F mu' (Eqs. 17-18), the value of
the best policy that agrees with the expert on the demonstrated states.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from . import margin
from .flow import feature_counts, state_action_occupancy
from .mdp import MDP, empirical_policy, expert_fixed, with_initial
from .planning import solve
from .result import LearnerResult
from .sampling import monte_carlo_feature_expectations
from .trust import assess, expert_set_regret, q_agreement, warn_if_untrusted
from .validate import integer, non_negative, one_of, positive, real, vector

OPTIMIZERS = ("dca", "subgradient")
# unvisited_cost="auto": the two readings of Eq. 9 off the demonstrated states, where pi_E is not
# observed: no action earns a margin there (0), or every action counts as a deviation (1, as if
# the empirical policy were 0 there: Ratliff et al.'s loss of a path, which charges every step
# the example path does not take); the fit keeps the one whose policy agrees best with the
# demonstrations
AUTO_UNVISITED_COSTS = (0.0, 1.0)
# unvisited_cost=None (the default): Eq. 9 as written, l = 1 off the demonstrated states, unless
# that fit is the zero reward, which it is when the expert's counts cannot pay a margin on every
# step the demonstrations never took (Monte Carlo MMP's Eq. 13 counts from short demonstrations,
# whose policies leave the demonstrated states after the horizon); l = 0 there is then fitted
# instead. A property of the fit alone, so the rule needs no true reward.
DEFAULT_UNVISITED_COST, FALLBACK_UNVISITED_COST = 1.0, 0.0
ZERO_REWARD = 1e-6  # largest |u| (per-step normalised units, margin 1) of a reward taken as zero
SCHEDULES = ("polyak", "sqrt", "harmonic", "constant")


def deviation_cost(mdp: MDP, demos, *, unvisited: float = 1.0, aliases: bool = False) -> np.ndarray:
    """l(s, a) = 1 - pi_E(s, a) on the demonstrated states (Eq. 9), ``unvisited`` elsewhere.

    Outside S^E the empirical policy is 0 for every action, so by default every action there
    counts as a deviation (l = 1, Eq. 9 read literally; Ratliff et al.'s loss of a path, which
    charges every step the example path does not take). ``unvisited=0`` charges nothing there, so
    the loss only asks the *demonstrated* choices to win; Eq. 17 is then smallest for rewards
    whose policies leave the demonstrated states (results/styles-discussion.md, session 16).
    ``aliases=True``: l(s, a) = 1 - pi_E(s, alias class of a) (:attr:`MDP.action_aliases`), so an
    action with exactly a demonstrated action's transitions and features, which no reward of the
    basis can tell from it, is not charged as a deviation (Eq. 9 as written charges it).
    """
    expert, visited = empirical_policy(mdp, demos)
    l = np.full((mdp.n_states, mdp.n_actions), float(unvisited))
    if aliases:
        rep = mdp.action_aliases[visited]
        mass = np.zeros((visited.size, mdp.n_actions))  # the expert's probability of each alias class
        np.add.at(mass, (np.arange(visited.size)[:, None], rep), expert[visited])
        l[visited] = 1.0 - np.take_along_axis(mass, rep, axis=1)
    else:
        l[visited] = 1.0 - expert[visited]
    return l


def _step_size(schedule: str, step: float, t: int) -> float:
    """The step length of iteration t (1-based) for the schedules that do not look at the loss."""
    if schedule == "sqrt":
        return step / np.sqrt(t)
    if schedule == "harmonic":
        return step / t
    if schedule == "constant":
        return step
    raise ValueError(f"unknown step-size schedule {schedule!r} (use 'polyak', 'sqrt', 'harmonic' or 'constant')")


def _subgradient_descent(
    mdp: MDP,
    l: np.ndarray,
    expert_term: Callable[[np.ndarray, np.ndarray | None], tuple[float, np.ndarray, np.ndarray | None]],
    *,
    q: int,
    lam: float,
    step: float,
    schedule: str,
    iterations: int,
    normalize: bool,
    tol: float,
    w0: np.ndarray | None,
) -> tuple[np.ndarray, list[float], int, dict]:
    """The subgradient loop of Eq. 10, keeping the best iterate seen (the loss is not monotone)."""
    k = mdp.n_features
    w = np.zeros(k) if w0 is None else vector("w0", w0, k)
    l_flat = l.reshape(-1)
    aug_plan, aug_mu = None, None  # warm starts: previous plan and its state occupancy
    exp_state = None
    best_w, best_loss = w.copy(), np.inf
    history: list[float] = []
    plans = 0
    for t in range(1, iterations + 1):
        aug = solve(mdp, mdp.F @ w + l_flat, init=aug_plan)
        aug_mu = aug.state_occupancy(mdp, aug_mu)
        aug_plan = aug
        v_plus = feature_counts(mdp, state_action_occupancy(aug_mu, aug.policy))
        value_E, v_E, exp_state = expert_term(w, exp_state)
        plans += 2
        gap = aug.value - value_E
        hinge = max(gap, 0.0)
        loss = hinge**q + 0.5 * lam * float(w @ w)
        history.append(loss)
        if loss < best_loss:
            best_loss, best_w = loss, w.copy()
        if hinge <= tol and lam == 0.0:
            break
        coef = 1.0 if q == 1 else 2.0 * hinge
        g = (coef * (v_plus - v_E) if gap > 0 else 0.0) + lam * w
        norm = float(np.linalg.norm(g))
        if norm == 0.0:
            break
        if schedule == "polyak":
            # Polyak's step towards the loss's lower bound 0: length loss / |g| along -g / |g|,
            # so the step follows the scale of the weights the loss needs (no step constant);
            # ``step`` scales it (1 = the full Polyak step).
            w = w - step * (loss / norm) * (g / norm)
        else:
            eta = _step_size(schedule, step, t)
            w = w - eta * (g / norm if normalize else g)
    return best_w, history, t, {"best_loss": best_loss, "plans": plans}


def _check_options(q, lam, step, schedule, iterations, tol, unvisited_cost) -> tuple[int, float, float, int, float, float]:
    """The MMP options, validated by name: (q, lam, step, iterations, tol, unvisited_cost)."""
    if isinstance(q, bool) or q not in (1, 2):
        raise ValueError(f"q must be 1 or 2, got {q!r}")
    one_of("schedule", schedule, SCHEDULES)
    return (int(q), non_negative("lam", lam), positive("step", step), integer("iterations", iterations, minimum=1),
            non_negative("tol", tol), real("unvisited_cost", unvisited_cost))


def _learn(
    mdp: MDP, demos, expert_term_factory, *, q, lam, step, schedule, iterations, normalize, tol, w0, unvisited_cost, name,
    aliases: bool = False,
) -> LearnerResult:
    t0 = time.perf_counter()
    q, lam, step, iterations, tol, unvisited_cost = _check_options(q, lam, step, schedule, iterations, tol, unvisited_cost)
    l = deviation_cost(mdp, demos, unvisited=unvisited_cost, aliases=aliases)
    expert_term = expert_term_factory()
    w, history, its, info = _subgradient_descent(
        mdp, l, expert_term, q=q, lam=lam, step=step, schedule=schedule, iterations=iterations,
        normalize=normalize, tol=tol, w0=w0,
    )
    greedy = solve(mdp, w)
    info.update(method=name, optimizer="subgradient", q=q, lam=lam, step=step, schedule=schedule, aliases=aliases)
    # the subgradient method has no convergence test beyond a vanishing hinge
    converged = bool(history) and history[-1] <= tol and lam == 0.0
    return _finish(mdp, demos, name, greedy, w, its, history, t0, info, converged, min(history))


def margin_problem(mdp: MDP, trajs, *, expert_set: str, unvisited_cost: float = 1.0, fixed=None,
                   v_hat=None, aliases: bool = False) -> margin.MarginProblem:
    """Eq. 8 / 17's data for :func:`learning.margin.fit`: the margin of Eq. 9 (``aliases``: see
    :func:`deviation_cost`), the feature scale, the expert's counts ``v_hat`` (Eq. 13,
    occupancy-scaled) in per-step normalised units."""
    scale = margin.feature_scale(mdp)
    l = deviation_cost(mdp, trajs, unvisited=unvisited_cost, aliases=aliases).reshape(-1)
    return margin.MarginProblem(mdp=mdp, demos=trajs, l=l, expert_set=expert_set, scale=scale, fixed=fixed,
                                v_hat=None if v_hat is None else v_hat * (1.0 - mdp.gamma) / scale)


def bootstrapped_inputs(mdp: MDP, trajs) -> tuple:
    """What bootstrapped MMP adds to :func:`margin_problem`: the forced rows of G_piE (Eq. 18)
    and the occupancy-scaled Monte Carlo counts its DCA starts from."""
    from .maxent import expert_counts_from_demonstrations

    v_hat, _ = expert_counts_from_demonstrations(mdp, trajs, "occupancy")
    return expert_fixed(mdp, trajs), v_hat


def _by_agreement(fits: list) -> int:
    """The index of the fit whose greedy policy takes most demonstrated actions (the rule that
    picks rho in :func:`learning.margin.fit`): never a degenerate one (w = 0, or tying over half
    the demonstrated states' actions) while another is not; the first on exact ties."""
    def key(i):
        p = fits[i].chosen
        return (not np.any(fits[i].u) or p["ties"] > 0.5, -round(p["agreement"], 12), i)
    return min(range(len(fits)), key=key)


def _literal(unvisited_cost):
    """The paper's subgradient has no fallback: the default is Eq. 9 as written."""
    return DEFAULT_UNVISITED_COST if unvisited_cost is None else unvisited_cost


def is_zero_reward(u) -> bool:
    """Whether weights ``u`` in per-step normalised units (w times
    :func:`learning.margin.feature_scale`) are the zero reward to the solvers' precision: every
    policy is optimal for them, as for w = 0."""
    return float(np.max(np.abs(np.asarray(u, float)), initial=0.0)) <= ZERO_REWARD


def _learn_dca(mdp: MDP, demos, *, expert_set: str, rho, unvisited_cost, name: str,
               fixed=None, v_hat=None, aliases: bool = False) -> LearnerResult:
    t0 = time.perf_counter()

    def fit_with(c: float) -> margin.Fit:
        return margin.fit(margin_problem(mdp, demos, expert_set=expert_set, unvisited_cost=c, fixed=fixed, v_hat=v_hat,
                                         aliases=aliases), rho=rho)

    if unvisited_cost is None:
        costs = (DEFAULT_UNVISITED_COST,)
        fits = [fit_with(costs[0])]
        if is_zero_reward(fits[0].u):
            costs, fits = (*costs, FALLBACK_UNVISITED_COST), [*fits, fit_with(FALLBACK_UNVISITED_COST)]
        i = 1 if len(fits) > 1 and not is_zero_reward(fits[1].u) else 0
    else:
        costs = AUTO_UNVISITED_COSTS if unvisited_cost == "auto" else (float(unvisited_cost),)
        fits = [fit_with(c) for c in costs]
        i = _by_agreement(fits)
    fit = fits[i]
    greedy = solve(mdp, fit.w)
    info = {"method": name, "optimizer": "dca", "expert_set": expert_set, "rho": fit.rho, "aliases": aliases,
            "unvisited_cost": costs[i], "path": fit.path, "plans": sum(f.plans for f in fits) + 1,
            "best_loss": fit.path[-1]["objective"]}
    if len(fits) > 1:
        info["unvisited_agreement"] = {c: f.chosen["agreement"] for c, f in zip(costs, fits)}
    chosen = fit.chosen
    return _finish(mdp, demos, name, greedy, fit.w, len(fit.history), fit.history, t0, info, fit.converged,
                   chosen["objective"])


def _finish(mdp: MDP, demos, name, greedy, w, its, history, t0, info, converged, objective) -> LearnerResult:
    agree, ties = q_agreement(mdp, demos, greedy.Q)
    regret = expert_set_regret(mdp, w, expert_fixed(mdp, demos), free=greedy) if name == "bootstrapped_mmp" else None
    trust = assess(objective, converged, agree, expert_set_regret=regret, ties=ties, weights=w)
    warn_if_untrusted(trust, name, stacklevel=4)
    return LearnerResult(policy=greedy.policy, weights=w, iterations=its, objective=list(history),
                         seconds=time.perf_counter() - t0, info=info, trust=trust)


def mmp(
    mdp: MDP, demos, *, optimizer: str = "dca", rho: float | None = None, q: int = 1, lam: float = 0.0,
    step: float = 10.0, schedule: str = "sqrt", iterations: int = 50, normalize: bool = True, tol: float = 1e-9,
    w0=None, unvisited_cost: float | str | None = None, expert_scale="occupancy", aliases: bool = False,
) -> LearnerResult:
    """Monte Carlo MMP (Eqs. 8-10): the expert's counts are the Eq. 13 estimate v_hat.

    ``optimizer="dca"`` (default) minimises the regularised, scale-free loss of
    :mod:`learning.margin` (convex here: solved exactly by cutting planes), with its
    regulariser ``rho`` chosen from the demonstrations (action agreement along a path) unless
    given; ``expert_scale`` ("occupancy", "none" or a number, as for
    :func:`learning.maxent_irl`) rescales v_hat to the occupancy's mass, since Eq. 13 stops at
    the demonstrations' horizon. ``optimizer="subgradient"`` is the paper's Eq. 10, for reproductions and timings,
    with its options: slack power ``q`` in {1, 2}; regulariser ``lam``; step size ``step``
    with ``schedule`` 'sqrt' (step/sqrt(t)), 'harmonic' (step/t), 'constant', or 'polyak'
    (length step * loss / |g|); ``normalize`` divides the subgradient by its norm;
    ``iterations`` caps the loop; ``w0`` starts it. ``unvisited_cost`` is the deviation cost
    l on states the expert never visited (see ``deviation_cost``): None (default) is Eq. 9 as
    written, 1, except that a zero reward from it is refitted with 0 (``info["unvisited_cost"]``
    says which was kept; :data:`DEFAULT_UNVISITED_COST`); a number is used as given; ``"auto"``,
    with ``optimizer="dca"``, fits with 0 and with 1 and keeps the one whose policy agrees best
    with the demonstrated actions (:data:`AUTO_UNVISITED_COSTS`); ``aliases=True``
    does not charge an action its demonstrated action's alias (same transitions and features,
    see ``deviation_cost``; off by default, Eq. 9 as written). Returns the
    optimal policy for the weights found and a :class:`learning.trust.Trust` in ``.trust``
    (a :class:`learning.TrustWarning` when the policy disagrees with the demonstrations).
    """
    trajs = mdp.check_demonstrations(demos)
    v_hat = monte_carlo_feature_expectations(mdp, trajs)
    _check_optimizer(mdp, optimizer, rho, q, lam, step, schedule, iterations, tol, unvisited_cost, w0)
    if optimizer == "dca":
        # Eq. 13 stops at the demonstrations' horizon, so its mass is below the occupancy's
        # 1 / (1 - gamma); unscaled, every direction that lowers all counts "beats" the expert.
        from .maxent import expert_counts_from_demonstrations

        v_hat, _ = expert_counts_from_demonstrations(mdp, trajs, expert_scale)
        return _learn_dca(mdp, trajs, expert_set="monte-carlo", rho=rho, unvisited_cost=unvisited_cost,
                          name="monte_carlo_mmp", v_hat=v_hat, aliases=aliases)

    def factory():
        def expert_term(w, state):
            return float(w @ v_hat), v_hat, None
        return expert_term

    return _learn(mdp, trajs, factory, q=q, lam=lam, step=step, schedule=schedule, iterations=iterations,
                  normalize=normalize, tol=tol, w0=w0, unvisited_cost=_literal(unvisited_cost), name="monte_carlo_mmp",
                  aliases=aliases)


def bootstrapped_mmp(
    mdp: MDP, demos, *, optimizer: str = "dca", rho: float | None = None, q: int = 1, lam: float = 0.0, step: float = 10.0, schedule: str = "sqrt",
    iterations: int = 50, normalize: bool = True, tol: float = 1e-9, w0=None, unvisited_cost: float | str | None = None,
    initial=None, aliases: bool = False,
) -> LearnerResult:
    """Analytically bootstrapped MMP (Eq. 17).

    The expert's value is that of the best policy under w that agrees with the expert's
    empirical actions on the demonstrated states (the set G_piE of Eq. 18). By default
    (``optimizer="dca"``, see :mod:`learning.margin`) Eq. 17 is minimised as a difference of
    convex functions with a regulariser ``rho`` chosen from the demonstrations (unless
    given). Demonstrated actions that are not optimal in the model under any reward make the
    learned policy disagree with them; the trust report then warns (:mod:`learning.trust`).
    ``optimizer="subgradient"`` is the paper's section 5.2 (hard set,
    exact policy iteration with the demonstrated states fixed), options as for ``mmp``.
    ``initial``: the start distribution both values of Eq. 17 are taken from (None: the
    model's alpha; "demonstrations": the demonstrations' first states, see
    :func:`learning.mdp.with_initial`). ``aliases`` and ``unvisited_cost`` (``"auto"`` included): as
    for ``mmp``.
    """
    mdp = with_initial(mdp, demos, initial)
    trajs = mdp.check_demonstrations(demos)
    _check_optimizer(mdp, optimizer, rho, q, lam, step, schedule, iterations, tol, unvisited_cost, w0)
    if optimizer == "dca":
        fixed, v_hat = bootstrapped_inputs(mdp, trajs)
        return _learn_dca(mdp, trajs, expert_set="hard", rho=rho, unvisited_cost=unvisited_cost,
                          name="bootstrapped_mmp", fixed=fixed, v_hat=v_hat, aliases=aliases)
    fixed = expert_fixed(mdp, trajs)

    def factory():
        def expert_term(w, state):
            prev, prev_mu = state if state is not None else (None, None)
            best = solve(mdp, w, fixed=fixed, init=prev)
            mu = best.state_occupancy(mdp, prev_mu)
            v = feature_counts(mdp, state_action_occupancy(mu, best.policy))
            return best.value, v, (best, mu)
        return expert_term

    return _learn(mdp, trajs, factory, q=q, lam=lam, step=step, schedule=schedule, iterations=iterations,
                  normalize=normalize, tol=tol, w0=w0, unvisited_cost=_literal(unvisited_cost), name="bootstrapped_mmp",
                  aliases=aliases)


def _check_optimizer(mdp: MDP, optimizer: str, rho, q, lam, step, schedule, iterations, tol, unvisited_cost,
                     w0) -> None:
    """Every option is checked by name, including those the chosen optimizer does not use."""
    one_of("optimizer", optimizer, OPTIMIZERS)
    if rho is not None:
        positive("rho", rho)
    unvisited_cost = _literal(unvisited_cost)
    if isinstance(unvisited_cost, str):
        if unvisited_cost != "auto":
            raise ValueError(f"unvisited_cost must be a number or 'auto', got {unvisited_cost!r}")
        if optimizer != "dca":
            raise ValueError("unvisited_cost='auto' chooses between fits, so it needs optimizer='dca'")
        unvisited_cost = 0.0
    _check_options(q, lam, step, schedule, iterations, tol, unvisited_cost)
    if w0 is not None:
        vector("w0", w0, mdp.n_features)
