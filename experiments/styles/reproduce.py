"""``apprentice reproduce styles``: learning driving styles from n demonstrations (a Fig. 7 for styles).

For each style (``learning/domains/styles``) and each setting:

* ``racetrack`` (the discrete model of section 7.4 with the rich basis): the demonstrator is
  the style's optimal policy; seed ``i`` samples ``max_trajectories`` demonstrations of
  section 7.5's length (20 steps on racetrack-1; ``--demo-length``) from it (``learning.sample_trajectories``); for n = 1..N every
  method learns from the first n, and its policy is scored exactly: its value under the
  style's true weights divided by the demonstrator's (``learning.policy_value``); as this setting
  has no MuJoCo race, a learned policy is also checked by whether it would drive like its
  demonstrations in the model (``learning.policy_fit``: a goodness-of-fit test with no true
  reward; its p-value is the ``fit_p_value`` column);
* ``mujoco`` (the model estimated from MuJoCo, rich basis): the demonstrator is the style's
  optimal policy of the estimated model driven with continuous commands by
  ``sim.controllers.PlanTracker``; seed ``i`` records ``max_trajectories`` whole episodes
  (start to finish); every method learns from the first n; its greedy table (sampled for
  the stochastic LPAL policies) drives ``episodes`` seeded MuJoCo episodes, the same seeds
  as the demonstrator's own reference episodes, and is scored by the ratio of race values
  under the style's reward and by the distance of feature expectations
  (:mod:`experiments.styles.demonstrator`).

The paper's expert (optimal under (5, 0, 200), what the three features alone describe) is
scored the same way, as the line a learner that ignored the style would reach.
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

import learning
from experiments import registry, run_progress
from experiments.preflight import check_output_dir
from experiments.styles import seed_cache
from experiments.argtypes import add_unvisited_cost_argument, positive_int, preset
from experiments.output import atomic_write_bytes, atomic_write_text, csv_text, markdown_table, output_dir, stamp
from learning.policy_fit import FIT_ALPHA, policy_fit
from learning.domains.racetrack_metrics import PAPER_DEMO_LENGTH
from learning.domains.racetrack_styles import load_style, style_names

SETTINGS = ("racetrack", "mujoco")
DEFAULT_METHODS = tuple(e.method.name for e in registry.MUJOCO_FIG7)  # Fig. 7's four learners
QUICK = dict(seeds=1, max_trajectories=2, episodes=5)
FULL = dict(seeds=10, max_trajectories=10, episodes=20)
DEMO_SEED = 2_000_000
DEMONSTRATOR_CLASS = {"tracker": "PlanTracker", "servo": "PlanServo"}  # --demonstrator -> sim.controllers
LEARN_TARGET = 10.0  # seconds per learning run on racetrack-1 with the rich basis (the target)
FIELDS = ["setting", "style", "method", "n", "seed", "ratio", "value", "demonstrator_value", "feature_distance",
          "learn_seconds", "learn_cpu_seconds", "finish_rate", "fit_p_value", "trust_warnings", "race_warnings",
          "trust_reasons"]


def register(reproduce_subparsers) -> None:
    p = reproduce_subparsers.add_parser("styles", help="driving styles learned from n demonstrations "
                                                       "(discrete racetrack and MuJoCo), results/styles.*")
    p.add_argument("--quick", action="store_true",
                   help="a smoke run: 1 seed, n = 1..2, 5 MuJoCo episodes (explicit flags still win)")
    p.add_argument("--track", default="racetrack-1", help="track (default racetrack-1)")
    p.add_argument("--styles", nargs="+", default=None, help="styles (default: every shipped style)")
    p.add_argument("--settings", nargs="+", choices=SETTINGS, default=list(SETTINGS), help="default: both")
    p.add_argument("--seeds", type=positive_int, default=None, help="seeds (default 10)")
    p.add_argument("--max-trajectories", type=positive_int, default=None,
                   help="n = 1..this many demonstrations (default 10)")
    p.add_argument("--n", type=positive_int, nargs="+", default=None, help="explicit n values (instead of 1..max)")
    p.add_argument("--episodes", type=positive_int, default=None, help="MuJoCo episodes per learned policy (default 20)")
    p.add_argument("--demo-length", type=positive_int, default=None,
                   help="steps per discrete-racetrack demonstration (default: section 7.5's, 20 on racetrack-1, "
                        "40 on racetrack-2)")
    p.add_argument("--demonstrator", choices=("tracker", "servo"), default="tracker",
                   help="MuJoCo demonstrator: PlanTracker, one command per decision period (default), or "
                        "PlanServo, a command at every physics step")
    p.add_argument("--samples", type=positive_int, default=20, help="rollouts per (state, action) for the model (default 20)")
    p.add_argument("--methods", nargs="+", default=list(DEFAULT_METHODS),
                   help=f"registry method names (default {' '.join(DEFAULT_METHODS)})")
    add_unvisited_cost_argument(p)
    p.add_argument("--jobs", type=positive_int, default=1,
                   help="worker processes, one (setting, style) each (default 1)")
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (default results/; with --quick runs/styles-quick/, not committed)")
    p.add_argument("--no-resume", action="store_true",
                   help="run every seed again (by default each finished seed is kept in OUT/.styles-runs/ and a "
                        "rerun of the same command, on the same code, takes it from there)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    for k, full in FULL.items():  # an explicit flag beats --quick
        setattr(args, k, preset(getattr(args, k), args.quick, QUICK[k], full))
    styles = args.styles or style_names()
    for s in styles:
        load_style(s)  # unknown names fail before any work
    for m in args.methods:
        registry.method(m)
    ns = sorted(set(args.n)) if args.n else list(range(1, args.max_trajectories + 1))
    command = "apprentice " + " ".join(sys.argv[1:]) if len(sys.argv) > 1 else "apprentice reproduce styles"
    out = check_output_dir(output_dir(args.out, quick=args.quick, name="styles"), "--out")
    cache = None if (args.quick or args.no_resume) else seed_cache.cache_dir(out)
    tasks = [(setting, style) for setting in args.settings for style in styles]
    tags = {t: seed_cache.options_tag(args, t[0], ns) for t in tasks}
    kept = {t: seed_cache.load(cache, *t, args.seeds, tags[t]) for t in tasks}
    per_seed = len(ns) * len(args.methods)
    resumed = sum(len(k) for k in kept.values()) * per_seed
    if resumed:
        print(f"resuming: {resumed} runs of earlier attempts kept in {cache} (--no-resume runs them again)")
    runs = multiprocessing.get_context().Queue() if args.jobs > 1 else None  # the workers' finished runs
    pool = (ProcessPoolExecutor(max_workers=args.jobs, initializer=run_progress.worker_setup, initargs=(runs,))
            if args.jobs > 1 else _Serial())
    bar = run_progress.RunProgress(len(tasks) * args.seeds * per_seed, "styles runs", done=resumed,
                                   on_message=lambda done: seed_cache.save(cache, done))
    with pool, bar:
        futures = [pool.submit(_task, args, t, ns, kept[t], tags[t]) for t in tasks]
        try:
            kept_note = (f"{resumed} of the {bar.total} runs were kept from an earlier attempt of this command "
                         f"({cache}); their learn seconds are that attempt's." if resumed else "")
            _collect(args, tasks, futures, bar, runs, cache, out, command, kept_note)
        except BaseException:
            if runs is not None:  # a task runs for up to an hour: stop the workers, do not wait for them
                from sim.executor import stop_pool

                stop_pool(pool)
            raise
    return 0


def _collect(args, tasks, futures, bar, runs, cache, out: Path, command: str, kept_note: str) -> None:
    """Each task's rows in task order as it finishes; the outputs rewritten after each."""
    rows, refs = [], []
    t0 = time.perf_counter()
    for i, ((setting, style), fut) in enumerate(zip(tasks, futures)):
        r, ref, seeds = fut.result() if runs is None else bar.wait(fut, runs)
        for done in seeds:  # every seed, in case the last ones' messages are still in the queue
            seed_cache.save(cache, done)
        rows += r
        refs.append(ref)
        bar.print(f"{setting} {style}: {len(r)} runs, {time.perf_counter() - t0:.0f} s")
        # the outputs are rewritten (atomically) after every (setting, style): a run stopped
        # part-way keeps what it finished, and says so in its stamp
        note = "" if i == len(tasks) - 1 else f"Partial: {i + 1} of {len(tasks)} (setting, style) tasks done."
        write_outputs(out, rows, refs, command, quick=args.quick, note=" ".join(filter(None, (note, kept_note))))
    if runs is not None:
        bar.settle(runs)


