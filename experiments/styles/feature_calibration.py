"""How often the race's feature check flags policies that drive the style: its false-alarm rate.

``python -m experiments.styles.feature_calibration [--seeds 10] [--n 1] [--episodes 20]
[--track racetrack-1] [--samples 20] [--output FILE]``: for each shipped style in MuJoCo, as ``apprentice reproduce
styles`` sets it up (the estimated model, the per-period ``PlanTracker`` demonstrator, its
``--episodes`` race episodes from seed 0 as the reference, ``n`` demonstrations per seed from
the reproduction's demonstration seeds), ``experiments.mujoco.job.feature_check`` is asked
about two policies that drive the style itself:

* the demonstrator's own plan raced as a greedy table (what a learner that recovered the
  style exactly would return: the complete policy);
* the tracker itself, over other seeded episodes (the same controller as the reference, so
  any flag is a false alarm by episode noise).

No true reward is used, and nothing here chose the check's constant (two standard errors,
``RACE_NOISE_Z``, shared with ``demonstration_check``). The race episodes of the reference and
of the table are the same for every seed; the demonstrations and the tracker's other episodes
change with the seed.
"""

from __future__ import annotations

import argparse
import sys

from experiments.argtypes import positive_int
from experiments.cli import run_interruptible
from experiments.output import diagnostic_report_status, markdown_table
from experiments.preflight import check_track_and_output

OTHER_EPISODES_SEED = 10_000  # the tracker's own episodes for seed k start at this + 1000 k


def calibrate(seeds: int, n: int, episodes: int, *, track: str = "racetrack-1", samples: int = 20) -> list[list[str]]:
    """One row per style: in how many seeds the feature check flags each of the two policies."""
    import abstraction
    import sim
    from experiments.mujoco.style_race import _demonstrator_controller, race_flags, style_features
    from experiments.styles.demonstrator import continuous_env, drive_style, style_domain, style_plan
    from experiments.styles.reproduce import DEMO_SEED
    from learning.domains.racetrack_styles import load_style, style_names

    env = sim.RacetrackEnv(track, max_steps=200)
    cenv = continuous_env(env)
    disc = abstraction.Discretizer.for_env(env)
    _, report = abstraction.estimate_model(env, samples=samples, seed=0, jobs=1)
    rows = []
    try:
        for name in style_names():
            dom = style_domain(report.domain, load_style(name))
            plan = style_plan(dom)
            features = style_features(disc, dom, gamma=dom.mdp.gamma)

            def demonstrate(k: int, seed: int) -> list:
                return drive_style(cenv, disc, plan, episodes=k, seed=seed,
                                   controller=_demonstrator_controller("tracker", plan, disc))

            reference = demonstrate(episodes, 0)
            table = sim.drive(env, abstraction.TablePolicy(plan, disc, mode="greedy"), episodes=episodes, seed=0)
            flags = {"table": 0, "tracker": 0}
            for seed in range(seeds):
                demos = demonstrate(n, DEMO_SEED + 1000 * seed)
                own = demonstrate(episodes, OTHER_EPISODES_SEED + 1000 * seed)
                for label, eps in (("table", table), ("tracker", own)):
                    reasons = race_flags(eps, reference, demos, gamma=dom.mdp.gamma, features=features)
                    flags[label] += any("drives unlike the demonstrations" in r for r in reasons)
                print(f"  {name} seed {seed}: table flagged {flags['table']}, tracker {flags['tracker']}",
                      file=sys.stderr, flush=True)
            rows.append([name, f"{flags['table']} / {seeds}", f"{flags['tracker']} / {seeds}"])
    finally:
        env.close()
        cenv.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.styles.feature_calibration",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=positive_int, default=10, help="demonstration seeds per style (default 10)")
    ap.add_argument("--n", type=positive_int, default=1, help="demonstrations per seed (default 1)")
    ap.add_argument("--episodes", type=positive_int, default=20,
                    help="MuJoCo episodes per policy, as reproduce styles' --episodes (default 20)")
    ap.add_argument("--track", default="racetrack-1", help="track (default racetrack-1)")
    ap.add_argument("--samples", type=positive_int, default=20,
                    help="rollouts per (state, action) for the model (default 20, the reproduction's)")
    ap.add_argument("--output", default=None, help="write the table to this markdown file")
    args = ap.parse_args(argv)
    try:  # before minutes of driving, not after
        check_track_and_output(args.track, args.output)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    rows, status = run_interruptible(  # stopped, nothing has been written yet
        lambda: calibrate(args.seeds, args.n, args.episodes, track=args.track, samples=args.samples))
    if status:
        return status
    table = markdown_table(["style", "the plan as a table: flagged", "the tracker's own episodes: flagged"], rows)
    table += (f"\n\n{args.seeds} seeds x {args.n} demonstration(s), {args.episodes} MuJoCo episodes per policy; "
              "flagged = the feature check names the run (its other checks are not counted here).")
    return diagnostic_report_status("experiments.styles.feature_calibration", "The race's feature check on policies "
                                    "that drive the style", __doc__, table, argv, args.output)


if __name__ == "__main__":
    sys.exit(main())
