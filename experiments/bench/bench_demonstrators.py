"""Any demonstrator: does ``apprentice race --demonstrations FILE`` learn a table that drives as
well as the demonstrator, or say that it did not?

Demonstrators, each finishing every one of its own episodes: the three driving styles'
``PlanTracker`` drivers (``apprentice drive --controller style:NAME``, written for the style
experiments, not for this check) and two drivers written only for this check
(:mod:`experiments.unusual_drivers`): the continuous centerline driver with Gaussian noise
on its commands and a zig-zag driver weaving across its path.

For each demonstrator and n in {1, 5}: n episodes are recorded to a file as ``apprentice
drive --demonstrations`` does, ``apprentice race --demonstrations FILE`` runs on it (the
default learner and model, 20 MuJoCo episodes, no comparison row), and the demonstrator
drives the same 20 seeded episodes. Reward is the race's (5 per road step, 0 per wall
contact, 200 at the finish).

Target: the learned table finishes >= 0.99 of its episodes at a reward per step no lower
than the demonstrator's, or the race prints a warning saying the learned reward is not to
be trusted (and why). A case that does neither is a silent failure of the trust check.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from learning.trust import AGREEMENT_THRESHOLD, VALUE_AGREEMENT_THRESHOLD

TITLE = "Any demonstrator: the learned table finishes as well as the demonstrator, or the race warns"
DEMOS = (1, 5)
EPISODES = 20
TARGET_FINISH = 0.99
DEMO_SEED = 3_000_000


def demonstrators(track_name: str = "racetrack-1"):
    """``[(name, env, controller, metadata)]``: the demonstrators of the module docstring."""
    import sim
    from experiments.styles.demonstrator import style_controller
    from experiments.unusual_drivers import NoisyDriver, ZigZagDriver
    from learning.domains.racetrack_styles import style_names
    from sim.controllers import CenterlineDriver

    out = []
    for style in style_names():
        env, ctl, meta = style_controller(sim.RacetrackEnv(track_name), style)
        out.append((f"style:{style} (PlanTracker)", env, ctl, meta))
    cenv = sim.RacetrackEnv(track_name, action_mode="continuous")
    out.append(("noisy centerline (sigma 0.3)", cenv, NoisyDriver(CenterlineDriver(cenv.track, continuous=True), sigma=0.3),
                {"controller": "NoisyDriver", "sigma": 0.3}))
    out.append(("zig-zag (amplitude 0.6, period 2)", cenv, ZigZagDriver(cenv.track),
                {"controller": "ZigZagDriver", "amplitude": 0.6, "period": 2}))
    return out


def _case(name: str, env, ctl, meta: dict, n: int, episodes: int, workdir: Path) -> dict:
    import sim
    from abstraction.evaluation import measure_episodes
    from experiments.mujoco.job import RaceConfig, run_race

    demos = sim.drive(env, ctl, episodes=n, seed=DEMO_SEED)
    path = workdir / f"demos-{len(list(workdir.iterdir()))}.npz"
    sim.save_demonstrations(path, demos, metadata={**env.world.settings(), **meta, "episodes": n, "seed": DEMO_SEED})
    own = measure_episodes(sim.drive(env, ctl, episodes=episodes, seed=0), gamma=0.99)
    cfg = RaceConfig(demonstrations=path, episodes=episodes, seed=0, compare=False, jobs=1,
                     rerun=workdir / f"race-{path.stem}.rrd")
    res = run_race(cfg, command=f"apprentice race --demonstrations {path.name} --episodes {episodes} --no-compare")
    learned = res["learned"]
    ok = learned["finish_rate"] >= TARGET_FINISH and learned["reward_per_step"] >= own.reward_per_step
    warnings = learned.get("trust_warnings", [])
    return {"demonstrator": name, "n": n, "demo_finished": sum(t.finished for t in demos),
            "own_rps": own.reward_per_step, "own_finish": own.finish_rate,
            "learned_rps": learned["reward_per_step"], "learned_finish": learned["finish_rate"],
            "expert_rps": res["expert"]["reward_per_step"], "learn_seconds": learned["learn_seconds"],
            "weights": learned.get("weights"), "warnings": warnings,
            "agreement": (learned["agreement"], learned["explained_agreement"], learned["value_agreement"]),
            "learner_warned": bool(learned.get("learner_trust_warnings")),
            "verdict": "meets" if ok else ("warns" if warnings else "SILENT")}


def run(quick: bool = False) -> str:
    demos, episodes = ((1,), 5) if quick else (DEMOS, EPISODES)
    load_before = os.getloadavg()[0]
    cases = demonstrators()
    if quick:
        cases = cases[-2:]
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-demonstrators-") as tmp:
        for name, env, ctl, meta in cases:
            for n in demos:
                rows.append(_case(name, env, ctl, meta, n, episodes, Path(tmp)))
                r = rows[-1]
                print(f"  {name} n={n}: demonstrator {r['own_rps']:.2f}/{r['own_finish']:.2f} learned "
                      f"{r['learned_rps']:.2f}/{r['learned_finish']:.2f} {r['verdict']}", flush=True)
    for env in {id(c[1]): c[1] for c in cases}.values():
        env.close()
    return _report(rows, episodes, load_before, os.getloadavg()[0])


def _report(rows: list[dict], episodes: int, load_before: float, load_after: float) -> str:
    from experiments.output import markdown_table

    table = [[r["demonstrator"], r["n"], f"{r['demo_finished']}/{r['n']}", f"{r['own_rps']:.2f}",
              f"{r['own_finish']:.2f}", f"{r['learned_rps']:.2f}", f"{r['learned_finish']:.2f}",
              f"{r['learned_rps'] / r['own_rps']:.3f}",
              " / ".join("-" if x is None else f"{x:.2f}" for x in r["agreement"]),
              "yes" if r["learner_warned"] else "no", r["verdict"],
              "; ".join(r["warnings"]) if r["warnings"] else "-"] for r in rows]
    silent = [r for r in rows if r["verdict"] == "SILENT"]
    counts = {v: sum(r["verdict"] == v for r in rows) for v in ("meets", "warns", "SILENT")}
    not_all_finish = [r for r in rows if r["own_finish"] < 1.0]
    return "\n".join([
        f"Racetrack-1; per demonstrator and n, `apprentice race --demonstrations FILE --episodes {episodes} "
        "--no-compare` with the defaults (demonstration-aware model, bootstrapped MMP); the demonstrator drives the "
        f"same {episodes} seeded episodes. 'meets': the learned table finishes >= {TARGET_FINISH} at a reward per "
        "step >= the demonstrator's; 'warns': it does not, and the race printed the warning in the last column; "
        "'SILENT': neither. Agreement: the share of demonstrated actions the learned table takes, of demonstrated "
        "transitions it reproduces (`learning.trust.explained_agreement`) and of demonstrated actions its reward "
        "rates within one step's reward of its best (`learning.trust.value_agreement`, the race's test, threshold "
        f"{VALUE_AGREEMENT_THRESHOLD:.0%}); 'learner warns (actions)': the learner's own TrustWarning by the bare "
        f"action agreement (threshold {AGREEMENT_THRESHOLD:.0%}), which the race replaces.",
        "",
        markdown_table(["demonstrator", "demos", "demos finished", "demonstrator r/step", "demonstrator finish",
                        "learned r/step", "learned finish", "÷ demonstrator",
                        "agreement: actions / transitions / value", "learner warns (actions)", "verdict",
                        "race warning"], table),
        "",
        f"The learner's own action-agreement warning fires on {sum(r['learner_warned'] for r in rows)}/{len(rows)} "
        "cases; the race's trust warning (value agreement) on "
        f"{sum(any('not to be trusted' in w for w in r['warnings']) for r in rows)}/{len(rows)}. "
        f"Target (every demonstrator that finishes every episode, 1 or 5 demonstrations: meets or warns): "
        f"{counts['meets']} meet, {counts['warns']} warn, {counts['SILENT']} silent "
        f"({'meets' if not silent else 'misses'})."
        + ("" if not not_all_finish else " Demonstrators that did not finish every one of their own episodes "
           "(outside the target): " + ", ".join(sorted({r['demonstrator'] for r in not_all_finish})) + "."),
        "",
        f"Machine load average (1 min) {load_before:.1f} before, {load_after:.1f} after (2 cores).",
    ])
