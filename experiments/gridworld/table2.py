"""Table 2 of the paper (section 7.3): analytical bootstrapping on the gridworlds.

One run = one (size, regions, reward draw): plan the expert, sample 10 demonstrations of
length 50 (the same seeds as Table 1's runs, so both tables see the same demonstrations),
learn with each method and score the policy by its average reward per step over the
demonstration length from (0, 0): exactly, and with the paper's Monte Carlo trials.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

import learning
from experiments.gridworld import records as gridworld_records
from experiments.gridworld.records import RunSpec
from experiments.gridworld.table2_paired import paired_section
from experiments import registry
from experiments.output import atomic_write_text, markdown_table, stamp
from learning.domains import gridworld
from learning.margin import RHO_PATH

N_TRAJECTORIES = 10
METHODS = ("expert", *(e.key for e in registry.TABLE2))
# results keys of the methods this module's claims name
_KEYS = registry.keys(registry.TABLE2)
MC_MMP, BOOT_MMP, MC_LPAL = (_KEYS[m.name] for m in (
    registry.MMP, registry.BOOTSTRAPPED_MMP, registry.LPAL))

ROWS = [(16, 16), (16, 64), (16, 256), (24, 64), (24, 144), (24, 576)]
QUICK_ROWS = [(8, 4), (8, 16)]

# Table 2 of the paper (average reward per step), columns in METHODS order.
PAPER_TABLE2 = {
    (16, 16): (0.4672, 0.4635, 0.0000, 0.4678, 0.0380, 0.1572),
    (16, 64): (0.5281, 0.5198, 0.0000, 0.5252, 0.0255, 0.4351),
    (16, 256): (0.3988, 0.4062, 0.0537, 0.3828, 0.0555, 0.1706),
    (24, 64): (0.5210, 0.6334, 0.0000, 0.5217, 0.0149, 0.2767),
    (24, 144): (0.5916, 0.5876, 0.0122, 0.5252, 0.0400, 0.4432),
    (24, 576): (0.3102, 0.2814, 0.0974, 0.0514, 0.0439, 0.0349),
}
# Table 4 of the paper (seconds): its 24x24 rows are labelled 16/64/256 regions, unlike
# Table 2's 64/144/576; we place them by position (first, second, third 24x24 row).
PAPER_TABLE4 = {
    (16, 16): (0.15, 15.7, 44.89, 0.31, 13.35),
    (16, 64): (0.26, 18.75, 40.48, 0.54, 35.8),
    (16, 256): (0.62, 21.74, 41.51, 0.75, 127.37),
    (24, 64): (0.22, 38.04, 102.47, 2.55, 45.72),
    (24, 144): (0.64, 46.71, 100.72, 1.81, 168.16),
    (24, 576): (0.22, 51.52, 98.05, 3.13, 455.05),
}


def run(spec: RunSpec) -> list[dict]:
    """Every method on one (size, regions, seed): one record dict per method."""
    domain = gridworld(spec.size, spec.regions, seed=spec.seed)
    mdp, weights = domain.mdp, domain.weights
    expert = learning.plan(mdp, weights)
    demos = learning.sample_trajectories(mdp, expert, N_TRAJECTORIES, spec.horizon, seed=10_000 + spec.seed)
    eval_seed = 20_000 + spec.seed  # common random numbers across the methods of a run

    def score(method: str, policy: np.ndarray, seconds: float) -> dict:
        exact = learning.average_reward(mdp, policy, weights, spec.horizon)
        mc, se = learning.monte_carlo_average_reward(mdp, policy, weights, spec.horizon, trials=spec.trials, seed=eval_seed)
        return dict(size=spec.size, regions=spec.regions, horizon=spec.horizon, seed=spec.seed, method=method,
                    exact=exact, monte_carlo=mc, monte_carlo_se=se, seconds=seconds)

    records = [score(METHODS[0], expert, float("nan"))]
    context = registry.Context(expert_policy=expert, coordinates=domain.coordinates)
    for entry in registry.TABLE2:
        learned = entry.learn(mdp, demos, context)
        records.append(score(entry.key, learned.policy, learned.seconds))
    return records


FIELDS = ["size", "regions", "horizon", "seed", "method", "exact", "monte_carlo", "monte_carlo_se", "seconds"]
_INT = {"size", "regions", "horizon", "seed"}


def records_to_csv(records: list[dict]) -> str:
    return gridworld_records.records_to_csv(records, FIELDS, METHODS)


def read_records(path: Path) -> list[dict]:
    return gridworld_records.read_records(path, {k: int if k in _INT else str if k == "method" else float for k in FIELDS})


def _group(records):
    cells = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))
    for r in records:
        for key in ("exact", "monte_carlo", "seconds"):
            cells[(r["size"], r["regions"])][r["method"]][key].append(r[key])
    return {k: {m: {f: np.asarray(v) for f, v in fs.items()} for m, fs in ms.items()} for k, ms in cells.items()}


def _ms(values) -> str:
    if values is None or len(values) == 0:
        return "n/a"
    return f"{values.mean():.4f} ± {values.std(ddof=1) if len(values) > 1 else 0.0:.4f}"


def report(records: list[dict], command: str, runs_stamp: str | None = None) -> str:
    """table2.md; ``runs_stamp``: the provenance line of the run that made ``records`` when the
    report is rewritten from table2.csv alone (it then comes first, this command second)."""
    groups = _group(records)
    n_seeds = len({r["seed"] for r in records})
    horizons = sorted({r["horizon"] for r in records})
    lead = lambda key: [f"{key[0]}x{key[0]}", key[1]]  # noqa: E731
    ours = [lead(k) + [_ms(groups[k].get(m, {}).get("exact")) for m in METHODS] for k in sorted(groups)]
    mc = [lead(k) + [f"{groups[k][m]['monte_carlo'].mean():.4f}" if m in groups[k] else "n/a" for m in METHODS]
          for k in sorted(groups)]
    paper = [lead(k) + [f"{v:.4f}" for v in PAPER_TABLE2[k]] for k in sorted(groups) if k in PAPER_TABLE2]
    frac_rows, checks = [], []
    for k in sorted(groups):
        e = groups[k]["expert"]["exact"].mean()
        fr = {m: groups[k][m]["exact"].mean() / e for m in METHODS if m in groups[k]}
        frac_rows.append(lead(k) + [f"{fr.get(m, float('nan')):.3f}" for m in METHODS])
        if k != (24, 576) and BOOT_MMP in fr:
            checks.append((f"{k[0]}x{k[0]}/{k[1]}", "bootstrapped MMP >= 0.95 expert", fr[BOOT_MMP] >= 0.95,
                           f"{fr[BOOT_MMP]:.3f}"))
        if BOOT_MMP in fr:
            checks.append((f"{k[0]}x{k[0]}/{k[1]}", "bootstrapped MMP >= 0.99 expert (learners' target)",
                           fr[BOOT_MMP] >= 0.99, f"{fr[BOOT_MMP]:.3f}"))
        if MC_MMP in fr and MC_LPAL in fr:
            far = max(fr[MC_MMP], fr[MC_LPAL]) <= 0.6
            checks.append((f"{k[0]}x{k[0]}/{k[1]}", "Monte Carlo MMP and LPAL far below (<= 0.6 of the expert)", far,
                           f"{fr[MC_MMP]:.3f}, {fr[MC_LPAL]:.3f}"))
    times = []
    for k in sorted(groups):
        row = lead(k)
        for i, m in enumerate(METHODS[1:]):
            s = groups[k].get(m, {}).get("seconds")
            p = PAPER_TABLE4.get(k, (None,) * 5)[i]
            row.append("n/a" if s is None else f"{s.mean():.3f}" + (f" ({p:g}; x{p / s.mean():.0f})" if p else ""))
        times.append(row)
    heads = ["size", "regions", *METHODS]
    parts = [
        "# Table 2: analytically bootstrapped MMP and LPAL on the gridworlds (section 7.3)\n",
        (stamp(command) if runs_stamp is None
         else f"{runs_stamp}\n\nThe text and tables were rewritten from that run's table2.csv by "
              f"{stamp(command)[1:-1].replace('Generated by ', '', 1)}") + "\n",
        f"{n_seeds} reward draws per row, {N_TRAJECTORIES} expert trajectories of length {horizons} from (0, 0), "
        "gamma 0.99, failure 0.3. Score: average reward per step over the same length from (0, 0), computed exactly "
        "by propagating the "
        "state distribution (mean ± std over draws); the paper's 1000 Monte Carlo trials are the second table. "
        "Euclidean k-NN = the k-NN generaliser + LPAL (section 7.2).\n",
        "## Ours (exact)\n", markdown_table(heads, ours) + "\n",
        "## Ours (1000 Monte Carlo trials, mean)\n", markdown_table(heads, mc) + "\n",
        "## The paper's Table 2\n", markdown_table(heads, paper) + "\n",
        "## Fraction of the expert (ours, mean over draws)\n", markdown_table(heads, frac_rows) + "\n",
        "## The issue's claims on our numbers\n",
        markdown_table(["row", "claim", "holds", "value"], [[r, c, "yes" if h else "NO", v] for r, c, h, v in checks])
        + "\n",
        paired_section(records),
        "## Learning times in seconds (mean per run; in brackets the paper's Table 4 and its ratio to ours)\n",
        "Wall-clock seconds of this run, which may share the machine with other jobs; the speed targets are "
        "measured in `docs/benchmarks.md`.\n",
        markdown_table(["size", "regions", *METHODS[1:]], times) + "\n",
        "## Where ours differ from the paper, and why\n",
        _differences(groups),
    ]
    return "\n".join(parts)


def _differences(groups) -> str:
    """The section on where ours differ from the paper, its ranges read from this run."""
    def span(method, key="exact", frac=True):
        vals = []
        for k in groups:
            if method in groups[k]:
                v = groups[k][method][key].mean()
                vals.append(v / groups[k]["expert"]["exact"].mean() if frac else v)
        return f"{min(vals):.2f}-{max(vals):.2f}" if vals else "n/a"

    boot_lpal = registry.keys(registry.TABLE2)[registry.BOOTSTRAPPED_LPAL.name]
    rows = [k for k in groups if boot_lpal in groups[k] and MC_LPAL in groups[k]]
    between = sum(groups[k][MC_LPAL]["exact"].mean() < groups[k][boot_lpal]["exact"].mean()
                  < groups[k]["expert"]["exact"].mean() for k in rows)

    # per draw, not per row mean: one failed draw hides in a row's mean of ten
    draws = [groups[k][MC_MMP]["exact"] / groups[k]["expert"]["exact"] for k in groups if MC_MMP in groups[k]]
    mc_low = sum(int(np.sum(d < 0.5)) for d in draws)
    mc_draws = sum(d.size for d in draws)

    return f"""\
