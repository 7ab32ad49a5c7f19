"""Every method of several ``styles.csv`` files side by side, on the cases they share.

``python -m experiments.styles.pooled A.csv B.csv [...] [--seeds ...] [--n ...] [--output FILE]``:
pools the run rows of the files (for example one reproduction of the generalisers and the
committed ones of the MMP and MaxEnt learners) and keeps only the (setting, style, n, seed)
cases that every method of that setting ran, so each column compares the methods on the same
demonstrations.
Per setting, one row per method and one column per (style, n): the mean ratio of the learned
policy's true style return to the demonstrator's over that column's shared seeds (their number
in brackets; ``--seeds`` keeps only some), then how many of the method's runs the trust column
flags (warnings that use no style reward).
Methods are in the registry's order; a method absent from every file is not listed.
``--paired`` adds the paired comparisons of ``apprentice reproduce styles`` (each bootstrapped
learner minus its Monte Carlo counterpart, per seed) on the shared cases, and ``--figure PNG``
draws them as its figure does (ratio against n per method and style, with the demonstrator's
line and, where a file's ``styles.md`` beside it names it, the paper's expert's), so slices of a
grid run by separate commands (n = 1 in one, n = 10 in another) make one figure.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

from experiments import registry
from experiments.output import atomic_write_bytes, diagnostic_report_status, markdown_table
from experiments.styles.paired_report import read_all
from experiments.styles.reproduce import is_flagged, paired_section

# the heading `apprentice reproduce styles` writes per (setting, style) into its styles.md
_HEADING = re.compile(r"^## (\S+), style (\S+) \(.*paper's expert: (-?[0-9.]+) of it\)$", re.MULTILINE)
# the columns the figure's summary averages besides the ratio (read_rows types only ratio, n, seed)
_NUMERIC = ("feature_distance", "learn_seconds", "learn_cpu_seconds", "finish_rate")


def common_cases(rows: list[dict]) -> tuple[list[dict], list[str]]:
    """The rows of the (setting, style, n, seed) cases that every method of their setting has,
    and the methods in the registry's order. A method appearing twice for one case keeps its
    first row."""
    methods = [m for m in registry.METHODS if any(r["method"] == m for r in rows)]
    of_setting: dict[str, set[str]] = {}
    for r in rows:
        of_setting.setdefault(r["setting"], set()).add(r["method"])
    first: dict[tuple, dict] = {}
    for r in rows:
        first.setdefault((r["setting"], r["style"], r["n"], r["seed"], r["method"]), r)
    by_case: dict[tuple, set[str]] = {}
    for (setting, style, n, seed, m) in first:
        by_case.setdefault((setting, style, n, seed), set()).add(m)
    shared = {case for case, present in by_case.items() if present >= of_setting[case[0]]}
    return [r for key, r in first.items() if key[:4] in shared], methods


def pooled_tables(rows: list[dict], n_values: list[int] | None = None, seeds: list[int] | None = None) -> str:
    """Markdown: per setting, mean ratio per method and (style, n) on the shared cases; each
    column's header says over how many seeds."""
    methods = common_cases(rows)[1]
    kept = _filtered(rows, n_values, seeds)
    if not kept:
        return "no (setting, style, n, seed) case has every method of these files"
    out = []
    for setting in sorted({r["setting"] for r in kept}):
        here = [r for r in kept if r["setting"] == setting]
        columns = sorted({(r["style"], r["n"]) for r in here})
        seeds_of = {c: sorted({r["seed"] for r in here if (r["style"], r["n"]) == c}) for c in columns}
        body = []
        for m in [m for m in methods if any(r["method"] == m for r in here)]:
            cells = []
            for style, n in columns:
                ratios = [r["ratio"] for r in here if r["method"] == m and r["style"] == style and r["n"] == n]
                cells.append(f"{np.mean(ratios):.3f}" if ratios else "")
            mine = [r for r in here if r["method"] == m]
            body.append([registry.METHODS[m].label, *cells, f"{sum(map(is_flagged, mine))} / {len(mine)}"])
        seeds = sorted({r["seed"] for r in here})
        out.append(f"### {setting} (seeds {', '.join(map(str, seeds))}; mean ratio to the demonstrator over the "
                   f"seeds in each column's brackets)\n\n"
                   + markdown_table(["method", *[f"{style} n={n} ({len(seeds_of[style, n])})" for style, n in columns],
                                     "runs flagged"], body))
    return "\n\n".join(out)


