"""``apprentice race``'s demonstration stage: which model the learners get, which actions, and the fit.

``--model demonstrations`` (the default) learns on :func:`abstraction.demonstration_model`
(the rows of the visited states re-estimated from the continuous states the demonstrations
visited, and the demonstrated transitions counted as observations); ``--model uniform`` on
the uniform estimate alone. ``--actions``: ``inferred`` (the inverse model's action per step,
:func:`abstraction.infer_actions`), ``command`` (the command itself, or "towards the commanded
level" for continuous commands), ``auto`` (the default: inferred for continuous commands, the
command for discrete ones, which are the actions the car really executed).

The fit block of ``results.json`` holds, for the uniform model with the command actions and
with the inferred ones, and for the model the learners use with the assigned actions: the
per-step log-likelihood of the demonstrated transitions, the share with probability 0 (under
the assigned action, and under every action), and the held-out TV on the visited pairs
(fresh rollouts from the visited continuous states) beside the uniform held-out TV;
``--holdout-pairs 0`` skips those rollouts as it skips the uniform ones.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

import abstraction
from abstraction.fit import full_fit, outcome_probabilities

MODELS = ("demonstrations", "uniform")
ACTIONS = ("auto", "inferred", "command")


def action_rule(option: str, continuous_commands: bool) -> str:
    """The rule ``--actions option`` means for these demonstrations."""
    if option not in ACTIONS:
        raise ValueError(f"--actions must be one of {ACTIONS}, got {option!r}")
    if option == "auto":
        return "inferred" if continuous_commands else "command"
    return option


def demonstration_stage(cfg, env, disc, report, trajectories: Sequence) -> tuple[Any, Any, list, dict[str, Any]]:
    """The learners' model and domain, the discrete demonstrations, and the fit block."""
    if cfg.model not in MODELS:
        raise ValueError(f"--model must be one of {MODELS}, got {cfg.model!r}")
    steps = abstraction.demonstrated_steps(trajectories, disc)
    rule = action_rule(cfg.actions, steps.continuous_commands)
    holdout = 50 if cfg.holdout_pairs else 0
    P_u = outcome_probabilities(report.domain.dynamics)
    inferred = abstraction.infer_actions(P_u, steps)

    def fit(P, actions, seed):
        return full_fit(env, P, steps, actions, holdout_samples=holdout, seed=seed, jobs=cfg.jobs).summary()

    block: dict[str, Any] = {
        "action_rule": rule, "model": cfg.model, "continuous_commands": steps.continuous_commands,
        "uniform_model": {"command_actions": fit(P_u, steps.commands, cfg.seed),
                          "inferred_actions": fit(P_u, inferred.actions, cfg.seed),
                          "inverse_model": inferred.summary(),
                          "uniform_holdout_tv": report.summary()["holdout_tv_mean"]},
    }
    if cfg.model == "uniform":
        actions = inferred.actions if rule == "inferred" else steps.commands
        return report.domain.mdp, report.domain, steps.pairs(actions), block
    cache = None if cfg.no_cache else (cfg.cache_dir or "default")
    mdp, rep = abstraction.demonstration_model(env, report.domain, report, trajectories, actions=rule, seed=cfg.model_seed,
                                               jobs=cfg.jobs, cache_dir=cache)
    block["demonstration_model"] = {**rep.summary(),
                                    "fit": fit(outcome_probabilities(rep.domain.dynamics), rep.actions, cfg.seed + 1)}
    return mdp, rep.domain, steps.pairs(rep.actions), block


def fit_caption(results: dict[str, Any]) -> str:
    """A few lines for the console: how well the models explain the demonstrations."""
    f = results.get("demonstration_fit")
    if not f:
        return ""
    u = f["uniform_model"]
    kind = "continuous" if f["continuous_commands"] else "discrete"
    lines = [f"How the models explain the {u['command_actions']['steps']} demonstrated transitions ({kind} commands; "
             f"the learners get the {f['action_rule']} actions; uniform held-out TV {u['uniform_holdout_tv']:.3f}):",
             f"  uniform model, command actions:  {_line(u['command_actions'])}",
             f"  uniform model, inferred actions: {_line(u['inferred_actions'])} "
             f"(inferred = command on {u['inverse_model']['agreement_with_command']:.0%} of the steps)"]
    d = f.get("demonstration_model")
    if d:
        lines.append(f"  demonstration-aware model:       {_line(d['fit'])} ({d['states_reestimated']} states "
                     f"re-estimated, {d['rollouts']:,} rollouts, {'cached' if d['cached'] else _seconds(d)})")
    return "\n".join(lines)


def _line(fit: dict[str, Any]) -> str:
    tv = fit.get("visited_holdout_tv", float("nan"))
    tv_text = f", visited held-out TV {tv:.3f}" if np.isfinite(tv) else ""
    return (f"P = 0 for {fit['zero_share']:.1%} ({fit['zero_share_every_action']:.1%} under every action), "
            f"log-likelihood {fit['log_likelihood_per_step']:.2f}/step{tv_text}")


def _seconds(block: dict[str, Any]) -> str:
    return f"{block['seconds']:.1f} s"
