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
# (learner, options) rows: the defaults, then the MMP learners with the other readings of Eq. 9's
# margin off the demonstrated states (learning.mmp's unvisited_cost; 0 was the default until session 17)
ROWS = tuple((m, {}) for m in METHODS) + tuple(
    (m, {"unvisited_cost": c}) for c in (0.0, "auto") for m in (registry.BOOTSTRAPPED_MMP, registry.MMP))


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
    cases = []  # (style, domain, its optimal plan, one demonstration per seed), shared by both tables
    for name in styles:
        dom = style_domain(base, load_style(name))
        plan = style_plan(dom)
        cases.append((name, dom, plan, [learning.sample_trajectories(dom.mdp, plan, 1, 20, seed=seed)
                                        for seed in seeds]))
    for name, dom, plan, per_seed in cases:
        k = dom.mdp.n_features
        for m, options in ROWS:
            wall, cpu, plans = [], [], []
            for demos in per_seed:
                c0 = time.process_time()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", learning.TrustWarning)
                    out = m.learner(dom.mdp, demos, **options)  # the registry's learner, its defaults unless given
                cpu.append(time.process_time() - c0)
                wall.append(out.seconds)
                # MMP counts its exact plans, MaxEnt IRL its soft policy-iteration solves
                plans.append(out.info["plans"] if "plans" in out.info else out.info["soft_solves"])
            worst = max(max(wall), max(cpu))
            label = m.label + "".join(f" ({key}={value})" for key, value in options.items())
            rows.append([name, label, k, f"{np.mean(wall):.3g}", f"{np.mean(cpu):.3g}", f"{np.mean(plans):.0f}",
                         f"{1000 * np.sum(cpu) / max(np.sum(plans), 1):.0f}", TARGET,
                         "yes" if worst <= TARGET else "**no**"])
    return (_header(seeds, load0) + markdown_table(
        ["style", "learner", "features", "wall s", "CPU s", "exact plans", "ms CPU / plan", "target s", "met"], rows)
        + "\n\n" + _other_methods(cases))


def _other_methods(cases) -> str:
    """CPU seconds of every other registry method (LPAL, the generalisers alone and under LPAL)."""
    import learning

    styles = [name for name, *_ in cases]
    others = [m for m in registry.METHODS.values() if m not in METHODS]
    cpu = {m.name: {name: [] for name in styles} for m in others}
    for name, dom, plan, per_seed in cases:
        ctx = registry.Context(plan, dom.coordinates)
        for demos in per_seed:
            for m in others:
                c0 = time.process_time()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", learning.TrustWarning)
                    m.learn(dom.mdp, demos, ctx, {})  # generaliser, its Eq. 5-6 counts and LPAL, as reproduce styles
                cpu[m.name][name].append(time.process_time() - c0)
    worst = {m.name: max(max(v) for v in cpu[m.name].values()) for m in others}
    rows = [[m.label, *(f"{np.mean(cpu[m.name][name]):.2f}" for name in styles), TARGET,
             "yes" if worst[m.name] <= TARGET else "**no**"] for m in others]
    over = [m.label for m in others if worst[m.name] > TARGET]
    return ("Every other method, CPU seconds per run on the same demonstrations (a generaliser's time includes "
            "its policy's Eq. 5-6 counts and, under LPAL, the LP), as `apprentice reproduce styles` runs them:\n\n"
            + markdown_table(["method", *styles, "target s", "met"], rows)
            + f"\n\nOver the target: {', '.join(over) if over else 'none'}.\n")


def _header(seeds, load0) -> str:
    return (f"Seconds per learning run on racetrack-1 (5900 states, the analytic model) with the rich basis, one "
            f"demonstration of 20 steps from each style's optimal policy, seeds {', '.join(map(str, seeds))}; "
            f"learning's defaults unless a row names an option. Load average {os.getloadavg()[0]:.1f} at the end ({load0:.1f} at the start): "
            f"wall seconds grow with the load, CPU seconds (this process) are what a run costs on an idle core. "
            f"`exact plans`: policy-iteration solves of the run (the cutting planes' loss-augmented plans, the "
            f"expert-consistent plans of DCA, the greedy plan per rho; for the MaxEnt learners, their soft "
            f"policy-iteration solves); nearly all of the time is spent in them (`ms CPU / plan`).\n\n")