# ---- the two settings ------------------------------------------------------------------------

class _Serial:
    """``ProcessPoolExecutor``'s interface, run in this process (``--jobs 1``)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    def submit(self, fn, *args) -> "_Later":
        return _Later(fn, args)


class _Later:
    """A call run when its result is asked for (so progress prints as each task ends)."""

    def __init__(self, fn, args) -> None:
        self.fn, self.args = fn, args

    def result(self):
        return self.fn(*self.args)


def _task(args, task: tuple[str, str], ns: list[int], kept: dict, tag: str):
    """One (setting, style): ``(rows, ref, [SeedDone of each seed it ran])``; the seeds in ``kept``
    are not run again, each other one is reported to the driver as it finishes."""
    setting, style = task
    run = _racetrack if setting == "racetrack" else _mujoco
    seeds = []

    def seed_done(seed: int, rows: list[dict], own: list[bool]) -> None:
        seeds.append(seed_cache.SeedDone(setting, style, seed, tag, rows, own))
        run_progress.report(seeds[-1])

    rows, ref = run(args, load_style(style), ns, kept, seed_done)
    return rows, ref, seeds


def _stochastic(method: str) -> bool:
    """LPAL's policies are mixtures (Eq. 12): sampled in MuJoCo, the others run greedily."""
    return registry.method(method).learner in (learning.lpal, learning.bootstrapped_lpal)


