"""``apprentice reproduce mujoco``: Fig. 7 (section 7.6) with the model estimated from MuJoCo and the
learned table policies evaluated in MuJoCo.

For each seed: the expert (the optimal policy of the estimated model under (5, 0, 200)) is
driven in MuJoCo for ``max_trajectories`` demonstration episodes, each cut to the paper's
20 decision steps on racetrack 1 (section 7.5); for n = 1..N the four learners of Fig. 7
(Monte Carlo MMP, bootstrapped MMP, Monte Carlo LPAL, bootstrapped LPAL) learn from the
first n on the estimated model, and each table policy is driven in MuJoCo (sampled: LPAL's are stochastic, Eq. 12) for
``episodes`` seeded episodes, the same episodes for every method and every n of a seed
(:func:`episode_seed`: common random numbers, so a difference between two n or two methods
is the policies', not the episodes'); the expert drives every seed's episodes. Measured per run: reward
per step (total reward / steps), steps to the finish (a truncated episode counts
``max_steps``), wall contacts per step, finish rate, and the model's predicted values.
"""

from __future__ import annotations

import argparse
import io
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

from experiments import registry
from experiments.output import COMMITTED, csv_text, output_dir

METHODS = registry.MUJOCO_FIG7
# results keys of the methods this module's claims name
_KEYS = registry.keys(registry.MUJOCO_FIG7)
BOOT_MMP, MC_MMP, MC_LPAL, BOOT_LPAL = (_KEYS[m.name] for m in (
    registry.BOOTSTRAPPED_MMP, registry.MMP, registry.LPAL, registry.BOOTSTRAPPED_LPAL))

DEMO_LENGTH = {"racetrack-1": 20, "racetrack-2": 40}
METRICS = ("reward_per_step", "steps_to_finish", "wall_contacts_per_step", "finish_rate")
LABELS = {"reward_per_step": "reward per step", "steps_to_finish": "steps to the finish",
          "wall_contacts_per_step": "wall contacts per step", "finish_rate": "finish rate"}
QUICK = dict(seeds=1, max_trajectories=2, episodes=10)
FULL = dict(seeds=10, max_trajectories=10, episodes=20)
MAX_STEPS = 200
# What each metric can possibly be: the bands are clipped to it.
RANGES = {"reward_per_step": (0.0, 200.0), "steps_to_finish": (0.0, float(MAX_STEPS)),
          "wall_contacts_per_step": (0.0, 1.0), "finish_rate": (0.0, 1.0)}
BAND = "band: mean ± 1 sd over seeds, clipped to the possible range"

_STATE: dict = {}


def _setup(track: str, samples: int, executor=None):
    """The env, discretiser, estimated model and expert of a process (built once per process;
    the model's rollouts on ``executor``, by default in this process)."""
    key = (track, samples)
    if key not in _STATE:
        import abstraction
        import learning
        import sim
        from learning.domains.racetrack import TRUE_WEIGHTS

        env = sim.RacetrackEnv(track, max_steps=MAX_STEPS)
        mdp, report = abstraction.estimate_model(env, samples=samples, seed=0, executor=executor)
        expert = learning.plan(mdp, TRUE_WEIGHTS)
        _STATE[key] = (env, abstraction.Discretizer.for_env(env), mdp, report, expert)
    return _STATE[key]


def _measure(trajs) -> dict:
    steps = np.array([t.steps for t in trajs], dtype=float)
    return {"reward_per_step": float(sum(t.total_reward for t in trajs) / steps.sum()),
            "steps_to_finish": float(steps.mean()),
            "wall_contacts_per_step": float(sum(t.wall_contacts for t in trajs) / steps.sum()),
            "finish_rate": float(np.mean([t.finished for t in trajs]))}


def _demos(track: str, samples: int, seed: int, n: int):
    import abstraction
    import sim

    env, disc, _, _, expert = _setup(track, samples)
    trajs = sim.drive(env, abstraction.TablePolicy(expert, disc), episodes=n, seed=2_000_000 + 1000 * seed)
    return [d[:DEMO_LENGTH.get(track, 20)] for d in abstraction.discretize_demonstrations(trajs, disc)]


