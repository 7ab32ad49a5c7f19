"""Soft local homomorphism (Algorithm 1, Eq. 24) on the estimated racetrack-1 model.

Runs ``apprentice race --track racetrack-1 --method soft-local-homomorphism --episodes 2
--no-compare --jobs 1`` as a subprocess with the model cache of ``$APPRENTICE_CACHE_DIR``
(or runs/cache: the first run estimates the model, which is not part of the learn stage)
and reads the learn stage's wall-clock and CPU seconds from its results file.

Other jobs share the 2 cores, so wall-clock times are upper bounds; the load average is printed.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

from experiments import registry

TITLE = "Soft local homomorphism on the estimated racetrack-1 model (issue 13)"
TARGET_LEARN = 10.0  # seconds, the learn stage of apprentice race --method soft-local-homomorphism
ARGS = ["race", "--track", "racetrack-1", "--method", registry.SOFT_LOCAL_HOMOMORPHISM.name, "--episodes", "2",
        "--no-compare", "--jobs", "1"]


def _race_learn_stage() -> dict:
    from experiments.bench.bench_abstraction import _run
    from experiments.mujoco.job import results_path_for

    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "race.rrd"
        _run(ARGS + ["--rerun", str(rrd)], dict(os.environ))
        results = json.loads(results_path_for(rrd).read_text())
    return results["stages"]["learn"]


def run(quick: bool = False) -> str:
    from experiments.output import markdown_table

    load_before = os.getloadavg()[0]
    learn = _race_learn_stage()
    verdict = "met" if learn["seconds"] <= TARGET_LEARN else "**missed**"
    rows = [["apprentice " + " ".join(ARGS), f"{learn['seconds']:.2f}", f"{learn['cpu_seconds']:.2f}",
             f"<= {TARGET_LEARN:g} s: {verdict}"]]
    return "\n".join([
        f"Learn stage of one run (the model loaded from the cache; Python {sys.version.split()[0]}). "
        f"Load average {load_before:.1f} at the start and {os.getloadavg()[0]:.1f} at the end on "
        f"{os.cpu_count()} cores: other jobs shared the machine, so the wall-clock time is an upper bound.",
        "",
        markdown_table(["command", "learn s (wall)", "learn s (CPU)", "target"], rows),
        "",
        "In the estimated model nearly every state's local MDP is a class of its own, so one",
        "demonstration gives |classes| x |demonstrated classes| pairs to decide. Each pair is",
        "settled, in this order, by the root self-loop bound, by invariants every feasible Eq. 24",
        "mapping preserves (total variation between the root's 1- and 2-step distributions can only",
        "shrink, the root keeps its mass; compared per class in bulk), by a collapsing witness",
        "mapping that proves feasibility, and only then by the feasibility LP.",
        "All of these are proofs, so the decisions are those of the LP alone.",
    ])
