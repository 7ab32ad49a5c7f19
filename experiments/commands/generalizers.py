"""``apprentice reproduce table1``: Tables 1 and 3 of the paper (section 7.2).

Every (size, regions, reward draw) is an independent run (``experiments.gridworld.table1_run``);
``--jobs N`` runs N at a time in separate processes. Finished runs are appended to
results/table1.csv as they complete and the tables are rewritten, so an interrupted
reproduction keeps its runs and ``--resume`` skips them.
"""

from __future__ import annotations

import argparse
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from experiments.gridworld.table1_report import read_records, write_reports
from experiments.output import output_dir
from experiments.gridworld.table1_run import RunSpec, run

# (size, regions) rows of Table 1 and the demonstration length by size (section 7.1).
ROWS = [(16, 16), (16, 64), (16, 256), (24, 64), (24, 144), (24, 576),
        (32, 64), (32, 256), (32, 1024), (48, 64), (48, 256), (48, 2304)]
HORIZON = {16: 50, 24: 50, 32: 100, 48: 200}
QUICK_ROWS = [(8, 4), (8, 16)]
QUICK_HORIZON = {8: 20}


def register_reproduce(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("table1", help="Tables 1 and 3: policy generalisers + LPAL on the gridworlds (section 7.2)")
    p.add_argument("--quick", action="store_true", help="8x8 grids, 2 draws, 200 trials: a smoke run")
    p.add_argument("--jobs", type=int, default=1, help="runs in parallel processes (default 1)")
    p.add_argument("--seeds", type=int, default=None, help="reward draws per row (default 10; quick: 2)")
    p.add_argument("--sizes", type=int, nargs="+", default=None, help="only these grid sizes (e.g. 16 24)")
    p.add_argument("--resume", action="store_true", help="keep the runs already in table1.csv, do only the rest")
    p.add_argument("--report-only", action="store_true", help="rewrite the tables from table1.csv, run nothing")
    p.add_argument("--note", action="append", default=[], help="a provenance note for the run notes of both tables (repeatable)")
    p.add_argument("--output-dir", type=Path, default=None, help="default results/ (quick: runs/table1-quick/, not committed)")
    p.set_defaults(func=reproduce_table1)


def _specs(args) -> list[RunSpec]:
    rows, horizon = (QUICK_ROWS, QUICK_HORIZON) if args.quick else (ROWS, HORIZON)
    if args.sizes:
        unknown = sorted(set(args.sizes) - {s for s, _ in rows})
        if unknown:
            raise ValueError(f"--sizes {unknown}: not a grid size of this table ({sorted(horizon)})")
        rows = [r for r in rows if r[0] in args.sizes]
    seeds = args.seeds if args.seeds is not None else (2 if args.quick else 10)
    if seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {seeds}")
    trials = 200 if args.quick else 1000
    specs = [RunSpec(size, regions, horizon[size], seed, trials) for size, regions in rows for seed in range(seeds)]
    # Seed by seed (an interrupted run leaves every row with as many draws), largest first
    # within a seed (the parallel runs finish together).
    return sorted(specs, key=lambda s: (s.seed, -s.size, -s.regions))


def reproduce_table1(args) -> int:
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    out_dir = output_dir(args.output_dir, quick=args.quick, name="table1")
    command = "apprentice reproduce table1" + (" " + " ".join(sys.argv[3:]) if len(sys.argv) > 3 else "")
    records = read_records(out_dir / "table1.csv") if args.resume or args.report_only else []
    if args.report_only and not records:
        raise ValueError(f"--report-only: no runs in {out_dir / 'table1.csv'}")
    done = {(r["size"], r["regions"], r["seed"]) for r in records}
    specs = [] if args.report_only else [s for s in _specs(args) if (s.size, s.regions, s.seed) not in done]
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TimeRemainingColumn())
    with Progress(*columns, transient=False) as progress:
        task = progress.add_task("table1 runs", total=len(specs))

        def finished(spec: RunSpec, result: list[dict]) -> None:
            records.extend(result)
            write_reports(records, out_dir, command, args.jobs, args.note)
            progress.update(task, advance=1, description=f"table1 {spec.size}x{spec.size}/{spec.regions} seed {spec.seed}")

        if args.jobs == 1:
            for spec in specs:
                finished(spec, run(spec))
        else:
            # One BLAS/HiGHS thread per process: the parallelism is across runs.
            os.environ.setdefault("OMP_NUM_THREADS", "1")
            with ProcessPoolExecutor(max_workers=args.jobs) as pool:
                futures = {pool.submit(run, spec): spec for spec in specs}
                for future in as_completed(futures):
                    finished(futures[future], future.result())
    if records:
        paths = write_reports(records, out_dir, command, args.jobs, args.note)
        print("wrote " + ", ".join(str(p) for p in paths))
    return 0
