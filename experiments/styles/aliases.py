"""Are the tied demonstrated actions aliases, and does Eq. 9's margin on them cost the fit? A diagnostic.

``python -m experiments.styles.aliases [--styles ...] [--seeds N] [--jobs J] [--race] [--output FILE]``: for
the one 20-step demonstration per seed of :mod:`experiments.styles.basins` (discrete racetrack-1,
rich basis), two things.

* Of the (demonstrated step, other action) pairs the style's true reward leaves tied
  (:func:`experiments.styles.ties.tied_actions`), how many are *aliases*: the
  other action has exactly the demonstrated action's transition row T(s, a, .) and feature row
  F(s, a, .), so no reward of the basis can tell the two apart (a car at its top speed that
  accelerates, one pressed against a wall that steers into it).
* Bootstrapped MMP's Eq. 17 fit (:func:`learning.margin.fit`, the default start) with Eq. 9's
  margin as the learner has it by default, and the same fit with the margin not charged on
  aliases (``learning.bootstrapped_mmp(..., aliases=True)``: l(s, b) = 1 - the expert's
  probability of b's alias class, :attr:`learning.MDP.action_aliases`): Eq. 9 charges an alias
  of the demonstrated action as a deviation that no reward can remove.

The true reward only scores and counts here (ratio to the demonstrator, ties); the alias rule
uses T and F alone. Nothing here chooses a default or an option.
"""

from __future__ import annotations

import sys
import time
import warnings
from dataclasses import replace

import numpy as np

import learning
import models
from experiments.output import diagnostic_report_status, markdown_table
from experiments.paired import paired
from experiments.styles.basins import _cost, _problem, one_demonstration, rows_per_style, style_arguments
from experiments.styles.demonstrator import style_domain, style_plan
from experiments.styles.ties import tied_actions
from learning import margin
from learning.domains.racetrack import racetrack
from learning.domains.racetrack_styles import load_style, style_names
from learning.mdp import MDP
from learning.mmp import deviation_cost
from learning.planning import solve


def tied_pairs(mdp: MDP, weights: np.ndarray, demo: np.ndarray, rep: np.ndarray) -> tuple[int, int]:
    """(tied (step, other action) pairs under ``weights``, how many of them are aliases)."""
    tied = tied_actions(mdp, weights, demo)
    s, a = demo[:, 0], demo[:, 1]
    aliased = tied & (rep[s] == rep[s, a][:, None])
    return int(tied.sum()), int(aliased.sum())


def _fit_row(prob: margin.MarginProblem, mdp: MDP, weights: np.ndarray, best: float) -> list[str]:
    c0 = time.process_time()
    fit = margin.fit(prob)
    chosen = fit.chosen
    ratio = learning.policy_value(mdp, solve(mdp, fit.w).policy, weights) / best
    return [f"{chosen['agreement']:.2f}", f"{ratio:.3f}", f"{time.process_time() - c0:.0f}"]


def _style_rows(name: str, seeds: int, unvisited_cost: str | None = None) -> list[list]:
    warnings.simplefilter("ignore", learning.TrustWarning)
    dom = style_domain(racetrack(models.load_track("racetrack-1")), load_style(name))
    plan, mdp = style_plan(dom), dom.mdp
    best = learning.policy_value(mdp, plan, dom.weights)
    rep = mdp.action_aliases
    rows = []
    for seed in range(seeds):
        trajs = mdp.check_demonstrations(one_demonstration(mdp, plan, seed))
        tied, aliased = tied_pairs(mdp, dom.weights, trajs[0], rep)
        prob = _problem(mdp, trajs, unvisited_cost)
        as_learned = _fit_row(prob, mdp, dom.weights, best)
        # the learner's own problem with aliases=True (margin_problem builds it the same way)
        free = deviation_cost(mdp, trajs, unvisited=_cost(unvisited_cost), aliases=True)
        without = _fit_row(replace(prob, l=free.reshape(-1)), mdp, dom.weights, best)
        rows.append([name, str(seed), str(tied), str(aliased), *as_learned, *without])
        print(" | ".join(rows[-1]), flush=True)
    return rows


