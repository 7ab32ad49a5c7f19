"""Table 2's learner comparisons (section 7.3) judged on per-seed paired differences.

C5: analytically bootstrapped MMP is as good as the expert while Monte Carlo MMP and LPAL fail,
so it beats both on the same reward draw and demonstrations. C6: bootstrapped LPAL lies
between Monte Carlo LPAL and the expert, so it beats Monte Carlo LPAL and the expert beats it.
"""

from __future__ import annotations

from experiments import registry
from experiments.output import markdown_table
from experiments.paired import INTERVAL_NOTE, paired

_KEYS = registry.keys(registry.TABLE2)
MC_MMP, BOOT_MMP, MC_LPAL, BOOT_LPAL = (_KEYS[m.name] for m in (
    registry.MMP, registry.BOOTSTRAPPED_MMP, registry.LPAL, registry.BOOTSTRAPPED_LPAL))
EXPERT = "expert"
# (claim, minuend, subtrahend): each holds where the minuend beats the subtrahend
COMPARISONS = (
    ("C5", BOOT_MMP, MC_MMP),
    ("C5", BOOT_MMP, MC_LPAL),
    ("C6", BOOT_LPAL, MC_LPAL),
    ("C6", EXPERT, BOOT_LPAL),
)


def _fractions(records: list[dict], row: tuple[int, int], method: str) -> dict:
    """seed -> the method's exact average reward per step as a fraction of that draw's expert."""
    expert = {r["seed"]: r["exact"] for r in records
              if (r["size"], r["regions"]) == row and r["method"] == EXPERT}
    return {r["seed"]: r["exact"] / expert[r["seed"]] for r in records
            if (r["size"], r["regions"]) == row and r["method"] == method and r["seed"] in expert}


def paired_section(records: list[dict]) -> str:
    """The markdown section: one line per (row, comparison) with its interval and per-seed values."""
    rows = sorted({(r["size"], r["regions"]) for r in records})
    body, verdicts = [], {}
    for claim, a, b in COMPARISONS:
        for row in rows:
            fa, fb = _fractions(records, row, a), _fractions(records, row, b)
            if not (set(fa) & set(fb)):
                continue
            p = paired(fa, fb)
            verdicts.setdefault((claim, a, b), []).append(p.holds)
            body.append([claim, f"{row[0]}x{row[0]}/{row[1]}", f"{a} - {b}", p.interval(), "yes" if p.holds else "NO",
                         p.per_seed()])
    if not body:
        return ""
    summary = "; ".join(f"{c}, {a} - {b}: holds on {sum(v)} of {len(v)} rows" for (c, a, b), v in verdicts.items())
    return "\n".join([
        "## Paired differences for the learner comparisons (C5, C6)\n",
        "C5: bootstrapped MMP beats Monte Carlo MMP and Monte Carlo LPAL (the paper: it matches the expert "
        "while both fail). C6: bootstrapped LPAL lies between Monte Carlo LPAL and the expert. Differences are "
        "in fractions of the expert's exact average reward per step on the same draw. " + INTERVAL_NOTE + "\n",
        markdown_table(["claim", "row", "difference", "mean [95% interval]", "holds", "per seed"], body) + "\n",
        summary + ".\n",
    ])
