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
    ])
