"""The abstraction bridge and the main job: model estimation time, ``apprentice race`` cold and cached.

What is measured:

* ``apprentice race`` (the ``make run`` default: racetrack-1, one demonstration,
  bootstrapped MMP beside Monte Carlo MMP, 100 MuJoCo episodes per policy) as a
  subprocess, twice with a fresh model cache directory: *cold* (the model is estimated:
  590,000 one-period rollouts at 20 samples per pair, plus 50,000 held-out ones) and
  *cached* (the model is loaded). Wall-clock time of the whole command, CPU time of the
  child process (all its threads), and the per-stage times ``results.json`` records.
* The estimation's figures from the cold run: rollouts, held-out TV, distance to the
  analytic model, measured success probabilities.

Other jobs share the 2 cores, so wall-clock times are inflated; the load average is printed.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TITLE = "Abstraction bridge and `apprentice race` (issue 6)"
TARGET_ESTIMATE = 60.0  # seconds, racetrack-1 at 20 samples per pair
TARGET_COLD = 180.0  # make run end to end after install
TARGET_CACHED = 30.0  # make run with the cached model


def _apprentice() -> list[str]:
    exe = Path(sys.executable).with_name("apprentice")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "experiments.cli"]


def _run(args: list[str], env: dict) -> tuple[float, float, str]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(_apprentice() + args, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"apprentice {' '.join(args)} failed:\n{proc.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc.stdout


def run(quick: bool = False) -> str:
    from experiments.mujoco.summary import ROWS
    from experiments.output import markdown_table

    load_before = os.getloadavg()[0]
    rows, runs = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "APPRENTICE_CACHE_DIR": str(Path(tmp) / "cache")}
        args = ["race", "--rerun", str(Path(tmp) / "race.rrd")]
        if quick:
            args += ["--track", "tiny", "--samples", "5", "--episodes", "10", "--holdout-pairs", "50"]
        for name in ("cold", "cached"):
            wall, cpu, _ = _run(args, env)
            results = json.loads((Path(tmp) / "race.results.json").read_text())
            runs[name] = (wall, cpu, results)
    load_after = os.getloadavg()[0]

    cold, cached = runs["cold"], runs["cached"]
    est = cold[2]["stages"]["estimate / load model"]
    model = cold[2]["model"]
    rows.append([f"estimate {model['track']} ({model['rollouts']:,} rollouts, {model['samples_per_pair']}/pair)",
                 f"{est['seconds']:.1f} s", f"{est['cpu_seconds']:.1f} s", f"<= {TARGET_ESTIMATE:.0f} s"])
    rows.append(["`apprentice race`, cold (estimates the model)", f"{cold[0]:.1f} s", f"{cold[1]:.1f} s",
                 f"<= {TARGET_COLD:.0f} s"])
    rows.append(["`apprentice race`, cached model", f"{cached[0]:.1f} s", f"{cached[1]:.1f} s",
                 f"<= {TARGET_CACHED:.0f} s"])
    stage_rows = [[name, f"{cold[2]['stages'][name]['seconds']:.1f}", f"{cold[2]['stages'][name]['cpu_seconds']:.1f}",
                   f"{cached[2]['stages'][name]['seconds']:.1f}", f"{cached[2]['stages'][name]['cpu_seconds']:.1f}"]
                  for name in cold[2]["stages"]]
    res = cached[2]
    race_rows = [[slot, f"{res[slot]['reward_per_step']:.2f}", f"{res[slot].get('reward_ratio_to_expert', 1.0):.3f}",
                  f"{res[slot]['finish_rate']:.2f}", f"{res[slot]['predicted_value']:.1f}",
                  f"{res[slot]['measured_value']:.1f} ± {res[slot]['measured_value_se']:.1f}",
                  f"{res[slot]['value_error']:+.1%}"]
                 for slot in ROWS if slot in res]
    s = model["success"]
    lines = [
        f"Default `apprentice race` ({'quick: tiny track' if quick else 'racetrack-1, 1 demonstration, bootstrapped MMP'}), "
        "run as a subprocess with an empty model cache, then again with the cache it wrote. "
        "CPU = user + system time of the child (all threads).",
        "",
        markdown_table(["what", "wall clock", "CPU", "target (wall)"], rows),
        "",
        _verdict(est["seconds"], est["cpu_seconds"], cold[0], cold[1], cached[0], cached[1], load_before),
        "",
        "Per stage (seconds; from results.json):",
        "",
        markdown_table(["stage", "cold wall", "cold CPU", "cached wall", "cached CPU"], stage_rows),
        "",
        f"Estimate: held-out TV {model['holdout_tv_mean']:.3f} over {model['holdout_pairs']} pairs x "
        f"{model['holdout_samples']} fresh rollouts (an exact model would score {model['holdout_tv_floor_mean']:.3f} "
        f"against as many rollouts, a perfect estimate from {model['samples_per_pair']} samples "
        f"{model['holdout_tv_floor_estimate_mean']:.3f}); TV to the analytic model (section 7.4) {model['analytic_tv_mean']:.3f} mean, "
        f"{model['analytic_tv_median']:.3f} median; acceleration success {s['low']['success']:.3f} at low speed "
        f"(paper 0.9) and {s['high']['success']:.3f} at high speed (paper 0.5).",
        "",
        "The race (cached run; the figures of the cold run are identical: same seeds):",
        "",
        markdown_table(["policy", "reward/step", "/ expert", "finish rate", "V model", "V MuJoCo", "error"], race_rows),
        "",
        f"Machine load average (1 min) {load_before:.1f} before, {load_after:.1f} after (2 cores).",
    ]
    return "\n".join(lines)


def _verdict(est_wall: float, est_cpu: float, cold_wall: float, cold_cpu: float, cached_wall: float, cached_cpu: float,
             load: float) -> str:
    """Which targets the wall clock meets, and whether the CPU time would on free cores."""
    checks = [("estimate", est_wall, est_cpu, TARGET_ESTIMATE), ("cold run", cold_wall, cold_cpu, TARGET_COLD),
              ("cached run", cached_wall, cached_cpu, TARGET_CACHED)]
    wall = ", ".join(f"{n} {'meets' if w <= t else 'misses'}" for n, w, _, t in checks)
    cpu = ", ".join(f"{n} {'within' if c <= t else 'over'}" for n, _, c, t in checks)
    return (f"Wall clock against the targets: {wall} (load average {load:.1f} on 2 cores: other jobs held most of "
            f"the CPU). CPU time, i.e. the command's own cost, against the same targets: {cpu}; on free cores the "
            "wall clock is at most the CPU time (the rollouts use both cores).")
