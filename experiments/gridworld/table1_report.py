"""Tables 1 and 3 of the paper from the per-run records of ``experiments.gridworld.table1_run``.

Writes results/table1.md (average rewards, ours beside the paper's, the paper's claims
checked row by row and why ours differ), results/table1.csv (every run and method) and
results/table3.md (learning times beside the paper's).
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from experiments.gridworld import records as gridworld_records
from experiments import registry
from experiments.output import atomic_write_text, markdown_table, stamp
from experiments.gridworld.table1_run import METHODS, Record

# Table 1 of the paper (average reward per step), columns in METHODS order.
PAPER_TABLE1 = {
    (16, 16): (0.4672, 0.4692, 0.4663, 0.0380, 0.3825, 0.4672, 0.4370, 0.4635),
    (16, 64): (0.5281, 0.5310, 0.5210, 0.0255, 0.4607, 0.5218, 0.5038, 0.5198),
    (16, 256): (0.3988, 0.4029, 0.4053, 0.0555, 0.3672, 0.3915, 0.3180, 0.4062),
    (24, 64): (0.6407, 0.6386, 0.6394, 0.0149, 0.5855, 0.6394, 0.5530, 0.6334),
    (24, 144): (0.5916, 0.5892, 0.5827, 0.0400, 0.5206, 0.5890, 0.5069, 0.5876),
    (24, 576): (0.3568, 0.3553, 0.3489, 0.0439, 0.2814, 0.3114, 0.2701, 0.2814),
    (32, 64): (0.6204, 0.6179, 0.6188, 0.0145, 0.5694, 0.6198, 0.5735, 0.6177),
    (32, 256): (0.5773, 0.5779, 0.5726, 0.0556, 0.5118, 0.5730, 0.4372, 0.5729),
    (32, 1024): (0.4756, 0.4778, 0.4751, 0.0394, 0.4482, 0.4751, 0.4090, 0.4706),
    (48, 64): (0.6751, 0.6751, 0.6732, 0.0141, 0.6234, 0.6732, 0.6052, 0.6653),
    (48, 256): (0.6992, 0.7006, 0.6909, 0.0603, 0.6587, 0.6999, 0.6437, 0.6997),
    (48, 2304): (0.4950, 0.4972, 0.4876, 0.0528, 0.4640, 0.4913, 0.4437, 0.4330),
}
# Table 3 of the paper (seconds), columns in METHODS[1:] order.
PAPER_TABLE3 = {
    (16, 16): (0.26, 33.65, 0.3, 0.44, 0.15, 0.17, 0.16),
    (16, 64): (0.46, 30.09, 0.53, 0.67, 0.26, 0.3, 0.29),
    (16, 256): (0.73, 32.61, 0.74, 0.85, 0.62, 0.66, 0.62),
    (24, 64): (2.11, 107.27, 1.79, 2.61, 0.64, 0.87, 0.63),
    (24, 144): (3.56, 111.18, 1.79, 3.59, 1.34, 1.63, 1.37),
    (24, 576): (3.36, 108.71, 3.48, 4.26, 2.88, 3.47, 2.91),
    (32, 64): (1.27, 214.28, 1.66, 3.19, 1.65, 2.18, 1.73),
    (32, 256): (2.96, 225.24, 3.28, 4.86, 3.3, 4.19, 3.35),
    (32, 1024): (11.97, 226.46, 11.84, 13.7, 13.15, 12.55, 11.97),
    (48, 64): (3.24, 577.67, 6.21, 27.55, 6.21, 7.63, 6.3),
    (48, 256): (9.45, 590.41, 13.06, 58.89, 12.37, 13.7, 12.39),
    (48, 2304): (89.3, 671.9, 93.36, 183.47, 92.08, 93.62, 91.82),
}
SHORT = registry.TABLE1_SHORT
# results keys of the methods this module's claims name
_KEYS = registry.keys(registry.TABLE1)
COMPLETE, SOFT_HOM, MONTE_CARLO, MAX_ENT, EUCLIDEAN, REGRESSION, MANHATTAN = (_KEYS[m.name] for m in (
    registry.LPAL_COMPLETE_POLICY, registry.LPAL_SOFT_LOCAL_HOMOMORPHISM, registry.LPAL,
    registry.LPAL_MAXIMUM_ENTROPY, registry.LPAL_KNN_EUCLIDEAN, registry.LPAL_REGRESSION, registry.LPAL_KNN))

FIELDS = list(Record.__dataclass_fields__)


# ---- records <-> CSV --------------------------------------------------------------------

def records_to_csv(records: list[dict]) -> str:
    return gridworld_records.records_to_csv(records, FIELDS, METHODS)


def read_records(path: Path) -> list[dict]:
    return gridworld_records.read_records(path, {name: f.type for name, f in Record.__dataclass_fields__.items()})


# ---- aggregation --------------------------------------------------------------------------

def _group(records: list[dict]) -> dict[tuple[int, int], dict[str, dict[str, np.ndarray]]]:
    """(size, regions) -> method -> field -> values over seeds (seed order)."""
    cells: dict = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))
    for r in sorted(records, key=lambda r: r["seed"]):
        for key in ("exact", "monte_carlo", "seconds", "generalise_seconds", "lpal_seconds", "seed"):
            cells[(r["size"], r["regions"])][r["method"]][key].append(r[key])
    return {row: {m: {k: np.asarray(v, dtype=float) for k, v in f.items()} for m, f in ms.items()}
            for row, ms in cells.items()}


def _fmt(x: float, digits: int = 4) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def _one_cell(size: int, regions: int) -> bool:
    return regions == size * size


def check_claims(groups) -> list[tuple[str, str, bool, str]]:
    """The paper's orderings on our means: (row, claim, holds, numbers)."""
    out = []
    for (size, regions), ms in sorted(groups.items()):
        if not all(m in ms for m in METHODS):
            continue
        mean = {m: float(ms[m]["exact"].mean()) for m in METHODS}
        ratio = {m: mean[m] / mean["expert"] for m in METHODS}
        row = f"{size}x{size}, {regions}"
        out.append((row, "complete policy >= 0.98 expert", ratio[COMPLETE] >= 0.98,
                    f"{ratio[COMPLETE]:.3f}"))
        if not _one_cell(size, regions):
            for m in (SOFT_HOM, EUCLIDEAN, MANHATTAN):
                out.append((row, f"{m} >= 0.95 expert", ratio[m] >= 0.95, f"{ratio[m]:.3f}"))
        best_local = min(mean[m] for m in (SOFT_HOM, EUCLIDEAN, MANHATTAN))
        out.append((row, "maximum entropy < soft hom. and both k-NN", mean[MAX_ENT] < best_local,
                    f"{mean[MAX_ENT]:.4f} vs {best_local:.4f}"))
        out.append((row, "maximum entropy > Monte Carlo", mean[MAX_ENT] > mean[MONTE_CARLO],
                    f"{mean[MAX_ENT]:.4f} vs {mean[MONTE_CARLO]:.4f}"))
    return out


