"""What a short demonstration shows of a style: does the demonstrator reach the finish in it?

``python -m experiments.styles.coverage [--track racetrack-1]``: for each style on the discrete
racetrack (and the paper's expert), the exact probability that the style's optimal policy (the demonstrator of
``reproduce styles --settings racetrack``) crosses the finish line within one demonstration of
the section 7.5 length (20 steps on racetrack-1), and its expected steps to the finish
(``learning.domains.racetrack_metrics.race_metrics`` over 200 steps). A demonstration that
ends before the finish shows no finish count to Monte Carlo MMP (Eq. 13) and no finishing
action to bootstrapped MMP (Eq. 17).
"""

from __future__ import annotations

import argparse
import sys

import learning
import models
from experiments.styles.demonstrator import style_domain, style_plan
from learning.domains.racetrack import TRUE_WEIGHTS, racetrack
from learning.domains.racetrack_metrics import PAPER_DEMO_LENGTH, race_metrics
from learning.domains.racetrack_styles import load_style, style_names

HORIZON = 200


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.styles.coverage", description=__doc__.splitlines()[0])
    p.add_argument("--track", default="racetrack-1")
    args = p.parse_args(argv)
    base = racetrack(models.load_track(args.track))
    length = PAPER_DEMO_LENGTH.get(args.track, 20)
    print(f"style | P(finish within {length} steps) | expected steps to the finish ({HORIZON}-step horizon)")
    plans = [(name, style_plan(style_domain(base, load_style(name)))) for name in style_names()]
    plans.append(("paper's expert (5, 0, 200)", learning.plan(base.mdp, TRUE_WEIGHTS)))
    for name, plan in plans:
        short, long = race_metrics(base, plan, length), race_metrics(base, plan, HORIZON)
        print(f"{name} | {short.finish_rate:.3f} | {long.steps_to_finish:.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
