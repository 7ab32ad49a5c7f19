"""Why bootstrapped MMP earns less per step at n = 10 than at n = 1 in ``reproduce mujoco``.

Reruns single cells of the MuJoCo grid (:mod:`experiments.mujoco.figure`: the same estimated
model, demonstrations, learner and run seeds, so the learned tables and their MuJoCo
episodes are those of ``results/mujoco.csv``) and drives the expert table over the same
seeded episodes beside each learned one (common random numbers). Per seed and n it measures:

* the learned table's MuJoCo reward per step, steps to the finish, wall contacts per step and
  finish rate, and the expert's on the same episodes;
* the feature expectations (Eq. 6 with the race's features: on-road steps, wall contacts,
  finish; gamma 0.99) of both, in MuJoCo (discounted counts averaged over the episodes) and in
  the estimated model (exact), and their distance to the expert's;
* the share of the states the learned table visits in MuJoCo where it acts otherwise than
  the expert table.

Run: ``python -m experiments.mujoco.n_gap --seeds 10 --n 1 10 --episodes 20 --output FILE``
(one process; writes a Markdown section, atomically).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from experiments import registry
from experiments.output import atomic_write_text, markdown_table, stamp
from experiments.paired import paired

GAMMA = 0.99
GRID_MAX = 10  # the grid's --max-trajectories: its demonstrations are the first n of this many
FEATURES = ("on-road", "wall contact", "finish")


def mujoco_features(trajs, gamma: float = GAMMA) -> np.ndarray:
    """(3,) discounted counts of (on-road step, wall contact, finish), averaged over episodes:
    the race's features (:data:`learning.domains.racetrack.FEATURE_NAMES`) as MuJoCo measured them."""
    out = np.zeros(3)
    for t in trajs:
        disc = gamma ** np.arange(t.steps)
        wall = np.asarray(t.wall_contact, dtype=float)
        out += [disc @ (1.0 - wall), disc @ wall, disc @ np.asarray(t.finish, dtype=float)]
    return out / max(len(trajs), 1)


def _episode_figures(trajs) -> dict:
    from experiments.mujoco.figure import _measure

    return _measure(trajs)


def cell(seed: int, n: int, episodes: int, track: str = "racetrack-1", samples: int = 20) -> dict:
    """One (seed, n) cell of the grid for bootstrapped MMP, with the expert on the same episodes."""
    import abstraction
    import learning
    import sim
    from experiments.mujoco import figure

    env, disc, mdp, report, expert = figure._setup(track, samples)
    demos = figure._demos(track, samples, seed, GRID_MAX)[:n]  # as the grid draws them
    ctx = registry.Context(expert_policy=expert, coordinates=report.domain.coordinates)
    t0 = time.process_time()
    learned = registry.BOOTSTRAPPED_MMP.learn(mdp, demos, ctx)
    cpu = time.process_time() - t0
    run_seed = figure.episode_seed(seed)  # the grid's own episodes
    out = {"seed": seed, "n": n, "learn_cpu_seconds": cpu, "weights": [float(x) for x in learned.weights]}
    runs = {}
    for name, policy in (("learned", learned.policy), ("expert", expert)):
        table = abstraction.TablePolicy(policy, disc, mode="sample", seed=run_seed)
        runs[name] = sim.drive(env, table, episodes=episodes, seed=run_seed)
        out[name] = {**_episode_figures(runs[name]), "mujoco_features": mujoco_features(runs[name]).tolist(),
                     "model_features": learning.feature_expectations(mdp, policy).tolist()}
    visited = np.concatenate([disc.states_of(np.asarray(t.states)[:-1]) for t in runs["learned"]])
    out["differs_from_expert"] = float(np.mean(np.argmax(learned.policy[visited], axis=1)
                                               != np.argmax(expert[visited], axis=1)))
    return out


def _mean(rows: list[dict], key) -> float:
    return float(np.mean([key(r) for r in rows]))


