"""The summary table of ``apprentice race`` (rich), from its results dict."""

from __future__ import annotations

from typing import Any

from rich.table import Table

from experiments.registry import COMPARED

ROWS = ("expert", "learned", COMPARED.key)  # the results.json slots, in table order


def summary_table(results: dict[str, Any]) -> Table:
    model = results["model"]
    cfg = results["config"]
    title = (f"{cfg['track']}: {results['demonstrations']['trajectories']} demonstration(s), "
             f"{cfg['episodes']} MuJoCo episodes per policy; model from {model['samples_per_pair']} rollouts/pair "
             f"({_when(model)}), "
             f"held-out TV {model['holdout_tv_mean']:.3f} (a perfect {model['samples_per_pair']}-sample estimate: "
             f"{model['holdout_tv_floor_estimate_mean']:.3f})")
    t = Table(title=title)
    for col in ("policy", "reward/step", "÷expert", "steps", "walls/step", "finished",
                "V model", "V MuJoCo", "error", "on-policy error", "learn s", "trust"):
        t.add_column(col, justify="left" if col == "policy" else "right", no_wrap=True)
    for slot in ROWS:
        r = results.get(slot)
        if r is None:
            continue
        name = "expert" if slot == "expert" else ("learned: " if slot == "learned" else "") + r.get("method", slot)
        t.add_row(
            name, f"{r['reward_per_step']:.2f}", f"{r.get('reward_ratio_to_expert', 1.0):.3f}",
            f"{r['steps_to_finish']:.1f}", f"{r['wall_contacts_per_step']:.3f}", f"{r['finish_rate']:.0%}",
            f"{r['predicted_value']:.1f}", f"{r['measured_value']:.1f}±{r['measured_value_se']:.1f}",
            f"{r['value_error']:+.1%}", f"{r.get('on_policy_value_error', float('nan')):+.1%}",
            f"{r['learn_seconds']:.1f}" if "learn_seconds" in r else "",
            "" if slot == "expert" else ("WARNING" if r.get("trust_warnings") else "ok"),
        )
    notes = [f"{results[slot].get('method', slot)}: " + "; ".join(results[slot]["trust_warnings"])
             for slot in ROWS[1:] if results.get(slot, {}).get("trust_warnings")]
    if notes:
        t.caption = "WARNING, the learned reward is not to be trusted: " + " | ".join(notes)
    return t


def _when(model: dict[str, Any]) -> str:
    return "cached" if model["cached"] else f"{model['seconds']:.0f} s"
