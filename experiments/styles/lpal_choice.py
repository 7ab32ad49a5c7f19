"""Which optimal occupancy LPAL returns, by route and by choice rule: an ablation.

``python -m experiments.styles.lpal_choice [--seeds N] [--n N] [--output FILE]``: on the
discrete racetrack-1 with the rich basis, Monte Carlo and bootstrapped LPAL from the
demonstrations of ``apprentice reproduce styles`` (seeds 0..N-1, the first n of a draw of 10, as
in results/styles-racetrack and results/styles-racetrack-grid), each solved by column
generation and by Clarabel's whole LP, once with the default ``select="solver"`` (the route's
own optimum) and once with ``select="spread"`` (the least-norm occupancy of the optimal face,
the same whatever the route). Every cell is the learned policy's exact value under the style's
true weights over the demonstrator's; the margins of the two routes agree to the solvers'
tolerance, so any difference between the "solver" columns is the choice among optimal
occupancies, not the optimum. It uses the true reward to score, never to choose.
"""

from __future__ import annotations

import argparse
import sys
import warnings

import numpy as np

import learning
import models
from experiments.argtypes import positive_int
from experiments import registry
from experiments.cli import run_interruptible
from experiments.output import diagnostic_report_status, markdown_table
from experiments.preflight import check_output_file
from experiments.styles.demonstrator import style_domain, style_plan
from experiments.styles.reproduce import DEMO_SEED
from learning.domains.racetrack import racetrack
from learning.domains.racetrack_styles import load_style, style_names

VARIANTS = (("columns", "solver"), ("clarabel", "solver"), ("columns", "spread"), ("clarabel", "spread"))
LEARNERS = tuple((m.label, m.learner) for m in (registry.LPAL, registry.BOOTSTRAPPED_LPAL))
DRAW = 10  # demonstrations drawn per seed, as reproduce styles draws them for n up to 10


def ratios(seeds: int, n: int, length: int = 20) -> list[list[str]]:
    """One row per (style, seed, learner): the largest margin difference between the routes and
    the four variants' ratios to the demonstrator."""
    base = racetrack(models.load_track("racetrack-1"))
    rows = []
    for name in style_names():
        dom = style_domain(base, load_style(name))
        plan = style_plan(dom)
        best = learning.policy_value(dom.mdp, plan, dom.weights)
        for seed in range(seeds):
            demos = learning.sample_trajectories(dom.mdp, plan, max(DRAW, n), length, seed=DEMO_SEED + seed)[:n]
            for label, learner in LEARNERS:
                cells, margins = [], []
                for solver, select in VARIANTS:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", learning.TrustWarning)
                        out = learner(dom.mdp, demos, solver=solver, select=select)
                    margins.append(out.info["margin"])
                    cells.append(f"{learning.policy_value(dom.mdp, out.policy, dom.weights) / best:.3f}")
                rows.append([name, str(seed), label, f"{max(margins) - min(margins):.1e}", *cells])
    return rows


def means(rows: list[list[str]]) -> list[list[str]]:
    """Mean ratio per (style, learner) and variant over the seeds."""
    out = []
    keys = list(dict.fromkeys((r[0], r[2]) for r in rows))
    for style, label in keys:
        sel = np.array([[float(c) for c in r[4:]] for r in rows if (r[0], r[2]) == (style, label)])
        out.append([style, label, str(len(sel)), *(f"{m:.3f}" for m in sel.mean(axis=0))])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.styles.lpal_choice", description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=positive_int, default=5, help="demonstration seeds per style (default 5)")
    ap.add_argument("--n", type=positive_int, default=1, help="demonstrations per seed (default 1)")
    ap.add_argument("--output", default=None, help="write the tables to this markdown file")
    args = ap.parse_args(argv)
    if args.output:
        try:  # before minutes of LPs, not after
            check_output_file(args.output, "--output")
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    rows, status = run_interruptible(lambda: ratios(args.seeds, args.n))  # stopped, nothing has been written
    if status:
        return status
    head = [f"{solver}, {select}" for solver, select in VARIANTS]
    table = ("Mean over the seeds (ratio to the demonstrator):\n\n"
             + markdown_table(["style", "learner", "seeds", *head], means(rows))
             + "\n\nPer run (margin spread: the largest minus the smallest margin of the four solves):\n\n"
             + markdown_table(["style", "seed", "learner", "margin spread", *head], rows))
    return diagnostic_report_status("experiments.styles.lpal_choice", "LPAL's optimal occupancy by route and "
                                    "choice rule (ablation)", __doc__, table, argv, args.output)


if __name__ == "__main__":
    sys.exit(main())
