"""Seconds per learning run of the core learners on the gridworlds, beside the paper's Table 4.

Each learner runs on the section 7.1 setting (10 expert trajectories of length 50) for a
few reward draws; the table gives the median seconds, the paper's figure and the ratio.
The 128x128 gridworld with 64 regions (Abbeel and Ng's size) runs boot-MMP in a child
process so that its peak memory (ru_maxrss) is its own.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import resource
import time

import numpy as np

import learning
from experiments import registry
from experiments.output import markdown_table
from learning.domains import gridworld

TITLE = "Core learners on the gridworld (issue 2; paper Table 4)"
# results keys of the methods this module's claims name
_KEYS = registry.keys(registry.TABLE2)
BOOT_MMP, MC_LPAL, BOOT_LPAL = (_KEYS[m.name] for m in (
    registry.BOOTSTRAPPED_MMP, registry.LPAL, registry.BOOTSTRAPPED_LPAL))


# (size, regions) -> paper seconds: MC-MMP, boot-MMP, MC-LPAL, boot-LPAL (Table 4; its
# 24x24 rows are labelled 16/64/256 regions, we pair them by position with 64/144/576).
PAPER = {
    (16, 16): (15.7, 44.89, 0.31, 13.35),
    (16, 64): (18.75, 40.48, 0.54, 35.8),
    (16, 256): (21.74, 41.51, 0.75, 127.37),
    (24, 64): (38.04, 102.47, 2.55, 45.72),
    (24, 144): (46.71, 100.72, 1.81, 168.16),
    (24, 576): (51.52, 98.05, 3.13, 455.05),
}
_ENTRIES = {e.key: e for e in registry.TABLE2 if e.method.generaliser is None}
LEARNERS = tuple(_ENTRIES)  # Table 4's columns
TARGETS = {(BOOT_MMP, 16): 0.45, (BOOT_MMP, 24): 1.0,
           (MC_LPAL, 16): 0.3, (BOOT_LPAL, 16): 0.3}
MC_MMP = _KEYS[registry.MMP.name]
# Bootstrapped MMP's median seconds in this table on 2026-12-13 (the paper's subgradient
# optimiser with the then per-domain step options, load average 0.7 on 2 cores); issue 13's
# target for the step-free optimiser is at most twice these.
OLD_BOOT_MMP = {(16, 16): 0.124, (16, 64): 0.065, (16, 256): 0.024, (24, 64): 0.305, (24, 144): 0.143,
                (24, 576): 0.073}
OLD_FACTOR = 2.0


def _setup(size: int, regions: int, seed: int, horizon: int = 50):
    d = gridworld(size, regions, seed=seed)
    expert = learning.plan(d.mdp, d.weights)
    demos = learning.sample_trajectories(d.mdp, expert, 10, horizon, seed=10_000 + seed)
    return d, expert, demos


def _cold() -> None:
    """Forget MMP's feature scales (learning.margin.feature_scale), so a run pays for its own."""
    from learning import margin

    margin._SCALES.clear()
    margin._SCALES_BY_CONTENT.clear()


def _learn(name: str, mdp, demos, cold: bool = True, **options):
    if cold:
        _cold()
    t0, c0 = time.perf_counter(), time.process_time()
    res = _ENTRIES[name].method.learner(mdp, demos, **{**_ENTRIES[name].options, **options})
    return (time.perf_counter() - t0, time.process_time() - c0), res


def _mmp_rows(rows, seeds) -> list[list[object]]:
    """Bootstrapped MMP against the old rows (cold: the feature scale computed in the run;
    warm: known from an earlier run on the same model) and the C9 ratio, bootstrapped over
    Monte Carlo MMP CPU seconds, with the defaults and with the paper's subgradient method
    (same options for both: 50 iterations, the default step)."""
    out = []
    for size, regions in rows:
        cpu = {key: [] for key in ("cold", "warm", "wall", "mc", "boot_sub", "mc_sub")}
        for seed in seeds:
            d, _, demos = _setup(size, regions, seed)
            (wall, c), _ = _learn(BOOT_MMP, d.mdp, demos)
            cpu["cold"].append(c)
            cpu["wall"].append(wall)
            cpu["warm"].append(_learn(BOOT_MMP, d.mdp, demos, cold=False)[0][1])
            cpu["mc"].append(_learn(MC_MMP, d.mdp, demos)[0][1])
            cpu["boot_sub"].append(_learn(BOOT_MMP, d.mdp, demos, optimizer="subgradient")[0][1])
            cpu["mc_sub"].append(_learn(MC_MMP, d.mdp, demos, optimizer="subgradient")[0][1])
        med = {k: float(np.median(v)) for k, v in cpu.items()}
        old = OLD_BOOT_MMP.get((size, regions))
        ratio = med["cold"] / old if old else float("nan")
        verdict = "-" if old is None else f"<= {OLD_FACTOR:g}x: " + ("met" if ratio <= OLD_FACTOR else "**missed**")
        out.append([f"{size}x{size}", regions, "-" if old is None else f"{old:.3f}", f"{med['wall']:.3f}",
                    f"{med['cold']:.3f}", f"{med['warm']:.3f}", f"{ratio:.1f}x", verdict,
                    f"{med['cold'] / med['mc']:.2f}", f"{med['boot_sub'] / med['mc_sub']:.2f}"])
    return out