def _learn(method: str, mdp, demos, ctx, *, race_trust: bool = False, options: dict | None = None):
    """``(policy, wall seconds, CPU seconds, trust warnings' messages)`` with learning's defaults
    (nothing tuned per style) or ``options``; CPU seconds are this process's, what the run costs on an idle core.
    The messages are the learner's ``TrustWarning`` lines, or with ``race_trust`` its trust report
    judged again as ``apprentice race`` judges it (``experiments.mujoco.job.learned_trust``)."""
    m = registry.method(method)
    cpu = time.process_time()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", learning.TrustWarning)
        out = m.learn(mdp, demos, ctx, options or {})
    cpu = time.process_time() - cpu
    if race_trust:
        from experiments.mujoco.job import learned_trust

        return out.policy, out.seconds, cpu, learned_trust(out, mdp, demos, m.key)[1]
    return out.policy, out.seconds, cpu, [str(w.message) for w in caught if issubclass(w.category, learning.TrustWarning)]


def _racetrack(args, style, ns, kept: dict, seed_done):
    from experiments.styles.demonstrator import style_domain, style_plan
    from learning.domains.racetrack import TRUE_WEIGHTS, racetrack
    import models

    base = racetrack(models.load_track(args.track))
    dom = style_domain(base, style)
    plan = style_plan(dom)
    best = learning.policy_value(dom.mdp, plan, dom.weights)
    paper = learning.plan(base.mdp, TRUE_WEIGHTS)
    ref = {"setting": "racetrack", "style": style.name, "demonstrator_value": best,
           "paper_expert_ratio": learning.policy_value(dom.mdp, paper, dom.weights) / best}
    length = ref["demo_length"] = args.demo_length or PAPER_DEMO_LENGTH.get(args.track, 20)
    rows = []
    own = []  # the test on the demonstrator's own policy: flagged at the test's level, alpha, by chance alone
    for seed in range(args.seeds):
        if seed in kept:  # a seed an earlier attempt finished
            rows += kept[seed].rows
            own += kept[seed].own
            continue
        seed_rows, seed_own = [], []
        demos = learning.sample_trajectories(dom.mdp, plan, max(ns), length, seed=DEMO_SEED + seed)
        for n in ns:
            seed_own.append(not policy_fit(dom.mdp, demos[:n], plan, seed=seed).fits)
            for method in args.methods:
                policy, secs, cpu, distrust = _learn(method, dom.mdp, demos[:n], registry.Context(plan, dom.coordinates),
                                                     options=registry.learner_options(method, args.unvisited_cost))
                fit = policy_fit(dom.mdp, demos[:n], policy, seed=seed)
                v = learning.policy_value(dom.mdp, policy, dom.weights)
                mu = learning.feature_expectations(dom.mdp, policy) - learning.feature_expectations(dom.mdp, plan)
                seed_rows.append({"setting": "racetrack", "style": style.name, "method": method, "n": n, "seed": seed,
                                  "ratio": v / best, "value": v, "demonstrator_value": best,
                                  "feature_distance": float(np.linalg.norm(mu)), "learn_seconds": secs,
                                  "learn_cpu_seconds": cpu, "finish_rate": float("nan"), "fit_p_value": fit.p_value,
                                  **_trust(distrust, [] if fit.fits else [fit.reason(registry.method(method).label)])})
                run_progress.report(f"racetrack {style.name} {method} n={n} seed {seed}")
        seed_done(seed, seed_rows, seed_own)
        rows += seed_rows
        own += seed_own
    ref["demonstrator_fit_flags"] = (int(sum(own)), len(own))
    return rows, ref