# ---- Table 1 ----------------------------------------------------------------------------

def table1_markdown(records: list[dict], command: str) -> str:
    groups = _group(records)
    seeds = sorted({r["seed"] for r in records})
    headers = ["size", "regions", "H", *[SHORT[m] for m in METHODS]]
    horizon = {(r["size"], r["regions"]): r["horizon"] for r in records}
    ours, ours_mc, paper, ratios = [], [], [], []
    for key in sorted(groups):
        size, regions = key
        ms = groups[key]
        lead = [f"{size}x{size}", regions, horizon[key]]
        ours.append(lead + [_mean_std(ms.get(m, {}).get("exact")) for m in METHODS])
        ours_mc.append(lead + [_fmt(float(ms[m]["monte_carlo"].mean())) if m in ms else "n/a" for m in METHODS])
        p = PAPER_TABLE1.get(key)
        paper.append(lead + ([_fmt(v) for v in p] if p else ["n/a"] * len(METHODS)))
        row = lead[:2]
        for i, m in enumerate(METHODS[1:], start=1):
            r_ours = float(ms[m]["exact"].mean() / ms["expert"]["exact"].mean()) if m in ms else math.nan
            r_paper = p[i] / p[0] if p else math.nan
            row.append(f"{_fmt(r_ours, 3)} ({_fmt(r_paper, 3)})")
        ratios.append(row)
    n_runs = {k: len(v["expert"]["exact"]) for k, v in groups.items() if "expert" in v}
    claims = check_claims(groups)
    parts = [
        "# Table 1: gridworld average reward per step (section 7.2)",
        "",
        stamp(command),
        "",
        "Protocol (section 7.1-7.2): an x-by-x gridworld, 4 compass actions failing with probability 0.3",
        "(random move), gamma = 0.99, start (0, 0); one indicator feature per square region, weights 0",
        "with probability 0.9 and U(0, 1) otherwise (one draw per seed). The expert is the optimal",
        f"deterministic policy; {N_TRAJ} demonstrations of length H (50, 50, 100, 200 by size). Each",
        "column generalises the demonstrations (or, for Monte Carlo, estimates Eq. 13 counts from",
        "them), gives the Eq. 5 feature counts of the generalised policy to LPAL (Eqs. 11-12), and",
        "scores LPAL's policy by its average reward per step over H steps from (0, 0).",
        f"Seeds (reward draws): {len(seeds)} ({seeds[0]}..{seeds[-1]}); runs per row: "
        + ", ".join(f"{k[0]}x{k[0]}/{k[1]}: {v}" for k, v in sorted(n_runs.items())) + ".",
        "",
        "## Ours: exact expectation, mean ± std over the reward draws",
        "",
        markdown_table(headers, ours),
        "",
        "## Ours: the paper's estimate (1000 Monte Carlo trials), mean over the reward draws",
        "",
        markdown_table(headers, ours_mc),
        "",
        "## The paper's Table 1 (one reward draw per row, as far as the paper says)",
        "",
        markdown_table(headers, paper),
        "",
        "## Ratio to the expert: ours (paper)",
        "",
        markdown_table(["size", "regions", *[SHORT[m] for m in METHODS[1:]]], ratios),
        "",
        "## The paper's claims, checked on our means",
        "",
        markdown_table(["row", "claim", "holds", "ours"], [[r, c, "yes" if ok else "**no**", v] for r, c, ok, v in claims]),
        "",
        "## Where ours differ from the paper, and why",
        "",
        *differences(groups, claims),
        "",
    ]
    return "\n".join(parts)


