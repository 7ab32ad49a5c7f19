"""Learning time per run with the rich basis on racetrack-1 (driving styles) against 10 s."""

from __future__ import annotations

import os
import time
import warnings

import numpy as np

from experiments import registry
from experiments.output import markdown_table

TITLE = "Style learners on the rich basis (issue 17)"
TARGET = 10.0  # seconds per learning run on racetrack-1 with the rich basis
METHODS = (registry.BOOTSTRAPPED_MMP, registry.MMP, registry.BOOTSTRAPPED_MAXENT_IRL, registry.MAXENT_IRL)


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
            wall, cpu, plans = [], [], []
            for seed in seeds:
                demos = learning.sample_trajectories(dom.mdp, plan, 1, 20, seed=seed)
                c0 = time.process_time()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", learning.TrustWarning)
                    out = m.learner(dom.mdp, demos)  # the registry's learner with its defaults
                cpu.append(time.process_time() - c0)
                wall.append(out.seconds)
                # MMP counts its exact plans, MaxEnt IRL its soft policy-iteration solves
                plans.append(out.info["plans"] if "plans" in out.info else out.info["soft_solves"])
            worst = max(max(wall), max(cpu))
            rows.append([name, m.label, k, f"{np.mean(wall):.3g}", f"{np.mean(cpu):.3g}", f"{np.mean(plans):.0f}",
                         f"{1000 * np.sum(cpu) / max(np.sum(plans), 1):.0f}", TARGET,
                         "yes" if worst <= TARGET else "**no**"])
    return (f"Seconds per learning run on racetrack-1 (5900 states, the analytic model) with the rich basis, one "
            f"demonstration of 20 steps from each style's optimal policy, seeds {', '.join(map(str, seeds))}; "
            f"learning's defaults. Load average {os.getloadavg()[0]:.1f} at the end ({load0:.1f} at the start): "
            f"wall seconds grow with the load, CPU seconds (this process) are what a run costs on an idle core. "
            f"`exact plans`: policy-iteration solves of the run (the cutting planes' loss-augmented plans, the "
            f"expert-consistent plans of DCA, the greedy plan per rho; for the MaxEnt learners, their soft "
            f"policy-iteration solves); nearly all of the time is spent in them (`ms CPU / plan`).\n\n"
            + markdown_table(["style", "learner", "features", "wall s", "CPU s", "exact plans", "ms CPU / plan",
                              "target s", "met"], rows) + "\n")