- **Reward draws.** The paper does not give its draws; ours are seeds 0..N-1 of
  `learning.domains.gridworld`, so the expert's own value differs row by row. Compare
  fractions of the expert, not raw values. The paper's Table 2 also disagrees with its own
  Table 1 on the 24x24/64 expert (0.5210 vs 0.6407).
- **24x24 with 576 regions.** The paper's bootstrapped MMP collapses there (0.0514); ours
  does not. With one region per 1-cell square, the loss of Eq. 17 is satisfied as soon as
  the demonstrated actions win by the margin l, and the exact policy iteration with the
  demonstrated states fixed (G_piE) gives a consistent subgradient; we see no collapse, and
  we do not know what in the paper's solver produced it.
- **Monte Carlo MMP** does not fail here ({span(MC_MMP)} of the expert against the paper's
  0-0.1): not reproduced, by design. Eq. 13's counts (discounted from t = 1, finite horizon
  50) sum to about 39.5 while every occupancy sums to 100 (section 3.4); learning.mmp's
  default rescales them to the occupancy's mass (``expert_scale="occupancy"``) before the
  loss of Eq. 8 compares them; Eq. 13 as written with the paper's subgradient remains
  available (``expert_scale="none", optimizer="subgradient"``). Per draw it earns below half
  of the expert on {mc_low} of {mc_draws} draws.