N_TRAJ = 10


def _mean_std(values) -> str:
    if values is None or len(values) == 0:
        return "n/a"
    std = float(values.std(ddof=1)) if len(values) > 1 else 0.0
    return f"{values.mean():.4f} ± {std:.3f}"


def differences(groups, claims) -> list[str]:
    """Data-driven notes on where and why our numbers differ from the paper's."""
    notes = [
        "- **Absolute values.** The paper's rows come from its own random reward weights (section 7.1",
        "  does not give them); ours average several draws, so only the ratios to the expert and the",
        "  orderings are comparable, and the std column shows how much a single draw moves a row.",
    ]
    notes += [
        "- **What was tuned, on what: nothing.** Every column runs `learning`'s defaults: the generalisers",
        "  with the paper's settings (soft local homomorphism d = 1, epsilon = 0; k-NN by the nearest",
        "  demonstrated states; regression of degree 2), LPAL with `solver=\"auto\"`, `signs=\"nonnegative\"`",
        "  and `select=\"solver\"`. No MMP runs in this table.",
    ]
    runs = {key: len(ms["expert"]["exact"]) for key, ms in groups.items() if "expert" in ms}
    if runs and min(runs.values()) < max(runs.values()):
        short = [f"{k[0]}x{k[0]}/{k[1]} ({n})" for k, n in sorted(runs.items()) if n < max(runs.values())]
        notes += [
            f"- **Fewer reward draws on some rows:** {', '.join(short)} against {max(runs.values())} elsewhere: the",
            "  missing runs did not finish (the run notes at the end say why, where known);",
            "  `apprentice reproduce table1 --resume` runs the missing draws and rewrites these tables.",
        ]
    failed = [c for c in claims if not c[2]]
    if not failed:
        notes.append("- **Orderings.** Every claim of the paper listed above holds on our means.")
    else:
        notes.append("- **Orderings that do not hold on our means:** "
                     + "; ".join(f"{r}: {c} ({v})" for r, c, _, v in failed) + ".")
    lpal_gap = []
    for key, ms in sorted(groups.items()):
        if COMPLETE in ms and "expert" in ms:
            lpal_gap.append(float(ms[COMPLETE]["exact"].mean() / ms["expert"]["exact"].mean()))
    if lpal_gap:
        notes += [
            "- **Why LPAL reproduces the generalised policy's value.** The region indicators partition",
            "  the states, so sum_i v_i = 1/(1 - gamma) for every policy and LPAL's margin",
            "  min_i (v_i - v^E_i) can never exceed 0; the generalised policy itself reaches 0, so LPAL",
            "  returns a policy with the same region counts v_i and hence the same discounted value as",
            "  the generalised policy. Columns therefore rank the generalisers by the discounted value of",
            "  their completions; the average reward over H steps from (0, 0) can still differ slightly",
            f"  (complete policy / expert ranges {min(lpal_gap):.3f}-{max(lpal_gap):.3f} over the rows).",
        ]
    mc = {key: float(ms[MONTE_CARLO]["exact"].mean() / ms["expert"]["exact"].mean())
          for key, ms in groups.items() if MONTE_CARLO in ms and "expert" in ms}
    paper_mc = {key: PAPER_TABLE1[key][3] / PAPER_TABLE1[key][0] for key in mc if key in PAPER_TABLE1}
    if mc:
        lo, hi = min(mc.values()), max(mc.values())
        notes += [
            f"- **Monte Carlo is much better here than in the paper** (ours {lo:.2f}-{hi:.2f} of the expert",
            (f"  against the paper's {min(paper_mc.values()):.2f}-{max(paper_mc.values()):.2f}). " if paper_mc else "  ")
            + "With Eq. 13 as printed (1/M sum_m sum_{t=1..H} gamma^t f),",
            "  the counts total sum_{t=1..H} gamma^t (39.5 for H = 50, 63.4 for H = 100, 86.6 for H = 200)",
            "  while LPAL's total 1/(1 - gamma) = 100, so LPAL's optimum is forced: the margin is",
            "  (100 - sum_i v^E_i) / k and every region count is v_i = v^E_i + margin (checked in",
            "  tests/test_generalize.py). LPAL thus keeps the demonstrated counts, including the share of",
            "  the rewarded regions the 10 trajectories reached, but spends the remaining occupancy evenly",
            "  over all k regions, rewarded or not. The paper's near-zero values would need LPAL to lose",
            "  the demonstrated counts, which this LP does not allow; we do not know which detail of the",
            "  paper's implementation (normalisation, horizon, policy extraction) caused it.",
        ]
    reg = {key: float(ms[REGRESSION]["exact"].mean() / ms["expert"]["exact"].mean())
           for key, ms in groups.items() if REGRESSION in ms and "expert" in ms}
    if reg:
        paper_reg = [PAPER_TABLE1[k][6] / PAPER_TABLE1[k][0] for k in reg if k in PAPER_TABLE1]
        me = [float(groups[k][MAX_ENT]["exact"].mean() / groups[k]["expert"]["exact"].mean())
              for k in reg if MAX_ENT in groups[k]]
        notes += [
            f"- **Regression** reaches {min(reg.values()):.2f}-{max(reg.values()):.2f} of the expert"
            + (f" (paper {min(paper_reg):.2f}-{max(paper_reg):.2f})" if paper_reg else "")
            + (f", maximum entropy {min(me):.2f}-{max(me):.2f}" if me else "") + ".",
            "  Section 7.2's LP only asks the occupancy to look like a quadratic surface of (x, y); off the",
            "  demonstrated states it picks whatever actions make the flow fit best, which need not lead back",
            "  to the rewarded region, so it can fall below uniform actions (maximum entropy), as the paper",
            "  also reports on several rows. The fit only constrains sum_a mu(s, a), so the LP can have",
            "  many optimal occupancies, and which one the solver returns matters: here Clarabel's interior",
            "  point, a point inside the optimal face (`regression(..., solver=\"highs\")` returns a simplex",
            "  vertex instead; on 25 draws of 16x16-32x32 the two scored within 0.02 of each other on average,",
            "  up to 0.15 apart on single draws).",
        ]
    return notes


