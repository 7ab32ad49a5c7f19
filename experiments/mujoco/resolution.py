"""The learned table at the paper's resolution and at a finer one, raced in MuJoCo (results/resolution.md).

For each resolution the whole race (``apprentice race --resolution R``: model estimate,
expert demonstrations, bootstrapped MMP, MuJoCo episodes) runs with the same seeds, and the
file reports the learned policy's measured reward per step, steps to finish, wall contacts
and finishes beside the expert of the same model and the sizes and times of each stage.
The decision period and the velocity levels are the paper's at every resolution, so the
reward per step compares directly.

    python -m experiments.mujoco.resolution [--track racetrack-1] [--samples 10] [--episodes 50]
        [--resolutions 1 2] [--backend ray [--address ADDR]] [--out results/resolution.md]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from experiments.commands.backend import add_backend_arguments, backend_flags, executor_from
from experiments.output import atomic_write_text, stamp


def _run(args: argparse.Namespace, resolution: int, scratch: Path) -> dict:
    from experiments.mujoco.job import RaceConfig, run_race

    cfg = RaceConfig(track=args.track, demos=args.demos, episodes=args.episodes, samples=args.samples,
                     resolution=resolution, jobs=args.jobs, rerun=scratch / f"race-r{resolution}.rrd", compare=False,
                     executor=executor_from(args, args.jobs) if args.backend == "ray" else None)
    t0 = time.perf_counter()
    results = run_race(cfg, command=f"apprentice race --resolution {resolution}")
    results["wall_seconds"] = time.perf_counter() - t0
    return results


def _row(resolution: int, r: dict) -> str:
    learned, expert, model = r["learned"], r["expert"], r["model"]
    stages = r["stages"]
    return (f"| {resolution} | {model['pairs_estimated']:,} | {model['rollouts']:,} | {model['seconds']:.0f} "
            f"| {stages['learn']['seconds']:.1f} | {expert['reward_per_step']:.2f} | {learned['reward_per_step']:.2f} "
            f"| {learned['reward_ratio_to_expert']:.3f} | {learned['steps_to_finish']:.1f} "
            f"| {learned['wall_contacts_per_step']:.3f} | {learned['finish_rate']:.0%} | {model['holdout_tv_mean']:.3f} |")


def report(args: argparse.Namespace, runs: dict[int, dict], command: str) -> str:
    lines = [
        "# The learned table at a finer abstraction, in MuJoCo", "", stamp(command), "",
        f"Setup: {args.track}, fixed start; model from {args.samples} rollouts per (state, action) pair "
        f"(held-out TV on 1000 pairs x 50); {args.demos} expert demonstration(s) driven in MuJoCo by the optimal "
        f"table of the estimated model; the learner is the race's default (bootstrapped MMP); {args.episodes} "
        "seeded MuJoCo episodes per policy, the same seeds at every resolution. Resolution r splits every map cell "
        "into r x r discrete cells and keeps the paper's velocity levels, actions and one-second decision period, "
        "so reward per step compares across rows (5 per on-road step, 200 at the finish).", "",
        "| cells per map cell (r) | pairs estimated | rollouts | estimate s (when made, if cached) | learn s | expert reward/step "
        "| learned reward/step | ÷ expert | steps to finish | walls/step | finished | held-out TV |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
        *(_row(r, runs[r]) for r in sorted(runs)), "",
    ]
    base = runs.get(1)
    for r in sorted(runs):
        if r == 1 or base is None:
            continue
        diff = runs[r]["learned"]["reward_per_step"] - base["learned"]["reward_per_step"]
        lines.append(f"At r = {r} the learned table's reward per step in MuJoCo is {diff:+.2f} against the paper's "
                     f"resolution ({runs[r]['learned']['reward_per_step']:.2f} vs {base['learned']['reward_per_step']:.2f}); "
                     f"its expert's is {runs[r]['expert']['reward_per_step'] - base['expert']['reward_per_step']:+.2f}. "
                     f"The estimate took {runs[r]['model']['seconds'] / max(base['model']['seconds'], 1e-9):.1f}x "
                     f"the time of r = 1 and the learner {runs[r]['stages']['learn']['seconds'] / max(base['stages']['learn']['seconds'], 1e-9):.0f}x "
                     "(wall clock, on a shared machine). One model seed and one set of "
                     "demonstrations: a difference of this size is one draw, not a measured trend.")
    lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.mujoco.resolution", description=__doc__.split("\n")[0])
    p.add_argument("--track", default="racetrack-1")
    p.add_argument("--samples", type=int, default=10, help="rollouts per (state, action) pair (default 10)")
    p.add_argument("--episodes", type=int, default=50, help="MuJoCo episodes per policy (default 50)")
    p.add_argument("--demos", type=int, default=1, help="expert demonstrations (default 1)")
    p.add_argument("--resolutions", type=int, nargs="+", default=[1, 2], help="cells per map cell (default 1 2)")
    p.add_argument("--jobs", type=int, default=None, help="rollout threads (local) or the local Ray instance's CPUs")
    p.add_argument("--out", type=Path, default=Path("results/resolution.md"))
    add_backend_arguments(p)
    args = p.parse_args(argv)
    command = ("python -m experiments.mujoco.resolution" + f" --track {args.track} --samples {args.samples} "
               f"--episodes {args.episodes} --demos {args.demos} --resolutions "
               + " ".join(map(str, args.resolutions)) + backend_flags(args))
    with tempfile.TemporaryDirectory() as scratch:
        runs = {r: _run(args, r, Path(scratch)) for r in args.resolutions}
    text = report(args, runs, command)
    atomic_write_text(args.out, text)
    print(text)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
