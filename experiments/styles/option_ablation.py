"""One learner option against learning's default, paired by seed, from ``styles.csv`` files.

``python -m experiments.styles.option_ablation --baseline A.csv [...] --variant B.csv [...]
--option TEXT [--baseline-option TEXT] [--output FILE]``: the baseline files are ``apprentice
reproduce styles`` runs with learning's defaults (or with ``--baseline-option``), the variant
files the same command with one option added or changed (``TEXT`` names it, e.g.
``--unvisited-cost auto``). Seeds, n and styles being equal, both runs learn from the
same demonstrations, so each (setting, style, n, method) they share gives the mean ratio to the
demonstrator with each, the variant's minus the baseline's per seed with a 95 % t-interval, and
(in MuJoCo) the finish rates and how many runs the trust column flags. Then the paired
comparisons ``reproduce styles`` writes (each bootstrapped learner minus its Monte Carlo
counterpart), on the variant's runs.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

from experiments import registry
from experiments.output import diagnostic_report_status, markdown_table
from experiments.paired import INTERVAL_NOTE, paired
from experiments.styles.paired_report import read_all
from experiments.styles.reproduce import is_flagged, paired_section


def _by_case(rows: list[dict], side: str) -> dict[tuple, dict[int, dict]]:
    """Rows by (setting, style, n, method) and seed; ValueError if one run appears twice (files
    of two demonstrators, say, whose runs the CSV does not tell apart)."""
    out: dict[tuple, dict[int, dict]] = {}
    for r in rows:
        seeds = out.setdefault((r["setting"], r["style"], r["n"], r["method"]), {})
        if r["seed"] in seeds:
            raise ValueError(f"the {side} files hold two runs of {r['setting']} {r['style']} {r['method']} n={r['n']} "
                             f"seed {r['seed']} (runs of different demonstrators or options?): compare them in "
                             "separate reports")
        seeds[r["seed"]] = r
    return out


def _finish(rows) -> str:
    rates = [float(r.get("finish_rate") or "nan") for r in rows]
    return "n/a" if np.all(np.isnan(rates)) else f"{np.nanmean(rates):.2f}"


def comparison_table(baseline: list[dict], variant: list[dict], base_name: str = "default") -> str:
    """Per shared (setting, style, n, method): both means, the paired difference, finish rates, flags."""
    base, var = _by_case(baseline, "baseline"), _by_case(variant, "variant")
    order = {m: i for i, m in enumerate(registry.METHODS)}
    cases = sorted(set(base) & set(var), key=lambda c: (c[0], c[1], c[2], order.get(c[3], len(order))))
    table = []
    for case in cases:
        seeds = sorted(set(base[case]) & set(var[case]))
        if not seeds:
            continue
        b, v = [base[case][s] for s in seeds], [var[case][s] for s in seeds]
        p = paired({s: var[case][s]["ratio"] for s in seeds}, {s: base[case][s]["ratio"] for s in seeds})
        verdict = "yes" if p.holds else ("no: worse" if p.high < 0 else "no")
        table.append([case[0], case[1], str(case[2]), registry.method(case[3]).label, str(len(seeds)),
                      f"{np.mean([r['ratio'] for r in b]):.3f}", f"{np.mean([r['ratio'] for r in v]):.3f}",
                      p.per_seed(), p.interval(), verdict, f"{_finish(b)} / {_finish(v)}",
                      f"{sum(map(is_flagged, b))} / {sum(map(is_flagged, v))}"])
    if not table:
        raise ValueError("the baseline and variant files share no (setting, style, n, method, seed) case")
    return markdown_table(["setting", "style", "n", "method", "seeds", f"ratio, {base_name}", "ratio, option",
                           f"option minus {base_name}, per seed", "mean [95 %]", "option better",
                           f"finish rate ({base_name} / option)", f"flagged runs ({base_name} / option)"], table)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.styles.option_ablation", description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", nargs="+", type=Path, required=True, help="styles.csv files run with the defaults (or with --baseline-option)")
    ap.add_argument("--variant", nargs="+", type=Path, required=True, help="styles.csv files run with the option")
    ap.add_argument("--option", required=True, help="the option the variant adds, as the report names it")
    ap.add_argument("--baseline-option", default=None,
                    help="the option the baseline files were run with, as the report names it (default: none, "
                         "learning's defaults)")
    ap.add_argument("--output", default=None, help="write the report to this markdown file")
    args = ap.parse_args(argv)
    try:
        baseline, variant = read_all(args.baseline), read_all(args.variant)
        table = comparison_table(baseline, variant, "baseline" if args.baseline_option else "default")
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    against = f"`{args.baseline_option}` (the baseline)" if args.baseline_option else "the default"
    text = (f"Ratio to the demonstrator with `{args.option}` against {against}, same seeds and demonstrations. "
            + INTERVAL_NOTE + "\n\n" + table)
    within = "\n".join(paired_section(sorted(variant, key=lambda r: (r["setting"], r["style"], r["n"])))).rstrip()
    if within:
        text += f"\n\nWith `{args.option}`:\n\n" + re.sub(r"^## ", "### ", within, flags=re.MULTILINE)
    return diagnostic_report_status("experiments.styles.option_ablation", f"Learner option `{args.option}` against {against}",
                                    __doc__, text, argv, args.output)


if __name__ == "__main__":
    sys.exit(main())
