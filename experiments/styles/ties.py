"""How many demonstrated actions does the style's own reward leave tied? A diagnostic.

``python -m experiments.styles.ties [--seeds N] [--output FILE]``: for the one 20-step
demonstration per seed of :mod:`experiments.styles.basins`, the number of demonstrated steps
whose action the style's true reward does not strictly prefer: another action's Q is within
1e-9 of max |Q| of it, or above. The demonstrator is the style's optimal policy, so for it these
are ties.
Eq. 9's margin charges every deviation from a demonstrated action, so at a tied step even
the true reward, at any scale, pays the margin: Eq. 17's hinge cannot vanish at the truth, and
other rewards that break the tie towards the demonstrated action fit the demonstration better
than the style does. It uses the true reward, so it explains and chooses nothing.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import models
from experiments.output import diagnostic_report_status, markdown_table
from experiments.styles.basins import one_demonstration
from experiments.styles.demonstrator import style_domain, style_plan
from learning.domains.racetrack import racetrack
from learning.domains.racetrack_styles import load_style, style_names
from learning.planning import solve
from learning.trust import TIE_TOL


def tied_actions(mdp, weights, demo: np.ndarray) -> np.ndarray:
    """(steps, A) bool: the other actions b of each demonstrated step (s, a) with
    Q(s, b) >= Q(s, a) - TIE_TOL max |Q| under ``weights`` (tied, or better than a)."""
    Q = solve(mdp, weights).Q.reshape(mdp.n_states, mdp.n_actions)
    tol = TIE_TOL * float(np.abs(Q).max())
    s, a = demo[:, 0], demo[:, 1]
    tied = Q[s] >= (Q[s, a] - tol)[:, None]
    tied[np.arange(len(s)), a] = False
    return tied


def tied_steps(mdp, weights, demo: np.ndarray) -> int:
    """Demonstrated steps (s, a) with max_{b != a} Q(s, b) >= Q(s, a) - TIE_TOL max |Q| under ``weights``
    (ties, or a worse demonstrated action)."""
    return int(np.count_nonzero(tied_actions(mdp, weights, demo).any(axis=1)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.styles.ties", description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="demonstration seeds 0..N-1 (default 3)")
    ap.add_argument("--output", default=None, help="write the table to this markdown file")
    args = ap.parse_args(argv)
    base = racetrack(models.load_track("racetrack-1"))
    rows = []
    for name in style_names():
        dom = style_domain(base, load_style(name))
        plan = style_plan(dom)
        for seed in range(args.seeds):
            demo = np.asarray(one_demonstration(dom.mdp, plan, seed)[0])
            rows.append([name, str(seed), str(len(demo)), str(tied_steps(dom.mdp, dom.weights, demo))])
    table = markdown_table(["style", "seed", "demonstrated steps", "tied under the true reward"], rows)
    return diagnostic_report_status("experiments.styles.ties", "Demonstrated actions the style's own reward leaves tied (diagnostic)", __doc__,
                                    table, argv, args.output)


if __name__ == "__main__":
    sys.exit(main())