def episode_seed(seed: int) -> int:
    """The seed of a grid seed's MuJoCo episodes, shared by every method and n of that seed."""
    return 10_000 * (seed + 1)


def _group(args) -> list[dict]:
    """All methods for one (seed, n): learn, then race each policy in MuJoCo."""
    import abstraction
    import sim
    from abstraction.evaluation import predict_episode

    track, samples, seed, n, n_max, episodes, keys, unvisited_cost = args
    env, disc, mdp, report, expert = _setup(track, samples)
    demos = _demos(track, samples, seed, n_max)[:n]
    ctx = registry.Context(expert_policy=expert, coordinates=report.domain.coordinates)
    rows = []
    for entry in METHODS:
        if entry.key not in keys:
            continue
        t0 = time.process_time()
        learned = entry.method.learn(mdp, demos, ctx, {**entry.options,
                                                      **registry.learner_options(entry.method.name, unvisited_cost)})
        policy, weights = learned.policy, learned.weights
        seconds = time.process_time() - t0
        run_seed = episode_seed(seed)
        # LPAL's policy is stochastic by construction (Eq. 12): drive it as learned, by sampling
        # (MMP's deterministic tables sample to their single action), and predict that policy.
        table = abstraction.TablePolicy(policy, disc, mode="sample", seed=run_seed)
        trajs = sim.drive(env, table, episodes=episodes, seed=run_seed)
        pred = predict_episode(report.domain, policy, horizon=MAX_STEPS)
        rows.append(dict(track=track, method=entry.key, label=entry.label, seed=seed, n_trajectories=n, learn_cpu_seconds=seconds,
                         **_measure(trajs), predicted_reward_per_step=pred.reward_per_step,
                         predicted_finish_rate=pred.finish_rate,
                         weights="" if weights is None else " ".join(f"{x:.4g}" for x in weights)))
    return rows


def _expert_row(track: str, samples: int, episodes: int, seeds: int) -> dict:
    """The expert table over every seed's episodes (the learners' own, :func:`episode_seed`)."""
    import abstraction
    import sim
    from abstraction.evaluation import predict_episode

    env, disc, _, report, expert = _setup(track, samples)
    trajs = [t for s in range(seeds)
             for t in sim.drive(env, abstraction.TablePolicy(expert, disc), episodes=episodes, seed=episode_seed(s))]
    pred = predict_episode(report.domain, expert, horizon=MAX_STEPS)
    return dict(track=track, method="expert", label="expert", seed="", n_trajectories="", learn_cpu_seconds="",
                **_measure(trajs), predicted_reward_per_step=pred.reward_per_step, predicted_finish_rate=pred.finish_rate,
                weights="")


FIELDS = ["track", "method", "label", "seed", "n_trajectories", "learn_cpu_seconds", *METRICS,
          "predicted_reward_per_step", "predicted_finish_rate", "weights"]


def to_csv(rows: list[dict], header: str) -> str:
    return csv_text(rows, FIELDS, header=header)


def summarise(rows: list[dict]) -> dict:
    """(method, n) -> metric -> (mean, std over seeds)."""
    out: dict = {}
    for r in rows:
        if r["method"] == "expert":
            continue
        out.setdefault((r["method"], r["n_trajectories"]), []).append(r)
    return {k: {m: (float(np.mean([r[m] for r in v])), float(np.std([r[m] for r in v]))) for m in
                (*METRICS, "learn_cpu_seconds")} | {"seeds": len(v)} for k, v in out.items()}


