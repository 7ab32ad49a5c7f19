"""The trust check's warning rates: the learners' own rule (action agreement) against the
race's (:func:`learning.trust.reassess`: the value agreement of the learned reward).

Cases where the answer is known from outside the check:

* discrete, exact models (16x16 gridworld, 10 trajectories of 50 steps; the analytic
  racetrack-1 model, 5 of 20), seeds 1-3, bootstrapped and Monte Carlo MMP, on the optimal
  policy's demonstrations (*clean*), on the same with 30 % of the action labels replaced by
  uniformly random ones (*labels 30 %*: the states still follow the optimal policy), and on a
  demonstrator that takes a uniformly random action 30 % of the time (*random 30 %*); judged
  by the learned policy's true value against the optimal policy's (exact, Eq. 1);
* the MuJoCo grid's cells (``apprentice reproduce mujoco``: estimated racetrack-1 model, the
  expert table's 20-step demonstrations), seeds 0-2, n in {1, 5}; judged by the MuJoCo finish
  rate of the same cells in ``results/mujoco.csv`` (the learners are deterministic, so the
  tables are those the grid raced).

A case *should warn* when the learned table fails: below 0.9 of the optimal value (discrete)
or finishing fewer than half of its MuJoCo episodes. The check sees neither: only the
demonstrations and the model.
"""

from __future__ import annotations

import csv
import os
import warnings
from pathlib import Path

import numpy as np

TITLE = "Trust check: warning rates of the action agreement and of the value agreement"
SEEDS = (1, 2, 3)
MUJOCO_SEEDS = (0, 1, 2)
MUJOCO_N = (1, 5)
SHARE = 0.3
FAIL_RATIO = 0.9
FAIL_FINISH = 0.5
GRID_CSV = Path("results/mujoco.csv")


def _corrupt_labels(demos, share: float, n_actions: int, rng: np.random.Generator):
    return [[(s, int(rng.integers(n_actions)) if rng.random() < share else a) for s, a in d] for d in demos]


def _judge(mdp, demos, method, ctx) -> dict:
    import learning
    from experiments.mujoco.job import learned_trust

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", learning.TrustWarning)
        out = method.learn(mdp, demos, ctx)
    trust, messages = learned_trust(out, mdp, demos, method.key)
    return {"policy": out.policy, "before": any(issubclass(w.category, learning.TrustWarning) for w in caught),
            "after": bool(messages), "agreement": trust.agreement, "explained": trust.explained_agreement,
            "value": trust.value_agreement}


def discrete_cases(seeds=SEEDS):
    """The bench's discrete cases, one per (domain, seed, demonstrations):
    ``(domain name, mdp, true weights, horizon, Context, expert's average reward, seed, kind, demos)``
    for the gridworld and the analytic racetrack-1, clean, with 30 % of the labels replaced, and
    from a demonstrator acting at random 30 % of the time."""
    import learning
    import models
    from experiments import registry
    from learning.domains import gridworld
    from learning.domains.racetrack import TRUE_WEIGHTS, racetrack

    g = gridworld(16, 16, seed=0)
    r = racetrack(models.load_track("racetrack-1"))
    domains = [("gridworld 16x16", g.mdp, g.weights, 10, 50, g.coordinates),
               ("racetrack-1 (analytic)", r.mdp, TRUE_WEIGHTS, 5, 20, r.coordinates)]
    for name, mdp, w, n, horizon, coords in domains:
        expert = learning.plan(mdp, w)
        best = learning.average_reward(mdp, expert, w, horizon)
        ctx = registry.Context(expert, coords)
        for seed in seeds:
            clean = learning.sample_trajectories(mdp, expert, n, horizon, seed=seed)
            kinds = (("clean", clean),
                     ("labels 30 %", _corrupt_labels(clean, SHARE, mdp.n_actions, np.random.default_rng(seed))),
                     ("random 30 %", learning.sample_trajectories(mdp, (1 - SHARE) * expert + SHARE / mdp.n_actions,
                                                                  n, horizon, seed=seed)))
            for kind, demos in kinds:
                yield name, mdp, w, horizon, ctx, best, seed, kind, demos


def _discrete(quick: bool) -> list[dict]:
    import learning
    from experiments import registry

    rows = []
    for name, mdp, w, horizon, ctx, best, seed, kind, demos in discrete_cases(SEEDS[:1] if quick else SEEDS):
        for method in (registry.BOOTSTRAPPED_MMP, registry.COMPARED):
            j = _judge(mdp, demos, method, ctx)
            ratio = learning.average_reward(mdp, j.pop("policy"), w, horizon) / best
            rows.append({"domain": name, "demos": kind, "seed": seed, "method": method.key,
                         "outcome": f"{ratio:.3f} of optimal", "fails": ratio < FAIL_RATIO, **j})
    return rows