# ---- Table 3 ----------------------------------------------------------------------------

def table3_markdown(records: list[dict], command: str, jobs: int) -> str:
    groups = _group(records)
    methods = METHODS[1:]
    headers = ["size", "regions", *[SHORT[m] for m in methods]]
    total, generalise, paper = [], [], []
    for key in sorted(groups):
        ms, p = groups[key], PAPER_TABLE3.get(key)
        lead = [f"{key[0]}x{key[0]}", key[1]]
        total.append(lead + [_time_cell(ms.get(m), p[i] if p else None) for i, m in enumerate(methods)])
        generalise.append(lead + [f"{ms[m]['generalise_seconds'].mean():.3f}" if m in ms else "n/a" for m in methods])
    return "\n".join([
        "# Table 3: gridworld learning times in seconds (section 7.2)",
        "",
        stamp(command),
        "",
        "Same runs as results/table1.md. Time = generalising the demonstrations + their Eq. 5 feature",
        "counts + the LPAL solve (Monte Carlo: the Eq. 13 counts + LPAL), mean over the reward draws.",
        f"Runs went {jobs} at a time in separate processes on the machine above (shared with other",
        "sessions' jobs), so these are upper bounds of a quiet machine's times.",
        "",
        "## Ours (the paper's; ×paper / ours)",
        "",
        markdown_table(headers, total),
        "",
        "## Ours: the generaliser alone (without LPAL)",
        "",
        markdown_table(headers, generalise),
        "",
        *_time_notes(groups),
        "",
    ])


