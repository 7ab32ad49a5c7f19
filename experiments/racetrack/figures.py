"""Figs. 5 and 7 and Tables 5 and 6 of the paper (sections 7.5-7.6): learners on the racetracks.

For each track, seed and number of demonstrated trajectories n = 1..N: draw N expert
trajectories (the optimal policy under the true reward (5, 0, 200); length 20 on racetrack 1
from its fixed start, 40 on racetrack 2 from random road cells), give the first n to each
learner, and score the learned policy over the paper's trials (30 steps on racetrack 1, 50
on racetrack 2): reward per step, steps to the finish and off-road steps per step, exactly
(:func:`learning.domains.racetrack_metrics.race_metrics`) and by the paper's 1000 Monte
Carlo trials. The learning time of every run is recorded for Tables 5 and 6.
"""

from __future__ import annotations

import hashlib
import inspect
import io
import json
import os
import sys
from pathlib import Path
from typing import Callable

import numpy as np

import learning
import models
from experiments import registry
from experiments.output import atomic_write_text, csv_text
from learning.domains.racetrack import FEATURE_NAMES, RacetrackDomain, racetrack
from learning.domains.racetrack_metrics import PAPER_DEMO_LENGTH, PAPER_TRIALS, monte_carlo_race_metrics, race_metrics
from sim.executor import Executor

TRACKS = {"racetrack-1": "fixed", "racetrack-2": "random"}  # start of each track (section 7.5)
# Where a finish restarts the race. Racetrack 2 starts each trial anywhere (section 7.5) but
# later laps start at its start line: restarting anywhere would give every finishing (s, a)
# ~200 successors, and soft local homomorphism's one-step local MDPs would become ~200-state
# LPs (Eq. 24) that do not fit in memory. The paper does not say where a lap restarts.
RESTART = {"racetrack-2": "fixed"}
# The smoke runs (``--quick``) use the 8-cell test track: same pipeline, seconds instead of minutes.
QUICK_TRACK = "tiny"
START = {**TRACKS, QUICK_TRACK: "fixed"}
TRIALS = {**PAPER_TRIALS, QUICK_TRACK: (200, 20)}
DEMO_LENGTH = {**PAPER_DEMO_LENGTH, QUICK_TRACK: 10}
METRICS = ("reward_per_step", "steps_to_finish", "offroads_per_step")
METRIC_LABELS = {
    "reward_per_step": "average reward per step",
    "steps_to_finish": "average steps to the finish",
    "offroads_per_step": "average off-roads per step",
}


FIGURES = {"fig5": registry.FIG5, "fig7": registry.FIG7, "fig7-diagnostic": registry.FIG7_DIAGNOSTIC}

_DOMAINS: dict[str, tuple[RacetrackDomain, np.ndarray]] = {}


def domain_and_expert(track: str) -> tuple[RacetrackDomain, np.ndarray]:
    """The track's domain and its expert policy, built once per process."""
    if track not in _DOMAINS:
        d = racetrack(models.load_track(track), start=START[track], restart=RESTART.get(track))
        _DOMAINS[track] = (d, learning.plan(d.mdp, d.weights))
    return _DOMAINS[track]


# The Eq. 24 LP of learning.generalize compares two local MDPs of n and m states through dense
# Kronecker products of (n m) x (n m) per action; beyond this many bytes we do not start it.
HOMOMORPHISM_MEMORY_LIMIT = 2 * 2**30


def homomorphism_memory(track: str) -> float:
    """Bytes of one action's dense Eq. 24 residual for the largest pair of one-step local MDPs
    (a state and its successors) of ``track``."""
    d, _ = domain_and_expert(track)
    n = int(np.diff(d.mdp.successors.indptr).max()) + 1
    return float(n * n) ** 2 * 8.0


def demonstrations(track: str, seed: int, n: int):
    """``n`` expert trajectories of the paper's length; the first m of them are the m-trajectory set."""
    d, expert = domain_and_expert(track)
    return learning.sample_trajectories(d.mdp, expert, n, DEMO_LENGTH[track], seed=seed)


