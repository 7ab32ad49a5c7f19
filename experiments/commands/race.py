"""``apprentice race`` (the main job, ``make run``) and ``apprentice reproduce mujoco`` (Fig. 7 in MuJoCo).

See docs/race.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from experiments.commands.backend import add_backend_arguments, executor_from
from experiments.argtypes import add_unvisited_cost_argument, nonnegative_int, positive_int


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "race", help="estimate the discrete model from MuJoCo, learn from demonstrations, race the table policy")
    p.add_argument("--track", default="racetrack-1",
                   help="a shipped track (racetrack-1, racetrack-2, tiny) or a map file (default racetrack-1)")
    p.add_argument("--demos", type=nonnegative_int, default=1, help="expert demonstrations recorded in MuJoCo (default 1)")
    p.add_argument("--demonstrations", type=Path, metavar="FILE",
                   help="use recorded demonstrations (.npz of `apprentice drive --demonstrations`) instead")
    p.add_argument("--method", default=None,
                   help="learner (default bootstrapped-mmp); `--method list` prints the choices")
    p.add_argument("--episodes", type=positive_int, default=100, help="seeded MuJoCo episodes per compared policy (default 100)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="race episode i is seeded seed + i (default 0)")
    p.add_argument("--samples", type=positive_int, default=20, help="rollouts per (state, action) for the model (default 20)")
    p.add_argument("--model-seed", type=nonnegative_int, default=0, help="seed of the model estimation (default 0)")
    p.add_argument("--max-steps", type=positive_int, default=200, help="decision steps before an episode is truncated (default 200)")
    p.add_argument("--start", choices=("fixed", "random"), default="fixed", help="start distribution (default fixed)")
    p.add_argument("--policy", choices=("greedy", "sample"), default="greedy",
                   help="table lookup: most probable action or a draw from the row (default greedy)")
    p.add_argument("--jobs", type=positive_int, default=None, help="rollout threads (default: one per core)")
    p.add_argument("--cache-dir", type=Path, default=None, help="model cache (default $APPRENTICE_CACHE_DIR or runs/cache)")
    p.add_argument("--no-cache", action="store_true", help="estimate the model afresh and do not store it")
    p.add_argument("--holdout-pairs", type=nonnegative_int, default=1000,
                   help="pairs re-rolled for the held-out TV distance (default 1000; 0 skips)")
    p.add_argument("--model", choices=("demonstrations", "uniform"), default="demonstrations",
                   help="the learners' model: the uniform estimate with the rows the demonstrations visit "
                        "re-estimated where the car was (default), or the uniform estimate alone")
    p.add_argument("--actions", choices=("auto", "inferred", "command"), default="auto",
                   help="demonstrated actions: the model's best explanation of each step (inferred), the command "
                        "(command), or inferred for continuous commands and the command otherwise (auto, default)")
    p.add_argument("--style", metavar="NAME",
                   help="learn a driving style instead of the paper's expert: a shipped style "
                        "(cautious, racer, keep-right) or a style .json file; see docs/race.md")
    p.add_argument("--demonstrator", choices=("tracker", "servo", "table"), default="tracker",
                   help="with --style: drive the style's plan with continuous commands once per decision period "
                        "(tracker, default), with continuous commands at every physics step (servo), "
                        "or as the discrete table (table)")
    p.add_argument("--no-compare", action="store_true", help="do not race Monte Carlo MMP beside the chosen method")
    add_unvisited_cost_argument(p)
    p.add_argument("--resolution", type=int, default=1,
                   help="discrete cells per map cell and axis (default 1, the paper's grid; 2 is four times the states)")
    add_backend_arguments(p)
    p.add_argument("--force-size", action="store_true",
                   help="estimate the model even when its estimated memory exceeds the free memory")
    p.add_argument("--rerun", type=Path, metavar="PATH",
                   help="the Rerun recording (default runs/race.rrd); the results go beside it, named after it "
                        "(runs/race.results.json)")
    p.set_defaults(func=_race)


def register_reproduce(reproduce_subparsers) -> None:
    p = reproduce_subparsers.add_parser("mujoco", help="Fig. 7 (MC/boot MMP, MC/boot LPAL) evaluated in MuJoCo")
    p.add_argument("--quick", action="store_true",
                   help="a smoke run: 1 seed, 1..2 demonstrations, 10 episodes (explicit flags still win)")
    p.add_argument("--track", default="racetrack-1", help="track (default racetrack-1)")
    p.add_argument("--seeds", type=positive_int, default=None, help="seeds (default 10; --quick: 1)")
    p.add_argument("--max-trajectories", type=positive_int, default=None,
                   help="n = 1..this many demonstrations (default 10; --quick: 2)")
    p.add_argument("--episodes", type=positive_int, default=None,
                   help="MuJoCo episodes per learned policy (default 20; --quick: 10)")
    p.add_argument("--samples", type=positive_int, default=20, help="rollouts per (state, action) for the model (default 20)")
    p.add_argument("--jobs", type=positive_int, default=None, help="worker processes (default: min(2, cores))")
    p.add_argument("--methods", nargs="+", default=None, help="subset of the Fig. 7 methods (keys)")
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (default results/; with --quick runs/mujoco-quick/, not committed)")
    add_unvisited_cost_argument(p)
    p.add_argument("--from-csv", type=Path, default=None, metavar="CSV",
                   help="no run: rewrite mujoco.md and mujoco.png from a finished run's mujoco.csv (into --out, "
                        "default beside the CSV); the model is the run's, loaded from the cache")
    add_backend_arguments(p)
    p.set_defaults(func=_reproduce)


def _command_line() -> str:
    return "apprentice " + " ".join(sys.argv[1:]) if sys.argv and sys.argv[0].endswith("apprentice") else "apprentice race"


def _race(args: argparse.Namespace) -> int:
    from rich.console import Console

    from experiments.mujoco.demonstration_fit import fit_caption
    from experiments.mujoco.job import RaceConfig, run_race
    from experiments.mujoco.summary import summary_table
    from experiments.registry import METHODS

    if args.method == "list":
        for name, m in sorted(METHODS.items()):
            print(f"{name:<36} {m.label}")
        return 0
    console = Console(width=None if sys.stdout.isatty() else 160)  # a log file: no wrapping
    cfg = RaceConfig(
        track=args.track, demos=args.demos, demonstrations=args.demonstrations,
        method=args.method or RaceConfig.method,
        episodes=args.episodes, seed=args.seed, samples=args.samples, model_seed=args.model_seed,
        max_steps=args.max_steps, start=args.start, jobs=args.jobs, cache_dir=args.cache_dir, no_cache=args.no_cache,
        rerun=args.rerun, policy_mode=args.policy, holdout_pairs=args.holdout_pairs, compare=not args.no_compare,
        resolution=args.resolution,
        executor=executor_from(args, args.jobs) if args.backend == "ray" else None,
        model=args.model, actions=args.actions, force_size=args.force_size, unvisited_cost=args.unvisited_cost,
    )
    if args.style:
        from experiments.mujoco.style_race import run_style_race, style_summary_table

        results = run_style_race(cfg, args.style, demonstrator=args.demonstrator, console=console,
                                 command=_command_line())
        console.print(style_summary_table(results))
        console.print(f"wrote {results['rrd']} (open with `rerun {results['rrd']}`) and {results['results_path']}")
        return 0
    results = run_race(cfg, console=console, command=_command_line())
    console.print(summary_table(results))
    console.print(fit_caption(results))
    console.print(f"wrote {results['rrd']} (open with `rerun {results['rrd']}`) and {results['results_path']}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from experiments.mujoco.figure import reproduce

    return reproduce(args)
