"""Paired comparisons of the styles learners by seed, from committed ``styles.csv`` files.

``python -m experiments.styles.paired_report results/styles.csv [more.csv ...]`` prints the
paired sections that ``apprentice reproduce styles`` writes into its ``styles.md``
(:func:`experiments.styles.reproduce.paired_section`: each bootstrapped learner minus its Monte
Carlo counterpart, and bootstrapped MaxEnt IRL minus bootstrapped MMP), for runs whose markdown
predates them or that were split over several invocations (e.g. one file per learner).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from experiments.styles.reproduce import paired_section


def read_rows(path: Path) -> list[dict]:
    """The run rows of a ``styles.csv`` (its ``#`` provenance line skipped), ratio/n/seed typed."""
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    rows = list(csv.DictReader(lines))
    if not rows or not {"setting", "style", "method", "n", "seed", "ratio"} <= set(rows[0]):
        raise ValueError(f"{path} is not a styles.csv (no setting/style/method/n/seed/ratio rows)")
    return [{**r, "n": int(r["n"]), "seed": int(r["seed"]), "ratio": float(r["ratio"])} for r in rows]


def main(argv: list[str]) -> int:
    if not argv:
        print("usage: python -m experiments.styles.paired_report STYLES.csv [STYLES.csv ...]", file=sys.stderr)
        return 2
    rows = []
    for p in argv:
        try:
            rows += read_rows(Path(p))
        except (OSError, ValueError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    print("\n".join(paired_section(rows)) or "no (setting, style, n) has both learners of a compared pair on a common seed")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
