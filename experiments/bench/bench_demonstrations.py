"""Continuous demonstrations: how the models explain them, and what the default learner makes of them.

The demonstrator is the centerline driver with continuous commands
(``CenterlineDriver(track, continuous=True)``, env ``action_mode="continuous"``) on
racetrack-1, 10 seeds x 10 demonstrations (DEMOS); the uniform model is the cached
20-samples-per-pair estimate (model seed 0). Per seed and number of demonstrations:

* the share of demonstrated transitions with probability 0 in the uniform model (command
  actions, as ``apprentice race --model uniform --actions command`` learns; and under every
  action), the inverse model's agreement with the command mapping, and in the
  demonstration-aware model (``abstraction.demonstration_model``, defaults) on the
  demonstrations it was built from and on 10 *held-out* demonstrations of the same driver
  (other seeds; actions inferred in that model);
* the extra cost of the demonstration-aware estimate (uncached, one thread);
* the default learner of ``apprentice race`` (bootstrapped MMP) on the demonstration-aware
  model with the inferred actions (the race default), and on the uniform model with the
  command actions (the behaviour before the demonstration-aware model), raced for 20 MuJoCo
  episodes (seeds 0-19) beside the demonstrator's own 20 episodes on the same seeds, with
  the warnings ``apprentice race --demonstrations FILE`` would print for it (the learner's
  trust report as the race judges it, ``experiments.mujoco.job.learned_trust``, and the race's
  own check against the expert table, ``experiments.mujoco.job.race_check``), beside the
  warning the learner itself emits (``learning.TrustWarning``, by the bare action agreement).

Targets: zero-probability share <= 2 %; the learned table finishes >= 0.99 of its episodes
at a reward per step no lower than the demonstrator's; in every seed at 1 and 10
demonstrations the learned table finishes >= 0.99 of its episodes or a warning says it is
not to be trusted; demonstration-aware estimate < 10 s.
"""

from __future__ import annotations

import os
import time

import numpy as np

from learning.trust import AGREEMENT_THRESHOLD, VALUE_AGREEMENT_THRESHOLD

TITLE = "Continuous demonstrations: model fit and the default learner in MuJoCo"
SEEDS = tuple(range(100, 110))
# The numbers of demonstrations measured: the finish-or-warn target's.
DEMOS = (1, 10)
FINISH_OR_WARN = (1, 10)  # the numbers of demonstrations of the finish-or-warn target
# The numbers of demonstrations at which the default learner also learns on the uniform model
# with the command actions (the behaviour before the demonstration-aware model): none in the
# committed run, to halve its cost on a shared machine; its earlier figures are in git history.
UNIFORM_AT: tuple[int, ...] = ()
EPISODES = 20
HELD_OUT = 10
TARGET_ZERO = 0.02
TARGET_FINISH = 0.99
TARGET_SECONDS = 10.0