def band(mean: np.ndarray, std: np.ndarray, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """Mean -/+ one standard deviation, clipped to what ``metric`` can possibly be."""
    lo, hi = RANGES[metric]
    return np.clip(mean - std, lo, hi), np.clip(mean + std, lo, hi)


def plot(rows: list[dict], track: str) -> bytes:
    """One panel per metric: the mean over seeds per number of demonstrations, a band of one
    standard deviation (clipped to what the metric can be) and the expert's level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    summary = summarise(rows)
    expert = next(r for r in rows if r["method"] == "expert")
    fig, axes = plt.subplots(1, 4, figsize=(18, 4.6))
    for ax, metric in zip(axes, METRICS):
        for key, label in ((e.key, e.label) for e in METHODS):
            ns = sorted(n for (m, n) in summary if m == key)
            if not ns:
                continue
            mean = np.array([summary[(key, n)][metric][0] for n in ns])
            std = np.array([summary[(key, n)][metric][1] for n in ns])
            line, = ax.plot(ns, mean, marker="o", label=label)
            ax.fill_between(ns, *band(mean, std, metric), alpha=0.15, color=line.get_color())
        ax.axhline(expert[metric], color="k", ls="--", lw=1, label="expert")
        ax.set_xlabel("number of demonstrations")
        ax.set_ylabel(LABELS[metric])
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_title(f"{track} (MuJoCo): {LABELS[metric]}")
        ax.grid(alpha=0.3)
    from matplotlib.patches import Patch

    handles, labels = axes[0].get_legend_handles_labels()
    # below the panels, where it hides no line
    fig.legend(handles + [Patch(color="grey", alpha=0.3)], labels + [BAND], loc="lower center",
               ncol=len(handles) + 1, fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def report(rows: list[dict], track: str, line: str, setup: str, model: dict, lpal: str | None = None,
           scale=None) -> str:
    """The Markdown file: table, the issue's targets for bootstrapped MMP, differences from the
    paper and findings (``lpal``: the measured bootstrapped-LPAL explanation, if any)."""
    from experiments.output import markdown_table

    summary = summarise(rows)
    expert = next(r for r in rows if r["method"] == "expert")
    ns = sorted({n for (_, n) in summary})
    table = []
    for key, label in ((e.key, e.label) for e in METHODS):
        for n in ns:
            if (key, n) not in summary:
                continue
            s = summary[(key, n)]
            table.append([label, str(n), str(s["seeds"]), f"{s['reward_per_step'][0]:.2f} ± {s['reward_per_step'][1]:.2f}",
                          f"{s['reward_per_step'][0] / expert['reward_per_step']:.3f}",
                          f"{s['steps_to_finish'][0]:.1f}", f"{s['wall_contacts_per_step'][0]:.3f}",
                          f"{s['finish_rate'][0]:.2f}", f"{s['learn_cpu_seconds'][0]:.1f}"])
    succ = model["success"]
    return "\n".join([
        "# Fig. 7 in MuJoCo: analytical bootstrapping with an estimated model", "", line, "", setup, "",
        f"Expert (optimal in the estimated model, driven in MuJoCo): reward per step {expert['reward_per_step']:.2f}, "
        f"{expert['steps_to_finish']:.1f} steps to the finish, {expert['wall_contacts_per_step']:.3f} wall contacts "
        f"per step, finish rate {expert['finish_rate']:.2f}.", "",
        markdown_table(["method", "n", "seeds", "reward/step (mean ± sd)", "/ expert", "steps", "walls/step",
                        "finish rate", "learn CPU s"], table), "",
        *_targets(summary, expert, rows, line, scale),
        "## What differs from the paper, and why", "",
        "* The model is not given: it is estimated from one-period MuJoCo rollouts (`abstraction.estimate_model`, "
        f"{model['samples_per_pair']} samples per pair; held-out TV {model['holdout_tv_mean']:.3f} against 50 fresh "
        f"rollouts, where an exact model scores {model['holdout_tv_floor_mean']:.3f} and a perfect estimate from as "
        f"many samples {model.get('holdout_tv_floor_estimate_mean', float('nan')):.3f}; TV to the paper's 0.9/0.5 model {model['analytic_tv_mean']:.3f}). "
        f"The physics' acceleration succeeds {succ['low']['success']:.2f} of the time at low speed and "
        f"{succ['high']['success']:.2f} at high speed (paper 0.9 and 0.5), and a wall contact does not reset the "
        "velocity or keep the cell: the car slides along the wall. Wall contacts are therefore cheaper than the "
        "paper's off-roads, and the expert itself touches walls on some steps.",
        "* Evaluation is in MuJoCo, per episode (start at rest in the start cell, end at the finish or after "
        f"{MAX_STEPS} steps), not the paper's 1000 trials of 30 steps with restarts in the discrete model; reward "
        "per step is total reward over steps, so a finishing episode scores (5 (T - 1) + 200) / T. Learned tables "
        "are sampled, so LPAL's stochastic policies (Eq. 12) run as learned. Every method and n of a seed drives "
        "the same seeded episodes, and the expert drives all seeds' episodes, so comparisons across n and "
        "methods are paired on the episodes (`experiments/mujoco/n_gap.py` splits a difference into the "
        "episodes' part and the policies').",
        "* The paper's \"off-roads per step\" is our wall contacts per step (sim's reward-0 event).",
        f"* MMP runs with the learners' defaults{_option_note(line)}: cutting planes and DCA on the regularised loss "
        "of Eqs. 8/17, the regulariser chosen by agreement with the demonstrated actions (`learning.margin`); no "
        "step constant; Eq. 9's margin is 1 on the states no demonstration visits (refitted with 0 there when that "
        "fit is the zero reward). That margin was 0 until session 17, when it became 1 after a probe on the "
        "driving styles (which reads their rewards, not this reproduction's; `results/styles-unvisited-probe.md`); "
        "`results/mujoco-unvisited-0/` is this reproduction with 0.",
        "* Demonstrations are the expert's MuJoCo episodes cut to the paper's 20 steps (racetrack 1). The expert's "
        f"MuJoCo lap takes {expert['steps_to_finish']:.0f} steps, so a demonstration stops before the finish: the "
        "finish feature is never demonstrated (`apprentice race` demonstrates whole episodes instead).",
        "",
        "## Findings", "",
        *_findings(summary, expert, rows, lpal, scale),
        "",
    ])


# The targets the default bootstrapped MMP is held to on this reproduction, per n.
TARGET_FINISH = 0.99
TARGET_RATIO = 0.95


def _zero_weights(r: dict, scale=None) -> bool:
    """Whether a run's weights are the zero reward: exactly, or with ``scale`` (the model's
    :func:`learning.margin.feature_scale`) to the learners' precision
    (:func:`learning.mmp.is_zero_reward` of w s: a reward of 1e-8 ties every action as w = 0 does)."""
    if not r["weights"]:
        return False
    w = np.array([float(x) for x in str(r["weights"]).split()])
    if scale is None or len(scale) != len(w):
        return not np.any(w)
    from learning.mmp import is_zero_reward

    return is_zero_reward(w * scale)


def _option_note(line: str) -> str:
    """The report's clause ", but with `--unvisited-cost X`" when the stamp's command gave the MMP
    learners that option, else nothing."""
    found = re.search(r"--unvisited-cost ([^\s`]+)", line)
    return f", but with `--unvisited-cost {found.group(1)}` (Eq. 9's margin off the demonstrated states)" if found else ""


def _targets(summary: dict, expert: dict, rows: list[dict], line: str = "", scale=None) -> list[str]:
    """Bootstrapped MMP against its targets: finish rate and share of the expert at every n,
    the largest n not below n = 1, no run with w = 0."""
    ns = sorted(n for (m, n) in summary if m == BOOT_MMP)
    if not ns:
        return []
    table, missed = [], []
    for n in ns:
        s = summary[(BOOT_MMP, n)]
        finish, ratio = s["finish_rate"][0], s["reward_per_step"][0] / expert["reward_per_step"]
        runs = [r for r in rows if r["method"] == BOOT_MMP and r["n_trajectories"] == n]
        worst = min(r["finish_rate"] for r in runs)
        ok_f, ok_r = finish >= TARGET_FINISH, ratio >= TARGET_RATIO
        if not (ok_f and ok_r):
            missed.append(n)
        table.append([str(n), str(len(runs)), f"{finish:.3f}", f"{worst:.2f}", "met" if ok_f else "NOT met",
                      f"{ratio:.3f}", "met" if ok_r else "NOT met"])
    from experiments.output import markdown_table

    first, last = summary[(BOOT_MMP, ns[0])]["reward_per_step"][0], summary[(BOOT_MMP, ns[-1])]["reward_per_step"][0]
    runs = [r for r in rows if r["method"] == BOOT_MMP]
    zero = [r for r in runs if _zero_weights(r, scale)]
    lines = [
        "## Targets (bootstrapped MMP, the learners' default" + (", here with an option" if _option_note(line) else "")
        + ")", "",
        f"Finish rate >= {TARGET_FINISH} (mean over seeds) and >= {TARGET_RATIO} of the expert's reward per step at "
        f"every n; n = {ns[-1]} not below n = {ns[0]}; no run with w = 0.", "",
        markdown_table(["n", "seeds", "finish rate (mean)", "worst seed's", f">= {TARGET_FINISH}", "/ expert",
                        f">= {TARGET_RATIO}"], table), "",
        "* Every n: " + ("met." if not missed else "NOT met at n = " + ", ".join(str(n) for n in missed) + "."),
    ]
    if len(ns) > 1:
        lines.append(f"* n = {ns[-1]} ({last:.2f} per step) not below n = {ns[0]} ({first:.2f}): "
                     + ("met" if last >= first else f"NOT met ({last - first:+.2f} per step)")
                     + _paired(rows, ns[0], ns[-1]) + ".")
    lines += [f"* No run with w = 0 (to the learners' precision, `learning.mmp.ZERO_REWARD`): "
              + ("met" if not zero else "NOT met") + f" ({len(zero)} of {len(runs)} runs).", ""]
    return lines


def _findings(summary: dict, expert: dict, rows: list[dict], lpal: str | None = None, scale=None) -> list[str]:
    """Data-driven remarks on the table (which claims of section 7.6 carry over to MuJoCo)."""
    def ratio(key: str, n: int) -> float:
        return summary[(key, n)]["reward_per_step"][0] / expert["reward_per_step"] if (key, n) in summary else float("nan")

    ns = sorted({n for (_, n) in summary})
    out = []
    if (BOOT_MMP, 1) in summary and (MC_MMP, 1) in summary:
        out.append(f"* One demonstration: bootstrapped MMP reaches {ratio(BOOT_MMP, 1):.3f} of the expert's "
                   f"reward per step, Monte Carlo MMP {ratio(MC_MMP, 1):.3f} (paper: bootstrapped MMP near "
                   "optimal, Monte Carlo MMP clearly below). Over n = " + ", ".join(str(n) for n in ns) +
                   ": bootstrapped " + ", ".join(f"{ratio(BOOT_MMP, n):.2f}" for n in ns) +
                   "; Monte Carlo " + ", ".join(f"{ratio(MC_MMP, n):.2f}" for n in ns) + ".")
    if (BOOT_LPAL, 1) in summary:
        s1 = summary[(BOOT_LPAL, 1)]
        walls, finish = s1["wall_contacts_per_step"][0], s1["finish_rate"][0]
        how = ("it hits walls far more than the expert, as the paper's LPAL maximises the off-road feature"
               if walls > 2 * expert["wall_contacts_per_step"] else
               "it rarely finishes: its bounds v^E_i (Eq. 19) are each the best count of one feature alone, so no "
               "policy comes near all three and the LP trades the finish for on-road steps")
        out.append(f"* Bootstrapped LPAL fails as in the paper ({ratio(BOOT_LPAL, 1):.2f} of the expert at "
                   f"n = 1, {walls:.2f} wall contacts per step, finish rate {finish:.2f}): {how}.")
        if lpal:
            out.append(lpal)
    if (MC_LPAL, 1) in summary and ratio(MC_LPAL, 1) >= 0.8:
        out.append(f"* Monte Carlo LPAL does not fail here ({ratio(MC_LPAL, 1):.2f} of the expert at n = 1): the "
                   "paper's LPAL failure does not carry over. Not isolated; one candidate: the MuJoCo expert touches "
                   f"walls on {expert['wall_contacts_per_step']:.0%} of its steps, so the demonstrated off-road count "
                   "is high and beating it on every feature does not require hitting walls.")
    elif (MC_LPAL, 1) in summary:
        out.append(f"* Monte Carlo LPAL fails here too ({ratio(MC_LPAL, 1):.2f} of the expert at n = 1, finish rate "
                   f"{summary[(MC_LPAL, 1)]['finish_rate'][0]:.2f}).")
    labels = {e.key: e.label[:1].upper() + e.label[1:] for e in METHODS}
    for key, label in ((k, labels[k]) for k in (BOOT_MMP, MC_MMP) if k in labels):
        seq = [ratio(key, n) for n in ns if (key, n) in summary]
        if len(seq) > 1:
            steady = all(b >= a for a, b in zip(seq, seq[1:]))
            out.append(f"* {label} over n = {ns[0]}..{ns[-1]}: {min(seq):.3f} to {max(seq):.3f} of the expert, "
                       + ("non-decreasing in n." if steady else "not monotone in n") +
                       ("" if steady else f" (the largest drop between consecutive n: "
                        f"{max(a - b for a, b in zip(seq, seq[1:])):.3f})."))
    import learning

    for entry in (e for e in reversed(METHODS) if e.method.learner in (learning.mmp, learning.bootstrapped_mmp)):
        key, label = entry.key, entry.label
        runs = [r for r in rows if r["method"] == key]
        stuck = [r for r in runs if _zero_weights(r, scale)]
        if runs:
            fails = [r for r in runs if r["finish_rate"] < 0.5]
            both = sum(1 for r in fails if r in stuck)
            text = (f"* {label}: {len(fails)} of {len(runs)} runs finish less than half their episodes; "
                    + (f"{both} of them returned w = 0, whose greedy policy stands still" if both else
                       "none of them returned w = 0"))
            walls = [r for r in fails if r not in stuck and _prefers_walls(r)]
            if walls:
                text += (f"; {len(walls)} learned a larger weight on off-road steps than on on-road steps, so "
                         "their tables seek wall contacts")
            out.append(text + ".")
    return out


def _paired(rows: list[dict], n0: int, n1: int) -> str:
    """Bootstrapped MMP's per-seed paired difference in reward per step, n1 minus n0, with a 95 %
    t interval (empty with fewer than two seeds at both)."""
    from experiments.paired import paired

    at = {n: {r["seed"]: r["reward_per_step"] for r in rows if r["method"] == BOOT_MMP and r["n_trajectories"] == n}
          for n in (n0, n1)}
    if len(set(at[n0]) & set(at[n1])) < 2:
        return ""
    p = paired(at[n1], at[n0])
    return (f"; paired over {len(p.seeds)} seeds: {p.mean:+.2f} per step, 95 % interval [{p.low:+.2f}, "
            f"{p.high:+.2f}]" + (" (includes 0)" if p.low <= 0 <= p.high else ""))


def _prefers_walls(r: dict) -> bool:
    """Whether a run's learned weights (on-road, off-road, finish) put off-road above on-road."""
    w = [float(x) for x in str(r["weights"]).split()]
    return len(w) >= 2 and w[1] > w[0]