def _mujoco(quick: bool) -> list[dict]:
    from experiments import registry
    from experiments.mujoco import figure

    if not GRID_CSV.exists():
        return []
    finish = {(r["method"], int(r["seed"]), int(r["n_trajectories"])): float(r["finish_rate"])
              for r in csv.DictReader(line for line in GRID_CSV.open() if not line.startswith("#")) if r["seed"]}
    env, disc, mdp, report, expert = figure._setup("racetrack-1", 20)
    ctx = registry.Context(expert_policy=expert, coordinates=report.domain.coordinates)
    rows = []
    for seed in MUJOCO_SEEDS[:1] if quick else MUJOCO_SEEDS:
        for n in MUJOCO_N:
            demos = figure._demos("racetrack-1", 20, seed, 10)[:n]
            for method in (registry.BOOTSTRAPPED_MMP, registry.COMPARED):
                rate = finish.get((method.key, seed, n))
                if rate is None:
                    continue
                j = _judge(mdp, demos, method, ctx)
                j.pop("policy")
                rows.append({"domain": "MuJoCo grid (estimated model)", "demos": f"expert, n = {n}", "seed": seed,
                             "method": method.key, "outcome": f"finish {rate:.2f}", "fails": rate < FAIL_FINISH, **j})
    return rows


def run(quick: bool = False) -> str:
    load_before = os.getloadavg()[0]
    rows = _discrete(quick) + _mujoco(quick)
    return _report(rows, load_before, os.getloadavg()[0])


def _report(rows: list[dict], load_before: float, load_after: float) -> str:
    from experiments.output import markdown_table
    from learning.trust import AGREEMENT_THRESHOLD, VALUE_AGREEMENT_THRESHOLD

    def num(x) -> str:
        return "-" if x is None else f"{x:.2f}"

    table = [[r["domain"], r["demos"], r["seed"], r["method"], r["outcome"], "yes" if r["fails"] else "no",
              f"{r['agreement']:.2f} / {num(r['explained'])} / {num(r['value'])}",
              "warns" if r["before"] else "-", "warns" if r["after"] else "-"] for r in rows]
    groups = {}
    for r in rows:
        groups.setdefault((r["domain"], r["demos"]), []).append(r)
    summary = [[d, k, len(g), sum(r["fails"] for r in g), f"{sum(r['before'] for r in g)}/{len(g)}",
                f"{sum(r['after'] for r in g)}/{len(g)}",
                f"{sum(r['fails'] and not r['after'] for r in g)}"] for (d, k), g in groups.items()]
    missed = [r for r in rows if r["fails"] and not r["after"]]
    false = [r for r in rows if not r["fails"] and r["after"]]
    return "\n".join([
        f"Bootstrapped MMP and Monte Carlo MMP; 'before' = the learners' own `learning.TrustWarning` (action "
        f"agreement < {AGREEMENT_THRESHOLD:.0%}, or degenerate weights); 'after' = the race's judgement "
        f"(`experiments.mujoco.job.learned_trust`: value agreement < {VALUE_AGREEMENT_THRESHOLD:.0%}, or degenerate "
        f"weights). A case fails when its learned table earns < {FAIL_RATIO} of the optimal value (discrete) or finishes "
        f"< {FAIL_FINISH:.0%} of its MuJoCo episodes (the grid's own runs); the check does not see that.",
        "",
        markdown_table(["domain", "demonstrations", "cases", "fail", "warn before", "warn after",
                        "fail without a warning after"], summary),
        "",
        f"After: {len(missed)} failing case(s) without a warning, {len(false)} warning(s) on a case that does not fail"
        + (" (" + "; ".join(f"{r['domain']} {r['demos']} seed {r['seed']} {r['method']}" for r in false) + ")"
           if false else "") + ".",
        "",
        "Per case (agreement: actions taken / demonstrated transitions reproduced / demonstrated actions the "
        "learned reward rates within one step's reward of its best):",
        "",
        markdown_table(["domain", "demonstrations", "seed", "method", "outcome", "fails", "agreement", "before",
                        "after"], table),
        "",
        f"Machine load average (1 min) {load_before:.1f} before, {load_after:.1f} after (2 cores).",
    ])
