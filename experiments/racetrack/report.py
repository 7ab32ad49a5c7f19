"""Markdown reports of the racetrack experiments: Tables 5 and 6, figures of merit, claims C7/C8
(C8 with per-seed paired differences)."""

from __future__ import annotations

import numpy as np

from experiments import registry
from experiments.output import markdown_table
from experiments.paired import INTERVAL_NOTE, paired
from experiments.racetrack.figures import (FIGURES, METRICS, TRACKS, paper_seconds, seeds_without_finish,
                                           summarise)

LABELS = {m.key: m.label for figure in FIGURES.values() for m in figure}
# results keys of the methods this module's claims name
_KEYS = registry.keys((*registry.FIG5, *registry.FIG7))
BOOT_MMP, MC_MMP, MC_LPAL, BOOT_LPAL, HOMOMORPHISM, KNN = (_KEYS[m.name] for m in (
    registry.BOOTSTRAPPED_MMP, registry.MMP, registry.LPAL, registry.BOOTSTRAPPED_LPAL,
    registry.SOFT_LOCAL_HOMOMORPHISM, registry.KNN))
BOOT_MMP_MODEL_START, BOOT_LPAL_MODEL_START = (registry.keys(registry.FIG7_DIAGNOSTIC)[m.name] for m in (
    registry.BOOTSTRAPPED_MMP, registry.BOOTSTRAPPED_LPAL))