def _case(env, cenv, driver, domain, report, disc, learner, seed: int, n: int, episodes: int,
          expert: dict) -> dict:
    import warnings

    import abstraction
    import learning
    import sim
    from experiments.mujoco.job import learned_trust, race_check
    from abstraction.evaluation import measure_episodes
    from abstraction.fit import demonstration_fit, infer_actions, outcome_probabilities
    from experiments.registry import Context

    trajs = sim.drive(cenv, driver, episodes=n, seed=1000 * seed)
    held = sim.drive(cenv, driver, episodes=HELD_OUT, seed=1000 * seed + 500)
    demonstrator = measure_episodes(sim.drive(cenv, driver, episodes=episodes, seed=0), gamma=0.99)
    steps = abstraction.demonstrated_steps(trajs, disc)
    held_steps = abstraction.demonstrated_steps(held, disc)
    P_u = outcome_probabilities(domain.dynamics)
    inferred = infer_actions(P_u, steps)
    t0 = time.perf_counter()
    mdp, rep = abstraction.demonstration_model(env, domain, report, trajs, jobs=1, cache_dir=None)
    aware_seconds = time.perf_counter() - t0
    P_d = outcome_probabilities(rep.domain.dynamics)
    row = {
        "seed": seed, "n": n, "steps": steps.size,
        "zero_uniform_command": demonstration_fit(P_u, steps).zero_share,
        "zero_uniform_every": demonstration_fit(P_u, steps).zero_share_every_action,
        "agreement": inferred.agreement,
        "zero_aware": demonstration_fit(P_d, steps, rep.actions).zero_share,
        "zero_aware_held_out": demonstration_fit(P_d, held_steps, infer_actions(P_d, held_steps).actions).zero_share,
        "held_out_two_axis": _two_axis_share(P_d, held_steps, disc),
        "zero_uniform_held_out": demonstration_fit(P_u, held_steps, infer_actions(P_u, held_steps).actions).zero_share,
        "aware_seconds": aware_seconds,
        "demonstrator_rps": demonstrator.reward_per_step, "demonstrator_finish": demonstrator.finish_rate,
    }
    ctx = Context(expert_policy=None, coordinates=domain.coordinates)
    learners = [("aware", mdp, steps.pairs(rep.actions))] + ([("uniform", domain.mdp, steps.pairs())] if n in UNIFORM_AT
                                                             else [])
    row.update(uniform_rps=float("nan"), uniform_finish=float("nan"), uniform_warnings=[])
    for name, model, demos in learners:
        t0 = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", learning.TrustWarning)
            out = learner.learn(model, demos, ctx)
        row[f"{name}_learn_seconds"] = time.perf_counter() - t0
        policy = out.policy
        trust, judged = learned_trust(out, model, demos, learner.key)
        row[f"{name}_agreement"], row[f"{name}_explained"] = trust.agreement, trust.explained_agreement
        row[f"{name}_value"] = float("nan") if trust.value_agreement is None else trust.value_agreement
        row[f"{name}_learner_warnings"] = [str(w.message) for w in caught if issubclass(w.category, learning.TrustWarning)]
        runs = measure_episodes(sim.drive(env, abstraction.TablePolicy(policy, disc), episodes=episodes, seed=0),
                                gamma=0.99)
        row[f"{name}_rps"], row[f"{name}_finish"] = runs.reward_per_step, runs.finish_rate
        raced = {"reward_per_step": runs.reward_per_step, "finish_rate": runs.finish_rate}
        row[f"{name}_warnings"] = judged + race_check(raced, expert)
    return row


def _expert(env, domain, disc, episodes: int) -> dict:
    """The race's expert: the estimated model's optimal table under (5, 0, 200), same seeds."""
    import abstraction
    import learning
    import sim
    from abstraction.evaluation import measure_episodes
    from learning.domains.racetrack import TRUE_WEIGHTS

    plan = learning.plan(domain.mdp, TRUE_WEIGHTS)
    runs = measure_episodes(sim.drive(env, abstraction.TablePolicy(plan, disc), episodes=episodes, seed=0), gamma=0.99)
    return {"reward_per_step": runs.reward_per_step, "finish_rate": runs.finish_rate}


def _two_axis_share(P, steps, disc) -> float:
    """Among the held-out steps no action explains, the share whose velocity level changes on
    both axes in one period (a turn no single discrete action makes); NaN if there are none."""
    from abstraction.fit import infer_actions
    from learning.domains.racetrack import N_VELOCITIES

    bad = ~infer_actions(P, steps).explained & (steps.outcomes < 2 * steps.n_states)
    if not bad.any():
        return float("nan")
    before = disc.states.velocities[steps.states[bad] % N_VELOCITIES]
    after = disc.states.velocities[(steps.outcomes[bad] % steps.n_states) % N_VELOCITIES]
    return float(np.mean(np.all(before != after, axis=1)))


JOBS = 1  # worker processes over the (seed, n) cases (the machine is shared)
_STATE: dict = {}


def _setup(episodes: int):
    """The envs, driver, uniform estimate, discretiser, learner and expert figures of a process."""
    if episodes not in _STATE:
        import abstraction
        import sim
        from experiments.mujoco.job import RaceConfig
        from experiments.registry import method
        from sim.controllers import CenterlineDriver

        env = sim.RacetrackEnv("racetrack-1")
        cenv = sim.RacetrackEnv("racetrack-1", action_mode="continuous")
        _, report = abstraction.estimate_model(env, samples=20, seed=0, jobs=1)
        disc = abstraction.Discretizer.for_env(env)
        _STATE[episodes] = (env, cenv, CenterlineDriver(cenv.track, continuous=True), report, disc,
                            method(RaceConfig().method), _expert(env, report.domain, disc, episodes))
    return _STATE[episodes]


def _task(args: tuple[int, int, int]) -> dict:
    seed, n, episodes = args
    env, cenv, driver, report, disc, learner, expert = _setup(episodes)
    return _case(env, cenv, driver, report.domain, report, disc, learner, seed, n, episodes, expert)