class MujocoStyle:
    """One style in MuJoCo as ``reproduce styles`` runs it: the track's env (discrete actions) and
    its continuous twin, the discretiser, the estimated model (``mdp``, ``report``), the style's
    domain and plan on it, its (state, action) feature table; ``demonstrate``, ``race`` and
    ``score`` drive, race and score as the reproduction does (``experiments.styles.model_gap``
    uses the same, so its tables are the reproduction's)."""

    def __init__(self, track: str, style, *, samples: int, demonstrator: str, episodes: int):
        import abstraction
        import sim
        from experiments.styles.demonstrator import continuous_env, style_domain, style_plan
        from learning.domains.racetrack_features import state_action_features

        self.env = sim.RacetrackEnv(track, max_steps=200)
        self.cenv = continuous_env(self.env)
        self.disc = abstraction.Discretizer.for_env(self.env)
        self.mdp, self.report = abstraction.estimate_model(self.env, samples=samples, seed=0, jobs=1)
        self.dom = style_domain(self.report.domain, style)
        self.plan = style_plan(self.dom)
        self.table = state_action_features(self.dom.states)
        self.demonstrator, self.episodes = demonstrator, episodes

    def race(self, policy, stochastic: bool = False) -> list:
        """``episodes`` seeded MuJoCo episodes of a table (sampled for LPAL's mixtures, else greedy)."""
        import abstraction
        import sim

        ctl = abstraction.TablePolicy(policy, self.disc, mode="sample" if stochastic else "greedy")
        return sim.drive(self.env, ctl, episodes=self.episodes, seed=0)

    def score(self, trajs):
        from experiments.styles.demonstrator import style_scores

        return style_scores(trajs, self.disc, self.dom, sa_features=self.table)

    def demonstrate(self, episodes: int, seed: int) -> list:
        """The demonstrator's continuous episodes (a fresh controller per call)."""
        from experiments.mujoco.style_race import _demonstrator_controller
        from experiments.styles.demonstrator import drive_style

        return drive_style(self.cenv, self.disc, self.plan, episodes=episodes, seed=seed,
                           controller=_demonstrator_controller(self.demonstrator, self.plan, self.disc))

    def seed_demonstrations(self, seed: int, n: int) -> tuple[list, list]:
        """A seed's ``n`` demonstrations as the reproduction draws them (together, so a seed's
        first demonstration depends on the largest n drawn): the continuous episodes and their
        discretised (state, action) pairs."""
        import abstraction

        demos = self.demonstrate(n, DEMO_SEED + 1000 * seed)
        return demos, abstraction.discretize_demonstrations(demos, self.disc)

    def close(self) -> None:
        self.env.close()
        self.cenv.close()


def _mujoco(args, style, ns, kept: dict, seed_done):
    from experiments.mujoco.style_race import race_flags, style_features
    from learning.domains.racetrack import TRUE_WEIGHTS

    m = MujocoStyle(args.track, style, samples=args.samples, demonstrator=args.demonstrator, episodes=args.episodes)
    dom, plan = m.dom, m.plan
    features = style_features(m.disc, dom, gamma=dom.mdp.gamma, sa_features=m.table)
    reference = m.demonstrate(args.episodes, 0)
    demonstrator = m.score(reference)
    paper = m.score(m.race(learning.plan(m.mdp, TRUE_WEIGHTS)))
    ref = {"setting": "mujoco", "style": style.name, "demonstrator_value": demonstrator.value,
           "paper_expert_ratio": paper.value / demonstrator.value, "demonstrator": args.demonstrator}
    rows = []
    for seed in range(args.seeds):
        if seed in kept:  # a seed an earlier attempt finished
            rows += kept[seed].rows
            continue
        seed_rows = []
        demos, pairs = m.seed_demonstrations(seed, max(ns))
        for n in ns:
            for method in args.methods:
                policy, secs, cpu, distrust = _learn(method, dom.mdp, pairs[:n], registry.Context(plan, dom.coordinates),
                                                     race_trust=True, options=registry.learner_options(method, args.unvisited_cost))
                trajs = m.race(policy, _stochastic(method))
                sc = m.score(trajs)
                flags = race_flags(trajs, reference, demos[:n], gamma=dom.mdp.gamma, features=features)
                seed_rows.append({"setting": "mujoco", "style": style.name, "method": method, "n": n, "seed": seed,
                                  "ratio": sc.value / demonstrator.value, "value": sc.value,
                                  "demonstrator_value": demonstrator.value, "feature_distance": sc.distance(demonstrator),
                                  "learn_seconds": secs, "learn_cpu_seconds": cpu, "finish_rate": sc.finish_rate,
                                  "fit_p_value": float("nan"), **_trust(distrust, flags)})
                run_progress.report(f"mujoco {style.name} {method} n={n} seed {seed}")
        seed_done(seed, seed_rows, [])
        rows += seed_rows
    m.close()
    return rows, ref