- **Monte Carlo LPAL** earns {span(MC_LPAL)} of the expert where the paper reports 0.03-0.08.
  With only 10 x 50 steps, Eq. 13's counts sum to about 39.5 while every occupancy sums
  to 100, so the LP of Eq. 11 can beat v_hat on every region the expert visited and its
  policy (Eq. 12) spends much of its time there; that is worth a fair share of the expert's
  reward near the start. We do not know what made the paper's LPAL collect almost nothing.
  It remains far below bootstrapped MMP and the k-NN generaliser, which is the paper's point.
- **Bootstrapped LPAL** lies between Monte Carlo LPAL and the expert, as in the paper, on the
  means of {between} of {len(rows)} rows; whether its lead over Monte Carlo LPAL exceeds what the
  draws spread is C6's paired test above. It maximises each feature's best expert-consistent
  value, good or bad regions alike.
- **Times** of the LPAL columns are orders of magnitude below the paper's (Table 4):
  exact policy iteration with sparse LU solves instead of the paper's LP solves of the
  planning problems; the k planning problems of bootstrapped LPAL are solved in one batched
  policy iteration. The MMP columns are those of learning's default optimiser, which follows
  a path of up to {len(RHO_PATH)} regularisers with cutting planes (bootstrapped MMP
  {span(BOOT_MMP, "seconds", frac=False)} s per run here, wall clock on a possibly shared
  machine); the paper's subgradient is ``optimizer="subgradient"``.
- **MMP settings**: learning's defaults (``learning.margin``: the regularised loss of Eqs.
  8 / 17 by cutting planes and DCA, features scaled by the largest per-step frequency a
  policy reaches, rho chosen by agreement with the demonstrated actions, deviation cost
  l = 1 - pi_E of Eq. 9 on every state, so 1 for every action where no demonstration went,
  refitted with 0 there when that fit is the zero reward; ``info["unvisited_cost"]``). Until
  session 17 the default was 0 there; this table made with it (same draws and demonstrations)
  had bootstrapped MMP at 0.992-1.000 of the expert and Monte Carlo MMP at 0.961-0.999 by row
  mean. The design checks that looked at
  the true reward are listed in ``experiments/mmp_design_checks.py`` (gridworld draws with
  demonstration seeds 1000+, not this table's 10000+).
"""


def write_reports(records: list[dict], out_dir: Path, command: str, runs_stamp: str | None = None) -> list[Path]:
    out_dir = Path(out_dir)
    return [atomic_write_text(out_dir / "table2.csv", records_to_csv(records)),
            atomic_write_text(out_dir / "table2.md", report(records, command, runs_stamp))]


def runs_stamp(md: Path) -> str | None:
    """The provenance line of an existing table2.md (the run its tables came from), if any."""
    if not Path(md).exists():
        return None
    return next((line for line in Path(md).read_text().splitlines() if line.startswith("_Generated by ")), None)
