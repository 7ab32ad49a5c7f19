"""``apprentice drive``: a driver in the MuJoCo racetrack, recorded with Rerun.

``--controller centerline`` (default) is the map-only centerline driver with discrete
commands (the five actions of the discrete model); ``centerline-continuous`` drives the
same path with continuous target velocities (``action_mode="continuous"``), the kind of
demonstration a logged human or robot driver gives; ``style:NAME`` is a driving style's
demonstrator: the optimal policy of the estimated model under the style's weights on the
rich basis, driven with continuous commands by ``sim.controllers.PlanTracker`` once per
decision period, or by ``sim.controllers.PlanServo`` at every physics step with
``--command-rate physics`` (the model is estimated with ``--samples`` rollouts per pair,
or loaded from the cache).
``--demonstrations FILE`` saves any of them for ``apprentice race --demonstrations FILE``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from experiments.argtypes import nonnegative_int, positive_int


CONTROLLERS = ("centerline", "centerline-continuous")


def _controller(text: str) -> str:
    """``--controller``: one of CONTROLLERS or ``style:NAME``."""
    if text in CONTROLLERS or (text.startswith("style:") and len(text) > len("style:")):
        return text
    raise argparse.ArgumentTypeError(f"must be {', '.join(CONTROLLERS)} or style:NAME, got {text!r}")


def register(subparsers) -> None:
    p = subparsers.add_parser("drive", help="drive the centerline driver in the MuJoCo racetrack (Rerun recording)")
    p.add_argument("--track", default="racetrack-1",
                   help="a shipped track (racetrack-1, racetrack-2, tiny) or a map file (default racetrack-1)")
    p.add_argument("--controller", type=_controller, default="centerline", metavar="NAME",
                   help="centerline: discrete actions; centerline-continuous: continuous target velocities; "
                        "style:NAME: a driving style's demonstrator with continuous commands (cautious, racer, "
                        "keep-right, or style:FILE.json) (default centerline)")
    p.add_argument("--command-rate", choices=("period", "physics"), default="period",
                   help="with style:NAME, one command per decision period (period, default: the demonstrator of "
                        "race --style and reproduce styles) or a command at every physics step (physics)")
    p.add_argument("--samples", type=positive_int, default=20,
                   help="with style:NAME, rollouts per (state, action) of the estimated model (default 20)")
    p.add_argument("--cache-dir", type=Path, default=None,
                   help="with style:NAME, the model cache (default $APPRENTICE_CACHE_DIR or runs/cache)")
    p.add_argument("--episodes", type=positive_int, default=20, help="seeded episodes (default 20)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="episode i is seeded seed + i (default 0)")
    p.add_argument("--speed-limit", type=float, default=1.0, help="cells per decision period, at most 2 (default 1)")
    p.add_argument("--max-steps", type=positive_int, default=200, help="decision steps before truncation (default 200)")
    p.add_argument("--start", choices=("fixed", "random"), default="fixed", help="start cell distribution (default fixed)")
    p.add_argument("--rerun", type=Path, metavar="PATH", help="write a Rerun recording (.rrd); open it with `rerun PATH`")
    p.add_argument("--demonstrations", type=Path, metavar="PATH", help="save the trajectories (.npz, see docs/sim.md)")
    p.add_argument("--mjcf", type=Path, metavar="PATH", help="write the compiled MuJoCo world (MJCF) for the viewer")
    p.add_argument("--video", type=Path, metavar="FILE.mp4",
                   help="an MP4 of the first episode through the camera that follows the car (every physics step, "
                        "played 2x)")
    p.add_argument("--camera", choices=("follow", "overview"), default="follow",
                   help="the video's camera: behind the car or the whole map from above (default follow)")
    p.set_defaults(func=_drive)


def _drive(args: argparse.Namespace) -> int:
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    import sim
    from sim.driving import drive, save_demonstrations
    from sim.recording import Recorder

    from experiments.preflight import check_output_file

    if args.episodes < 1:
        raise ValueError("--episodes must be >= 1")
    if args.command_rate != "period" and not args.controller.startswith("style:"):
        raise ValueError(f"--command-rate {args.command_rate} needs --controller style:NAME "
                         f"(the {args.controller} driver commands once per decision period)")
    if args.video is not None and args.video.suffix.lower() != ".mp4":
        raise ValueError(f"--video must name an .mp4 file, got {args.video}")
    for flag in ("rerun", "demonstrations", "mjcf", "video"):  # before the drive, not after it
        if getattr(args, flag):
            check_output_file(getattr(args, flag), f"--{flag}")
    # Not a terminal (a pipe, a log file): do not wrap the table at 80 columns.
    console = Console(width=None if sys.stdout.isatty() else 120)
    env, driver, meta, title = _driver(args)
    label = args.controller.replace(":", "-")
    if args.mjcf:
        env.world.save_xml(args.mjcf)
        console.print(f"wrote {args.mjcf} (open with `python -m mujoco.viewer --mjcf={args.mjcf}`)")
    t0 = time.perf_counter()
    if args.rerun:
        with Recorder(args.rerun, env.world) as rec:
            trajs = drive(env, driver, episodes=args.episodes, seed=args.seed, recorder=rec, label=label)
    else:
        trajs = drive(env, driver, episodes=args.episodes, seed=args.seed, label=label)
    elapsed = time.perf_counter() - t0

    table = Table(title=f"{title} on {env.track.name} (MuJoCo, {args.episodes} seeded episodes)")
    for col in ("episode", "seed", "steps", "finished", "return", "reward/step", "wall contacts/step"):
        table.add_column(col, justify="right")
    for t in trajs:
        table.add_row(str(t.episode), str(t.seed), str(t.steps), "yes" if t.finished else "no", f"{t.total_reward:g}",
                      f"{t.reward_per_step:.2f}", f"{t.wall_contacts / t.steps:.3f}")
    finished = [t for t in trajs if t.finished]
    table.add_section()
    table.add_row(
        "mean", "", f"{np.mean([t.steps for t in trajs]):.1f}", f"{len(finished) / len(trajs):.0%}",
        f"{np.mean([t.total_reward for t in trajs]):.1f}", f"{np.mean([t.reward_per_step for t in trajs]):.2f}",
        f"{np.mean([t.wall_contacts / t.steps for t in trajs]):.3f}",
    )
    console.print(table)
    steps_to_finish = [t.steps for t in finished]
    console.print(
        f"finish rate {len(finished)}/{len(trajs)}; steps to finish "
        + (f"mean {np.mean(steps_to_finish):.1f}, min {min(steps_to_finish)}, max {max(steps_to_finish)}" if finished else "-")
        + f"; {sum(t.steps for t in trajs) / elapsed:.0f} decision steps/s"
    )
    if args.rerun:
        console.print(f"wrote {args.rerun} (open with `rerun {args.rerun}`)")
    if args.demonstrations:
        save_demonstrations(args.demonstrations, trajs, metadata={
            **env.world.settings(), **meta, "controller_option": args.controller,
            "episodes": args.episodes, "seed": args.seed,
        })
        console.print(f"wrote {args.demonstrations}")
    if args.video:
        from sim.video import record_episode

        video_env = sim.RacetrackEnv(env.world.track, world=env.world, max_steps=args.max_steps, start=args.start,
                                     action_mode=env.action_mode, render_mode="rgb_array", camera=args.camera)
        clip = record_episode(video_env, driver, args.video, seed=args.seed)
        video_env.close()
        console.print(f"wrote {clip['path']} (episode 0, {clip['steps']} steps, {clip['frames']} frames at "
                      f"{clip['fps']:g} fps)")
    env.close()
    return 0


def _driver(args: argparse.Namespace):
    """``(env, controller, metadata, table title)`` of ``--controller``."""
    import sim
    from sim.controllers import CenterlineDriver

    continuous = args.controller == "centerline-continuous"
    env = sim.RacetrackEnv(args.track, max_steps=args.max_steps, start=args.start,
                           action_mode="continuous" if continuous else "discrete")
    if args.controller.startswith("style:"):
        from experiments.styles.demonstrator import style_controller

        env, driver, meta = style_controller(env, args.controller[len("style:"):], samples=args.samples,
                                              cache_dir=args.cache_dir or "default", rate=args.command_rate)
        return env, driver, meta, meta["controller"]
    driver = CenterlineDriver(env.track, speed_limit=args.speed_limit, continuous=continuous)
    meta = {"controller": "CenterlineDriver", "action_mode": "continuous" if continuous else "discrete",
            "speed_limit": args.speed_limit}
    return env, driver, meta, f"Centerline driver ({'continuous' if continuous else 'discrete'} commands)"