def report(rows: list[dict], command: str, episodes: int) -> str:
    """The "n = 10 against n = 1" section: per n, the learned and expert figures on the same
    episodes, feature-expectation distances to the expert, and per-seed paired differences."""
    ns = sorted({r["n"] for r in rows})
    lo, hi = ns[0], ns[-1]
    dist = {"mujoco": lambda r: float(np.linalg.norm(np.subtract(r["learned"]["mujoco_features"],
                                                                 r["expert"]["mujoco_features"]))),
            "model": lambda r: float(np.linalg.norm(np.subtract(r["learned"]["model_features"],
                                                                r["expert"]["model_features"])))}
    table = []
    for n in ns:
        sel = [r for r in rows if r["n"] == n]
        lf = np.mean([r["learned"]["mujoco_features"] for r in sel], axis=0)
        ef = np.mean([r["expert"]["mujoco_features"] for r in sel], axis=0)
        table.append([n, len(sel), f"{_mean(sel, lambda r: r['learned']['reward_per_step']):.2f}",
                      f"{_mean(sel, lambda r: r['expert']['reward_per_step']):.2f}",
                      f"{_mean(sel, lambda r: r['learned']['reward_per_step'] - r['expert']['reward_per_step']):+.2f}",
                      f"{_mean(sel, lambda r: r['learned']['steps_to_finish']):.2f} / "
                      f"{_mean(sel, lambda r: r['expert']['steps_to_finish']):.2f}",
                      f"{_mean(sel, lambda r: r['learned']['wall_contacts_per_step']):.3f} / "
                      f"{_mean(sel, lambda r: r['expert']['wall_contacts_per_step']):.3f}",
                      f"{_mean(sel, lambda r: r['learned']['finish_rate']):.2f}",
                      " ".join(f"{x:+.2f}" for x in lf - ef),
                      f"{_mean(sel, dist['mujoco']):.3f}", f"{_mean(sel, dist['model']):.4f}",
                      f"{_mean(sel, lambda r: r['differs_from_expert']):.2f}"])
    by = {n: {r["seed"]: r for r in rows if r["n"] == n} for n in ns}

    def pair(key) -> str:
        p = paired({s: key(r) for s, r in by[hi].items()}, {s: key(r) for s, r in by[lo].items()})
        return f"{p.interval(2)} (per seed {p.per_seed(2)})"

    margin = lambda r: r["learned"]["reward_per_step"] - r["expert"]["reward_per_step"]  # noqa: E731
    return "\n".join([
        f"## n = {hi} against n = {lo}",
        "",
        stamp(command),
        "",
        f"Bootstrapped MMP, the grid's cells rerun (same model, demonstrations and {episodes} MuJoCo episodes "
        "per table, so the learned rows are those of `results/mujoco.csv`), with the expert table driven "
        "over the same seeded episodes beside each. Feature expectations: discounted (gamma "
        f"{GAMMA}) counts of ({', '.join(FEATURES)}) per episode; 'model' the exact ones (Eq. 6) in the "
        "estimated model from its start state.",
        "",
        markdown_table(["n", "seeds", "learned r/step", "expert r/step (same episodes)", "learned - expert",
                        "steps, learned / expert", "walls/step, learned / expert", "learned finish",
                        "MuJoCo features, learned - expert", "distance to expert, MuJoCo",
                        "distance to expert, model", "visited states acting otherwise than the expert"], table),
        "",
        f"Paired over seeds, n = {hi} minus n = {lo}: learned reward per step {pair(lambda r: r['learned']['reward_per_step'])}; "
        f"the expert table itself on the two n's episodes "
        f"{pair(lambda r: r['expert']['reward_per_step'])}; "
        f"learned minus expert on the same episodes {pair(margin)}; distance to the expert's feature "
        f"expectations in MuJoCo {pair(dist['mujoco'])}, in the model {pair(dist['model'])}.",
    ])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.mujoco.n_gap", description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0..SEEDS-1 of the grid")
    parser.add_argument("--n", type=int, nargs="+", default=[1, 10], help="numbers of demonstrations")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--output", type=Path, required=True,
                        help="Markdown file to write (the measured rows beside it, as OUTPUT with .json)")
    parser.add_argument("--rows", type=Path, help="rewrite the section from rows a previous run saved (no rerun)")
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.episodes < 1 or min(args.n) < 1 or max(args.n) > 10:
        parser.error("--seeds and --episodes must be >= 1, --n in 1..10 (the grid's demonstrations)")
    command = (f"python -m experiments.mujoco.n_gap --seeds {args.seeds} --n {' '.join(map(str, args.n))} "
               f"--episodes {args.episodes} --output {args.output}")
    if args.rows is not None:
        rows = json.loads(args.rows.read_text())
        text = report(rows, command, args.episodes) + "\n"
        atomic_write_text(args.output, text)
        print(text)
        return 0
    rows = []
    for n in args.n:
        for seed in range(args.seeds):
            rows.append(cell(seed, n, args.episodes))
            r = rows[-1]
            print(f"seed {seed} n={n}: learned {r['learned']['reward_per_step']:.3f} expert "
                  f"{r['expert']['reward_per_step']:.3f} differs {r['differs_from_expert']:.2f}", flush=True)
    text = report(rows, command, args.episodes) + "\n"
    atomic_write_text(args.output, text)
    atomic_write_text(args.output.with_suffix(".json"), json.dumps(rows, indent=1) + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
