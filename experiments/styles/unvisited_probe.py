"""How Eq. 9's margin off the demonstrated states changes the MMP learners in MuJoCo (a probe).

``python -m experiments.styles.unvisited_probe [--costs 0 1] [--cases STYLE:SEED:N ...] [--output FILE]``:
for each case (a style, a seed and n of ``apprentice reproduce styles --settings mujoco``: the
same tracker demonstrations, discretised), bootstrapped and Monte Carlo MMP are fitted with each
``unvisited_cost`` (the margin l of Eq. 9 on states no demonstration visits), and each fit's
greedy policy is rated in the estimated model under the style's *true* reward (over the style
plan's value), beside its agreement with the demonstrated actions, its regulariser and exact
plans. This is the probe that found the option (session 16, on the six cases of its default
``--cases``, seeds of the committed runs): it reads the hidden style reward, so it chose no
default and is no evidence for one; the reproductions with ``--unvisited-cost`` are.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings

import numpy as np

CASES = ("keep-right:0:1", "cautious:1:1", "cautious:2:1", "keep-right:1:1", "racer:2:1", "cautious:0:10")


def _case(text: str) -> tuple[str, int, int]:
    try:
        style, seed, n = text.split(":")
        return style, int(seed), int(n)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a case is STYLE:SEED:N (e.g. racer:2:1), got {text!r}") from None


def probe(cases, costs, track: str = "racetrack-1") -> list[list]:
    import learning
    from experiments.styles.reproduce import MujocoStyle
    from learning.domains.racetrack_styles import load_style

    settings, rows = {}, []
    for style, seed, n in cases:
        if style not in settings:
            settings[style] = MujocoStyle(track, load_style(style), samples=20, demonstrator="tracker", episodes=20)
        m = settings[style]
        # reproduce styles draws a seed's demonstrations together, up to its largest n (10 in the grids)
        pairs = m.seed_demonstrations(seed, max(10, n))[1][:n]
        mdp, weights = m.dom.mdp, np.asarray(m.dom.weights, float)
        best = learning.policy_value(mdp, m.plan, weights)
        for learner in (learning.bootstrapped_mmp, learning.mmp):
            for cost in costs:
                c0 = time.process_time()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", learning.TrustWarning)
                    out = learner(mdp, pairs, unvisited_cost=cost)
                rows.append([style, seed, n, out.info["method"], cost,
                             f"{learning.policy_value(mdp, out.policy, weights) / best:.3f}",
                             f"{out.trust.agreement:.2f}", f"{out.info['rho']:g}", out.info["plans"],
                             f"{time.process_time() - c0:.0f}"])
    for m in settings.values():
        m.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    from experiments.output import diagnostic_report_status, markdown_table

    ap = argparse.ArgumentParser(prog="python -m experiments.styles.unvisited_probe", description=__doc__.splitlines()[0])
    ap.add_argument("--costs", nargs="+", type=float, default=[0.0, 1.0], help="unvisited costs to fit (default 0 1)")
    ap.add_argument("--cases", nargs="+", type=_case, default=[_case(c) for c in CASES],
                    help=f"STYLE:SEED:N cases (default {' '.join(CASES)})")
    ap.add_argument("--track", default="racetrack-1", help="track (default racetrack-1)")
    ap.add_argument("--output", default=None, help="write the table to this markdown file")
    args = ap.parse_args(argv)
    from learning.domains.racetrack_styles import load_style

    try:
        for style, _, n in args.cases:
            load_style(style)
            if n < 1:
                raise ValueError(f"n must be >= 1, got {n}")
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    rows = probe(args.cases, args.costs, args.track)
    table = markdown_table(["style", "seed", "n", "learner", "unvisited cost", "style value in the model / plan's",
                            "agreement with the demonstrated actions", "rho", "exact plans", "CPU s"], rows)
    return diagnostic_report_status("experiments.styles.unvisited_probe", "Eq. 9's margin off the demonstrations (probe)",
                                    __doc__, table, argv, args.output)


if __name__ == "__main__":
    sys.exit(main())