def reproduce(args: argparse.Namespace) -> int:
    from experiments.output import atomic_write_text, stamp

    from experiments.argtypes import preset
    from experiments.preflight import check_output_dir

    if getattr(args, "from_csv", None):
        return render(args)
    given = {k: getattr(args, k) for k in FULL}  # explicit flags beat --quick
    seeds, n_max, episodes = (preset(given[k], args.quick, QUICK[k], FULL[k]) for k in FULL)
    if seeds < 1 or n_max < 1 or episodes < 1:
        raise ValueError("--seeds, --max-trajectories and --episodes must be >= 1")
    args.out = check_output_dir(output_dir(args.out, quick=args.quick, name="mujoco"), "--out")
    keys = tuple(e.key for e in METHODS)
    if args.methods:
        unknown = set(args.methods) - set(keys)
        if unknown:
            raise ValueError(f"unknown Fig. 7 method(s) {sorted(unknown)}; choose from {list(keys)}")
        keys = tuple(args.methods)
    from experiments.commands.backend import backend_flags, executor_from

    jobs = args.jobs or min(2, os.cpu_count() or 1)
    executor = executor_from(args, args.jobs if args.backend == "ray" else jobs)
    t0 = time.perf_counter()
    # Estimate (or load) once, before the workers: they load it from the shared cache.
    _, _, _, model_report, _ = _setup(args.track, args.samples, executor if executor.parallel else None)
    unvisited_cost = getattr(args, "unvisited_cost", None)
    groups = [(args.track, args.samples, s, n, n_max, episodes, keys, unvisited_cost)
              for s in range(seeds) for n in range(1, n_max + 1)]
    command = "apprentice reproduce mujoco" + (" --quick" if args.quick else "")
    for flag, key, value in (("--seeds", "seeds", seeds), ("--max-trajectories", "max_trajectories", n_max),
                             ("--episodes", "episodes", episodes)):
        if not args.quick or given[key] is not None:
            command += f" {flag} {value}"
    if args.track != "racetrack-1":
        command += f" --track {args.track}"
    if args.methods:
        command += " --methods " + " ".join(keys)
    if unvisited_cost is not None:
        command += f" --unvisited-cost {unvisited_cost}"
    if not args.quick and Path(args.out).resolve() != COMMITTED.resolve():
        command += f" --out {args.out}"  # the stamp must regenerate this file, not results/mujoco.md
    command += backend_flags(args)
    line = stamp(command)
    expert = _expert_row(args.track, args.samples, episodes, seeds)

    def setup_line() -> str:
        return (f"Setup: {args.track}; {seeds} seed(s); n = 1..{n_max} demonstrations of "
                f"{DEMO_LENGTH.get(args.track, 20)} steps; {episodes} MuJoCo episodes per learned policy; model "
                f"{args.samples} rollouts per pair; wall time {time.perf_counter() - t0:.0f} s on {executor.describe()}.")

    finished: dict[int, list[dict]] = {}
    partial = args.out / PARTIAL

    def done(i: int, out: list[dict]) -> None:
        # every finished group is kept on disk (atomically), so a run stopped early can still be
        # rendered, labelled partial, with --from-csv
        finished[i] = out
        print(f"\rmujoco: {len(finished)}/{len(groups)} (seed, n) groups, {time.perf_counter() - t0:.0f} s", end="",
              file=sys.stderr, flush=True)
        if len(finished) < len(groups):
            got = [r for k in sorted(finished) for r in finished[k]] + [expert]
            atomic_write_text(partial, to_csv(got, line + "\n# " + setup_line() + f"\n# {PARTIAL_MARK} "
                                              f"{len(finished)} of the command's {len(groups)} (seed, n) groups finished"))

    rows: list[dict] = []
    for out in executor.map(_group, groups, done):  # rows in group order, whatever finished first
        rows.extend(out)
    print(file=sys.stderr)
    rows.append(expert)
    setup = setup_line()
    # the setup line rides in the CSV header, so --from-csv can render the same report
    atomic_write_text(args.out / "mujoco.csv", to_csv(rows, line + "\n# " + setup))
    partial.unlink(missing_ok=True)
    print(f"wrote {args.out / 'mujoco.csv'}")
    return _write_report(rows, args.track, args.samples, line, setup, args.out, keys)


