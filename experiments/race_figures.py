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
import io
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

import learning
import models
from experiments.output import atomic_write_text, csv_text
from learning.domains.racetrack import RacetrackDomain, racetrack
from learning.domains.racetrack_metrics import PAPER_DEMO_LENGTH, PAPER_TRIALS, monte_carlo_race_metrics, race_metrics

TRACKS = {"racetrack-1": "fixed", "racetrack-2": "random"}  # start of each track (section 7.5)
# Where a finish restarts the race. Racetrack 2 starts each trial anywhere (section 7.5) but
# later laps start at its start line: restarting anywhere would give every finishing (s, a)
# ~200 successors, and soft local homomorphism's one-step local MDPs would become ~200-state
# LPs (Eq. 24) that do not fit in memory. The paper does not say where a lap restarts.
RESTART = {"racetrack-2": "fixed"}
# The analytically bootstrapped learners take alpha from the demonstrations' first states
# (learning.mdp.with_initial): on racetrack 2's random start, the model's alpha puts almost
# all occupancy on states one demonstration never saw, and Eqs. 17/19 then barely constrain
# the learner. On racetrack 1 (fixed start) both are the same distribution. The model-alpha
# variants run with ``apprentice reproduce fig7 --diagnose``.
BOOTSTRAP_INITIAL = "demonstrations"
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


@dataclass(frozen=True)
class Method:
    """``run(domain, demos, expert_policy, cache) -> (policy (S, A), learning seconds)``."""

    key: str
    label: str
    run: Callable


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def _generalised(name: str, d: RacetrackDomain, demos, expert, cache: dict):
    """A generalised expert policy (section 6), computed once per demonstration set: the
    generaliser alone and LPAL on its feature counts share it, and LPAL's learning time
    includes it, as in Table 5 (LPAL with homomorphism = homomorphism + LPAL)."""
    if name not in cache:
        from learning.generalize import complete_policy, knn, soft_local_homomorphism

        if name == "complete":
            cache[name] = _timed(complete_policy, expert, d.mdp)
        elif name == "homomorphism":
            cache[name] = _timed(soft_local_homomorphism, d.mdp, demos)
        elif name == "knn":
            cache[name] = _timed(knn, d.mdp, demos, metric="manhattan")
        else:
            raise ValueError(f"unknown generaliser {name!r}")
    return cache[name]


def _alone(name: str):
    def run(d, demos, expert, cache):
        return _generalised(name, d, demos, expert, cache)
    return run


def _lpal_on(name: str):
    """Section 7.2: LPAL against the exact (Eq. 5) feature counts of a generalised policy."""
    def run(d, demos, expert, cache):
        policy, seconds = _generalised(name, d, demos, expert, cache)
        t0 = time.perf_counter()
        v = learning.feature_expectations(d.mdp, policy)
        out = learning.lpal(d.mdp, expert_features=v).policy
        return out, seconds + time.perf_counter() - t0
    return run


# Subgradient options of the MMP learners on the racetrack. The defaults (unit step, 1/sqrt(t))
# suit the gridworld's [0, 1] rewards; here the margin must beat deviation costs with weights of
# order 100 (the true weights are 5 and 200), so each MMP variant takes the best of a small grid
# (defaults; step 10 / 30 constant; step 100 / sqrt with 30 / 50 iterations), tuned on one
# trajectory with seeds 100-102 of both tracks, seeds the experiments do not use.
MMP_OPTIONS: dict[str, dict] = {
    "monte_carlo_mmp": {"step": 10.0, "schedule": "constant", "iterations": 50},  # tuning: 0.991 of expert
    "bootstrapped_mmp": {"step": 30.0, "schedule": "constant", "iterations": 30},  # tuning: 0.886 of expert
}
MMP_OPTIONS_NOTE = (
    "MMP subgradient options (tuned on seeds 100-102, one trajectory, both tracks): Monte Carlo MMP "
    "step 10 constant, 50 iterations (0.991 of the expert in tuning); bootstrapped MMP step 30 constant, 30 iterations (0.886)."
)


def _learner(fn_name: str, key: str | None = None, **extra):
    def run(d, demos, expert, cache):
        fn = getattr(learning, fn_name)
        result, seconds = _timed(fn, d.mdp, demos, **(MMP_OPTIONS.get(key, {}) if key else {}), **extra)
        return result.policy, seconds
    return run


