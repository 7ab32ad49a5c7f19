"""Is bootstrapped MMP's style shortfall its objective's or its optimiser's? A diagnostic.

``python -m experiments.styles.basins [--styles ...] [--seeds N] [--jobs J] [--output FILE]``: on
the discrete racetrack-1 with the rich basis, one 20-step demonstration per seed (drawn alone
with the seed of ``apprentice reproduce styles``; that command draws a seed's demonstrations
together, so its n = 1 demonstration is another path), bootstrapped MMP's Eq. 17 fit (:func:`learning.margin.fit`,
the default start) beside the same DCA path started from the style's *true* reward direction
(the expert side linearised at 10 u* / |u*|). The second start uses the hidden truth, so it is a
diagnostic only: nothing here chooses a default or an option. If the true start ends at a lower
objective J (at the same rho) and a higher action agreement than the default fit, the objective
prefers a reward the default start does not reach: the optimiser's basin is (part of) the
shortfall. If it ends no lower, the objective itself does not single out the style from one
demonstration.
"""

from __future__ import annotations

import argparse
import sys
from functools import partial
import time
import warnings

import numpy as np

import learning
import models
from experiments.argtypes import UNVISITED_COSTS, add_unvisited_cost_argument
from experiments.output import diagnostic_report_status, markdown_table
from experiments.styles.demonstrator import style_domain, style_plan
from experiments.styles.reproduce import DEMO_SEED
from learning import margin
from learning.domains.racetrack import racetrack
from learning.domains.racetrack_styles import load_style, style_names
from learning.mmp import DEFAULT_UNVISITED_COST, bootstrapped_inputs, margin_problem
from learning.planning import solve

DEMO_LENGTH = 20


def one_demonstration(mdp, plan, seed: int) -> list:
    """The seed's single demonstration of ``DEMO_LENGTH`` steps, drawn alone (see the module)."""
    return learning.sample_trajectories(mdp, plan, 1, DEMO_LENGTH, seed=DEMO_SEED + seed)


def _problem(mdp, trajs, unvisited_cost: str | None = None) -> margin.MarginProblem:
    """Eq. 17's data exactly as :func:`learning.bootstrapped_mmp` builds it, with Eq. 9's margin off
    the demonstrated states ``unvisited_cost`` (``--unvisited-cost``; None: learning's default
    reading, without its refit of a zero reward, which these diagnostics do not meet)."""
    fixed, v_hat = bootstrapped_inputs(mdp, trajs)
    return margin_problem(mdp, trajs, expert_set="hard", fixed=fixed, v_hat=v_hat, unvisited_cost=_cost(unvisited_cost))


def _cost(unvisited_cost: str | None) -> float:
    """``--unvisited-cost`` as the margin's number (None: learning's default reading)."""
    return DEFAULT_UNVISITED_COST if unvisited_cost is None else float(unvisited_cost)


def _path_from(prob: margin.MarginProblem, lin: tuple) -> margin.Fit:
    """The DCA path of :func:`learning.margin.fit` from one starting linearisation."""
    run, u0 = margin.first_point(prob, lin, margin.RHO_PATH[0])
    return margin._fit_path(run, u0, margin.RHO_PATH, margin.MAX_DCA)


def _row(style, seed, start, fit, mdp, weights, best, cpu) -> list:
    by_rho = {p["rho"]: p for p in fit.path}
    chosen = by_rho[fit.rho]
    ratio = learning.policy_value(mdp, solve(mdp, fit.w).policy, weights) / best
    at = by_rho.get(1e-4)
    return [style, str(seed), start, f"{fit.rho:g}", f"{chosen['agreement']:.2f}",
            "-" if at is None else f"{at['objective']:.5f}", f"{ratio:.3f}", str(fit.plans), f"{cpu:.0f}"]


def _style_rows(name: str, seeds: int, unvisited_cost: str | None = None) -> list[list]:
    """Both starts for each seed's demonstration of one style."""
    warnings.simplefilter("ignore", learning.TrustWarning)
    base = racetrack(models.load_track("racetrack-1"))
    dom = style_domain(base, load_style(name))
    plan = style_plan(dom)
    mdp = dom.mdp
    best = learning.policy_value(mdp, plan, dom.weights)
    rows = []
    for seed in range(seeds):
        trajs = mdp.check_demonstrations(one_demonstration(mdp, plan, seed))
        prob = _problem(mdp, trajs, unvisited_cost)
        true_u = dom.weights * prob.scale
        starts = {"default (demonstrations only)": margin._start(prob),
                  "true reward's direction (diagnostic)": prob.expert(10.0 * true_u / np.linalg.norm(true_u))[1:]}
        for start, lin in starts.items():
            cpu = time.process_time()
            fit = _path_from(prob, lin)
            rows.append(_row(name, seed, start, fit, mdp, dom.weights, best, time.process_time() - cpu))
            print(" | ".join(rows[-1]), flush=True)
    return rows


def style_arguments(prog: str, description: str, *, mmp: str | None = None) -> argparse.ArgumentParser:
    """The options the style diagnostics share: --styles, --seeds, --jobs (one style per worker);
    ``mmp``: also --unvisited-cost, for the diagnostics of the MMP learners ("learner": every
    choice; "fit", one margin problem: 0 or 1)."""
    ap = argparse.ArgumentParser(prog=prog, description=description)
    ap.add_argument("--styles", nargs="+", default=None, help="styles (default: every shipped style)")
    ap.add_argument("--seeds", type=int, default=3, help="demonstration seeds 0..N-1 (default 3)")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes, one style each (default 1)")
    if mmp:
        add_unvisited_cost_argument(ap, UNVISITED_COSTS if mmp == "learner" else ("0", "1"))
    return ap


def rows_per_style(style_rows, args) -> list[list]:
    """``style_rows(name, seeds)`` for every style of ``args``, in ``args.jobs`` worker processes
    (with ``unvisited_cost=`` too when ``args`` has the option)."""
    styles = args.styles or style_names()
    if hasattr(args, "unvisited_cost"):
        style_rows = partial(style_rows, unvisited_cost=args.unvisited_cost)
    if args.jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(min(args.jobs, len(styles))) as pool:
            per_style = list(pool.map(style_rows, styles, [args.seeds] * len(styles)))
    else:
        per_style = [style_rows(name, args.seeds) for name in styles]
    return [r for rs in per_style for r in rs]


def main(argv: list[str] | None = None) -> int:
    ap = style_arguments("python -m experiments.styles.basins", __doc__.splitlines()[0], mmp="fit")
    ap.add_argument("--output", default=None, help="write the table to this markdown file")
    args = ap.parse_args(argv)
    rows = rows_per_style(_style_rows, args)
    table = markdown_table(["style", "seed", "start", "rho chosen", "action agreement", "J at rho = 1e-4",
                            "ratio to the demonstrator", "exact plans", "CPU s"], rows)
    return diagnostic_report_status("experiments.styles.basins", "Bootstrapped MMP's basins on the style rewards (diagnostic)", __doc__,
                                    table, argv, args.output)


if __name__ == "__main__":
    sys.exit(main())