DIFFERENCES = """\
## What differs from the paper, and why

- **The maps.** The paper's Fig. 4 is not in the text we have; `models/tracks/racetrack-1.txt` and
  `racetrack-2.txt` are our own circuits with the paper's sizes (236 and 204 road cells, so 5900 and
  5100 states). They are sized so that the expert finishes inside the paper's trials (a lap of ~21
  steps on racetrack 1, 30-step trials), which the paper's protocol implies.
- **Finishing restarts the race.** Reaching the finish gives 200 and the next state is drawn from
  the start distribution. An absorbing zero-reward finish would make never finishing optimal
  under 5 per step and gamma = 0.99 (500 - 300 gamma^T < 500); see `learning/domains/racetrack.py`.
- **Which speed is "high".** An acceleration on an axis whose current |level| is 2 succeeds with
  0.5, otherwise 0.9 (the paper only says "when the velocity is low / high").
- **Evaluation.** The figure and the columns without `mc_` are the exact expectations of the
  paper's trials (the state distribution propagated over the 30 / 50 steps); the `mc_` columns are
  the paper's 1000 Monte Carlo trials. "Steps to the finish" counts the steps up to the first
  finish, a trial that does not finish counting its full length.
- **Monte Carlo feature counts against this basis.** The three features are the probabilities of
  the step's outcome, so they sum to 1 in every pair and every policy's counts sum to
  1 / (1 - gamma) = 100, while the Monte Carlo estimate of Eq. 13 from 20-step demonstrations sums to
  gamma + ... + gamma^20 ~ 18 (40 steps: ~33). LPAL's margin min_i (v_i - v_hat_i) is then largest
  for the policy that raises the scarcest count, the finishes, so Monte Carlo LPAL races rather
  than fails. Monte Carlo MMP's default rescales Eq. 13's counts to the occupancy's mass
  (`expert_scale="occupancy"`) before its hinge compares them.
- **Monte Carlo MMP from one short demonstration.** A 20-step demonstration on racetrack 1 often
  ends before the finish (a lap takes ~21 steps), and then Eq. 13 says the expert never finishes:
  its rescaled counts are all road and a little off-road. A reward for the finish makes every
  finishing policy beat that "expert", a reward for the road makes standing still on it do so, so
  no reward lets the demonstrated actions win by the margin: the loss stays near its value at
  w = 0, the learned policy takes almost none of the demonstrated actions and the trust report
  warns (`TrustWarning`). The claims section counts these seeds. Bootstrapped MMP does not need the
  finish in the demonstration: Eq. 17's expert side is the best continuation of the demonstrated
  actions in the model, which does reach the finish.
  Bootstrapped LPAL compares with v^E_i, the best count of *each* feature separately among the
  policies that agree with the demonstration (Eqs. 19-20), including the most off-road steps one
  can make, so its LP trades finishes for off-roads: the paper's explanation of LPAL's failure.
- **Where a lap restarts on racetrack 2.** Trials start from a random road cell (section 7.5), and
  after a finish the next lap starts at the start line (`racetrack(..., restart="fixed")`). The paper
  does not say; restarting anywhere would give each finishing pair ~200 successors, and the one-step
  local MDPs of soft local homomorphism (Eq. 24) would become LPs too large for memory.
- **Bootstrapped learners take alpha from the demonstrations.** Eqs. 17 and 19 compare values from
  the start distribution alpha. On racetrack 2, alpha spreads over ~200 cells, and most of the
  occupancy from it lies on states one demonstration never visits, where the constraint of Eq. 18
  fixes no action. The figure's bootstrapped MMP and LPAL use alpha_hat, the demonstrations' first
  states (an unbiased sample of alpha, the one Eq. 13's Monte Carlo counts average over;
  `learning.mdp.with_initial`). On racetrack 1 (fixed start) alpha_hat = alpha. `--diagnose` adds
  both learners with the model's alpha, as the equations are written; the claims section gives both.
- **What was tuned, on what: nothing on these tracks.** Both MMPs run with `learning`'s default
  optimiser (`optimizer="dca"`: the regularised loss of Eqs. 8 / 17 by cutting planes and DCA, no
  step size; its regulariser rho is chosen along a fixed path by agreement with the demonstrated
  actions, i.e. from the demonstrations alone). The paper's subgradient (Eq. 10,
  `optimizer="subgradient"`) is not used here. LPAL runs with its defaults (`solver="auto"`,
  `signs="nonnegative"`, `select="solver"`), the generalisers of Fig. 5 with the paper's settings
  (soft local homomorphism d = 1, epsilon = 0; k-NN by the nearest demonstrated states). The design
  checks of the MMP default that looked at the true reward are `experiments/mmp_design_checks.py`
  (gridworld draws, not these tracks). One default was changed after a probe that reads a true
  reward: Eq. 9's margin on the states no demonstration visits (`unvisited_cost`) is 1 since
  session 17 (0 before), after `experiments/styles/unvisited_probe.py` found the reading 0 at
  fault on the driving styles (racetrack-1 with the rich basis and the style rewards, not this
  figure's reward; `results/styles-unvisited-probe.md`). 1 is Eq. 9 as written, where the empirical
  policy is zero; with 0 this figure's bootstrapped MMP earned 0.999 (racetrack-1) and 0.998
  (racetrack-2) of the expert from one trajectory, mean over the seeds (git history of
  results/table6.md).
- **Generaliser caches.** `learning.generalize` keeps Eq. 24 errors and local models per process,
  so a worker's later runs reuse the LPs of its earlier ones: the soft local homomorphism's times
  in Table 5 are amortised over a worker's runs (the max is close to a cold run);
  `python -m experiments.bench --only racetrack` times cold runs.
- **Learning times.** Ours run on the machine in the stamp with sparse exact solvers (policy
  iteration with sparse LU; LPAL's LP by column generation or Clarabel, `solver="auto"`; MMP's
  cutting-plane QPs by Clarabel); the paper's machine and code are unknown, so only
  the order of magnitude and the ranking of the methods are comparable.
"""


def time_table(rows: list[dict], figure: str, tracks) -> str:
    summary = summarise(rows)
    headers = ["method"]
    for t in tracks:
        headers += [f"{t} ours (s, mean / max)", f"{t} paper (s)", f"{t} paper / ours"]
    body = []
    for m in FIGURES[figure]:
        line = [m.label]
        for t in tracks:
            e = summary.get((t, m.key))
            paper = paper_seconds(m.key, t)
            if e is None:
                line += ["-", paper if paper is not None else "-", "-"]
                continue
            mean = float(np.mean(e["seconds"]))
            line += [f"{mean:.3g} / {float(np.max(e['seconds'])):.3g}", paper if paper is not None else "-",
                     f"{paper / mean:.0f}x" if paper is not None else "-"]
        body.append(line)
    return markdown_table(headers, body)