def _trust(learner: list[str], race: list[str]) -> dict:
    """A run's trust columns: every reason not to trust it (the learner's TrustWarnings, then the
    checks beyond the learner's own report, counted in ``race_warnings``: in MuJoCo the race's
    checks of :func:`experiments.mujoco.style_race.race_flags`, as ``race --style`` shows them; on
    the discrete racetrack the model's policy fit, :func:`learning.policy_fit`)."""
    return {"trust_warnings": len(learner) + len(race), "race_warnings": len(race),
            "trust_reasons": " | ".join(learner + race)}


# ---- outputs ---------------------------------------------------------------------------------

def summarise(rows: list[dict]) -> dict:
    """(setting, style, method, n) -> (mean ratio, std, mean distance, mean learn s, runs, mean learn
    CPU s, runs the trust column flags, runs finishing none of their MuJoCo episodes)."""
    out: dict = {}
    for r in rows:
        out.setdefault((r["setting"], r["style"], r["method"], r["n"]), []).append(r)
    return {k: (float(np.mean([r["ratio"] for r in v])), float(np.std([r["ratio"] for r in v])),
                float(np.mean([r["feature_distance"] for r in v])), float(np.mean([r["learn_seconds"] for r in v])),
                len(v), float(np.mean([r.get("learn_cpu_seconds", np.nan) for r in v])),
                sum(is_flagged(r) for r in v), sum(_finishes_none(r) for r in v)) for k, v in out.items()}


def is_flagged(row: dict) -> bool:
    """Whether the trust column warns about this run (a count of warnings, from a run or a CSV)."""
    return float(row.get("trust_warnings") or 0) > 0


def _finishes_none(row: dict) -> bool:
    return float(row.get("finish_rate", np.nan)) == 0.0


def write_outputs(out: Path, rows: list[dict], refs: list[dict], command: str, *, quick: bool = False,
                  note: str = "") -> None:
    """``styles.csv`` (every run), ``styles.md`` (the table) and ``styles.png`` (the figure);
    ``note`` follows the provenance stamp (e.g. that the run is partial)."""
    name = "styles-quick" if quick else "styles"
    out.mkdir(parents=True, exist_ok=True)
    header = stamp(command)
    if note:
        header = header[:-1] + f" {note}_"  # inside the stamp's italics
    # rows read back from CSVs written before the policy fit test carry no p-value
    csv_rows = [{"fit_p_value": float("nan"), **r} for r in rows]
    atomic_write_text(out / f"{name}.csv", csv_text(csv_rows, FIELDS, header=header.strip("_")))
    atomic_write_text(out / f"{name}.md", _markdown(rows, refs, header))
    atomic_write_bytes(out / f"{name}.png", _figure(rows, refs))
    print(f"wrote {out / name}.csv, .md, .png")


# (bootstrapped learner, its Monte Carlo counterpart): the target is set on the first pair's
# bootstrapped learner; the others are measured beside it on the same demonstrations.
LEARNER_PAIRS = ((registry.BOOTSTRAPPED_MMP, registry.MMP), (registry.BOOTSTRAPPED_MAXENT_IRL, registry.MAXENT_IRL))
TARGET_RATIO = 0.95