def _lpal_text(track: str, samples: int, n_max: int) -> str:
    """The bootstrapped-LPAL explanation, measured on seed 0's demonstrations at n = 1 and n_max."""
    from experiments.mujoco.lpal_failure import lpal_counts, lpal_finding

    _, _, mdp, _, expert = _setup(track, samples)
    demos = _demos(track, samples, 0, n_max)
    counts = [lpal_counts(mdp, demos[:n], expert) for n in sorted({1, n_max})]
    return lpal_finding(counts, f"this run's estimated model and seed 0's demonstrations")


def _write_report(rows: list[dict], track: str, samples: int, line: str, setup: str, out: Path, keys) -> int:
    from experiments.output import atomic_write_bytes, atomic_write_text

    from learning.margin import feature_scale

    _, _, mdp, model_report, _ = _setup(track, samples)
    n_max = max(int(r["n_trajectories"]) for r in rows if r["method"] != "expert")
    lpal = _lpal_text(track, samples, n_max) if BOOT_LPAL in keys else None
    atomic_write_bytes(out / "mujoco.png", plot(rows, track))
    text = report(rows, track, line, setup, model_report.summary(), lpal, feature_scale(mdp))
    atomic_write_text(out / "mujoco.md", text)
    print(text)
    print(f"wrote {out / 'mujoco.png'}, {out / 'mujoco.md'}")
    return 0