def seeds_without_finish(track: str, seeds: int, n_max: int) -> tuple[int, ...]:
    """The seeds of 0..seeds-1 whose first demonstration (of the ``n_max`` drawn) has no step
    that can cross the finish (Eq. 13's finish count is 0): from that demonstration alone the
    expert seems never to finish."""
    d, _ = domain_and_expert(track)
    finish = FEATURE_NAMES.index("finish")
    out = []
    for seed in range(seeds):
        demo = demonstrations(track, seed, n_max)[:1]
        if learning.monte_carlo_feature_expectations(d.mdp, d.mdp.check_demonstrations(demo))[finish] <= 0.0:
            out.append(seed)
    return tuple(out)


def score(track: str, policy: np.ndarray, seed: int) -> dict:
    d, _ = domain_and_expert(track)
    trials, horizon = TRIALS[track]
    exact = race_metrics(d, policy, horizon)
    mc = monte_carlo_race_metrics(d, policy, horizon, trials=trials, seed=seed)
    out = {m: getattr(exact, m) for m in METRICS}
    out["finish_rate"] = exact.finish_rate
    out.update({f"mc_{m}": getattr(mc, m) for m in METRICS})
    return out


def _run_group(args) -> list[dict]:
    """All methods of a figure for one (track, seed, n): the unit of work of a process."""
    figure, track, seed, n, n_max = args
    d, expert = domain_and_expert(track)
    demos = demonstrations(track, seed, n_max)[:n]
    rows = []
    cache: dict = {}  # the generalised policy of this demonstration set, shared by its methods
    context = registry.Context(expert_policy=expert, coordinates=d.coordinates)
    for entry in FIGURES[figure]:
        learned = entry.learn(d.mdp, demos, context, cache)
        rows.append(dict(figure=figure, track=track, method=entry.key, label=entry.label, seed=seed,
                         n_trajectories=n, seconds=learned.seconds, **score(track, learned.policy, 10_000 + seed)))
    return rows


def paper_seconds(method: str, track: str) -> float | None:
    """The paper's learning time of the Fig. 5/7 method keyed ``method`` on ``track`` (Tables 5-6),
    None off the paper's tracks."""
    seconds = next(e.paper_seconds for e in (*registry.FIG5, *registry.FIG7) if e.key == method)
    return {"racetrack-1": seconds[0], "racetrack-2": seconds[1]}.get(track)


# The MMP options of Fig. 7 as the cache tags have always hashed them (results key -> options)
_MMP_TAG = {e.key: {k: v for k, v in e.options.items() if k != "initial"}
            for e in registry.FIG7 if e.method.learner in (learning.mmp, learning.bootstrapped_mmp)}


def _mmp_defaults() -> dict:
    """The MMP learners' keyword defaults: a default changed in ``learning`` (unvisited_cost's in
    session 17) reruns the groups it changes instead of reusing them."""
    return {f.__name__: {k: repr(p.default) for k, p in inspect.signature(f).parameters.items()
                         if p.default is not p.empty}
            for f in (learning.mmp, learning.bootstrapped_mmp)}


def _cache_file(cache_dir: Path, group) -> Path:
    figure, track, seed, n, n_max = group
    mmp = [_MMP_TAG, "mmp-dca", registry.BOOTSTRAP_INITIAL, _mmp_defaults()] if figure.startswith("fig7") else []
    options = json.dumps(mmp, sort_keys=True)
    options += json.dumps(RESTART, sort_keys=True)
    tag = hashlib.sha1(options.encode()).hexdigest()[:8]
    return cache_dir / figure / f"{track}-seed{seed}-n{n}-of{n_max}-{tag}.json"