def paper_expert_ratios(paths: list[Path]) -> dict[tuple[str, str], float]:
    """(setting, style) -> the paper's expert's ratio to the demonstrator, from the ``styles.md``
    beside each CSV (the first file that names it wins); a file without one adds nothing."""
    out: dict[tuple[str, str], float] = {}
    for path in paths:
        md = path.with_suffix(".md")
        try:
            text = md.read_text()
        except (OSError, UnicodeDecodeError):
            continue
        for setting, style, ratio in _HEADING.findall(text):
            out.setdefault((setting, style), float(ratio))
    return out


def pooled_figure(rows: list[dict], paper: dict[tuple[str, str], float], n_values=None, seeds=None) -> bytes:
    """PNG: the shared cases drawn as ``apprentice reproduce styles`` draws its runs."""
    from experiments.styles.reproduce import _figure

    kept = _filtered(rows, n_values, seeds)
    if not kept:
        raise ValueError("no (setting, style, n, seed) case has every method of these files: nothing to draw")
    order = {m: i for i, m in enumerate(registry.METHODS)}  # the legend in the registry's order, as the tables
    numeric = [{**r, **{c: float(r.get(c) or "nan") for c in _NUMERIC}}
               for r in sorted(kept, key=lambda r: order[r["method"]])]
    refs = [{"setting": setting, "style": style, "paper_expert_ratio": paper.get((setting, style))}
            for setting, style in dict.fromkeys((r["setting"], r["style"]) for r in kept)]
    return _figure(numeric, refs)


def _filtered(rows: list[dict], n_values=None, seeds=None) -> list[dict]:
    kept, _ = common_cases(rows)
    if n_values:
        wanted_n = set(n_values)
        kept = [r for r in kept if r["n"] in wanted_n]
    if seeds is not None:
        wanted_seeds = set(seeds)
        kept = [r for r in kept if r["seed"] in wanted_seeds]
    return kept


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.styles.pooled", description=__doc__.splitlines()[0])
    ap.add_argument("csv", nargs="+", type=Path, help="styles.csv files (their rows are pooled)")
    ap.add_argument("--n", nargs="+", type=int, default=None, help="only these numbers of demonstrations")
    ap.add_argument("--seeds", nargs="+", type=int, default=None, help="only these seeds")
    ap.add_argument("--paired", action="store_true",
                    help="add the paired comparisons by seed (bootstrapped minus Monte Carlo learner)")
    ap.add_argument("--figure", default=None, metavar="PNG", help="also draw the shared cases into this PNG file")
    ap.add_argument("--output", default=None, help="write the tables to this markdown file")
    args = ap.parse_args(argv)
    try:
        rows = read_all(args.csv)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    unknown = sorted({r["method"] for r in rows} - set(registry.METHODS))
    if unknown:
        print(f"error: unknown method(s) {', '.join(unknown)} in the files", file=sys.stderr)
        return 2
    try:
        tables = pooled_tables(rows, args.n, args.seeds)
    except ValueError as e:  # a trust_warnings field that is not a number
        print(f"error: a trust_warnings value in the files is not a count: {e}", file=sys.stderr)
        return 2
    if args.paired:
        # in (setting, style, n) order: the files' order would put one file's n after another's
        cases = sorted(_filtered(rows, args.n, args.seeds), key=lambda r: (r["setting"], r["style"], r["n"]))
        tables += "\n\n" + "\n".join(paired_section(cases)).rstrip()
    if args.figure:
        try:
            atomic_write_bytes(args.figure, pooled_figure(rows, paper_expert_ratios(args.csv), args.n, args.seeds))
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        except OSError as e:
            print(f"error: cannot write {args.figure}: {e}", file=sys.stderr)
            return 2
    return diagnostic_report_status("experiments.styles.pooled", "Every styles method on the cases they share",
                                    __doc__, tables, argv, args.output)


if __name__ == "__main__":
    sys.exit(main())