def run(quick: bool = False) -> str:
    from experiments.mujoco.job import RaceConfig
    from sim.executor import Executor

    seeds, episodes = (SEEDS[:2], 5) if quick else (SEEDS, EPISODES)
    load_before = os.getloadavg()[0]
    expert = _setup(episodes)[-1]

    def done(i: int, row: dict) -> None:
        print(f"  seed {row['seed']} n={row['n']}: zero {row['zero_aware']:.3f} held-out {row['zero_aware_held_out']:.3f}"
              f" aware {row['aware_rps']:.2f}/{row['aware_finish']:.2f} ({len(row['aware_warnings'])} warning(s))"
              f" uniform {_num(row['uniform_rps'])}/{_num(row['uniform_finish'])}", flush=True)

    tasks = [(seed, n, episodes) for n in DEMOS for seed in seeds]
    rows = Executor(jobs=JOBS).map(_task, tasks, done)
    for env in _STATE.pop(episodes)[:2]:
        env.close()
    return _report(rows, RaceConfig().method, episodes, expert, load_before, os.getloadavg()[0])


def _num(x: float) -> str:
    return f"{x:.2f}" if np.isfinite(x) else "-"


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _finish_or_warn(rows: list[dict]) -> str:
    """The finish-or-warn target at each of FINISH_OR_WARN: seeds that finish, seeds that warn
    instead, and seeds that do neither (a silent failure)."""
    parts, silent = [], 0
    for n in FINISH_OR_WARN:
        sel = [r for r in rows if r["n"] == n]
        if not sel:
            continue
        finish = [r for r in sel if r["aware_finish"] >= TARGET_FINISH]
        warned = [r for r in sel if r["aware_finish"] < TARGET_FINISH and r["aware_warnings"]]
        quiet = [r for r in sel if r["aware_finish"] < TARGET_FINISH and not r["aware_warnings"]]
        silent += len(quiet)
        part = (f"{n} demonstration(s): {len(finish)}/{len(sel)} seeds finish >= {TARGET_FINISH}, "
                f"{len(warned)} warn instead, {len(quiet)} neither")
        if quiet:
            part += " (seeds " + ", ".join(str(r["seed"]) for r in quiet) + ")"
        parts.append(part)
    if not parts:
        return ""
    flagged = sum(1 for r in rows if r["aware_warnings"])
    own = sum(1 for r in rows if r.get("aware_learner_warnings"))
    return (f"Finish-or-warn target (bootstrapped MMP finishes >= {TARGET_FINISH} of its episodes in every seed, or "
            "`apprentice race` warns): " + "; ".join(parts) + f" ({'meets' if not silent else 'misses'}). "
            f"Warnings printed on {flagged}/{len(rows)} cases in all"
            + (": " + "; ".join(sorted({w for r in rows for w in r["aware_warnings"]})) if flagged else "") + ". "
            f"The learner's own TrustWarning (the bare action agreement against "
            f"{AGREEMENT_THRESHOLD:.0%}, which the race replaces by the value agreement against "
            f"{VALUE_AGREEMENT_THRESHOLD:.0%}) fires on {own}/{len(rows)} cases.")