def merit_table(rows: list[dict], figure: str, tracks) -> str:
    """Per method and track: the metrics at the smallest and largest n, and relative to the expert."""
    summary = summarise(rows)
    headers = ["track", "method", "n", *METRICS, "reward / expert's", "finish rate"]
    body = []
    for t in tracks:
        ex = summary[(t, "expert")]
        body.append([t, "expert", "-", *(ex[m] for m in METRICS), 1.0, ex["finish_rate"]])
        for m in (*FIGURES[figure], *(FIGURES["fig7-diagnostic"] if figure == "fig7" else ())):
            e = summary.get((t, m.key))
            if e is None:
                continue
            for i in sorted({0, len(e["n"]) - 1}):
                vals = [f"{e[k][0][i]:.4g} ± {e[k][1][i]:.2g}" for k in METRICS]
                body.append([t, m.label, int(e["n"][i]), *vals,
                             f"{e['reward_per_step'][0][i] / ex['reward_per_step']:.3f}",
                             f"{e['finish_rate'][0][i]:.3f}"])
    return markdown_table(headers, body)


def _ratios(rows: list[dict], track: str, method: str, n: int) -> dict:
    """seed -> the method's reward per step at ``n`` trajectories as a fraction of the expert's."""
    expert = next(r["reward_per_step"] for r in rows if r["track"] == track and r["method"] == "expert")
    return {r["seed"]: r["reward_per_step"] / expert for r in rows
            if r["track"] == track and r["method"] == method and r["n_trajectories"] == n}


# C8's comparisons: bootstrapped MMP against each LPAL variant, with alpha as the figure's
# learners take it and, for the diagnostic rows, with the model's alpha on both sides
# LPAL "clearly below" (the paper: LPAL fails on the racetracks) when the whole interval of
# bootstrapped MMP's lead exceeds this share of the expert's reward
CLEAR_GAP = 0.1
C8_PAIRS = ((BOOT_MMP, MC_LPAL), (BOOT_MMP, BOOT_LPAL), (BOOT_MMP_MODEL_START, BOOT_LPAL_MODEL_START))