def claims(rows: list[dict], refs: list[dict]) -> list[str]:
    """The issue's target, checked on the numbers: bootstrapped MMP from ONE demonstration earns
    >= 0.95 of the demonstrator in every style, with Monte Carlo MMP beside it; the same
    measure for the other bootstrapped learner of :data:`LEARNER_PAIRS` where the run has it."""
    summary = summarise(rows)
    out = []
    for pair_index, (boot_m, mc_m) in enumerate(LEARNER_PAIRS):
        boot, mc = boot_m.name, mc_m.name
        for setting in dict.fromkeys(r["setting"] for r in refs):
            parts, met, beats, runs = [], True, True, 0
            for ref in (r for r in refs if r["setting"] == setting):
                b = summary.get((setting, ref["style"], boot, 1))
                m = summary.get((setting, ref["style"], mc, 1))
                if b is None:
                    met = False
                    continue
                met &= b[0] >= TARGET_RATIO
                runs = b[4]
                beats &= m is None or b[0] > m[0]
                parts.append(f"{ref['style']} {b[0]:.3f} ({mc_m.label} {m[0]:.3f})" if m else f"{ref['style']} {b[0]:.3f}")
            if parts:
                target = "Target" if pair_index == 0 else f"The target's threshold (set on {LEARNER_PAIRS[0][0].label})"
                out.append(f"* {setting}, n = 1, {boot_m.label} / demonstrator over {runs} "
                           f"seed(s): {'; '.join(parts)}. {target} >= {TARGET_RATIO} in every style: "
                           f"{'met' if met else 'not met'}; bootstrapping beats Monte Carlo in every style: "
                           f"{'yes' if beats else 'no'}.")
    for method in (m.name for pair in LEARNER_PAIRS for m in pair):
        mine = [r for r in rows if r["method"] == method]
        if mine:
            wall = [r["learn_seconds"] for r in mine]
            cpu = [r.get("learn_cpu_seconds", np.nan) for r in mine]
            out.append(f"* {registry.method(method).label}: learning took {np.mean(wall):.1f} s wall "
                       f"(max {np.max(wall):.1f}), {np.mean(cpu):.1f} s CPU (max {np.max(cpu):.1f}) per run over "
                       f"{len(mine)} runs; target < {LEARN_TARGET:.0f} s per run: "
                       f"{'met' if np.max(cpu) < LEARN_TARGET and np.max(wall) < LEARN_TARGET else 'not met'}.")
    return out


def trust_claims(rows: list[dict], refs: list[dict]) -> list[str]:
    """How many runs the trust column flags, and (MuJoCo) how many of the runs that finish none of
    their episodes are among them."""
    out = []
    for setting in dict.fromkeys(r["setting"] for r in refs):
        for method in (m.name for pair in LEARNER_PAIRS for m in pair):
            mine = [r for r in rows if r["setting"] == setting and r["method"] == method]
            if not mine:
                continue
            none = [r for r in mine if _finishes_none(r)]
            line = (f"* {setting}, {registry.method(method).label}: the trust column flags "
                    f"{sum(map(is_flagged, mine))} of {len(mine)} runs")
            if setting == "mujoco":
                line += (f"; {len(none)} finish none of their MuJoCo episodes, {sum(map(is_flagged, none))} of them "
                         "flagged")
            else:
                fit = [r for r in mine if float(r.get("race_warnings") or 0) > 0]
                line += f", {len(fit)} of them by the model's policy fit (p < {FIT_ALPHA:g})"
            out.append(line + ".")
    for ref in refs:
        if "demonstrator_fit_flags" in ref:
            a, b = ref["demonstrator_fit_flags"]
            out.append(f"* {ref['setting']}, {ref['style']}: the policy fit test flags the demonstrator's own policy "
                       f"in {a} of {b} (seed, n) cases (by chance alone it would flag {FIT_ALPHA:.0%} of them).")
    return out


