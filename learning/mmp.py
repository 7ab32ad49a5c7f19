"""Maximum margin planning (MMP, section 3.2) and its analytical bootstrapping (section 5.2).

Both minimise a loss of the form (Eqs. 8 and 17)

    c_q(w) = (max_{mu in G} (w^T F + l) mu - V_E(w))^q + lambda/2 ||w||^2

by the subgradient method (Eq. 10). Monte Carlo MMP uses V_E(w) = w^T v_hat (Eq. 13);
bootstrapped MMP uses V_E(w) = max_{mu' in G_piE} w^T F mu' (Eqs. 17-18), the value of
the best policy that agrees with the expert on the demonstrated states.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from .flow import feature_counts, state_action_occupancy
from .mdp import MDP, empirical_policy, expert_fixed, with_initial
from .planning import solve
from .result import LearnerResult
from .sampling import monte_carlo_feature_expectations
from .validate import integer, non_negative, one_of, positive, real, vector

SCHEDULES = ("polyak", "sqrt", "harmonic", "constant")


def deviation_cost(mdp: MDP, demos, *, unvisited: float = 0.0) -> np.ndarray:
    """l(s, a) = 1 - pi_E(s, a) on the demonstrated states (Eq. 9), ``unvisited`` elsewhere.

    Outside S^E the expert's action is unknown, so by default no action there earns a
    margin (l = 0): the loss only asks the expert's *demonstrated* choices to win by a margin.
    """
    expert, visited = empirical_policy(mdp, demos)
    l = np.full((mdp.n_states, mdp.n_actions), float(unvisited))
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
    mdp: MDP, demos, expert_term_factory, *, q, lam, step, schedule, iterations, normalize, tol, w0, unvisited_cost, name
) -> LearnerResult:
    t0 = time.perf_counter()
    q, lam, step, iterations, tol, unvisited_cost = _check_options(q, lam, step, schedule, iterations, tol, unvisited_cost)
    l = deviation_cost(mdp, demos, unvisited=unvisited_cost)
    expert_term = expert_term_factory()
    w, history, its, info = _subgradient_descent(
        mdp, l, expert_term, q=q, lam=lam, step=step, schedule=schedule, iterations=iterations,
        normalize=normalize, tol=tol, w0=w0,
    )
    policy = solve(mdp, w).policy
    info.update(method=name, q=q, lam=lam, step=step, schedule=schedule)
    return LearnerResult(policy=policy, weights=w, iterations=its, objective=history,
                         seconds=time.perf_counter() - t0, info=info)


def mmp(
    mdp: MDP, demos, *, q: int = 1, lam: float = 0.0, step: float = 10.0, schedule: str = "sqrt",
    iterations: int = 50, normalize: bool = True, tol: float = 1e-9, w0=None, unvisited_cost: float = 0.0,
) -> LearnerResult:
    """Monte Carlo MMP (Eqs. 8-10): the expert's counts are the Eq. 13 estimate v_hat.

    Options: slack power ``q`` in {1, 2}; regulariser ``lam``; step size ``step`` with
    ``schedule`` 'sqrt' (step/sqrt(t)), 'harmonic' (step/t), 'constant', or 'polyak' (length
    step * loss / |g|: invariant to the scale of the features, no step constant to tune; it
    can keep growing w where the loss only vanishes at infinity); ``normalize``
    divides the subgradient by its norm; ``iterations`` caps the loop; ``unvisited_cost`` is
    the deviation cost l on states the expert never visited (0 by default, see
    ``deviation_cost``). Returns the optimal policy for the best weights found.
    """
    trajs = mdp.check_demonstrations(demos)
    v_hat = monte_carlo_feature_expectations(mdp, trajs)

    def factory():
        def expert_term(w, state):
            return float(w @ v_hat), v_hat, None
        return expert_term

    return _learn(mdp, trajs, factory, q=q, lam=lam, step=step, schedule=schedule, iterations=iterations,
                  normalize=normalize, tol=tol, w0=w0, unvisited_cost=unvisited_cost, name="monte_carlo_mmp")


def bootstrapped_mmp(
    mdp: MDP, demos, *, q: int = 1, lam: float = 0.0, step: float = 10.0, schedule: str = "sqrt",
    iterations: int = 50, normalize: bool = True, tol: float = 1e-9, w0=None, unvisited_cost: float = 0.0,
    initial=None,
) -> LearnerResult:
    """Analytically bootstrapped MMP (Eq. 17 with the subgradient of section 5.2).

    The expert's value is that of the best policy under w that agrees with the expert's
    empirical actions on the demonstrated states (the set G_piE of Eq. 18), found by exact
    policy iteration with those states fixed, warm-started between iterations. Options as
    for ``mmp``, plus ``initial``: the start distribution both values of Eq. 17 are taken
    from (None: the model's alpha; "demonstrations": the demonstrations' first states, see
    :func:`learning.mdp.with_initial`).
    """
    mdp = with_initial(mdp, demos, initial)
    trajs = mdp.check_demonstrations(demos)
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
                  normalize=normalize, tol=tol, w0=w0, unvisited_cost=unvisited_cost, name="bootstrapped_mmp")
