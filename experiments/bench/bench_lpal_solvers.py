"""LPAL's LP (Eqs. 11 / 20) by each exact route: HiGHS, Clarabel and column generation."""

from __future__ import annotations

import os
import time

import learning
from experiments.bench.bench_learners import _setup
from experiments.output import markdown_table

TITLE = "LPAL solvers (issue 13; the choice of learning.lpal's solver=\"auto\")"


_SOLVERS = ("highs-ipm", "clarabel", "columns")


def _solver_cells(mdp, vE) -> tuple[list[str], str]:
    """CPU seconds of each exact route on one LP and the spread of the optima they reached."""
    from learning.lpal import max_margin_occupancy

    cells, margins = [], []
    for solver in _SOLVERS:
        c0 = time.process_time()
        try:
            margins.append(max_margin_occupancy(mdp, vE, solver=solver)[1])
            cells.append(f"{time.process_time() - c0:.3f}")
        except Exception as err:  # noqa: BLE001 - the table reports a solver that fails
            cells.append(f"failed ({type(err).__name__})")
    spread = f"{max(margins) - min(margins):.1e}" if len(margins) > 1 else "-"
    return cells, spread


def _rich_racetrack_cases(quick: bool):
    """(label, mdp, demos) of racetrack-1 with the 32-feature rich basis, one style's demonstration."""
    import models
    from experiments.styles.demonstrator import style_domain, style_plan
    from learning.domains.racetrack import racetrack
    from learning.domains.racetrack_styles import load_style, style_names

    base = racetrack(models.load_track("racetrack-1"))
    for name in style_names()[:1] if quick else style_names():
        dom = style_domain(base, load_style(name))
        demos = learning.sample_trajectories(dom.mdp, style_plan(dom), 1, 20, seed=0)
        yield f"racetrack-1, {name}", dom.mdp, demos


def _solver_rows(quick: bool) -> list[list[object]]:
    """CPU seconds of the LPAL LP (Eqs. 11 / 20) by each exact route, and which one "auto" takes."""
    from learning.lpal import _prefer_columns, bootstrapped_feature_bounds
    from learning.mdp import with_initial

    cases = [(16, 4), (16, 16)] if quick else [(16, 4), (16, 16), (16, 64), (32, 4), (32, 16), (48, 4), (48, 16)]
    problems = []
    for size, regions in cases:
        d, _, demos = _setup(size, regions, 0)
        problems.append((f"{size}x{size}", d.mdp, demos))
    problems += list(_rich_racetrack_cases(quick))
    rows = []
    for label, mdp, demos in problems:
        boot = with_initial(mdp, demos, None)  # bootstrapped LPAL's start distribution
        for kind, m, vE in (("Monte Carlo", mdp, learning.monte_carlo_feature_expectations(mdp, demos)),
                            ("bootstrapped", boot, bootstrapped_feature_bounds(boot, demos))):
            cells, spread = _solver_cells(m, vE)
            rows.append([label, m.n_states, m.n_features, kind, *cells, spread,
                         "columns" if _prefer_columns(m.n_states, m.n_features) else "clarabel"])
    return rows


def run(quick: bool = False) -> str:
    load0 = os.getloadavg()[0]
    rows = _solver_rows(quick)
    return ("CPU seconds of the LP of Eqs. 11 / 20 alone, as the whole sparse LP in HiGHS's interior point "
            "method and in Clarabel's (`learning.lpal_clarabel`), and by column generation over deterministic "
            "policies (`learning.column_generation`). Gridworlds: one reward draw, 10 trajectories, k = regions; "
            "racetrack-1: the rich basis (k = 32), one demonstration of 20 steps of the style's optimal policy, "
            "seed 0. 'margin spread' is the largest minus the smallest optimum the routes reached; 'auto' is what "
            "`learning.lpal` starts with for that size (`_prefer_columns`; if it fails, the other route, then "
            "HiGHS). The gridworld part of that rule was set against HiGHS, the LP route before Clarabel, and is "
            f"kept (see its docstring). Load average {load0:.1f} at the start and {os.getloadavg()[0]:.1f} at the "
            f"end on {os.cpu_count()} cores: CPU seconds grow with the load, alike for every route.\n\n"
            + markdown_table(["problem", "states", "features", "expert counts", "highs-ipm (s)", "clarabel (s)",
                              "columns (s)", "margin spread", "auto"], rows) + "\n")
