"""What the gridworld reproductions (Tables 1-4) share: the run spec and the CSV of records.

A record is one (run, method) dict; the CSV holds one row per record, sorted by grid, draw
and method, floats to 6 significant digits.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from experiments.output import csv_text


@dataclass(frozen=True)
class RunSpec:
    """One gridworld run: ``size`` x ``size`` grid, ``regions``, demonstration ``horizon``,
    reward draw ``seed``, Monte Carlo evaluation ``trials``."""

    size: int
    regions: int
    horizon: int
    seed: int
    trials: int = 1000


def records_to_csv(records: list[dict], fields: Sequence[str], methods: Sequence[str]) -> str:
    order = list(methods)
    ordered = sorted(records, key=lambda r: (r["size"], r["regions"], r["seed"], order.index(r["method"])))
    return csv_text(ordered, list(fields))


def read_records(path: Path, types: dict[str, object]) -> list[dict]:
    """Rows of a records CSV, typed by ``types`` (field -> int/str/float or their names)."""
    path = Path(path)
    if not path.exists():
        return []

    def convert(name: str, value: str):
        kind = types[name]
        if kind in (int, "int"):
            return int(value)
        if kind in (str, "str"):
            return value
        return float(value)

    rows = []
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        for row in reader:
            try:
                rows.append({k: convert(k, v) for k, v in row.items()})
            except (KeyError, TypeError, ValueError):
                raise ValueError(f"{path}, line {reader.line_num}: not a row of this records file "
                                 f"(fields {sorted(types)}); move the file aside to start afresh") from None
    return rows
