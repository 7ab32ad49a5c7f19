"""``apprentice race --style NAME``: learn a driving style from its continuous MuJoCo demonstrations.

The stages of :mod:`experiments.mujoco.job` with a style's demonstrator in place of the
paper's expert:

1. the MuJoCo world, a discrete-action env (the learned tables) and a continuous one (the
   demonstrator), and the estimated discrete model (cached);
2. the demonstrator: the optimal policy of the estimated model under the style's weights
   on the rich basis (:mod:`learning.domains.racetrack_features`), driven in MuJoCo by
   ``sim.controllers.PlanTracker`` with continuous commands once per decision period
   (``--demonstrator tracker``, the default), by ``sim.controllers.PlanServo`` with
   continuous commands at every physics step (``--demonstrator servo``) or as the discrete
   table (``--demonstrator table``); ``demos`` episodes
   (or a recorded file) are discretised into (state, action) pairs;
3. the learners run on the estimated model with the rich basis; they never see the weights;
4. the race: the demonstrator, the learned policy, Monte Carlo MMP and the paper's expert
   (optimal under (5, 0, 200): what the three features alone would drive) over the same
   seeded episodes; every policy is scored under the style's true reward (race value, its
   ratio to the demonstrator's) and by the distance of its feature expectations to the
   demonstrator's (:mod:`experiments.styles.demonstrator`);
5. one ``.rrd`` with the demonstrations, the demonstrator's race episodes and the learned
   policy's, and ``<recording>.results.json`` beside it.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any, Callable

import numpy as np

import abstraction
import learning
import models
import sim
from abstraction.cost import estimation_cost
from experiments import registry
from abstraction.evaluation import measure_episodes
from experiments.mujoco.job import (
    COMPARED, PolicyRun, RaceConfig, Stages, _Counting, _estimate, _learn, _load_demonstrations,
    demonstration_check, drive_or_replay, feature_check, race_check,
)
from experiments.mujoco.summary import trust_notes
from experiments.output import atomic_write_text, stamp
from experiments.registry import Context, method as find_method
from experiments.styles.demonstrator import continuous_env, episode_features, style_domain, style_plan, style_scores
from learning.domains.racetrack import TRUE_WEIGHTS
from learning.domains.racetrack_features import state_action_features
from learning.domains.racetrack_styles import load_style
from learning.resources import require_fits
from sim.controllers import PlanServo, PlanTracker

DEMONSTRATORS = ("tracker", "servo", "table")
SLOTS = ("demonstrator", "learned", COMPARED, "paper_expert")  # results.json keys, table order


def _demonstrator_controller(kind: str, plan: np.ndarray, disc):
    if kind == "tracker":
        return PlanTracker(plan, disc)
    if kind == "servo":
        return PlanServo(plan, disc)
    if kind == "table":
        return abstraction.TablePolicy(plan, disc)
    raise ValueError(f"--demonstrator must be one of {', '.join(DEMONSTRATORS)}, got {kind!r}")


def run_style_race(cfg: RaceConfig, style_name: str, *, demonstrator: str = "tracker", console=None,
                   command: str = "apprentice race --style") -> dict[str, Any]:
    """Every stage of the module docstring; returns the results dict (also written)."""
    cfg.validate()
    style = load_style(style_name)
    if demonstrator not in DEMONSTRATORS:
        raise ValueError(f"--demonstrator must be one of {', '.join(DEMONSTRATORS)}, got {demonstrator!r}")
    chosen = find_method(cfg.method)
    results: dict[str, Any] = {"stamp": stamp(command), "command": command,
                               "config": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items()},
                               "style": {"name": style.name, "description": style.description,
                                         "weights": style.weights, "demonstrator": demonstrator}}
    rrd = cfg.rrd_path
    if not cfg.force_size:  # as run_race: a track too large is refused before its world is built
        require_fits(estimation_cost(models.load_track(cfg.track), cfg.samples, cfg.holdout_pairs, jobs=cfg.jobs),
                     "--force-size")
    with Stages(console) as stages:
        with stages.stage("build world", 1):
            env = sim.RacetrackEnv(cfg.track, max_steps=cfg.max_steps, start=cfg.start)
            cenv = continuous_env(env)
            disc = abstraction.Discretizer.for_env(env)
            loaded = None if cfg.demonstrations is None else _load_demonstrations(cfg.demonstrations, env.world)
        mdp, report = _estimate(cfg, env, stages)
        results["model"] = {**report.summary(), "cache_path": str(report.cache_path) if report.cache_path else None}
        domain = style_domain(report.domain, style)
        recorder = sim.Recorder(rrd, env.world)
        try:
            with stages.stage("style demonstrations", max(cfg.demos if loaded is None else 0, 1)) as st:
                plan = style_plan(domain)
                demo_env = env if demonstrator == "table" else cenv
                ctl = _demonstrator_controller(demonstrator, plan, disc)
                shown = drive_or_replay(cfg, demo_env, disc, ctl, plan, loaded, recorder, st,
                                        f"style demonstrator ({type(ctl).__name__}) driven in MuJoCo")
            results["demonstrations"] = shown.summary()
            paper = learning.plan(mdp, TRUE_WEIGHTS)
            runs = [PolicyRun("demonstrator", plan),
                    *_learn(cfg, chosen, domain.mdp, shown, Context(plan, domain.coordinates), stages),
                    PolicyRun("paper_expert", paper, {"method": "optimal policy of the estimated model under (5, 0, 200)",
                                                      "label": "the paper's expert"})]
            _race_all(cfg, env, demo_env, ctl, disc, runs, recorder, stages)
            recorder.close()
        except BaseException:
            recorder.abort()
            env.close()
            raise
        table = state_action_features(domain.states)  # one (state, action) feature table for scores and checks
        with stages.stage("score under the style", len(runs)) as st:
            _score(results, runs, disc, domain, cfg.gamma, st, table)
        features = style_features(disc, domain, gamma=cfg.gamma, sa_features=table)
        for run in runs:  # the race's own checks, as apprentice race makes them, against the demonstrator
            if run.learning is not None and "trust_warnings" in run.learning:
                results[run.slot]["trust_warnings"] = run.learning["trust_warnings"] + race_flags(
                    run.episodes, runs[0].episodes, shown.trajectories, gamma=cfg.gamma, features=features)
    if cfg.compare and chosen.key == COMPARED:
        results[COMPARED] = results["learned"]
    env.close()
    results["stages"] = stages.seconds
    results["rrd"] = str(rrd)
    out = cfg.results_path
    atomic_write_text(out, json.dumps(results, indent=2, default=float) + "\n")
    results["results_path"] = str(out)
    return results


def _race_all(cfg: RaceConfig, env, demo_env, ctl, disc, runs: list[PolicyRun], recorder, stages: Stages) -> None:
    """The demonstrator with its own controller, the others as greedy tables, same seeds."""
    with stages.stage("race in MuJoCo", cfg.episodes * len(runs)) as st:
        for run in runs:
            if run.slot == "demonstrator":
                run.episodes = sim.drive(demo_env, _Counting(ctl, st), episodes=cfg.episodes, seed=cfg.seed,
                                         recorder=recorder, label="demonstrator", discretizer=disc)
            else:
                table = abstraction.TablePolicy(run.policy, disc, mode=cfg.policy_mode, seed=cfg.seed)
                rec = recorder if run.slot == "learned" else None
                run.episodes = sim.drive(env, _Counting(table, st), episodes=cfg.episodes, seed=cfg.seed,
                                         recorder=rec, label="learned", discretizer=disc)
            st.advance()


def _score(results: dict, runs: list[PolicyRun], disc, domain, gamma: float, stage, table: np.ndarray) -> None:
    scores = {run.slot: style_scores(run.episodes, disc, domain, gamma=gamma, sa_features=table) for run in runs}
    ref = scores["demonstrator"]
    model_ref = learning.policy_value(domain.mdp, runs[0].policy, domain.weights)
    for run in runs:
        sc = scores[run.slot]
        walls = sum(t.wall_contacts for t in run.episodes) / max(sum(t.steps for t in run.episodes), 1)
        model_value = learning.policy_value(domain.mdp, run.policy, domain.weights)
        results[run.slot] = {
            "style_value": sc.value, "style_value_se": sc.value_se,
            "ratio_to_demonstrator": sc.value / ref.value if ref.value else float("nan"),
            "feature_distance": sc.distance(ref),
            "model_style_value": model_value,
            "model_ratio_to_demonstrator": model_value / model_ref,
            "finish_rate": sc.finish_rate, "steps": sc.steps, "wall_contacts_per_step": walls,
            "episodes": len(run.episodes),
            **(run.learning or {"method": "optimal policy of the estimated model under the style's weights"}),
        }
        stage.advance()


def race_flags(episodes: list, demonstrator_episodes: list, demonstrations: list, *, gamma: float,
               features: Callable[[list], np.ndarray] | None = None) -> list[str]:
    """Why a learned table's MuJoCo episodes are not to be trusted, by the checks of ``apprentice
    race`` with the style's demonstrator in the expert's place: ``race_check`` against the
    demonstrator's own race episodes (it finishes fewer, or earns under 95 % of its track reward
    per step) and ``demonstration_check`` against the continuous demonstrations it learned from;
    with ``features`` (episodes -> (n, k) feature vectors, e.g. the style's rich basis) also
    ``feature_check``: it drives further from the demonstrations than the demonstrator does.
    The track reward is not the style's, so only ``feature_check`` judges the style itself; like
    ``demonstration_check`` it needs every demonstration to be a whole episode that finished."""
    learned, ref = ({"finish_rate": m.finish_rate, "reward_per_step": m.reward_per_step}
                    for m in (measure_episodes(ts, gamma=gamma) for ts in (episodes, demonstrator_episodes)))
    out = race_check(learned, ref, reference="demonstrator", reward="track reward")
    out += demonstration_check(episodes, demonstrations, reward="track reward")
    if (features is not None and episodes and demonstrator_episodes and demonstrations
            and all(t.finished for t in demonstrations)):
        out += feature_check(features(episodes), features(demonstrator_episodes), features(demonstrations))
    return out


def style_features(discretizer, domain, *, gamma: float,
                   sa_features: np.ndarray | None = None) -> Callable[[list], np.ndarray]:
    """MuJoCo episodes -> (n, k) their discounted realised features on ``domain``'s rich basis
    (``experiments.styles.demonstrator.episode_features``), for ``race_flags``; ``sa_features``
    is ``state_action_features(domain.states)`` when the caller has it already."""
    table = state_action_features(domain.states) if sa_features is None else sa_features
    return lambda trajectories: episode_features(trajectories, discretizer, domain.states, gamma=gamma,
                                                 sa_features=table)[0]


def style_summary_table(results: dict[str, Any]):
    """The rich table of a style race."""
    from rich.table import Table

    cfg, style = results["config"], results["style"]
    t = Table(title=f"{cfg['track']}, style {style['name']!r} ({style['description']}): "
                    f"{results['demonstrations']['trajectories']} continuous demonstration(s), "
                    f"{cfg['episodes']} MuJoCo episodes per policy, scored under the style's true reward")
    for col in ("policy", "style value", "÷demonstrator", "model ÷demo", "|mu - mu_demo|", "steps", "walls/step",
                "finished", "learn s", "trusted"):
        t.add_column(col, justify="left" if col == "policy" else "right", no_wrap=True)
    for slot in SLOTS:
        r = results.get(slot)
        if r is None:
            continue
        name = {"demonstrator": f"demonstrator ({style['demonstrator']})", "paper_expert": "paper's expert (5, 0, 200)",
                "learned": "learned: " + r.get("method", "")}.get(slot, r.get("method", slot))
        t.add_row(name, f"{r['style_value']:.1f}±{r['style_value_se']:.1f}", f"{r['ratio_to_demonstrator']:.3f}",
                  f"{r['model_ratio_to_demonstrator']:.3f}", f"{r['feature_distance']:.1f}", f"{r['steps']:.1f}",
                  f"{r['wall_contacts_per_step']:.3f}", f"{r['finish_rate']:.0%}",
                  f"{r['learn_seconds']:.1f}" if "learn_seconds" in r else "",
                  ("no" if r.get("trust_warnings") else "yes") if "learn_seconds" in r else "")
    notes = trust_notes(results, SLOTS)
    if notes:
        t.caption = notes
    return t


__all__ = ["DEMONSTRATORS", "race_flags", "run_style_race", "style_features", "style_summary_table"]
