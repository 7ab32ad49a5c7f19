"""The summary table of ``apprentice race`` (rich, and Markdown for the recording), from its results dict."""

from __future__ import annotations

from typing import Any

from rich.table import Table

from experiments.registry import COMPARED

ROWS = ("expert", "learned", COMPARED.key)  # the results.json slots, in table order
COLUMNS = ("policy", "reward/step", "÷expert", "steps", "walls/step", "finished",
           "V model", "V MuJoCo", "error", "on-policy error", "learn s", "trust")


def summary_rows(results: dict[str, Any]) -> list[list[str]]:
    """One row of ``COLUMNS`` per raced policy."""
    rows = []
    for slot in ROWS:
        r = results.get(slot)
        if r is None:
            continue
        name = "expert" if slot == "expert" else ("learned: " if slot == "learned" else "") + r.get("method", slot)
        rows.append([
            name, f"{r['reward_per_step']:.2f}", f"{r.get('reward_ratio_to_expert', 1.0):.3f}",
            f"{r['steps_to_finish']:.1f}", f"{r['wall_contacts_per_step']:.3f}", f"{r['finish_rate']:.0%}",
            f"{r['predicted_value']:.1f}", f"{r['measured_value']:.1f}±{r['measured_value_se']:.1f}",
            f"{r['value_error']:+.1%}", f"{r.get('on_policy_value_error', float('nan')):+.1%}",
            f"{r['learn_seconds']:.1f}" if "learn_seconds" in r else "",
            "" if slot == "expert" else ("WARNING" if r.get("trust_warnings") else "ok"),
        ])
    return rows


def summary_title(results: dict[str, Any]) -> str:
    model = results["model"]
    cfg = results["config"]
    return (f"{cfg['track']}: {results['demonstrations']['trajectories']} demonstration(s), "
            f"{cfg['episodes']} MuJoCo episodes per policy; model from {model['samples_per_pair']} rollouts/pair "
            f"({_when(model)}), "
            f"held-out TV {model['holdout_tv_mean']:.3f} (a perfect {model['samples_per_pair']}-sample estimate: "
            f"{model['holdout_tv_floor_estimate_mean']:.3f})")


def trust_notes(results: dict[str, Any], slots=ROWS[1:]) -> str | None:
    """The learners (of ``slots``) whose reward is not to be trusted, and why (None when all are)."""
    notes = [f"{results[slot].get('method', slot)}: " + "; ".join(results[slot]["trust_warnings"])
             for slot in slots if results.get(slot, {}).get("trust_warnings")]
    return "WARNING, the learned reward is not to be trusted: " + " | ".join(notes) if notes else None


def summary_markdown(results: dict[str, Any]) -> str:
    """The summary table as Markdown (the recording's ``/results/table``), with the learned weights."""
    lines = [f"**{summary_title(results)}**", "", "| " + " | ".join(COLUMNS) + " |",
             "|" + "|".join("---" for _ in COLUMNS) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in summary_rows(results)]
    notes = trust_notes(results)
    if notes:
        lines += ["", notes]
    weights = [(slot, results[slot]["weights"]) for slot in ROWS[1:] if results.get(slot, {}).get("weights")]
    if weights:
        lines += ["", "Learned reward weights (on-road step, off-road step, finish; the expert's: 5, 0, 200):", ""]
        lines += [f"* {slot}: " + ", ".join(f"{w:.4g}" for w in ws) for slot, ws in weights]
    lines += ["", f"`{results.get('command', 'apprentice race')}`"]
    return "\n".join(lines) + "\n"


def summary_table(results: dict[str, Any]) -> Table:
    t = Table(title=summary_title(results))
    for col in COLUMNS:
        t.add_column(col, justify="left" if col == "policy" else "right", no_wrap=True)
    for row in summary_rows(results):
        t.add_row(*row)
    notes = trust_notes(results)
    if notes:
        t.caption = notes
    return t


def _when(model: dict[str, Any]) -> str:
    return "cached" if model["cached"] else f"{model['seconds']:.0f} s"