def _time_cell(cell, paper: float | None) -> str:
    if cell is None:
        return "n/a"
    ours = float(cell["seconds"].mean())
    if paper is None:
        return f"{ours:.2f}"
    return f"{ours:.2f} ({paper:g}; ×{paper / ours:.1f})"


def _time_notes(groups) -> list[str]:
    lp_share = [float(ms[m]["lpal_seconds"].mean() / ms[m]["seconds"].mean())
                for ms in groups.values() for m in METHODS[1:] if m in ms and m != MONTE_CARLO]
    slh = [float(ms[SOFT_HOM]["generalise_seconds"].mean())
           for ms in groups.values() if SOFT_HOM in ms]
    notes = []
    if lp_share:
        notes.append(f"The LPAL solve takes {min(lp_share):.0%}-{max(lp_share):.0%} of each generaliser column's time.")
    if slh:
        notes += [
            f"Soft local homomorphism's generaliser takes {min(slh):.2f}-{max(slh):.2f} s (the paper's column is",
            "30-670 s): the Eq. 24 LPs are solved once per pair of local-MDP classes (9 classes on an",
            "open grid: interior, 4 edges, 4 corners) instead of once per pair of states, and the",
            "growing searches of Algorithm 1 are one multi-source search per set of similar states.",
        ]
    reg = [float(ms[REGRESSION]["generalise_seconds"].mean()) for ms in groups.values() if REGRESSION in ms]
    if reg:
        notes += [
            f"Regression's generaliser takes {min(reg):.2f}-{max(reg):.2f} s: section 7.2's LP solved by Clarabel's",
            "interior point method; HiGHS's dual simplex (`solver=\"highs\"`) takes about 9 s on 48x48 alone",
            "(docs/benchmarks.md compares the two).",
        ]
    return notes


def _run_notes(notes: list[str]) -> str:
    if not notes:
        return ""
    return "\n## Run notes\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"


def write_reports(records: list[dict], out_dir: Path, command: str, jobs: int, notes: list[str] | None = None) -> list[Path]:
    """Write table1.csv, table1.md and table3.md; ``notes`` (operator provenance) end both tables."""
    out_dir = Path(out_dir)
    extra = _run_notes(list(notes or []))
    return [
        atomic_write_text(out_dir / "table1.csv", records_to_csv(records)),
        atomic_write_text(out_dir / "table1.md", table1_markdown(records, command) + extra),
        atomic_write_text(out_dir / "table3.md", table3_markdown(records, command, jobs) + extra),
    ]