def _large_run(queue, size: int, regions: int) -> None:
    d, expert, demos = _setup(size, regions, 0, horizon=50)
    (seconds, cpu), res = _learn(BOOT_MMP, d.mdp, demos)
    frac = learning.average_reward(d.mdp, res.policy, d.weights, 50) / learning.average_reward(d.mdp, expert, d.weights, 50)
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    queue.put((seconds, cpu, frac, peak_mib, res.iterations))


def run(quick: bool = False) -> str:
    load_before = os.getloadavg()[0]
    rows = [(16, 16), (24, 64)] if quick else list(PAPER)
    seeds = range(1 if quick else 3)
    table = []
    for size, regions in rows:
        times = {name: [] for name in LEARNERS}
        cpus = {name: [] for name in LEARNERS}
        fracs = {name: [] for name in LEARNERS}
        for seed in seeds:
            d, expert, demos = _setup(size, regions, seed)
            e = learning.average_reward(d.mdp, expert, d.weights, 50)
            for name in LEARNERS:
                (sec, cpu), res = _learn(name, d.mdp, demos)
                times[name].append(sec)
                cpus[name].append(cpu)
                fracs[name].append(learning.average_reward(d.mdp, res.policy, d.weights, 50) / e)
        for i, name in enumerate(LEARNERS):
            ours = float(np.median(times[name]))
            paper = PAPER[(size, regions)][i]
            target = TARGETS.get((name, size))
            cpu = float(np.median(cpus[name]))
            verdict = "" if target is None else f"<= {target:g} s: " + (
                "met" if ours <= target else "met on cpu, wall inflated by load" if cpu <= target else "MISSED")
            table.append([f"{size}x{size}", regions, name, f"{ours:.3f}", f"{np.median(cpus[name]):.3f}",
                          f"{paper:g}", f"{paper / ours:.0f}x",
                          f"{np.mean(fracs[name]):.3f}", verdict])
    body = [
        f"Median seconds per learning run over {len(seeds)} reward draws (10 trajectories of length 50), "
        f"machine load average {load_before:.1f} at the start and {os.getloadavg()[0]:.1f} at the end of the "
        f"table on {os.cpu_count()} cores; "
        "'of expert' is the mean fraction of the expert's exact average reward per step; 'cpu' is the process's "
        "CPU time (the learners are single-threaded, so it is the wall time of an unloaded machine).",
        "",
        markdown_table(["grid", "regions", "learner", "ours (s)", "cpu (s)", "paper (s)", "paper/ours", "of expert", "target"], table),
        "",
        "Every run above is cold: MMP's feature scale (`learning.margin.feature_scale`, k exact plans, one "
        "per feature, computed once per model) is forgotten before it, so each run pays for its own.",
        "",
        "Bootstrapped MMP against this table's rows of 2026-12-13 (the paper's subgradient optimiser with the "
        "then per-domain step options; issue 13's target: at most twice those) and the C9 ratio (the paper: "
        "bootstrapped MMP costs about twice Monte Carlo MMP, two plans per step instead of one). Medians over "
        "the same draws, CPU seconds unless marked wall; cold = the feature scale computed in the run, warm = "
        "known from an earlier run on the same model (a second set of demonstrations, another reward draw "
        "of the same grid); C9 = bootstrapped / Monte Carlo MMP, both cold, with the defaults (DCA) and with "
        "the paper's subgradient method (`optimizer=\"subgradient\"`, the same 50 iterations and step for both).",
        "",
        markdown_table(["grid", "regions", "old (s)", "new wall (s)", "new cold cpu (s)", "new warm cpu (s)",
                        "cold / old", "target", "C9, defaults", "C9, subgradient"], _mmp_rows(rows, seeds)),
    ]
    if not quick:
        ctx = mp.get_context("spawn")
        queue = ctx.Queue()
        proc = ctx.Process(target=_large_run, args=(queue, 128, 64))
        proc.start()
        seconds, cpu, frac, peak, its = queue.get()
        proc.join()
        body += [
            "",
            "Abbeel and Ng's size: 128x128 gridworld (16384 states), 64 regions, bootstrapped MMP, one draw "
            "(child process; peak = its ru_maxrss).",
            "",
            markdown_table(["grid", "learner", "seconds", "cpu (s)", "iterations", "of expert", "peak memory (MiB)", "target"],
                           [["128x128", BOOT_MMP, f"{seconds:.1f}", f"{cpu:.1f}", its, f"{frac:.3f}", f"{peak:.0f}",
                             "<= 60 s and < 2048 MiB: " + ("met" if seconds <= 60 and peak < 2048 else "MISSED")]]),
        ]
    return "\n".join(body)
