"""Policy iteration with and without the component order, on the models the reproductions learn on.

``python -m experiments.planning_order_ab [--seeds N] [--n ...] [--output FILE]`` learns with
``learning.planning.component_order`` on and off: the same learners, the same demonstrations,
the order switched off by ``_COMPONENT_SHARE = -1`` (every solve then takes the warm BiCGSTAB /
minimum-degree LU path of before).

It reports, per case, the largest difference of the two learned policies' rows and weights,
the states whose most probable action differs and the share of the policy's discounted visits
(from the model's start) they hold, the relative difference of the two policies' values in
the model under the case's true reward, and the learn CPU seconds of each: the speed-up is
measured on the same inputs, and its effect on the results is seen rather than assumed.
Linear solves that agree to rounding can still break an exact tie of two actions' values the
other way (policy iteration keeps the incumbent only against a strictly better action).

Cases: the MuJoCo-estimated racetrack-1 (20 rollouts per pair; as ``apprentice reproduce
mujoco``: the expert's MuJoCo demonstrations of 20 steps, the Fig. 7 learners) and the
analytic racetrack-1 / racetrack-2 with the paper's features (as ``reproduce fig7``).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings

import numpy as np

import experiments  # noqa: F401  (one BLAS thread, as every apprentice command)
from experiments import registry
from experiments.output import diagnostic_report_status, markdown_table


def _learn_both(mdp, demos, ctx, entries, weights) -> list[list]:
    import learning
    import learning.planning as planning
    from learning.margin import feature_scale

    feature_scale(mdp)  # kept per model: computed here so that neither timed run pays for it
    rows = []
    for entry in entries:
        out = {}
        for mode, share in (("ordered", planning._COMPONENT_SHARE), ("off", -1.0)):
            old = planning._COMPONENT_SHARE
            planning._COMPONENT_SHARE = share
            try:
                t0 = time.process_time()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", learning.TrustWarning)
                    learned = entry.learn(mdp, demos, ctx)
                out[mode] = (learned, time.process_time() - t0)
            finally:
                planning._COMPONENT_SHARE = old
        (a, ta), (b, tb) = out["ordered"], out["off"]
        dpi = float(np.max(np.abs(a.policy - b.policy)))
        dw = "-" if a.weights is None else f"{np.max(np.abs(np.asarray(a.weights) - np.asarray(b.weights))):.1e}"
        moved = np.flatnonzero(a.policy.argmax(axis=1) != b.policy.argmax(axis=1))
        visits = planning.occupancy(mdp, a.policy).sum(axis=1)
        va, vb = (learning.policy_value(mdp, x.policy, weights) for x in (a, b))
        rows.append([entry.label, f"{dpi:.1e}", dw, moved.size, f"{visits[moved].sum() / visits.sum():.1e}",
                     f"{abs(va - vb) / max(abs(vb), 1e-300):.1e}", f"{tb:.2f}", f"{ta:.2f}", f"{tb / max(ta, 1e-9):.1f}x"])
    return rows


def _analytic_cases(seeds, ns):
    import learning
    import models
    from learning.domains.racetrack import racetrack

    for track, length in (("racetrack-1", 20), ("racetrack-2", 40)):
        dom = racetrack(models.load_track(track))
        expert = learning.plan(dom.mdp, dom.weights)
        for seed in seeds:
            demos = learning.sample_trajectories(dom.mdp, expert, max(ns), length, seed=seed)
            for n in ns:
                ctx = registry.Context(expert_policy=expert, coordinates=dom.coordinates)
                yield f"{track} (analytic)", seed, n, dom.mdp, demos[:n], ctx, dom.weights


def _mujoco_cases(seeds, ns):
    from experiments.mujoco import figure
    from learning.domains.racetrack import TRUE_WEIGHTS

    for seed in seeds:
        _, _, mdp, report, expert = figure._setup("racetrack-1", 20)
        demos = figure._demos("racetrack-1", 20, seed, max(ns))
        for n in ns:
            ctx = registry.Context(expert_policy=expert, coordinates=report.domain.coordinates)
            yield "racetrack-1 (MuJoCo estimate)", seed, n, mdp, demos[:n], ctx, TRUE_WEIGHTS


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.planning_order_ab", description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 (default 3)")
    p.add_argument("--n", type=int, nargs="+", default=[1, 10], help="demonstration counts (default 1 10)")
    p.add_argument("--output", default=None, help="write the table to this markdown file")
    args = p.parse_args(argv)
    entries = registry.MUJOCO_FIG7
    rows = []
    for cases in (_mujoco_cases, _analytic_cases):
        for model, seed, n, mdp, demos, ctx, weights in cases(range(args.seeds), args.n):
            for r in _learn_both(mdp, demos, ctx, entries, weights):
                rows.append([model, seed, n] + r)
                print(" | ".join(map(str, rows[-1])), flush=True)
    table = markdown_table(["model", "seed", "n", "learner", "max policy diff", "max weight diff", "states whose action moved",
                            "their share of the visits", "value diff (relative)", "CPU s, order off", "CPU s, ordered",
                            "speed-up"], rows)
    moved = sum(r[6] > 0 for r in rows)
    summary = (f"The most probable action moved in some state in {moved}/{len(rows)} runs; the largest share of a "
               f"policy's visits at such states is {max(float(r[7]) for r in rows):.1e}, the largest relative value "
               f"difference {max(float(r[8]) for r in rows):.1e}.")
    return diagnostic_report_status("experiments.planning_order_ab", "Policy iteration with and without the component order",
                                    __doc__, table + "\n\n" + summary, argv, args.output)


if __name__ == "__main__":
    sys.exit(main())