FIG5 = (
    Method("lpal_complete", "LPAL with complete policy", _lpal_on("complete")),
    Method("lpal_homomorphism", "LPAL with soft local homomorphism", _lpal_on("homomorphism")),
    Method("lpal_knn", "LPAL with Manhattan k-NN", _lpal_on("knn")),
    Method("homomorphism", "soft local homomorphism", _alone("homomorphism")),
    Method("knn", "Manhattan k-NN", _alone("knn")),
)
FIG7 = (
    Method("monte_carlo_mmp", "Monte Carlo MMP", _learner("mmp", "monte_carlo_mmp")),
    Method("bootstrapped_mmp", "analytically bootstrapped MMP",
           _learner("bootstrapped_mmp", "bootstrapped_mmp", initial=BOOTSTRAP_INITIAL)),
    Method("monte_carlo_lpal", "Monte Carlo LPAL", _learner("lpal")),
    Method("bootstrapped_lpal", "analytically bootstrapped LPAL",
           _learner("bootstrapped_lpal", initial=BOOTSTRAP_INITIAL)),
)
DIAGNOSTIC = (
    Method("bootstrapped_mmp_model_start", "bootstrapped MMP, alpha = the model's (diagnostic)",
           _learner("bootstrapped_mmp", "bootstrapped_mmp")),
    Method("bootstrapped_lpal_model_start", "bootstrapped LPAL, alpha = the model's (diagnostic)",
           _learner("bootstrapped_lpal")),
)
FIGURES = {"fig5": FIG5, "fig7": FIG7, "fig7-diagnostic": DIAGNOSTIC}

# The paper's learning times in seconds (Tables 5 and 6): method -> (racetrack 1, racetrack 2)
PAPER_SECONDS = {
    "lpal_complete": (3.98, 2.3),
    "homomorphism": (161.61, 183.45),
    "lpal_homomorphism": (163.2, 188.05),
    "knn": (0.79, 1.21),
    "lpal_knn": (4.09, 2.33),
    "monte_carlo_mmp": (356.51, 306.27),
    "bootstrapped_mmp": (694.73, 698.4),
    "monte_carlo_lpal": (4.04, 2.47),
    "bootstrapped_lpal": (59.57, 62.81),
}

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
    cache: dict = {}
    for method in FIGURES[figure]:
        policy, seconds = method.run(d, demos, expert, cache)
        rows.append(dict(figure=figure, track=track, method=method.key, label=method.label, seed=seed,
                         n_trajectories=n, seconds=seconds, **score(track, policy, 10_000 + seed)))
    return rows


def paper_seconds(method: str, track: str) -> float | None:
    """The paper's learning time of ``method`` on ``track`` (Tables 5-6), None off the paper's tracks."""
    return {"racetrack-1": PAPER_SECONDS[method][0], "racetrack-2": PAPER_SECONDS[method][1]}.get(track)


def _cache_file(cache_dir: Path, group) -> Path:
    figure, track, seed, n, n_max = group
    options = json.dumps([MMP_OPTIONS, BOOTSTRAP_INITIAL] if figure.startswith("fig7") else [], sort_keys=True)
    options += json.dumps(RESTART, sort_keys=True)
    tag = hashlib.sha1(options.encode()).hexdigest()[:8]
    return cache_dir / figure / f"{track}-seed{seed}-n{n}-of{n_max}-{tag}.json"


def run_figure(figure: str, *, seeds: int, max_trajectories: int, tracks=tuple(TRACKS), jobs: int = 1,
               progress: Callable[[int, int], None] | None = None, cache_dir: Path | None = None,
               only_n: tuple[int, ...] | None = None) -> list[dict]:
    """Every (track, seed, n) group of ``figure``, in ``jobs`` processes; rows sorted.

    With ``cache_dir`` each finished group is kept there (atomically) and reused by a rerun,
    so an interrupted full run resumes where it stopped.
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

    def finished(g, out, i):
        done[g] = out
        if cache_dir is not None:
            atomic_write_text(_cache_file(cache_dir, g), json.dumps(out))
        if progress:
            progress(i + len(groups) - len(todo), len(groups))

    if jobs > 1 and len(todo) > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for i, (g, out) in enumerate(zip(todo, pool.map(_run_group, todo)), start=1):
                finished(g, out, i)
    else:
        for i, g in enumerate(todo, start=1):
            finished(g, _run_group(g), i)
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
    methods = [m for m in FIGURES[figure]]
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
            ax.tick_params(labelsize=8)
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def default_jobs() -> int:
    return max(1, min(2, os.cpu_count() or 1))
