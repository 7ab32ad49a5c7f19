"""Benchmark of the policy generalisers beside the paper's Table 3.

Times each generaliser alone on one reward draw per grid size (the first Table 1 row of the
size, median of a few repetitions), one LPAL solve on the generalised counts, and the Eq. 24
LP through the three solver routes that were considered.
"""

from __future__ import annotations

import functools
import statistics
import time

import numpy as np

import learning
from experiments import registry
from experiments.output import markdown_table
from experiments.gridworld.table1_report import PAPER_TABLE3
from learning import generalize as G
from learning.domains import gridworld
from learning.generalize.local_mdp import LocalModels
from learning.generalize.transfer_lp import transfer_error, transfer_lp

TITLE = "Policy generalisers (issue 3, Table 3)"
# results keys of the methods this module's claims name
_KEYS = registry.keys(registry.TABLE1)
SOFT_HOM, EUCLIDEAN, MANHATTAN, REGRESSION, MAX_ENT = (_KEYS[m.name] for m in (
    registry.LPAL_SOFT_LOCAL_HOMOMORPHISM, registry.LPAL_KNN_EUCLIDEAN, registry.LPAL_KNN,
    registry.LPAL_REGRESSION, registry.LPAL_MAXIMUM_ENTROPY))


SIZES = [(16, 16, 50), (24, 64, 50), (32, 64, 100), (48, 64, 200)]
QUICK_SIZES = [(8, 4, 20), (16, 16, 50)]
# generaliser (its Table 1 key in experiments.registry) -> target seconds by grid size
TARGETS = {
    SOFT_HOM: {32: 2.0, 48: 6.0},
    EUCLIDEAN: {48: 1.0},
    MANHATTAN: {48: 1.0},
    REGRESSION: {48: 1.0},
    MAX_ENT: {},
}
LPAL_TIMED = EUCLIDEAN  # the LPAL + generaliser run whose LPAL time every row reports


def _median_time(fn, repeat: int, mdp) -> float:
    times = []
    for _ in range(repeat):
        G.clear_caches(mdp)  # cold: local MDPs and Eq. 24 LPs recomputed every time
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _regression_routes(domain, demos) -> list[object]:
    """One grid's section 7.2 LP through both solvers: seconds and the optimal L1 misfit."""
    from learning.generalize.regression import polynomial_features, regression_occupancy

    phi = polynomial_features(domain.coordinates, 2)
    row: list[object] = []
    for solver in ("clarabel", "highs"):
        t0 = time.perf_counter()
        mu, theta = regression_occupancy(domain.mdp, demos, coordinates=domain.coordinates, solver=solver)
        row += [f"{time.perf_counter() - t0:.3f}", f"{np.abs(mu.sum(axis=1) - phi @ theta).sum():.6f}"]
    return row


def _lp_routes(repeat_pairs: int = 40) -> list[list[object]]:
    """ms per Eq. 24 LP: highspy direct (used), scipy linprog, cvxpy with Parameters."""
    import cvxpy as cp
    import scipy.sparse as sp
    from scipy.optimize import linprog

    models = LocalModels(gridworld(8, 4).mdp, 1).models
    pairs = [(a, b) for a in range(len(models)) for b in range(len(models)) if a != b][:repeat_pairs]

    def via_linprog(x, y):
        c, rows, rl, ru, cl, cu = transfer_lp(x, y)
        ub = ~np.isfinite(rl)
        res = linprog(c, A_ub=sp.csc_matrix(rows[ub]), b_ub=ru[ub], A_eq=sp.csc_matrix(rows[~ub]), b_eq=ru[~ub],
                      bounds=np.stack([cl, cu], axis=1), method="highs")
        return res.x[-1]

    problems = {}

    def via_cvxpy(x, y):
        A, n, m = x.shape[0], x.shape[1], y.shape[1]
        if (n, m) not in problems:
            tx = [cp.Parameter((n, n)) for _ in range(A)]
            ty = [cp.Parameter((m, m)) for _ in range(A)]
            f, e = cp.Variable((n, m), nonneg=True), cp.Variable()
            cons = [cp.sum(f, axis=1) == 1, f[0, 0] == 1] + [cp.abs(tx[a] @ f - f @ ty[a]) <= e for a in range(A)]
            problems[(n, m)] = (cp.Problem(cp.Minimize(e), cons), tx, ty, e)
        prob, tx, ty, e = problems[(n, m)]
        for a in range(x.shape[0]):
            tx[a].value, ty[a].value = x[a], y[a]
        prob.solve(solver=cp.HIGHS)
        return e.value

    rows = []
    reference = None
    for name, fn in [("highspy, dense build (used)", transfer_error), ("scipy.optimize.linprog(method='highs')", via_linprog),
                     ("cvxpy with Parameters (HiGHS)", via_cvxpy)]:
        for a, b in pairs[:3]:  # warm-up (cvxpy compiles each shape once)
            fn(models[a], models[b])
        t0 = time.perf_counter()
        values = np.array([fn(models[a], models[b]) for a, b in pairs])
        ms = 1000 * (time.perf_counter() - t0) / len(pairs)
        reference = values if reference is None else reference
        rows.append([name, f"{ms:.2f}", f"{np.abs(values - reference).max():.1e}"])
    return rows