def run_figure(figure: str, *, seeds: int, max_trajectories: int, tracks=tuple(TRACKS), jobs: int = 1,
               progress: Callable[[int, int], None] | None = None, cache_dir: Path | None = None,
               only_n: tuple[int, ...] | None = None, executor: Executor | None = None) -> list[dict]:
    """Every (track, seed, n) group of ``figure`` on ``executor`` (default: ``jobs`` local
    processes); rows sorted.

    With ``cache_dir`` each finished group is kept there (atomically, by this process) and
    reused by a rerun, so an interrupted full run resumes where it stopped.
    """
    # seed-major order: an interrupted run leaves whole seeds of every track behind
    groups = [(figure, t, s, n, max_trajectories) for s in range(seeds) for t in tracks
              for n in (only_n or range(1, max_trajectories + 1))]
    done: dict = {}
    if cache_dir is not None:
        for g in groups:
            f = _cache_file(cache_dir, g)
            if f.exists():
                try:
                    done[g] = json.loads(f.read_text())
                except (OSError, UnicodeDecodeError, ValueError):  # a damaged group is run again
                    print(f"notice: unreadable finished group {f}; recomputing it", file=sys.stderr)
    todo = [g for g in groups if g not in done]

    count = [len(groups) - len(todo)]

    def finished(i: int, out) -> None:
        done[todo[i]] = out
        if cache_dir is not None:
            atomic_write_text(_cache_file(cache_dir, todo[i]), json.dumps(out))
        count[0] += 1
        if progress:
            progress(count[0], len(groups))

    (executor or Executor("local", jobs)).map(_run_group, todo, finished)
    rows: list[dict] = [r for g in sorted(groups, key=lambda g: (g[1], g[2], g[3])) for r in done[g]]
    for t in tracks:  # the expert's line
        d, expert = domain_and_expert(t)
        rows.append(dict(figure=figure, track=t, method="expert", label="expert", seed="", n_trajectories="",
                         seconds="", **score(t, expert, 10_000)))
    return rows


CSV_FIELDS = ["figure", "track", "method", "label", "seed", "n_trajectories", "seconds", *METRICS, "finish_rate",
              *(f"mc_{m}" for m in METRICS)]


def to_csv(rows: list[dict], header: str) -> str:
    return csv_text(rows, CSV_FIELDS, header=header)


def summarise(rows: list[dict]) -> dict:
    """(track, method) -> {"n": (n,), metric: (mean (n,), std (n,)), "seconds": all}; expert -> metrics."""
    out: dict = {}
    for r in rows:
        key = (r["track"], r["method"])
        out.setdefault(key, []).append(r)
    summary = {}
    for key, rs in out.items():
        if key[1] == "expert":
            summary[key] = {m: rs[0][m] for m in (*METRICS, "finish_rate")}
            continue
        ns = sorted({r["n_trajectories"] for r in rs})
        entry = {"n": np.array(ns), "label": rs[0]["label"], "seconds": np.array([r["seconds"] for r in rs])}
        for m in (*METRICS, "finish_rate"):
            vals = [np.array([r[m] for r in rs if r["n_trajectories"] == n]) for n in ns]
            entry[m] = (np.array([v.mean() for v in vals]), np.array([v.std() for v in vals]))
            entry[f"{m}_range"] = (np.array([v.min() for v in vals]), np.array([v.max() for v in vals]))
        summary[key] = entry
    return summary


def plot(rows: list[dict], figure: str, tracks) -> bytes:
    """The paper's 6 panels: reward per step, steps to finish, off-roads per step x tracks;
    lines are means over seeds, bands +- one standard deviation across seeds (within their range)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    summary = summarise(rows)
    methods = FIGURES[figure]
    fig, axes = plt.subplots(len(tracks), 3, figsize=(13, 3.6 * len(tracks)), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, track in enumerate(tracks):
        for j, metric in enumerate(METRICS):
            ax = axes[i, j]
            for c, method in enumerate(methods):
                e = summary.get((track, method.key))
                if e is None:
                    continue
                mean, std = e[metric]
                lo, hi = e[f"{metric}_range"]
                ax.plot(e["n"], mean, "-o", markersize=3, color=colors[c % len(colors)], label=method.label)
                # mean +- std across seeds, clipped to the seeds' range (no impossible values)
                ax.fill_between(e["n"], np.maximum(mean - std, lo), np.minimum(mean + std, hi),
                                color=colors[c % len(colors)], alpha=0.15)
            ax.axhline(summary[(track, "expert")][metric], color="black", linestyle="--", linewidth=1, label="expert")
            ax.set_title(f"({'abcdef'[3 * i + j]}) {METRIC_LABELS[metric]}, {track}", fontsize=9)
            ax.set_xlabel("number of trajectories in the demonstration", fontsize=8)
            ax.set_ylabel(METRIC_LABELS[metric].removeprefix("average "), fontsize=8)
            ax.tick_params(labelsize=8)
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    from matplotlib.patches import Patch

    handles, labels = axes[0, 0].get_legend_handles_labels()
    axes[0, 0].legend(handles + [Patch(color="grey", alpha=0.3)],
                      labels + ["band: mean ± 1 sd over seeds, clipped to the seeds' range"], fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def default_jobs() -> int:
    return max(1, min(2, os.cpu_count() or 1))