def claims_fig7(rows: list[dict], tracks) -> str:
    """C8: bootstrapped MMP >= 0.9 of the expert's reward per step from one trajectory; LPAL
    below it, judged on per-seed paired differences."""
    lines = ["## Claim C8 (section 7.6)", "",
             "Reward per step as a fraction of the expert's, from one trajectory (n = 1), mean over seeds "
             "(lowest seed in brackets).", ""]
    seeds = sorted({r["seed"] for r in rows if r["method"] != "expert"})
    n_max = max((r["n_trajectories"] for r in rows if r["method"] != "expert"), default=1)
    for t in tracks:
        ratio = {k: _ratios(rows, t, k, 1) for k in (BOOT_MMP, BOOT_MMP_MODEL_START, MC_MMP, MC_LPAL, BOOT_LPAL)}
        ratio = {k: v for k, v in ratio.items() if v}
        if BOOT_MMP not in ratio:
            continue

        def show(k):
            v = np.array(list(ratio[k].values()))
            return f"{v.mean():.3f} ({v.min():.3f})"

        b = float(np.mean(list(ratio[BOOT_MMP].values())))
        line = (f"- {t}: bootstrapped MMP {show(BOOT_MMP)}, {'meets' if b >= 0.9 else 'misses'} >= 0.9 on the mean")
        if BOOT_MMP_MODEL_START in ratio:
            bm = float(np.mean(list(ratio[BOOT_MMP_MODEL_START].values())))
            line += (f"; with the model's alpha (Eq. 17 as written) {show(BOOT_MMP_MODEL_START)}, "
                     f"{'meets' if bm >= 0.9 else 'misses'} >= 0.9")
        line += "; " + ", ".join(f"{LABELS[k]} {show(k)}" for k in (MC_MMP, MC_LPAL, BOOT_LPAL) if k in ratio) + "."
        lines.append(line)
        if MC_MMP in ratio and t in TRACKS and seeds == list(range(len(seeds))):
            low = {s for s, v in ratio[MC_MMP].items() if v < 0.5}
            blind = set(seeds_without_finish(t, len(seeds), n_max))
            names = lambda ss: "seeds " + ", ".join(map(str, sorted(ss))) if ss else "no seed"  # noqa: E731
            lines.append(f"  At n = 1 Monte Carlo MMP is below 0.5 of the expert on {names(low)}; the one "
                         f"demonstration has no step that can cross the finish (Eq. 13's finish count is 0, see "
                         f"below) on {names(blind)}.")
    lines += ["", "### Paired differences (C8: bootstrapped MMP minus each LPAL variant)", "",
              "In fractions of the expert's reward per step. " + INTERVAL_NOTE, ""]
    for t in tracks:
        for a, b in C8_PAIRS:
            if not (_ratios(rows, t, a, 1) and _ratios(rows, t, b, 1)):
                continue
            p = paired(_ratios(rows, t, a, 1), _ratios(rows, t, b, 1))
            verdict = ("does not hold" if not p.holds else f"holds, clearly (the interval lies above {CLEAR_GAP})"
                       if p.low > CLEAR_GAP else f"holds, but not clearly (the interval reaches {CLEAR_GAP} or below)")
            lines.append(f"- {t}, n = 1, {LABELS[a]} - {LABELS[b]}: {p.interval()} over {len(p.seeds)} seed(s), "
                         f"{verdict}; per seed: {p.per_seed()}.")
    ns = sorted({r["n_trajectories"] for r in rows if r["method"] != "expert"})
    body = []
    for t in tracks:
        for a, b in C8_PAIRS:
            cells = []
            for n in ns:
                ra, rb = _ratios(rows, t, a, n), _ratios(rows, t, b, n)
                if not (set(ra) & set(rb)):
                    cells.append("-")
                    continue
                p = paired(ra, rb)
                cells.append(p.interval(2) + ("" if p.holds else " (no)"))
            if any(c != "-" for c in cells):
                body.append([t, f"{LABELS[a]} - {LABELS[b]}", *cells])
    if body:
        lines += ["", "The same differences at every n: mean [95% t-interval]; \"(no)\" where the interval "
                  "reaches 0 or below.", "", markdown_table(["track", "difference", *(f"n = {n}" for n in ns)], body)]
    return "\n".join(lines) + "\n"


def claims_fig5(rows: list[dict], tracks) -> str:
    """C7: soft local homomorphism beats Manhattan k-NN on reward, steps to finish and off-roads."""
    summary = summarise(rows)
    lines = ["## Claim C7 (section 7.5)", ""]
    better = {"reward_per_step": np.greater, "steps_to_finish": np.less, "offroads_per_step": np.less}
    for t in tracks:
        h, k = summary.get((t, HOMOMORPHISM)), summary.get((t, KNN))
        if h is None or k is None:
            continue
        parts = []
        for m in METRICS:
            wins = int(np.sum(better[m](h[m][0], k[m][0])))
            parts.append(f"{m.replace('_', ' ')}: {np.mean(h[m][0]):.4g} vs {np.mean(k[m][0]):.4g} "
                         f"(homomorphism better at {wins}/{len(h['n'])} values of n)")
        lines.append(f"- {t}, mean over n, soft local homomorphism vs Manhattan k-NN: " + "; ".join(parts) + ".")
    return "\n".join(lines) + "\n"


def report(rows: list[dict], figure: str, tracks, stamp_line: str, setup: str) -> str:
    table = {"fig5": "Table 5", "fig7": "Table 6"}[figure]
    claims = claims_fig5(rows, tracks) if figure == "fig5" else claims_fig7(rows, tracks)
    return "\n".join([
        f"# {table}: racetrack learning times ({'first' if figure == 'fig5' else 'second'} experiment, "
        f"{'section 7.5' if figure == 'fig5' else 'section 7.6'}) and Fig. {figure[-1]}'s figures of merit",
        "", stamp_line, "", setup, "",
        f"## {table}: learning time per run (seconds)", "", time_table(rows, figure, tracks), "",
        f"## Fig. {figure[-1]}: figures of merit (mean ± std over seeds)", "", merit_table(rows, figure, tracks), "",
        claims, DIFFERENCES,
    ])