def _markdown(rows: list[dict], refs: list[dict], header: str) -> str:
    summary = summarise(rows)
    lines = [f"# Driving styles learned from n demonstrations\n", header, "", "## The target, on these numbers\n",
             *claims(rows, refs), *trust_claims(rows, refs), "",
             "Ratio of the learned policy's true style return to the demonstrator's (mean ± std over seeds; "
             "racetrack: exact values in the discrete model; MuJoCo: race values of seeded MuJoCo episodes), "
             "and the mean distance |mu - mu_demo| of feature expectations. `paper's expert`: the optimal policy "
             "under (5, 0, 200), scored under the style.", ""]
    for ref in refs:
        keys = sorted({k for k in summary if k[0] == ref["setting"] and k[1] == ref["style"]}, key=lambda k: (k[2], k[3]))
        if not keys:
            continue
        ns = sorted({k[3] for k in keys})
        methods = list(dict.fromkeys(k[2] for k in keys))
        shown = (f"demonstrations of {ref['demo_length']} steps; " if "demo_length" in ref else
                 f"whole-episode demonstrations by {DEMONSTRATOR_CLASS[ref['demonstrator']]}; " if "demonstrator" in ref else "")
        lines.append(f"## {ref['setting']}, style {ref['style']} ({shown}demonstrator's value {ref['demonstrator_value']:.1f}; "
                     f"paper's expert: {ref['paper_expert_ratio']:.3f} of it)\n")
        table = []
        for m in methods:
            cells = []
            for n in ns:
                s = summary.get((ref["setting"], ref["style"], m, n))
                cells.append("" if s is None else f"{s[0]:.3f} ± {s[1]:.3f} ({s[2]:.0f})")
            secs = np.mean([summary[k][3] for k in keys if k[2] == m])
            cpu = np.mean([summary[k][5] for k in keys if k[2] == m])
            mine = [summary[k] for k in keys if k[2] == m]
            flagged = f"{sum(x[6] for x in mine)} / {sum(x[4] for x in mine)}"
            if ref["setting"] == "mujoco":
                flagged += f" ({sum(x[7] for x in mine)} finish none)"
            table.append([m, *cells, f"{secs:.1f} / {cpu:.1f}", flagged])
        table.append(["demonstrator", *["1.000" for _ in ns], "", ""])
        table.append(["paper's expert", *[f"{ref['paper_expert_ratio']:.3f}" for _ in ns], "", ""])
        lines += [markdown_table(["method", *[f"n={n}" for n in ns], "learn s (wall / CPU)", "runs flagged"], table), ""]
    lines += paired_section(rows)
    return "\n".join(lines) + "\n"


# The paired comparisons a styles run reports where it has both learners: each bootstrapped
# learner against its Monte Carlo counterpart, and the two bootstrapped learners.
PAIRED = (*LEARNER_PAIRS, (registry.BOOTSTRAPPED_MAXENT_IRL, registry.BOOTSTRAPPED_MMP))


def paired_section(rows: list[dict], pairs=PAIRED) -> list[str]:
    """Per (a, b) of ``pairs``: a's ratio minus b's, per seed at each (setting, style, n)."""
    from experiments.paired import INTERVAL_NOTE, paired

    ratio = {(r["setting"], r["style"], r["method"], r["n"], r["seed"]): r["ratio"] for r in rows}
    cases = list(dict.fromkeys((r["setting"], r["style"], r["n"]) for r in rows))
    out = []
    for first, second in pairs:
        if (first, second) == (registry.BOOTSTRAPPED_MMP, registry.MMP):  # the words committed files carry
            title, better, worse = "Bootstrapped minus Monte Carlo MMP", "bootstrapping better", "no: Monte Carlo better"
        else:
            title = f"{first.label[0].upper()}{first.label[1:]} minus {second.label}"
            better, worse = f"{first.label} better", f"no: {second.label} better"
        table = []
        for setting, style, n in cases:
            a, b = ({k[4]: v for k, v in ratio.items() if k[:4] == (setting, style, m.name, n)} for m in (first, second))
            if not a or not b or not set(a) & set(b):
                continue
            p = paired(a, b)
            table.append([setting, style, str(n), p.per_seed(), p.interval(),
                          "yes" if p.holds else (worse if p.high < 0 else "no")])
        if table:
            out += [f"## {title}, paired by seed\n",
                    f"Ratio to the demonstrator, {first.label}'s minus {second.label}'s on the same seed "
                    "(same demonstrations). " + INTERVAL_NOTE, "",
                    markdown_table(["setting", "style", "n", "per-seed differences", "mean [95 % interval]", better],
                                   table), ""]
    return out


def _line_looks(methods: list[str]) -> dict[str, dict]:
    """A colour, line style and marker per method: LPAL on a generaliser's policy is drawn
    dashed, with crosses, in its generaliser's colour (the two often coincide, and then the
    dashes show both); every other method gets the next colour of matplotlib's cycle (tab10,
    or tab20 beyond ten colours)."""
    import matplotlib

    def family(m: str) -> str:
        method = registry.method(m)
        return f"generaliser:{method.generaliser.name}" if method.generaliser is not None else m

    families = list(dict.fromkeys(family(m) for m in methods))
    palette = matplotlib.colormaps["tab10" if len(families) <= 10 else "tab20"].colors
    looks = {}
    for m in methods:
        method = registry.method(m)
        on_generaliser = method.generaliser is not None and method.learner is not None
        looks[m] = {"color": palette[families.index(family(m)) % len(palette)],
                    "ls": "--" if on_generaliser else "-", "marker": "x" if on_generaliser else "o"}
    return looks


