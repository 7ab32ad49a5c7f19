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
# of 23 steps), 2026-12-16 (Xeon, load average 4-6 on 2 cores) and 2026-12-21 (AMD EPYC VM).
WHERE_THE_TIME_GOES = [
    "Where the time goes, for the methods that were over the target (one profiled run each, same "
    "inputs, CPU seconds):",
    "",
    "- bootstrapped MaxEnt IRL (5.6 s; 68 s with a sparse LU per soft policy): 20 L-BFGS iterations, "
    "29 objective evaluations, 297 exact soft-policy evaluations. A soft policy mixes all 5 actions' "
    "successors and its LU fills to 1.5-1.7 million non-zeros (0.12-0.19 s each); warm-started BiCGSTAB "
    "reaches a relative residual of 1e-14 in 50-110 sparse products (10-20 ms), because the spectrum of "
    "gamma P_pi stays in the disc of radius gamma whatever the policy (`learning.chain_solver`, "
    "`linear_solver=\"auto\"`: Krylov from 4000 states, the LU below and as fallback). The LU of an earlier "
    "policy as preconditioner was measured and rejected: each application costs 1.7 ms (26 products) and "
    "a stale factor saves fewer iterations than that (34 s in all). Same optimum: the L-BFGS path is the "
    "same (20 iterations, 29 evaluations), final objective -0.0570982262789 both ways, |w| difference "
    "5e-10 (MaxEnt IRL: 1e-11); on 16x16 to 48x48 gridworlds (64 regions) the LU stays the default.",
    "  2026-12-21 (this VM, about half the Xeon's speed here): 11.0 s, over the target; 9.2 s now. The 297 "
    "soft policies' matrices I - gamma P_pi took 2.0 s of a 13.1 s profile to build by the sparse product; "
    "their non-zero pattern depends only on which actions have a positive probability (all of them, or the "
    "demonstrated one on the fixed states), so `learning.flow.bellman_matrix` keeps it per model and fills "
    "the next matrix in (the product's sums in its order, its column order kept: the same matrix entry for "
    "entry; 1.3-1.5 ms against 4.4 ms). The weights and policies of both MaxEnt IRLs are the same bits on "
    "the race's inputs and on a 16x16 gridworld. What remains is BiCGSTAB: 46,000 products of 0.13 ms.",
    "- MaxEnt IRL (0.9 s; 9.2 s with the LU): 11 L-BFGS iterations, 48 soft-policy evaluations, 61 "
    "BiCGSTAB solves.",
    "- soft local homomorphism and lpal+soft local homomorphism (2026-12-21, this VM: 10.9 / 11.9 s, over "
    "the target; about 6.5 s now): 85 % of a 29.4 s profile was the canonical form of the 5,568 distinct "
    "local MDPs (about ten states each), a colour refinement that compared tuples of probabilities in "
    "Python, two per pair of states in every round. `canonical_form` now ranks the edges' probability "
    "tuples once and refines on integers whose order is the tuples' (colour * |tuples| + rank): the same "
    "colours and canonical matrices (tested against the tuple comparison on every state of the estimated "
    "and the analytic racetrack-1 at distance 1, and of a gridworld at 1 and 2), 3x faster.",
    "- regression and lpal+regression (LP 7.0 s; 19 s before): one Clarabel interior-point solve of the "
    "section 7.2 LP. Now on its reachable states only (4669 of 5900 states, 23,253 of 29,408 columns: "
    "elsewhere every flow is 0), through its dual (one variable per reachable state and per state, the "
    "primal x its multipliers: half the KKT size) and with faer's LDL on one thread (QDLDL: 15.3 s on the "
    "same dual); 29 iterations, optimal misfit 52.6287020 (HiGHS: 52.6287021). Measured and not taken: "
    "HiGHS IPM 22 s (with crossover), 18.7 s without; the primal with faer 9.3 s; an epigraph form "
    "(t >= |misfit|) 10.8 s. lpal+regression adds the Eq. 5 counts (0.4 s) and LPAL (0.8 s). The "
    "optimum is not unique and the returned interior point moved within the optimal face (racetrack-1: "
    "policy rows up to 0.025 apart, occupancy L1 difference 0.0013 of 100).",
    "  2026-12-21, this VM: 13.7-14.1 s, over the target. The same 29 interior-point iterations, each a "
    "factorisation of the 45,600-row KKT system (10,567 variables, 35,058 constraints) in about 0.5 s; "
    "nothing else in the learn takes measurable time. Left as it is: another solver, ordering or tolerance "
    "returns another point of the optimal face, which would move the regression column of Tables 1 "
    "and 3.",
    "- 2026-12-22: every method under the target, regression and lpal+regression included, with no change "
    "to them: this VM ran about 2-3x faster than on 2026-12-21 (bootstrapped MaxEnt IRL, unchanged, "
    "9.2 s then). Read the CPU column against the day's machine: on the slower day's VM these two were "
    "over.",
]