def _alias_shares() -> str:
    """The share of states with an aliased action pair, in the rich-basis model of each track and
    in the paper's three-feature one (F enters the rule: a feature can tell two moves apart)."""
    parts = []
    for track in ("racetrack-1", "racetrack-2"):
        base = racetrack(models.load_track(track))
        for label, mdp in (("rich basis", style_domain(base, load_style(style_names()[0])).mdp), ("paper's features", base.mdp)):
            shared = np.any(mdp.action_aliases != np.arange(mdp.n_actions), axis=1)
            parts.append(f"{track} ({label}) {shared.mean():.0%}")
    return "States with an aliased action pair: " + ", ".join(parts) + "."


def _race_aliases() -> str:
    """How many steps of the race's demonstration (MuJoCo, its estimated model) have an alias."""
    from experiments.mmp_identity_check import _race_inputs

    mdp, demos = _race_inputs()
    rep = mdp.action_aliases
    demo = np.asarray(demos[0])
    aliased = sum(int(np.count_nonzero(rep[s] == rep[s, a]) > 1) for s, a in demo)
    shared = np.any(rep != np.arange(mdp.n_actions), axis=1)
    return (f"In the MuJoCo-estimated model of `apprentice race` (racetrack-1, paper's features) {shared.mean():.0%} "
            f"of the states have an aliased pair; its demonstration has {aliased} step(s) of {len(demo)} whose "
            "demonstrated action has an alias.")


def _summary(rows: list[list]) -> str:
    tied, aliased = (sum(int(r[i]) for r in rows) for i in (2, 3))
    before, after = (np.array([float(r[i]) for r in rows]) for i in (5, 8))
    agree_before, agree_after = (np.array([float(r[i]) for r in rows]) for i in (4, 7))
    changed = (agree_after != agree_before) | (after != before)
    return (f"{aliased} of the {tied} tied (step, action) pairs are aliases. Without the margin on aliases the "
            f"fit changed in {int(changed.sum())} of {len(rows)} runs; its agreement with the demonstrated actions "
            f"(which uses no true reward) rose in {int((agree_after > agree_before).sum())} and fell in "
            f"{int((agree_after < agree_before).sum())}; the ratio to the demonstrator rose in "
            f"{int((after > before).sum())} and fell in {int((after < before).sum())}, mean "
            f"{before.mean():.3f} -> {after.mean():.3f} over the {len(rows)} runs. Paired by seed (without minus "
            "with the margin on aliases): " + "; ".join(_paired_line(rows, style) for style in dict.fromkeys(r[0] for r in rows))
            + " (mean [95 % Student-t interval over the seeds]).")


def _paired_line(rows: list[list], style: str) -> str:
    mine = [r for r in rows if r[0] == style]
    p = paired({r[1]: float(r[8]) for r in mine}, {r[1]: float(r[5]) for r in mine})
    return f"{style} {p.interval()}"


def main(argv: list[str] | None = None) -> int:
    ap = style_arguments("python -m experiments.styles.aliases", __doc__.splitlines()[0], mmp="fit")
    ap.add_argument("--race", action="store_true",
                    help="also count aliases on the demonstration of `apprentice race` (its MuJoCo-estimated "
                         "model, from the model cache)")
    ap.add_argument("--output", default=None, help="write the table to this markdown file")
    args = ap.parse_args(argv)
    rows = rows_per_style(_style_rows, args)
    shares = _alias_shares() + (" " + _race_aliases() if args.race else "")
    table = markdown_table(["style", "seed", "tied (step, action) pairs", "of them aliases",
                            "agreement, Eq. 9", "ratio, Eq. 9", "CPU s", "agreement, aliases free",
                            "ratio, aliases free", "CPU s"], rows)
    return diagnostic_report_status("experiments.styles.aliases", "Tied demonstrated actions that are aliases (diagnostic)",
                                    __doc__, table + "\n\n" + _summary(rows) + " " + shares, argv, args.output)


if __name__ == "__main__":
    sys.exit(main())