def _fitted_legend(fig, handles, labels, ncol: int) -> int:
    """The figure's legend below its panels in at most ``ncol`` columns, as many as fit its width
    (long labels such as "LPAL with maximum-entropy completion" make columns wide, and a legend
    wider than the figure is cut at both edges); returns its number of rows."""
    renderer = fig.canvas.get_renderer()
    while True:
        legend = fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
        if ncol == 1 or legend.get_window_extent(renderer).width <= fig.bbox.width:
            return -(-len(labels) // ncol)
        legend.remove()
        ncol -= 1


def _figure(rows: list[dict], refs: list[dict]) -> bytes:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401  (integer ticks)

    summary = summarise(rows)
    settings = list(dict.fromkeys(r["setting"] for r in refs))
    styles = list(dict.fromkeys(r["style"] for r in refs))
    # one look per method for the whole figure: a panel that lacks a method keeps the legend's colours
    look = _line_looks(list(dict.fromkeys(r["method"] for r in rows)))
    ncol = 6 if len(styles) >= 3 else 3 if len(styles) == 2 else 2
    legend_rows = -(-(len(look) + 2) // ncol)  # the methods, the demonstrator, the paper's expert
    # at least 5.6 inches wide, for the legend's two columns under one style's panel (labels up to
    # "LPAL with the complete expert policy"), and taller by the legend rows beyond two
    row_inches = 0.238
    height = 3.4 * len(settings) + row_inches * max(0, legend_rows - 2)
    fig, axes = plt.subplots(len(settings), len(styles), figsize=(max(4.2 * len(styles), 5.6), height),
                             squeeze=False, sharey=True)
    for i, setting in enumerate(settings):
        for j, style in enumerate(styles):
            ax = axes[i][j]
            keys = [k for k in summary if k[0] == setting and k[1] == style]
            ref = next((r for r in refs if r["setting"] == setting and r["style"] == style), None)
            if ref is None:  # a partial run: this (setting, style) is not done yet
                ax.set_title(f"{style} ({'MuJoCo' if setting == 'mujoco' else 'discrete racetrack'}): not run yet",
                             fontsize=10)
                continue
            methods = list(dict.fromkeys(k[2] for k in keys))
            for mi, m in enumerate(methods):
                ns = sorted(k[3] for k in keys if k[2] == m)
                mean = np.array([summary[(setting, style, m, n)][0] for n in ns])
                std = np.array([summary[(setting, style, m, n)][1] for n in ns])
                if len(ns) == 1:  # a band around one point is invisible: error bars, side by side, show the spread
                    dodge = 0.3 * (mi - (len(methods) - 1) / 2) / max(len(methods) - 1, 1)
                    ax.errorbar([ns[0] + dodge], mean, yerr=std, marker=look[m]["marker"], ms=4, capsize=4, ls="none",
                                color=look[m]["color"], label=registry.method(m).label)
                else:
                    ax.plot(ns, mean, ms=3, label=registry.method(m).label, **look[m])
                    ax.fill_between(ns, mean - std, mean + std, alpha=0.15, color=look[m]["color"])
            ax.axhline(1.0, color="k", lw=1.2, label="demonstrator")
            if ref.get("paper_expert_ratio") is not None:  # a pooled figure may not know it
                ax.axhline(ref["paper_expert_ratio"], color="grey", ls="--", lw=1, label="paper's expert")
            ax.set_title(f"{style} ({'MuJoCo' if setting == 'mujoco' else 'discrete racetrack'})", fontsize=10)
            ax.set_xlabel("demonstrations n")
            ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
            shown = sorted({k[3] for k in keys})
            if len(shown) == 1:  # one n: a tick at it, not a fractional axis around it
                ax.set_xticks(shown)
                ax.set_xlim(shown[0] - 1, shown[0] + 1)
            if j == 0:
                ax.set_ylabel("style return / demonstrator's")
            ax.grid(alpha=0.3)
    # one legend below the panels, where it hides no line (every panel has the same entries)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fitted_rows = _fitted_legend(fig, handles, labels, ncol)
    if fitted_rows != legend_rows:  # fewer columns than planned: taller by the extra rows
        height += row_inches * (max(0, fitted_rows - 2) - max(0, legend_rows - 2))
        fig.set_size_inches(fig.get_size_inches()[0], height)
    fig.tight_layout(rect=(0, row_inches * fitted_rows / height, 1, 1))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()