def _report(rows: list[dict], learner: str, episodes: int, expert: dict, load_before: float,
            load_after: float) -> str:
    from experiments.output import markdown_table

    summary = []
    for n in DEMOS:
        sel = [r for r in rows if r["n"] == n]
        col = lambda k: np.array([r[k] for r in sel])  # noqa: E731
        ok = lambda name: int(sum(r[f"{name}_finish"] >= TARGET_FINISH and  # noqa: E731
                                  r[f"{name}_rps"] >= r["demonstrator_rps"] for r in sel))
        learned = lambda name: (f"{col(name + '_rps').mean():.2f} / {col(name + '_finish').mean():.2f} "  # noqa: E731
                                f"({ok(name)}/{len(sel)})" if np.isfinite(col(name + "_rps")).all() else "not run")
        summary.append([
            n, len(sel), _pct(col("zero_uniform_command").mean()), _pct(col("zero_uniform_every").mean()),
            f"{col('agreement').mean():.2f}", _pct(col("zero_aware").max()), _pct(col("zero_aware_held_out").mean()),
            _pct(col("zero_aware_held_out").max()), f"{col('aware_seconds').max():.2f} s",
            f"{col('demonstrator_rps').mean():.2f}",
            learned("aware"), learned("uniform"),
        ])
    per_seed = [[r["seed"], r["n"], r["steps"], _pct(r["zero_uniform_command"]), _pct(r["zero_aware_held_out"]),
                 f"{r['aware_seconds']:.2f}", f"{r['demonstrator_rps']:.2f}",
                 f"{r['aware_rps']:.2f}", f"{r['aware_finish']:.2f}",
                 f"{r['aware_agreement']:.2f} / {r['aware_explained']:.2f} / {_num(r['aware_value'])}",
                 "yes" if r["aware_learner_warnings"] else "no", "yes" if r["aware_warnings"] else "no",
                 _num(r["uniform_rps"]), _num(r["uniform_finish"])]
                for r in rows]
    meets = [r for r in rows if r["aware_finish"] >= TARGET_FINISH and r["aware_rps"] >= r["demonstrator_rps"]]
    lines = [
        f"Centerline driver, continuous commands, racetrack-1; {len(rows) // len(DEMOS)} seeds x {list(DEMOS)} "
        f"demonstrations; learner `{learner}` (the `apprentice race` default), {episodes} MuJoCo episodes per "
        f"learned table and for the demonstrator (seeds 0-{episodes - 1}). Zero = share of demonstrated transitions with probability "
        "0 under the assigned action. 'aware' = the demonstration-aware model with inferred actions (the race default); "
        "'uniform' = the uniform estimate with the command mapping ("
        + (f"learned at n in {list(UNIFORM_AT)}" if UNIFORM_AT else "not learned in this run, to halve its cost on a "
           "shared machine; its earlier figures are in git history") + "). Finish/reward columns: mean reward per step / "
        "mean finish rate (seeds meeting both parts of the target).",
        "",
        markdown_table(["demos", "seeds", "zero, uniform", "zero, uniform (every action)", "inferred = command",
                        "zero, aware (max)", "zero, aware, held-out demos (mean)", "(max)", "aware estimate (max)",
                        "demonstrator reward/step", "learned on aware", "learned on uniform"], summary),
        "",
        f"Targets: zero-probability share <= {TARGET_ZERO:.0%} on the demonstrations the model is given: worst "
        f"{_pct(max(r['zero_aware'] for r in rows))} "
        f"({'meets' if max(r['zero_aware'] for r in rows) <= TARGET_ZERO else 'misses'}; the observed prior makes it 0 "
        "by construction). On held-out demonstrations of the same driver (not a target, the honest test of the model): "
        + "; ".join(f"{n} demonstration(s): mean {_pct(np.mean([r['zero_aware_held_out'] for r in rows if r['n'] == n]))}, "
                    f"worst {_pct(max(r['zero_aware_held_out'] for r in rows if r['n'] == n))}" for n in DEMOS)
        + ". Learned table finishes >= "
        f"{TARGET_FINISH} at a reward per step >= the demonstrator's: {len(meets)}/{len(rows)} cases "
        f"({'meets' if len(meets) == len(rows) else 'misses'}). Demonstration-aware estimate < {TARGET_SECONDS:.0f} s: "
        f"worst {max(r['aware_seconds'] for r in rows):.2f} s "
        f"({'meets' if max(r['aware_seconds'] for r in rows) < TARGET_SECONDS else 'misses'}).",
        "",
        _finish_or_warn(rows) + ("" if set(FINISH_OR_WARN) <= set(DEMOS) else
                                 f" Not measured in this run: n = {sorted(set(FINISH_OR_WARN) - set(DEMOS))} (see "
                                 "the previous run of this bench, in the git history of docs/benchmarks.md).")
        + f" The race's check compares with the expert table (optimal in the uniform estimate "
        f"under (5, 0, 200), {expert['reward_per_step']:.2f} per step, finish rate {expert['finish_rate']:.2f} on the "
        "same seeds).",
        "",
        "Why held-out transitions stay unexplained: of the held-out steps no action of the demonstration-aware model "
        f"explains, {_pct(np.nanmean([r['held_out_two_axis'] for r in rows]))} (mean over cases) change the velocity "
        "level on both axes in one period (the continuous driver turns; each discrete action changes one axis), so "
        "no re-estimation from the visited states can produce them; only observing them (the prior) does. The rest "
        "change one axis or none but end where no rollout from the states the given demonstrations visited ended.",
        "",
        "Per seed (agreement: the share of demonstrated actions the learned table takes; of demonstrated "
        "transitions it reproduces, `learning.trust.explained_agreement`; of demonstrated actions the learned "
        "reward rates within one step's reward of its best, `learning.trust.value_agreement`, the race's test):",
        "",
        markdown_table(["seed", "demos", "steps", "zero, uniform", "zero, aware, held-out", "aware s",
                        "demonstrator r/step", "aware r/step", "aware finish",
                        "aware agreement: actions / transitions / value", "learner warns (actions)",
                        "race warns", "uniform r/step",
                        "uniform finish"],
                       per_seed),
        "",
        f"Machine load average (1 min) {load_before:.1f} before, {load_after:.1f} after (2 cores).",
    ]
    return "\n".join(lines)