def _racetrack_rows() -> list[list[object]]:
    from learning.domains.racetrack import racetrack
    from models.track import load_track

    domain = racetrack(load_track("racetrack-1"))
    mdp = domain.mdp
    expert = learning.plan(mdp, domain.weights)
    G.clear_caches(mdp)
    rows = []
    for call, seed in (("first (cold)", 1), ("second, other demonstrations", 2)):
        demos = learning.sample_trajectories(mdp, expert, 5, 30, seed=seed)
        t0 = time.perf_counter()
        _, stats = G.soft_local_homomorphism_with_stats(mdp, demos)
        rows.append([call, f"{time.perf_counter() - t0:.2f}", stats.n_classes, stats.lps_solved, stats.pairs_checked])
    return rows


def run(quick: bool) -> str:
    sizes = QUICK_SIZES if quick else SIZES
    repeat = 1 if quick else 3
    table, checks, regression_rows = [], [], []
    for size, regions, horizon in sizes:
        domain = gridworld(size, regions, seed=0)
        mdp = domain.mdp
        expert = learning.plan(mdp, domain.weights)
        demos = learning.sample_trajectories(mdp, expert, 10, horizon, seed=10_000)
        context = registry.Context(expert_policy=expert, coordinates=domain.coordinates)
        table1 = {e.key: e for e in registry.TABLE1}
        lpal_s = table1[LPAL_TIMED].learn(mdp, demos, context).seconds
        paper_row = PAPER_TABLE3.get((size, regions))
        G.clear_caches(mdp)
        _, stats = G.soft_local_homomorphism_with_stats(mdp, demos)
        for name, targets in TARGETS.items():
            generaliser = registry.BENCH_GENERALISERS[name].method.generaliser
            seconds = _median_time(functools.partial(generaliser, mdp, demos, context), repeat, mdp)
            paper = paper_row[list(table1).index(name)] if paper_row else None
            target = targets.get(size)
            note = f"{stats.n_classes} classes, {stats.lps_solved} Eq. 24 tests" if name == SOFT_HOM else ""
            table.append([
                f"{size}x{size}/{regions}", name, f"{seconds:.3f}", f"{lpal_s:.2f}", f"{seconds + lpal_s:.2f}",
                f"{paper:g}" if paper else "n/a",
                f"{paper / (seconds + lpal_s):.1f}" if paper else "n/a",
                (f"<= {target:g} s: " + ("met" if seconds <= target else "**missed**")) if target else "", note,
            ])
            if target:
                checks.append((f"{name}, {size}x{size}", seconds, target))
        regression_rows.append([f"{size}x{size}/{regions}", *_regression_routes(domain, demos)])
    race = [] if quick else _racetrack_rows()
    parts = [
        "Generaliser alone (median of %d runs), one LPAL solve on the generalised Eq. 5 counts, and" % repeat,
        "the paper's Table 3 figure (generaliser + LPAL, 2011 hardware). 10 demonstrations, reward",
        "draw 0. The targets of issue 3 apply to the generaliser alone.",
        "",
        markdown_table(["grid", "method", "generaliser s", "LPAL s", "total s", "paper s", "paper/total",
                        "target", "notes"], table),
        "",
        "Targets: " + ("; ".join(f"{n} {sec:.2f} s vs <= {t:g} s ({'met' if sec <= t else 'missed'})"
                                 for n, sec, t in checks) if checks else "none at these sizes (quick run)") + ".",
        "",
        "Soft local homomorphism decides one pair of local-MDP classes at a time (an unvisited class",
        "against a demonstrated one; equal classes are 0 without an LP), most of them by exact",
        "certificates (invariants any feasible mapping preserves, a collapsing witness mapping, a QR",
        "test of Eq. 24's equalities on small pairs) and the rest by its feasibility LP, so its cost no longer grows with",
        "|S|^2 LPs; what remains is building the |S| local MDPs and one multi-source search per set of",
        "similar states.",
        "",
        "Regression is one LP (S*A + 2S + 6 variables, 2S rows; a demonstrated state has one",
        "column, the expert's action mixture). HiGHS's dual simplex needs ~23,000 iterations at",
        "48x48 (gamma = 0.99 flow rows, 6 dense polynomial columns); primal simplex, IPX with and",
        "without crossover, PDLP, per-state coefficient copies, the dual LP and column generation",
        "over state occupancies were all slower. Clarabel's interior point method (direct",
        "factorisation of the sparse KKT system) solves it in ~40 iterations and is the default.",
        "It returns a point inside the optimal face, not a vertex: the misfit is the same (below),",
        "but where the optimum is not unique the occupancy, hence the Eq. 12 policy, differs.",
        "One run of each route (seconds, optimal misfit sum |eps(s)|):",
        "",
        markdown_table(["grid", "Clarabel s (default)", "Clarabel misfit", "HiGHS simplex s", "HiGHS misfit"],
                       regression_rows),
        "",
        *(["Soft local homomorphism on racetrack-1 (section 7.4 state space; paper Table 5: 161.61 s),",
            "5 demonstrations of 30 steps; the second call reuses the MDP's local models and the",
            "process-wide cache of Eq. 24 errors (new demonstrations only add the new class pairs):", "",
            markdown_table(["call", "seconds", "classes", "pairs tested (QR or LP)", "class pairs"], race), ""] if race else []),
        "Eq. 24 LP solver route, ms per LP over the 8x8 grid's class pairs (max |e - e_used| beside):",
        "",
        markdown_table(["route", "ms/LP", "max diff"], _lp_routes()),
    ]
    return "\n".join(parts)