INT_FIELDS = ("seed", "n_trajectories")
PARTIAL = "mujoco.partial.csv"  # the finished groups of a run still going (removed when it ends)
PARTIAL_MARK = "Partial run:"
TEXT_FIELDS = ("track", "method", "label", "weights")


def read_rows(path: Path) -> tuple[list[dict], list[str]]:
    """The rows of a ``mujoco.csv`` and its ``#`` header lines (provenance, setup)."""
    import csv

    lines = Path(path).read_text().splitlines()
    header = [ln[2:] for ln in lines if ln.startswith("# ")]
    body = [ln for ln in lines if not ln.startswith("#")]
    rows = []
    for i, r in enumerate(csv.DictReader(body)):
        missing = [f for f in FIELDS if f not in r]
        if missing:
            raise ValueError(f"{path}: not a mujoco.csv (columns {missing} missing)")
        try:
            rows.append({k: (v if k in TEXT_FIELDS or v == "" else int(v) if k in INT_FIELDS else float(v))
                         for k, v in r.items()})
        except ValueError as e:
            raise ValueError(f"{path}: row {i + 1}: {e}") from None
    if not any(r["method"] == "expert" for r in rows):
        raise ValueError(f"{path}: no expert row")
    return rows, header


def render(args: argparse.Namespace) -> int:
    """``--from-csv``: rewrite mujoco.md and mujoco.png from a finished run's CSV (no learning, no
    MuJoCo episodes; the model comes from the cache, the LPAL explanation is recomputed)."""
    from experiments.preflight import check_input_file, check_output_dir

    path = Path(args.from_csv)
    check_input_file(path, "--from-csv")
    rows, header = read_rows(path)
    out = check_output_dir(Path(args.out) if args.out else path.parent, "--out")
    line = header[0] if header else "_Provenance not recorded in the CSV._"
    tracks = {r["track"] for r in rows}
    if len(tracks) != 1:
        raise ValueError(f"{path}: rows from more than one track: {sorted(tracks)}")
    track = tracks.pop()
    samples = args.samples
    if len(header) > 1:
        setup = header[1]
        recorded = re.search(r"model (\d+) rollouts per pair", setup)
        samples = int(recorded.group(1)) if recorded else samples  # the run's model, not the flag's default
    else:
        learned = [r for r in rows if r["method"] != "expert"]
        setup = (f"Setup: {track}; {len({r['seed'] for r in learned})} seed(s); n = 1..{max(r['n_trajectories'] for r in learned)} "
                 f"demonstrations of {DEMO_LENGTH.get(track, 20)} steps; model {samples} rollouts per pair; "
                 "episodes per policy and wall time as in the command above (not recorded in the CSV).")
    import datetime as _dt

    note = next((h for h in header if h.startswith(PARTIAL_MARK)), None)
    if note:
        seeds_done = sorted({r["seed"] for r in rows if r["method"] != "expert"})
        setup += (f" **{note} before the run was stopped; the tables below hold seeds "
                  f"{', '.join(str(x) for x in seeds_done)}, not the command's full grid.**")
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    line += f" _Report rendered from its CSV by `apprentice reproduce mujoco --from-csv {path}` on {now}._"
    keys = {r["method"] for r in rows}
    return _write_report(rows, track, samples, line, setup, out, keys)
