"""Every ``apprentice race --method`` on the estimated racetrack-1 model: the learn stage's time.

Runs ``apprentice race --track racetrack-1 --method M --episodes 1 --no-compare --jobs 1``
as a subprocess per method (fresh process: no cache of an earlier method helps a later one)
with the model cache of ``$APPRENTICE_CACHE_DIR`` (or runs/cache: a first run estimates the
model, which is not part of the learn stage), and reads the learn stage's wall-clock and CPU
seconds and the trust warnings from its results file. The target: every method learns in
<= 10 s. Other jobs share the 2 cores, so the wall clock is an upper bound; CPU time is the
method's own cost.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

from experiments import registry

TITLE = "Every race method on the estimated racetrack-1 model (issue 13)"
TARGET_LEARN = 10.0  # seconds, the learn stage of apprentice race --method M
QUICK_METHODS = (registry.BOOTSTRAPPED_MMP.name, registry.LPAL_KNN.name)


def _args(method: str, rrd: Path) -> list[str]:
    return ["race", "--track", "racetrack-1", "--method", method, "--episodes", "1", "--no-compare",
            "--jobs", "1", "--rerun", str(rrd)]


def learn_stage(method: str) -> dict:
    """The learn stage of one ``apprentice race --method`` run: seconds, CPU seconds, warnings."""
    from experiments.bench.bench_abstraction import _run
    from experiments.mujoco.job import results_path_for

    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "race.rrd"
        _run(_args(method, rrd), dict(os.environ))
        results = json.loads(results_path_for(rrd).read_text())
    return {**results["stages"]["learn"], "trust_warnings": results["learned"].get("trust_warnings", []),
            "ratio": results["learned"].get("reward_ratio_to_expert")}


def _verdict(seconds: float) -> str:
    return "met" if seconds <= TARGET_LEARN else "**missed**"


def run(quick: bool = False) -> str:
    from experiments.output import markdown_table

    methods = QUICK_METHODS if quick else tuple(registry.METHODS)
    load_before = os.getloadavg()
    rows, missed_wall, missed_cpu = [], [], []
    for name in methods:
        stage = learn_stage(name)
        print(f"  {name}: {stage['seconds']:.2f} s wall, {stage['cpu_seconds']:.2f} s CPU", file=sys.stderr, flush=True)
        if stage["seconds"] > TARGET_LEARN:
            missed_wall.append(name)
        if stage["cpu_seconds"] > TARGET_LEARN:
            missed_cpu.append(name)
        ratio = stage["ratio"]
        rows.append([name, f"{stage['seconds']:.2f}", f"{stage['cpu_seconds']:.2f}", _verdict(stage["seconds"]),
                     _verdict(stage["cpu_seconds"]), "-" if ratio is None else f"{ratio:.3f}",
                     "WARNING" if stage["trust_warnings"] else "ok"])
    load_after = os.getloadavg()[0]
    summary = (f"Target <= {TARGET_LEARN:g} s: wall clock met by {len(methods) - len(missed_wall)}/{len(methods)} "
               f"methods, CPU time by {len(methods) - len(missed_cpu)}/{len(methods)}"
               + (f"; over it in CPU time: {', '.join(missed_cpu)}" if missed_cpu else "") + ".")
    return "\n".join([
        f"`apprentice race --track racetrack-1 --method M --episodes 1 --no-compare --jobs 1`, one fresh "
        f"process per method, the model loaded from the cache (1 demonstration, the demonstration-aware "
        f"model the race's learners get); Python {sys.version.split()[0]}. Load average "
        f"{load_before[0]:.1f} / {load_before[1]:.1f} (1 / 5 min) at the start and {load_after:.1f} at the "
        f"end on {os.cpu_count()} cores: other jobs shared the machine, so the wall clock is an upper bound "
        "and the CPU time (all threads of the child) is the method's own cost. '/ expert' is the learned "
        "table's reward per step in its one MuJoCo episode over the expert's; 'trust' is the race table's "
        "column (a TrustWarning of the learner or the race's own check).",
        "",
        markdown_table(["method", "learn s (wall)", "learn s (CPU)", "<= 10 s (wall)", "<= 10 s (CPU)",
                        "/ expert", "trust"], rows),
        "",
        summary,
        "",
        *WHERE_THE_TIME_GOES,
    ])


# Profiles of the learn stage in this process (cProfile and process_time on the race's
# learning inputs: the demonstration-aware racetrack-1 model, 5900 states, one demonstration
# of 23 steps), 2026-12-16, load average 9-14 on 2 cores.
WHERE_THE_TIME_GOES = [
    "Where the time goes, for the methods over the target and the default (one profiled run each, same "
    "inputs, CPU seconds):",
    "",
    "- bootstrapped MaxEnt IRL (74 s): 20 L-BFGS iterations, 29 objective evaluations, each two soft "
    "solves (free and G_piE), 297 exact soft-policy evaluations in all; every one is a sparse LU of "
    "I - gamma P_pi, where a soft policy mixes all 5 actions' successors (61,000 non-zeros) and the LU "
    "fills to 1.5-1.7 million: SuperLU's factorisation is 96 % of the run. Two speed-ups were measured on "
    "the recorded systems: COLAMD ordering (fill 1.44 M, 1.6x faster factorisation) and GMRES "
    "preconditioned by the LU of the previous matrix of the same chain (refactorising 9 times in 90 "
    "solves; 2.5x with COLAMD), both agreeing with the direct solves to 2e-14. Neither is applied: the "
    "learners' numerics are frozen to 1e-9, and with COLAMD alone MaxEnt IRL's weights moved by 1.4e-8 "
    "and bootstrapped MaxEnt IRL's by 3.3e-6 on a 16x16 gridworld with 64 regions (L-BFGS stops at a "
    "gradient of 1e-5, so a rounding change can shift its last step). Even 2.5x would leave it near 30 s.",
    "- regression and lpal+regression (22 s): one Clarabel interior-point solve of the section 7.2 LP "
    "(29,500 + 11,800 variables) is 99.9 % of it. Its optimum is an interior point of a non-unique "
    "optimal face, so another solver or setting changes the returned policy; not changed.",
    "- MaxEnt IRL (9.4 s): as bootstrapped MaxEnt IRL, one soft solve per evaluation: 11 L-BFGS "
    "iterations, 48 soft-policy evaluations, each a sparse LU.",
    "- bootstrapped MMP, the default (4.8 s): 60 exact plans; warm-started BiCGSTAB solves 2.1 s (229 "
    "reach 1e-13, 3 fall back to the LU), 70 sparse LU factorisations 1.7 s, the feature scale "
    "(`learning.margin.feature_scale`, one batched plan per feature) 0.4 s; the first start's fit was trusted, so no restart ran.",
]
