"""``apprentice track show`` and ``apprentice reproduce fig5 | fig7`` (sections 7.4-7.6)."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from experiments import registry
from experiments.commands.backend import add_backend_arguments, backend_flags, executor_from
from experiments.argtypes import nonnegative_int, positive_int, preset
from experiments.output import atomic_write_bytes, atomic_write_text, output_dir, stamp
from experiments.preflight import check_output_dir
from experiments.run_progress import CountProgress

QUICK = dict(seeds=1, max_trajectories=2)  # on the tiny test track: a smoke run of the whole pipeline
FULL = dict(seeds=10, max_trajectories=10)


def register(subparsers) -> None:
    track = subparsers.add_parser("track", help="racetrack maps (section 7.4)")
    sub = track.add_subparsers(dest="track_command", metavar="ACTION", required=True)
    show = sub.add_parser("show", help="print a map; --expert-png draws an expert run on it")
    show.add_argument("name", help="a shipped track (racetrack-1, racetrack-2, tiny) or a map file")
    show.add_argument("--expert-png", type=Path, metavar="PATH", help="write a PNG of the map with one expert run")
    show.add_argument("--start", choices=("fixed", "random"), default="fixed", help="start distribution (default fixed)")
    show.add_argument("--seed", type=nonnegative_int, default=0, help="seed of the drawn expert run")
    show.set_defaults(func=_show)


def register_reproduce(reproduce_subparsers) -> None:
    for figure, what in (("fig5", "homomorphism bootstrapping on the racetracks (section 7.5, Table 5)"),
                         ("fig7", "analytical bootstrapping on the racetracks (section 7.6, Table 6)")):
        p = reproduce_subparsers.add_parser(figure, help=f"Fig. {figure[-1]}: {what}")
        p.add_argument("--quick", action="store_true",
                       help=f"a smoke run: {QUICK['seeds']} seed, 1..{QUICK['max_trajectories']} trajectories, "
                            "on the tiny test track unless --tracks is given")
        p.add_argument("--seeds", type=positive_int, default=None,
                       help=f"number of seeds (default {FULL['seeds']}; --quick: {QUICK['seeds']})")
        p.add_argument("--max-trajectories", type=positive_int, default=None,
                       help=f"n = 1..this many trajectories (default {FULL['max_trajectories']}; "
                            f"--quick: {QUICK['max_trajectories']})")
        p.add_argument("--jobs", type=positive_int, default=None, help="worker processes (default: min(2, cores))")
        p.add_argument("--tracks", nargs="+", default=None, choices=["racetrack-1", "racetrack-2", "tiny"],
                       help="default: racetrack-1 racetrack-2 (tiny with --quick)")
        p.add_argument("--out", type=Path, default=None,
                       help=f"output directory (default results/; with --quick runs/{figure}-quick/, not committed)")
        p.add_argument("--no-resume", action="store_true",
                       help="recompute every group (by default finished groups are kept in OUT/.racetrack-runs/)")
        if figure == "fig7":
            p.add_argument("--diagnose", action="store_true",
                           help="also run the bootstrapped learners with the model's alpha (the paper's Eqs. 17/19 "
                                "as written; the figure's use the demonstrations' starts)")
        add_backend_arguments(p)
        p.set_defaults(func=_reproduce, figure=figure)


def _show(args: argparse.Namespace) -> int:
    import learning
    import models
    from experiments.racetrack.track_map import describe, draw_png, race_once
    from learning.domains.racetrack import racetrack

    d = racetrack(models.load_track(args.name), start=args.start)
    print(describe(d))
    if args.expert_png:
        expert = learning.plan(d.mdp, d.weights)
        steps = race_once(d, expert, seed=args.seed)
        title = f"{d.track.name}: an expert run, {len(steps)} steps" + (
            "" if steps and steps[-1][2] == 2 else " (no finish)")
        atomic_write_bytes(args.expert_png, draw_png(d, steps, title=title))
        print(f"wrote {args.expert_png}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from experiments.racetrack import figures as rf
    from experiments.racetrack.report import report

    seeds = preset(args.seeds, args.quick, QUICK["seeds"], FULL["seeds"])  # explicit flags beat --quick
    n_max = preset(args.max_trajectories, args.quick, QUICK["max_trajectories"], FULL["max_trajectories"])
    if seeds < 1 or n_max < 1:
        raise ValueError("--seeds and --max-trajectories must be >= 1")
    args.out = check_output_dir(output_dir(args.out, quick=args.quick, name=args.figure), "--out")
    jobs = args.jobs or rf.default_jobs()
    executor = executor_from(args, args.jobs if args.backend == "ray" else jobs)
    tracks = tuple(args.tracks or (["tiny"] if args.quick else ["racetrack-1", "racetrack-2"]))
    skipped = []
    if args.figure == "fig5":
        # The soft local homomorphism's dense Eq. 24 LPs do not fit in memory where a state has
        # hundreds of successors (racetrack-2: a finish restarts at any of ~200 random start cells).
        for t in tracks:
            need = rf.homomorphism_memory(t)
            if need > rf.HOMOMORPHISM_MEMORY_LIMIT:
                skipped.append(f"{t} (the largest one-step local MDPs need {need / 2**30:.1f} GiB per action "
                               f"in the Eq. 24 LP, over the {rf.HOMOMORPHISM_MEMORY_LIMIT / 2**30:.0f} GiB limit)")
                print(f"skipping {skipped[-1]}", file=sys.stderr)
        tracks = tuple(t for t in tracks if not any(x.startswith(t + " ") for x in skipped))
        if not tracks:
            raise ValueError("no track left to run: " + "; ".join(skipped))
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]

    cache = None if (args.quick or args.no_resume) else args.out / ".racetrack-runs"
    with CountProgress(f"{args.figure} (track, seed, n) groups") as progress:
        rows = rf.run_figure(args.figure, seeds=seeds, max_trajectories=n_max, tracks=tracks, jobs=jobs,
                             progress=progress, cache_dir=cache, executor=executor)
    if getattr(args, "diagnose", False):
        with CountProgress("fig7-diagnostic (track, seed, n) groups") as progress:
            rows += [r for r in rf.run_figure("fig7-diagnostic", seeds=seeds, max_trajectories=n_max, tracks=tracks,
                                              jobs=jobs, progress=progress, cache_dir=cache, executor=executor)
                     if r["method"] != "expert"]
    command = f"apprentice reproduce {args.figure}" + (" --quick" if args.quick else "")
    if not args.quick or args.seeds is not None:
        command += f" --seeds {seeds}"
    if not args.quick or args.max_trajectories is not None:
        command += f" --max-trajectories {n_max}"
    command += " --diagnose" * bool(getattr(args, "diagnose", False))
    command += f" --jobs {jobs}" + ("" if args.tracks is None else " --tracks " + " ".join(tracks))
    command += backend_flags(args)
    line = stamp(command)
    per_track = "; ".join(f"{t}: demonstrations of {rf.DEMO_LENGTH[t]} steps from a {rf.START[t]} start"
                          + (f" (a finish restarts at a {rf.RESTART[t]} start)" if t in rf.RESTART else "") + ", "
                          f"{rf.TRIALS[t][0]} trials of {rf.TRIALS[t][1]} steps" for t in tracks)
    setup = (f"Setup: {seeds} seed(s); n = 1..{n_max} expert trajectories; {per_track}; "
             f"this invocation took {time.perf_counter() - t0:.0f} s on {executor.describe()} (load average "
             f"{load0:.1f} at its start, {os.getloadavg()[0]:.1f} at its end, on {os.cpu_count()} cores)"
             + (f"; groups finished by earlier runs (in {cache}) were reused, not re-timed" if cache is not None else "")
             + ". Learning times are wall-clock per run and include whatever else shared the machine."
             + ("" if not skipped else " Not run: " + "; ".join(skipped) + "."))
    out = args.out
    table = {"fig5": "table5", "fig7": "table6"}[args.figure]
    atomic_write_text(out / f"{args.figure}.csv", rf.to_csv(rows, line))
    atomic_write_bytes(out / f"{args.figure}.png", rf.plot(rows, args.figure, tracks))
    text = report(rows, args.figure, tracks, line, setup)
    atomic_write_text(out / f"{table}.md", text)
    print(text)
    print(f"wrote {out / (args.figure + '.csv')}, {out / (args.figure + '.png')}, {out / (table + '.md')}")
    return 0
