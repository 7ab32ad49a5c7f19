"""The gridworld commands (sections 7.1-7.3): ``apprentice reproduce table1`` (Tables 1 and 3),
``apprentice reproduce table2`` (Table 2 and Table 4's times) and ``apprentice bound`` (Theorem 1).

Every (size, regions, reward draw) is an independent run; ``--jobs N`` runs N at a time
in separate processes (``--backend ray`` on a Ray cluster instead). Table 1's finished runs are appended to results/table1.csv as they
complete and the tables rewritten, so an interrupted reproduction keeps its runs and
``--resume`` skips them.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Callable

from rich.console import Console
from rich.table import Table

from experiments.commands.backend import add_backend_arguments, executor_from
from experiments.gridworld import table2
from experiments.gridworld.records import RunSpec
from experiments.gridworld.table1_report import read_records, write_reports
from experiments.gridworld.table1_run import run as run_table1
from experiments.run_progress import RunProgress
from sim.executor import Executor
from experiments.output import output_dir
from experiments.preflight import check_output_dir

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
    add_backend_arguments(p)
    p.set_defaults(func=reproduce_table1)

    p = sub.add_parser("table2", help="Table 2 (and Table 4's times): bootstrapped MMP/LPAL on the gridworlds")
    p.add_argument("--quick", action="store_true", help="8x8 grids, 2 draws, 200 trials: a smoke run")
    p.add_argument("--seeds", type=int, default=None, help="reward draws per row (default 10; quick: 2)")
    p.add_argument("--jobs", type=int, default=1, help="runs in parallel processes (default 1)")
    p.add_argument("--report-only", action="store_true", help="rewrite table2.md from table2.csv, run nothing")
    p.add_argument("--output-dir", type=Path, default=None,
                   help="default results/ (quick: runs/table2-quick/, not committed)")
    add_backend_arguments(p)
    p.set_defaults(func=reproduce_table2)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bound", help="Theorem 1: Monte Carlo feature-count error bound for a domain")
    p.add_argument("--domain", default="gridworld:16:16",
                   help="gridworld:SIZE:REGIONS or racetrack:NAME (default gridworld:16:16)")
    p.add_argument("--trajectories", type=int, default=10, help="M, the number of demonstrations (default 10)")
    p.add_argument("--horizon", type=int, default=None,
                   help="H, their length (default: the shortest H whose cut-off tail gamma^H f+/(1-gamma) is at most "
                        "half of epsilon, so that the bound says something)")
    p.add_argument("--epsilon", type=float, default=None, help="error (default: 10%% of the feature range / (1-gamma))")
    p.add_argument("--delta", type=float, default=0.05, help="1 - confidence for the inverse (default 0.05)")
    p.add_argument("--force-size", action="store_true",
                   help="build the domain even when its estimated memory exceeds the free memory")
    p.set_defaults(func=print_bound)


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


def run_specs(specs: list[RunSpec], run: Callable[[RunSpec], list[dict]], executor: Executor | int, name: str,
              finished: Callable[[RunSpec, list[dict]], None]) -> None:
    """Every run of ``specs`` on ``executor`` (or that many local processes),
    ``finished(spec, records)`` in this process as each completes, under one progress bar."""
    if not isinstance(executor, Executor):
        if executor < 1:
            raise ValueError(f"--jobs must be >= 1, got {executor}")
        executor = Executor("local", executor)
    with RunProgress(len(specs), f"{name} runs") as progress:

        def done(spec: RunSpec, result: list[dict]) -> None:
            finished(spec, result)
            progress.advance(f"{spec.size}x{spec.size}/{spec.regions} seed {spec.seed}")

        executor.map(run, specs, lambda i, result: done(specs[i], result))


def _command(target: str) -> str:
    """The command line of this invocation; a ``--note`` text is shown as NOTE (the run notes hold it)."""
    args = list(sys.argv[3:])
    for i in range(len(args) - 1):
        if args[i] == "--note":
            args[i + 1] = "NOTE"
        elif args[i].startswith("--note="):
            args[i] = "--note=NOTE"
    return f"apprentice reproduce {target}" + (" " + " ".join(args) if args else "")


def reproduce_table1(args) -> int:
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    out_dir = check_output_dir(output_dir(args.output_dir, quick=args.quick, name="table1"), "--output-dir")
    command = _command("table1")
    records = read_records(out_dir / "table1.csv") if args.resume or args.report_only else []
    if args.report_only and not records:
        raise ValueError(f"--report-only: no runs in {out_dir / 'table1.csv'}")
    done = {(r["size"], r["regions"], r["seed"]) for r in records}
    specs = [] if args.report_only else [s for s in _specs(args) if (s.size, s.regions, s.seed) not in done]

    def finished(spec: RunSpec, result: list[dict]) -> None:
        records.extend(result)
        write_reports(records, out_dir, command, args.jobs, args.note)

    run_specs(specs, run_table1, executor_from(args, args.jobs), "table1", finished)
    if records:
        paths = write_reports(records, out_dir, command, args.jobs, args.note)
        print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def reproduce_table2(args) -> int:
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    seeds = args.seeds if args.seeds is not None else (2 if args.quick else 10)
    if seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {seeds}")
    rows = table2.QUICK_ROWS if args.quick else table2.ROWS
    horizon = 20 if args.quick else 50
    trials = 200 if args.quick else 1000
    specs = [RunSpec(s, r, horizon, seed, trials) for s, r in rows for seed in range(seeds)]
    out_dir = check_output_dir(output_dir(args.output_dir, quick=args.quick, name="table2"), "--output-dir")
    records: list[dict] = table2.read_records(out_dir / "table2.csv") if args.report_only else []
    if args.report_only and not records:
        raise ValueError(f"--report-only: no runs in {out_dir / 'table2.csv'}")
    if not args.report_only:
        run_specs(specs, table2.run, executor_from(args, args.jobs), "table2",
                  lambda spec, result: records.extend(result))
    previous = table2.runs_stamp(out_dir / "table2.md") if args.report_only else None
    paths = table2.write_reports(records, out_dir, _command("table2"), previous)
    _print_summary(records)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _print_summary(records: list[dict]) -> None:
    groups = table2._group(records)
    table = Table(title="Average reward per step (exact, mean over draws) and fraction of the expert")
    table.add_column("grid")
    for m in table2.METHODS:
        table.add_column(m, justify="right")
    for key in sorted(groups):
        e = groups[key]["expert"]["exact"].mean()
        cells = [f"{groups[key][m]['exact'].mean():.4f} ({groups[key][m]['exact'].mean() / e:.2f})"
                 for m in table2.METHODS]
        table.add_row(f"{key[0]}x{key[0]}/{key[1]}", *cells)
    Console().print(table)


def _domain(spec: str, force_size: bool = False):
    kind, _, rest = spec.partition(":")
    if kind == "gridworld":
        from learning.domains import gridworld
        from learning.resources import gridworld_cost, require_fits

        try:
            size, regions = (int(v) for v in rest.split(":"))
        except ValueError:
            raise ValueError(f"--domain gridworld:SIZE:REGIONS, got {spec!r}") from None
        if size < 1 or regions < 1:
            raise ValueError(f"--domain gridworld:SIZE:REGIONS needs SIZE >= 1 and REGIONS >= 1, got {spec!r}")
        if not force_size:
            require_fits(gridworld_cost(size, regions), "--force-size")
        return gridworld(size, regions)
    if kind == "racetrack":
        import models
        from learning.domains.racetrack import racetrack

        return racetrack(models.load_track(rest or "racetrack-1"))
    raise ValueError(f"unknown domain {spec!r} (gridworld:SIZE:REGIONS or racetrack:NAME)")


def horizon_for_tail(epsilon: float, f_max: float, gamma: float, share: float = 0.5) -> int:
    """The shortest H with gamma^H f_max / (1 - gamma) <= share * epsilon (Theorem 1's tail)."""
    if f_max <= 0 or gamma == 0.0:
        return 1
    return max(1, math.ceil(math.log(share * epsilon * (1.0 - gamma) / f_max) / math.log(gamma)))


def print_bound(args) -> int:
    from learning import hoeffding_bound, trajectories_needed

    if args.trajectories < 1:
        raise ValueError(f"--trajectories must be >= 1, got {args.trajectories}")
    if args.horizon is not None and args.horizon < 1:
        raise ValueError(f"--horizon must be >= 1, got {args.horizon}")
    if args.epsilon is not None and args.epsilon <= 0:
        raise ValueError(f"--epsilon must be > 0, got {args.epsilon}")
    if not 0.0 < args.delta < 1.0:
        raise ValueError(f"--delta must be in (0, 1), got {args.delta}")
    domain = _domain(args.domain, args.force_size)
    mdp = domain.mdp
    F = mdp.F.tocsc()  # per-feature ranges without a dense (S, k) copy
    lows, highs = F.min(axis=0).toarray().ravel(), F.max(axis=0).toarray().ravel()
    epsilons = [args.epsilon if args.epsilon is not None else 0.1 * max(hi - lo, 1e-12) / (1 - mdp.gamma)
                for lo, hi in zip(lows, highs)]
    if args.horizon is None:
        args.horizon = max(horizon_for_tail(e, float(hi), mdp.gamma) for e, hi in zip(epsilons, highs))
        print(f"H = {args.horizon}: the shortest horizon whose tail is at most half of epsilon (set --horizon to change)")
    table = Table(title=f"Theorem 1 on {args.domain}: M={args.trajectories}, H={args.horizon}, gamma={mdp.gamma}")
    for col in ("feature", "f-", "f+", "epsilon", "Pr(error >= eps) <=", f"M for 1-delta={1 - args.delta:g}",
                "tail gamma^H f+/(1-gamma)"):
        table.add_column(col, justify="right")
    k = mdp.n_features
    shown = range(k) if k <= 12 else list(range(6)) + list(range(k - 3, k))
    uninformative = []
    for i in shown:
        lo, hi = float(lows[i]), float(highs[i])
        eps = epsilons[i]
        p = hoeffding_bound(args.trajectories, args.horizon, eps, gamma=mdp.gamma, f_min=lo, f_max=hi)
        m = trajectories_needed(args.horizon, eps, args.delta, gamma=mdp.gamma, f_min=lo, f_max=hi)
        tail = mdp.gamma**args.horizon * hi / (1 - mdp.gamma)
        table.add_row(str(i), f"{lo:g}", f"{hi:g}", f"{eps:.4g}", f"{p:.4g}",
                      "none (eps <= tail)" if m == float("inf") else str(m), f"{tail:.4g}")
    Console().print(table)
    for i in range(k):
        if trajectories_needed(args.horizon, epsilons[i], args.delta, gamma=mdp.gamma, f_min=float(lows[i]),
                               f_max=float(highs[i])) == float("inf"):
            uninformative.append((i, epsilons[i], float(highs[i])))
    if uninformative:
        need = max(horizon_for_tail(e, hi, mdp.gamma) for _, e, hi in uninformative)
        print(f"{len(uninformative)} feature(s) get no bound: at H={args.horizon} the cut-off tail exceeds epsilon, so no "
              f"number of trajectories suffices. Use --horizon {need} or more, or a larger --epsilon.")
    if k > len(list(shown)):
        print(f"({k - len(list(shown))} more features with the same range not shown)")
    return 0
