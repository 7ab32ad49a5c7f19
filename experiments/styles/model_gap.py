"""Is a MuJoCo style shortfall the learner's or the model's? A diagnostic.

``python -m experiments.styles.model_gap [--styles ...] [--seeds N] [--n ...] [--methods ...] [--jobs J]
[--track racetrack-1] [--samples 20] [--episodes 20] [--output FILE]``: in MuJoCo, with the demonstrations, learners and races of
``apprentice reproduce styles --settings mujoco`` (the per-period tracker, the same seeds, so the
same learned tables), each learned table's true style value *in the estimated model* (exact, from
the model's start distribution) over the style plan's, beside its ratio in MuJoCo (the race's
value over the demonstrator's), and the table's discounted visits to the finish in the model
(over the plan's) beside its MuJoCo finish rate. A table that is poor in the model too was
chosen by the learner: its reward's optimal policy is one the model itself rates poorly. A table
that is good in the model and poor in MuJoCo is the model's miss: it does not predict how that
table drives. The style rewards are the hidden truth, so this explains and chooses nothing.
"""

from __future__ import annotations

import sys
import warnings
from functools import partial

import numpy as np

import learning
from experiments import registry
from experiments.argtypes import positive_int
from experiments.cli import run_interruptible
from experiments.output import diagnostic_report_status, markdown_table
from experiments.preflight import check_track_and_output
from experiments.styles.basins import rows_per_style, style_arguments

FINISH = 2  # the paper basis's finish column (learning.domains.racetrack.FEATURE_NAMES)


def _style_rows(name: str, seeds: int, ns: tuple[int, ...], methods: tuple[str, ...], *, track: str, samples: int,
                episodes: int, unvisited_cost: str | None = None) -> list[list]:
    from experiments.styles.reproduce import MujocoStyle, _learn, _stochastic
    from learning.domains.racetrack_styles import load_style

    warnings.simplefilter("ignore", learning.TrustWarning)
    m = MujocoStyle(track, load_style(name), samples=samples, demonstrator="tracker", episodes=episodes)
    dom, plan, paper_basis = m.dom, m.plan, m.report.domain.mdp
    best = learning.policy_value(dom.mdp, plan, dom.weights)
    finish = learning.feature_expectations(paper_basis, plan)[FINISH]
    demonstrator = m.score(m.demonstrate(episodes, 0))
    rows = []
    for seed in range(seeds):
        _, pairs = m.seed_demonstrations(seed, max(ns))
        for n in ns:
            for method in methods:
                policy, *_ = _learn(method, dom.mdp, pairs[:n], registry.Context(plan, dom.coordinates),
                                    options=registry.learner_options(method, unvisited_cost))
                raced = m.score(m.race(policy, _stochastic(method)))
                rows.append([name, str(seed), str(n), registry.method(method).label,
                             f"{learning.policy_value(dom.mdp, policy, dom.weights) / best:.3f}",
                             f"{raced.value / demonstrator.value:.3f}",
                             f"{learning.feature_expectations(paper_basis, policy)[FINISH] / finish:.3f}",
                             f"{raced.finish_rate:.2f}"])
                print(" | ".join(rows[-1]), flush=True)
    m.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = style_arguments("python -m experiments.styles.model_gap", __doc__.splitlines()[0], mmp="learner")
    ap.add_argument("--n", nargs="+", type=positive_int, default=[1], help="numbers of demonstrations (default 1)")
    ap.add_argument("--methods", nargs="+", default=[registry.BOOTSTRAPPED_MMP.name, registry.MMP.name],
                    help="registry method names (default: the two MMP learners)")
    ap.add_argument("--track", default="racetrack-1", help="track (default racetrack-1)")
    ap.add_argument("--samples", type=positive_int, default=20,
                    help="rollouts per (state, action) for the model (default 20, the reproduction's)")
    ap.add_argument("--episodes", type=positive_int, default=20,
                    help="MuJoCo episodes per policy, as reproduce styles' --episodes (default 20)")
    ap.add_argument("--output", default=None, help="write the table to this markdown file")
    args = ap.parse_args(argv)
    from learning.domains.racetrack_styles import style_names

    try:  # before minutes of driving and learning, not after
        methods = tuple(registry.method(m).name for m in args.methods)
        unknown = sorted(set(args.styles or ()) - set(style_names()))
        if unknown:
            raise ValueError(f"unknown style(s) {', '.join(unknown)}; choose from {', '.join(style_names())}")
        check_track_and_output(args.track, args.output)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    work = partial(_style_rows, ns=tuple(args.n), methods=methods, track=args.track, samples=args.samples,
                   episodes=args.episodes)
    rows, status = run_interruptible(lambda: rows_per_style(work, args))  # stopped, nothing written yet
    if status:
        return status
    table = markdown_table(["style", "seed", "n", "method", "style value in the model / plan's", "ratio in MuJoCo",
                            "finish visits in the model / plan's", "MuJoCo finish rate"], rows)
    return diagnostic_report_status("experiments.styles.model_gap",
                                    "Style shortfalls in MuJoCo: the learner's or the model's? (diagnostic)",
                                    __doc__, table + "\n\n" + _summary(rows), argv, args.output)


def _summary(rows: list[list]) -> str:
    """Per (style, n, method): the mean of both ratios over the seeds."""
    groups: dict[tuple, list] = {}
    for r in rows:
        groups.setdefault((r[0], r[2], r[3]), []).append(r)
    body = [[*k, f"{np.mean([float(r[4]) for r in g]):.3f}", f"{np.mean([float(r[5]) for r in g]):.3f}",
             f"{np.mean([float(r[7]) for r in g]):.2f}", str(len(g))] for k, g in groups.items()]
    return "Means over the seeds:\n\n" + markdown_table(
        ["style", "n", "method", "in the model", "in MuJoCo", "MuJoCo finish rate", "seeds"], body)


if __name__ == "__main__":
    sys.exit(main())
