"""Learning time per run with the rich basis on racetrack-1 (driving styles) against 10 s."""

from __future__ import annotations

import os

import numpy as np

from experiments import registry
from experiments.output import markdown_table

TITLE = "Style learners on the rich basis (issue 17)"
TARGET = 10.0  # seconds per learning run on racetrack-1 with the rich basis
METHODS = (registry.BOOTSTRAPPED_MMP, registry.MMP)


def run(quick: bool) -> str:
    import learning
    import models
    from experiments.styles.demonstrator import style_domain, style_plan
    from learning.domains.racetrack import racetrack
    from learning.domains.racetrack_styles import load_style, style_names

    base = racetrack(models.load_track("racetrack-1"))
    styles = style_names()[:1] if quick else style_names()
    seeds = (0,)
    rows = []
    load0 = os.getloadavg()[0]
    for name in styles:
        dom = style_domain(base, load_style(name))
        plan = style_plan(dom)
        k = dom.mdp.n_features
        for m in METHODS:
            times = []
            for seed in seeds:
                demos = learning.sample_trajectories(dom.mdp, plan, 1, 20, seed=seed)
                times.append(m.learn(dom.mdp, demos, registry.Context(plan, dom.coordinates), {}).seconds)
            worst = float(np.max(times))
            rows.append([name, m.label, k, f"{np.mean(times):.3g}", f"{worst:.3g}", TARGET,
                         "yes" if worst <= TARGET else "**no**"])
    return (f"Seconds per learning run on racetrack-1 (5900 states, the analytic model) with the rich basis, one "
            f"demonstration of 20 steps from each style's optimal policy, seeds {', '.join(map(str, seeds))}; "
            f"learning's defaults. Load average {load0:.1f} at the start.\n\n"
            + markdown_table(["style", "learner", "features", "mean s", "worst s", "target s", "met"], rows) + "\n")
