"""Ablation: the rich basis with and without its progress-segment features, on the discrete racetrack.

An ablation that explains a failure, not a tuning step: it scores learned policies by the
style's TRUE return, which a user does not have, so its outcome must not choose the default
basis. The question it answers: does a 20-step demonstration fail on the rich basis because
the 15 ``speed ... in segment j`` columns (no style weighs them) let the learner read a
demonstration that stops early on the track as "stay in the early segments"?

For each style and seed: one demonstration of ``--length`` steps from the style's optimal
policy (sampled as ``reproduce styles`` samples it), bootstrapped and Monte Carlo MMP learn on
the full 32-feature basis and on the same basis without the segment columns (the style's
true weights are unchanged: it gives those columns weight 0), and each policy's exact style
value is divided by the demonstrator's. Differences are paired by seed (same demonstration).

Run: ``python -m experiments.styles.segment_ablation --seeds 3 --output results/styles-segment-ablation.md``
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from experiments import registry  # (and one BLAS thread before numpy's first use in the workers)
from experiments.output import atomic_write_text, markdown_table, stamp
from experiments.paired import paired

LEARNERS = (registry.BOOTSTRAPPED_MMP, registry.MMP)
BASES = ("rich (32)", "rich without segments (17)")


def _segment_free(domain):
    """``domain`` with the progress-segment columns of its rich features dropped."""
    import learning
    from learning.domains.racetrack_features import rich_feature_names

    names = rich_feature_names()
    keep = [i for i, name in enumerate(names) if " in segment " not in name]
    w = np.asarray(domain.weights, dtype=float)
    if np.any(np.delete(w, keep) != 0):
        raise ValueError("the style weighs a segment feature: dropping them would change its reward")
    mdp = domain.mdp
    return domain._replace(mdp=learning.MDP(mdp.T, mdp.F[:, keep], mdp.initial, mdp.gamma, n_actions=mdp.n_actions),
                           weights=w[keep])


def _task(args) -> list[dict]:
    import learning
    import models
    from experiments.styles.demonstrator import style_domain, style_plan
    from experiments.styles.reproduce import DEMO_SEED, _learn
    from learning.domains.racetrack import racetrack
    from learning.domains.racetrack_styles import load_style

    style_name, seed, length, n_sampled = args
    full = style_domain(racetrack(models.load_track("racetrack-1")), load_style(style_name))
    plan = style_plan(full)
    best = learning.policy_value(full.mdp, plan, full.weights)
    demos = learning.sample_trajectories(full.mdp, plan, n_sampled, length, seed=DEMO_SEED + seed)[:1]
    rows = []
    for basis, dom in zip(BASES, (full, _segment_free(full))):
        for m in LEARNERS:
            policy, _, cpu, warned = _learn(m.name, dom.mdp, demos, registry.Context(plan, dom.coordinates))
            rows.append({"style": style_name, "seed": seed, "basis": basis, "learner": m.name,
                         "ratio": learning.policy_value(dom.mdp, policy, dom.weights) / best, "cpu": cpu,
                         "warned": bool(warned)})
    return rows


def report(rows: list[dict], command: str, length: int) -> str:
    styles = list(dict.fromkeys(r["style"] for r in rows))
    table, pairs = [], []
    for style in styles:
        for m in LEARNERS:
            by = {b: {r["seed"]: r for r in rows if r["style"] == style and r["learner"] == m.name and r["basis"] == b}
                  for b in BASES}
            cells = [f"{np.mean([r['ratio'] for r in by[b].values()]):.3f} ± {np.std([r['ratio'] for r in by[b].values()]):.3f}"
                     f" ({sum(r['warned'] for r in by[b].values())} warned)" for b in BASES]
            p = paired({s: r["ratio"] for s, r in by[BASES[1]].items()}, {s: r["ratio"] for s, r in by[BASES[0]].items()})
            cpu = [f"{np.mean([r['cpu'] for r in by[b].values()]):.1f}" for b in BASES]
            table.append([style, m.label, *cells, p.interval(3), " / ".join(cpu)])
    seeds = len({r["seed"] for r in rows})
    return "\n".join([
        "# Ablation: the rich basis without its progress-segment features (discrete racetrack-1)", "",
        stamp(command), "",
        f"One demonstration of {length} steps per seed ({seeds} seeds) from each style's optimal policy; the "
        "ratio is the learned policy's exact style value over the demonstrator's (mean ± sd over seeds; "
        "'warned': runs whose learner emitted a TrustWarning). The segment columns carry weight 0 in every "
        "style, so both bases hold the same true reward. **This scores by the true reward, which a user does "
        "not have: it explains a failure and chooses nothing**; the default basis is unchanged.", "",
        markdown_table(["style", "learner", *[f"ratio, {b}" for b in BASES],
                        "without minus with segments, paired [95 % interval]", "CPU s (with / without)"], table),
        ""])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.styles.segment_ablation",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--length", type=int, default=20, help="demonstration steps (reproduce styles' default: 20)")
    parser.add_argument("--styles", nargs="+", default=["cautious", "keep-right", "racer"])
    parser.add_argument("--sampled", type=int, default=10,
                        help="trajectories drawn per seed before the first is kept (reproduce styles draws max n)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--output", type=Path, required=True)
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.length < 1 or args.jobs < 1 or args.sampled < 1:
        parser.error("--seeds, --length, --sampled and --jobs must be >= 1")
    command = (f"python -m experiments.styles.segment_ablation --seeds {args.seeds} --length {args.length} "
               f"--styles {' '.join(args.styles)} --output {args.output}")
    tasks = [(s, seed, args.length, args.sampled) for s in args.styles for seed in range(args.seeds)]
    rows: list[dict] = []
    with ProcessPoolExecutor(args.jobs) as pool:
        for out in pool.map(_task, tasks):
            rows.extend(out)
            print(" ".join(f"{r['style']}/{r['seed']}/{r['basis'][:6]}/{r['learner']}={r['ratio']:.3f}" for r in out),
                  flush=True)
    text = report(rows, command, args.length)
    atomic_write_text(args.output, text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
