"""Learning time per run on the racetracks (Tables 5 and 6) against their speed targets."""

from __future__ import annotations

import os

import numpy as np

from experiments import registry
from experiments.output import markdown_table

TITLE = "Racetrack learners (issue 4, Tables 5-6)"
# results keys of the methods this module's claims name
_KEYS = registry.keys((*registry.FIG5, *registry.FIG7))
BOOT_MMP, MC_MMP, BOOT_LPAL, HOMOMORPHISM = (_KEYS[m.name] for m in (
    registry.BOOTSTRAPPED_MMP, registry.MMP, registry.BOOTSTRAPPED_LPAL, registry.SOFT_LOCAL_HOMOMORPHISM))


# results key of experiments.registry.FIG5 / FIG7 -> target seconds per run
TARGETS = {BOOT_MMP: 7.0, MC_MMP: 3.5, BOOT_LPAL: 0.6, HOMOMORPHISM: 2.0}


def run(quick: bool) -> str:
    from experiments.racetrack import figures as rf
    from learning.generalize import clear_caches

    tracks = ("racetrack-1",) if quick else ("racetrack-1", "racetrack-2")
    cases = [(0, 1)] if quick else [(0, 1), (0, 10)]  # (seed, n trajectories)
    entries = {e.key: e for e in (*registry.FIG5, *registry.FIG7)}
    rows = []
    load0 = os.getloadavg()[0]
    for track in tracks:
        d, expert = rf.domain_and_expert(track)
        context = registry.Context(expert_policy=expert, coordinates=d.coordinates)
        for key, target in TARGETS.items():
            label = entries[key].label
            paper = rf.paper_seconds(key, track)
            if key == HOMOMORPHISM and rf.homomorphism_memory(track) > rf.HOMOMORPHISM_MEMORY_LIMIT:
                need = rf.homomorphism_memory(track) / 2**30
                rows.append([track, label, "not run", f"needs {need:.1f} GiB per Eq. 24 LP", target, "**no**",
                             paper, "-"])
                continue
            times = []
            for seed, n in cases:
                demos = rf.demonstrations(track, seed, max(n for _, n in cases))[:n]
                clear_caches()  # cold runs: no Eq. 24 errors or local models kept from an earlier run
                times.append(entries[key].learn(d.mdp, demos, context, {}).seconds)
            mean, worst = float(np.mean(times)), float(np.max(times))
            rows.append([track, label, f"{mean:.3g}", f"{worst:.3g}", target, "yes" if worst <= target else "**no**",
                         paper, f"{paper / mean:.0f}x"])
    runs = ", ".join(f"seed {s} n={n}" for s, n in cases)
    return (
        f"Seconds per learning run ({runs}; demonstrations of 20 / 40 steps), options as in "
        f"`apprentice reproduce fig5/fig7`, each run cold (generaliser caches cleared). Load average {load0:.1f} at the start and "
        f"{os.getloadavg()[0]:.1f} at the end on {os.cpu_count()} cores: other jobs shared the machine, "
        "so these are upper bounds.\n\n"
        + markdown_table(["track", "method", "ours mean (s)", "ours max (s)", "target (s)", "max <= target",
                          "paper (s)", "paper / ours"], rows)
    )
