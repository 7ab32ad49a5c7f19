"""Paired comparisons of the styles learners by seed, from committed ``styles.csv`` files.

``python -m experiments.styles.paired_report results/styles.csv [more.csv ...] [--pair A B]`` prints the
paired sections that ``apprentice reproduce styles`` writes into its ``styles.md``
(:func:`experiments.styles.reproduce.paired_section`: each bootstrapped learner minus its Monte
Carlo counterpart, and bootstrapped MaxEnt IRL minus bootstrapped MMP), for runs whose markdown
predates them or that were split over several invocations (e.g. one file per learner).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from experiments import registry
from experiments.styles.reproduce import PAIRED, paired_section


def read_rows(path: Path) -> list[dict]:
    """The run rows of a ``styles.csv`` (its ``#`` provenance line skipped), ratio/n/seed typed."""
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    rows = list(csv.DictReader(lines))
    if not rows or not {"setting", "style", "method", "n", "seed", "ratio"} <= set(rows[0]):
        raise ValueError(f"{path} is not a styles.csv (no setting/style/method/n/seed/ratio rows)")
    return [{**r, "n": int(r["n"]), "seed": int(r["seed"]), "ratio": float(r["ratio"])} for r in rows]


def read_all(paths: list[Path]) -> list[dict]:
    """The pooled rows of several ``styles.csv`` files; ValueError naming the first bad one."""
    rows = []
    for p in paths:
        try:
            rows += read_rows(p)
        except OSError as e:
            raise ValueError(str(e)) from None
    return rows


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.styles.paired_report",
                                     description="Paired differences by seed of the styles learners, from styles.csv files.")
    parser.add_argument("csv", nargs="+", type=Path, help="styles.csv files (their rows are pooled)")
    parser.add_argument("--pair", nargs=2, action="append", metavar=("A", "B"),
                        help="report A minus B (registry method names; repeatable) instead of the default pairs")
    args = parser.parse_args(argv)
    try:
        pairs = [tuple(registry.method(name) for name in pair) for pair in args.pair] if args.pair else PAIRED
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        rows = read_all(args.csv)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print("\n".join(paired_section(rows, pairs)) or "no (setting, style, n) has both learners of a compared pair on a common seed")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
