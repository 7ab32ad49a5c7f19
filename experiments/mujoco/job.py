"""``apprentice race``: MuJoCo demonstrations -> estimated discrete model -> learner -> table policy in MuJoCo.

Stages (each with a progress bar; a summary table at the end):

1. build the MuJoCo world and env (``sim``);
2. estimate the discrete MDP from one-period rollouts, or load it from the cache
   (``abstraction.estimate_model``);
3. the expert: the optimal policy of the estimated model under the true weights
   (5, 0, 200), driven in MuJoCo as a table policy to record ``demos`` demonstrations
   (or recorded ones from a file), discretised into (state, action) pairs, with the
   learners' model (demonstration-aware by default) and how the models explain the
   demonstrations (``experiments.mujoco.demonstration_fit``);
4. learn with the chosen method, and with Monte Carlo MMP for comparison;
5. race: drive the expert, the learned policy and MC-MMP's policy for ``episodes``
   seeded episodes each (the same seeds for all: common random numbers);
6. write one ``.rrd`` (the demonstrations and every raced policy's episodes as labelled
   runs, with the discrete state and action per step, the results table and the learned
   weights) and ``<recording>.results.json`` beside it (``runs/race.results.json``).
"""

from __future__ import annotations

import json
import warnings
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import abstraction
import learning
import models
import sim
from abstraction.cost import estimation_cost
from abstraction.diagnosis import on_policy_model
from abstraction.evaluation import EpisodeFigures, greedy, measure_episodes, predict_episode
from experiments.output import atomic_write_text, stamp
from experiments import registry
from experiments.mujoco.demonstration_fit import ACTIONS, MODELS, demonstration_stage
from experiments.preflight import check_input_file, check_output_dir, check_output_file
from experiments.registry import Context, method as find_method
from learning.domains.racetrack import FEATURE_NAMES, TRUE_WEIGHTS
from learning.resources import require_fits
from learning.trust import assess, policy_agreement, reassess, untrusted_message
from sim.driving import demonstrations_metadata

COMPARED = registry.COMPARED.key  # results.json key of the method always raced beside the chosen one
DEMO_SEED = 1_000_000  # demonstration episodes are seeded apart from the race episodes


@dataclass
class RaceConfig:
    track: str = "racetrack-1"
    demos: int = 1
    demonstrations: Path | None = None
    method: str = registry.DEFAULT_METHOD.name
    episodes: int = 100
    seed: int = 0
    samples: int = 20
    model_seed: int = 0
    max_steps: int = 200
    start: str = "fixed"
    gamma: float = 0.99
    jobs: int | None = None
    cache_dir: Path | None = None  # None: abstraction's default (runs/cache)
    no_cache: bool = False
    rerun: Path | None = None  # default runs/race.rrd (results in runs/race.results.json)
    policy_mode: str = "greedy"
    holdout_pairs: int = 1000
    model: str = "demonstrations"  # the learners' model: "demonstrations" (demonstration-aware) or "uniform"
    actions: str = "auto"  # demonstrated actions: "auto", "inferred" or "command" (see demonstration_fit)
    compare: bool = True  # also race Monte Carlo MMP
    resolution: int = 1  # discrete cells per map cell and axis (abstraction.Discretizer)
    executor: Any = None  # sim.executor.Executor of the model's rollouts (None: in this process, jobs threads)
    force_size: bool = False  # skip the memory guard before the estimate
    unvisited_cost: str | None = None  # the MMP learners' Eq. 9 margin off the demonstrations (None: learning's)

    def validate(self) -> None:
        if self.demos < 1 and self.demonstrations is None:
            raise ValueError(f"--demos must be >= 1, got {self.demos}")
        if self.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {self.episodes}")
        if self.samples < 1:
            raise ValueError(f"--samples must be >= 1, got {self.samples}")
        if self.max_steps < 1:
            raise ValueError(f"--max-steps must be >= 1, got {self.max_steps}")
        if not 0.0 < self.gamma < 1.0:
            raise ValueError(f"--gamma must be in (0, 1), got {self.gamma}")
        if self.seed < 0 or self.model_seed < 0:
            raise ValueError(f"--seed and --model-seed must be >= 0, got {self.seed} and {self.model_seed}")
        if self.jobs is not None and self.jobs < 1:
            raise ValueError(f"--jobs must be >= 1, got {self.jobs}")
        if self.holdout_pairs < 0:
            raise ValueError(f"--holdout-pairs must be >= 0, got {self.holdout_pairs}")
        if self.demonstrations is not None:
            check_input_file(self.demonstrations, "--demonstrations")
        if isinstance(self.resolution, bool) or not isinstance(self.resolution, int) or self.resolution < 1:
            raise ValueError(f"--resolution must be an integer >= 1, got {self.resolution!r}")
        if self.model not in MODELS:
            raise ValueError(f"--model must be one of {MODELS}, got {self.model!r}")
        if self.actions not in ACTIONS:
            raise ValueError(f"--actions must be one of {ACTIONS}, got {self.actions!r}")
        find_method(self.method)  # unknown names fail before any work
        # outputs are proved writable now, not after the estimate, the learning and the race
        check_output_file(self.rrd_path, "--rerun")
        check_output_file(self.results_path, "--rerun (the results file beside it)")
        if not self.no_cache and self.cache_dir is not None:
            check_output_dir(self.cache_dir, "--cache-dir")

    @property
    def rrd_path(self) -> Path:
        return self.rerun or Path("runs") / "race.rrd"

    @property
    def results_path(self) -> Path:
        """Named after the recording, so two runs with their own recordings never share it."""
        return results_path_for(self.rrd_path)


def results_path_for(rrd: Path) -> Path:
    """``runs/race.rrd`` -> ``runs/race.results.json``."""
    return Path(rrd).with_suffix(".results.json")


@dataclass
class Stages:
    """A rich progress display with one bar per stage (silent when ``console`` is None)."""

    console: Any = None
    progress: Any = field(default=None, init=False)
    seconds: dict = field(default_factory=dict, init=False)

    def __enter__(self) -> "Stages":
        if self.console is not None:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self.progress = Progress(TextColumn("{task.description:<28}"), BarColumn(), MofNCompleteColumn(),
                                     TimeElapsedColumn(), console=self.console, transient=False)
            self.progress.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self.progress is not None:
            self.progress.__exit__(*exc)

    def stage(self, name: str, total: int) -> "Stage":
        return Stage(self, name, total)


class Stage:
    def __init__(self, stages: Stages, name: str, total: int) -> None:
        self.stages, self.name = stages, name
        self.task = stages.progress.add_task(name, total=max(total, 1)) if stages.progress else None
        self.t0 = time.perf_counter()
        self.c0 = time.process_time()

    def update(self, done: int, total: int | None = None) -> None:
        if self.task is not None:
            self.stages.progress.update(self.task, completed=done, **({"total": total} if total else {}))

    def advance(self, n: int = 1) -> None:
        if self.task is not None:
            self.stages.progress.advance(self.task, n)

    def __enter__(self) -> "Stage":
        return self

    def __exit__(self, exc_type, *rest) -> None:
        if exc_type is None and self.task is not None:
            t = self.stages.progress.tasks[self.task]
            self.stages.progress.update(self.task, completed=t.total)
        self.stages.seconds[self.name] = {"seconds": round(time.perf_counter() - self.t0, 3),
                                          "cpu_seconds": round(time.process_time() - self.c0, 3)}


class _Counting:
    """A controller wrapper that advances a stage at every episode (``sim.drive`` calls reset)."""

    def __init__(self, controller, stage: Stage) -> None:
        self.controller, self.stage, self.started = controller, stage, 0

    def reset(self, seed) -> None:
        if self.started:
            self.stage.advance()
        self.started += 1
        if hasattr(self.controller, "reset"):
            self.controller.reset(seed)

    def __call__(self, obs):
        return self.controller(obs)


def _figures(pred: EpisodeFigures, meas: EpisodeFigures, expert_rps: float | None) -> dict[str, float]:
    """The results.json block of one policy."""
    out = {
        "reward_per_step": meas.reward_per_step,
        "steps_to_finish": meas.steps,
        "wall_contacts_per_step": meas.wall_contacts_per_step,
        "finish_rate": meas.finish_rate,
        "predicted_value": pred.race_value,
        "measured_value": meas.race_value,
        "measured_value_se": meas.race_value_se,
        "value_error": (pred.race_value - meas.race_value) / abs(meas.race_value) if meas.race_value else float("nan"),
        "predicted_episode_value": pred.value,
        "measured_episode_value": meas.value,
        "measured_episode_value_se": meas.value_se,
        "predicted_reward_per_step": pred.reward_per_step,
        "predicted_steps_to_finish": pred.steps,
        "predicted_wall_contacts_per_step": pred.wall_contacts_per_step,
        "predicted_finish_rate": pred.finish_rate,
        "episodes": meas.episodes,
    }
    if expert_rps:
        out["reward_ratio_to_expert"] = meas.reward_per_step / expert_rps
    return {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in out.items()}


def _load_demonstrations(path: Path, world):
    trajs = sim.load_demonstrations(path)
    meta = demonstrations_metadata(path)  # the world settings the file was recorded with
    track = world.track.name
    recorded = meta.get("track")
    if recorded and recorded != track:
        raise ValueError(f"--demonstrations {path} was recorded on {recorded!r}, not on {track!r}")
    here = world.settings()
    if "map" in meta and meta["map"] != here["map"]:
        raise ValueError(f"--demonstrations {path} was recorded on another map named {track!r} "
                         "(its stored map differs from this track's)")
    for name in ("cell_size", "decision_period", "substeps"):
        if name in meta and meta[name] != here[name]:
            raise ValueError(f"--demonstrations {path} was recorded with {name} {meta[name]}, this run uses {here[name]}")
    if not trajs:
        raise ValueError(f"--demonstrations {path} holds no trajectory")
    return trajs


@dataclass
class Demonstrations:
    """The expert of the estimated model and the demonstrations it gave (driven or loaded)."""

    expert: np.ndarray  # (S, A) optimal policy of the estimated model under the true weights
    trajectories: list  # sim.Trajectory, continuous
    pairs: list  # discretised (state, action) demonstrations
    source: str

    def summary(self) -> dict[str, Any]:
        return {"source": self.source, "trajectories": len(self.pairs), "pairs": int(sum(len(d) for d in self.pairs)),
                "distinct_states": int(len({s for d in self.pairs for s, _ in d})),
                "finished": int(sum(t.finished for t in self.trajectories))}


@dataclass
class PolicyRun:
    """One raced policy: the expert, the learned one or the comparison, and its MuJoCo episodes."""

    slot: str  # its results.json key
    policy: np.ndarray  # (S, A)
    learning: dict[str, Any] | None = None  # method, key, label, learn seconds, weights (learned slots)
    episodes: list = field(default_factory=list)  # sim.Trajectory per raced episode


def run_race(cfg: RaceConfig, console=None, command: str = "apprentice race") -> dict[str, Any]:
    """Run every stage (see the module docstring); returns the results dict (also written)."""
    cfg.validate()
    chosen = find_method(cfg.method)
    results: dict[str, Any] = {"stamp": stamp(command), "command": command,
                               "config": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items()}}
    rrd = cfg.rrd_path
    if not cfg.force_size:  # from the map alone: a track too large is refused before its world is built
        require_fits(estimation_cost(models.load_track(cfg.track).refined(cfg.resolution), cfg.samples, cfg.holdout_pairs, jobs=cfg.jobs),
                     "--force-size")
    with Stages(console) as stages:
        with stages.stage("build world", 1):
            env = sim.RacetrackEnv(cfg.track, max_steps=cfg.max_steps, start=cfg.start)
            disc = abstraction.Discretizer.for_env(env, resolution=cfg.resolution)
            # recorded demonstrations are checked before the (possibly long) estimation
            loaded = None if cfg.demonstrations is None else _load_demonstrations(cfg.demonstrations, env.world)
        mdp, report = _estimate(cfg, env, stages)
        results["model"] = {**report.summary(), "cache_path": str(report.cache_path) if report.cache_path else None}
        recorder = sim.Recorder(rrd, env.world)
        try:
            shown = _demonstrate(cfg, env, disc, mdp, loaded, recorder, stages)
            with stages.stage("demonstrations: model, fit", 1):
                learn_mdp, domain, shown.pairs, results["demonstration_fit"] = demonstration_stage(
                    cfg, env, disc, report, shown.trajectories)
            results["demonstrations"] = shown.summary()
            runs = [PolicyRun("expert", shown.expert),
                    *_learn(cfg, chosen, learn_mdp, shown, Context(shown.expert, domain.coordinates), stages)]
            _race(cfg, env, disc, runs, recorder, stages)
            with stages.stage("check model vs MuJoCo", len(runs)) as st:
                expert_rps = None
                for run in runs:
                    results[run.slot] = _evaluate(cfg, env, domain, run, expert_rps)
                    expert_rps = expert_rps or results["expert"]["reward_per_step"]
                    st.advance()
            for run in runs[1:]:  # the race's own checks, before the table goes into the recording
                block = results[run.slot]
                block["trust_warnings"] = (block.get("trust_warnings", []) + race_check(block, results["expert"])
                                           + demonstration_check(run.episodes, shown.trajectories))
            _record_results(recorder, results, runs, domain)
            recorder.close()
        except BaseException:
            recorder.abort()
            env.close()
            raise
    if cfg.compare and chosen.key == COMPARED:
        results[COMPARED] = results["learned"]  # the chosen method is the comparison: same keys, one run
    env.close()
    results["diagnosis"] = diagnose(results, [run.slot for run in runs])
    results["stages"] = stages.seconds
    results["rrd"] = str(rrd)
    results["runs"] = {"demonstration": len(shown.trajectories), "learned": cfg.episodes}
    out = cfg.results_path
    atomic_write_text(out, json.dumps(results, indent=2, sort_keys=False, default=float) + "\n")
    results["results_path"] = str(out)
    return results


# A learned table is flagged when it finishes fewer of its MuJoCo episodes than this while the
# expert finishes at least this many, or earns less than RACE_REWARD_SHARE of the expert's
# reward per step (episode noise stays within a few per cent on 10 episodes).
RACE_FINISH_RATE = 0.99
RACE_REWARD_SHARE = 0.95


def race_check(learned: dict, expert: dict, *, reference: str = "expert", reward: str = "reward") -> list[str]:
    """Why a learned table's MuJoCo run is not to be trusted, measured against the expert's
    (``reference`` names whose figures ``expert`` holds, ``reward`` which reward per step it is)."""
    out = []
    if learned["finish_rate"] < RACE_FINISH_RATE <= expert["finish_rate"]:
        out.append(f"the learned table finishes {learned['finish_rate']:.0%} of its MuJoCo episodes, "
                   f"the {reference} {expert['finish_rate']:.0%}")
    if learned["reward_per_step"] < RACE_REWARD_SHARE * expert["reward_per_step"]:
        out.append(f"it earns {learned['reward_per_step']:.2f} {reward} per step, below {RACE_REWARD_SHARE:.0%} of "
                   f"the {reference}'s {expert['reward_per_step']:.2f}")
    return out


# How many standard errors of the episode noise a learned table may fall below the
# demonstrations' reward per step before the race says so.
RACE_NOISE_Z = 2.0


def demonstration_check(episodes: list, demonstrations: list, *, reward: str = "reward") -> list[str]:
    """Why a learned table's MuJoCo run is not to be trusted, measured against the demonstrations
    themselves: it earns less per step than they did, beyond episode noise (two standard errors
    of the difference, from the per-episode spread of both). Only when every demonstration is a
    whole episode that finished (a demonstrator's own figures) and there are more than two
    episodes in all (else the spread is unknown); otherwise nothing to compare."""
    if not episodes or not demonstrations or not all(t.finished for t in demonstrations):
        return []
    per_episode = [np.array([t.total_reward / max(t.steps, 1) for t in ts]) for ts in (episodes, demonstrations)]
    residuals = np.concatenate([x - x.mean() for x in per_episode])
    if residuals.size <= 2:
        return []  # one episode on each side: no spread to tell a shortfall from episode noise
    spread = float(np.sqrt(np.sum(residuals ** 2) / (residuals.size - 2)))
    tolerance = RACE_NOISE_Z * spread * float(np.sqrt(sum(1.0 / x.size for x in per_episode)))
    learned, shown = (sum(t.total_reward for t in ts) / max(sum(t.steps for t in ts), 1)
                      for ts in (episodes, demonstrations))
    if learned >= shown - tolerance:
        return []
    return [f"it earns {learned:.2f} {reward} per step, below the {shown:.2f} of its {len(demonstrations)} "
            f"demonstration(s) by more than the episode noise ({tolerance:.2f})"]


def feature_check(learned: np.ndarray, demonstrator: np.ndarray, demonstrations: np.ndarray) -> list[str]:
    """Why a learned table's MuJoCo run is not to be trusted, judged by behaviour alone: its
    episodes' feature vectors (n, k) lie further from the demonstrations' mean than the
    demonstrator's own episodes do, beyond episode noise (``RACE_NOISE_Z`` standard errors of the
    difference of the mean distances). Eq. 3 bounds the value gap under any reward on these
    features by the feature distance, so this needs no reward. Empty with one episode on each
    side (no spread to tell a shortfall from noise)."""
    learned, demonstrator, demonstrations = (np.atleast_2d(np.asarray(x, dtype=float))
                                             for x in (learned, demonstrator, demonstrations))
    if learned.shape[1] != demonstrator.shape[1] or learned.shape[1] != demonstrations.shape[1]:
        raise ValueError(f"feature vectors of different lengths: {learned.shape[1]}, {demonstrator.shape[1]} "
                         f"and {demonstrations.shape[1]}")
    if demonstrations.shape[0] == 0 or learned.shape[0] + demonstrator.shape[0] <= 2:
        return []
    centre = demonstrations.mean(axis=0)
    far, near = (np.linalg.norm(x - centre, axis=1) for x in (learned, demonstrator))
    residuals = np.concatenate([x - x.mean() for x in (far, near)])
    spread = float(np.sqrt(np.sum(residuals ** 2) / (residuals.size - 2)))
    tolerance = RACE_NOISE_Z * spread * float(np.sqrt(1.0 / far.size + 1.0 / near.size))
    if far.mean() <= near.mean() + tolerance:
        return []
    return [f"it drives unlike the demonstrations: its episodes' features lie {far.mean():.1f} from theirs on "
            f"average, the demonstrator's own episodes {near.mean():.1f}, further by more than the episode noise "
            f"({tolerance:.1f})"]


def _estimate(cfg: RaceConfig, env, stages: Stages):
    """Stage 2: the estimated discrete MDP and its report (abstraction.estimate_model)."""
    with stages.stage("estimate / load model", 1) as st:
        cache = None if cfg.no_cache else (cfg.cache_dir or "default")
        return abstraction.estimate_model(env, samples=cfg.samples, seed=cfg.model_seed, jobs=cfg.jobs,
                                          gamma=cfg.gamma, start=cfg.start, cache_dir=cache,
                                          holdout_pairs=cfg.holdout_pairs, progress=st.update,
                                          resolution=cfg.resolution, executor=cfg.executor,
                                          check_size=False)  # run_race's guard ran (or --force-size) before the world


def _demonstrate(cfg: RaceConfig, env, disc, mdp, loaded, recorder, stages: Stages) -> Demonstrations:
    """Stage 3: plan the expert in the model, drive it in MuJoCo (or replay ``loaded``), discretise."""
    with stages.stage("expert demonstrations", max(cfg.demos if loaded is None else 0, 1)) as st:
        expert = learning.plan(mdp, TRUE_WEIGHTS)
        return drive_or_replay(cfg, env, disc, abstraction.TablePolicy(expert, disc), expert, loaded, recorder, st,
                               "expert table policy (optimal in the estimated model) driven in MuJoCo")


def drive_or_replay(cfg: RaceConfig, env, disc, controller, plan: np.ndarray, loaded, recorder, stage,
                    driven: str) -> Demonstrations:
    """The demonstrations: ``controller`` driven for ``cfg.demos`` seeded episodes (described as
    ``driven``), or the ``loaded`` ones replayed into the recording; discretised either way."""
    if loaded is None:
        trajs = sim.drive(env, _Counting(controller, stage), episodes=cfg.demos, seed=DEMO_SEED + cfg.seed,
                          recorder=recorder, label="demonstration", discretizer=disc)
        source = driven
    else:
        trajs = loaded
        for i, t in enumerate(trajs):
            _replay(recorder, env, t, i, disc)
        source = str(cfg.demonstrations)
    return Demonstrations(plan, trajs, abstraction.discretize_demonstrations(trajs, disc), source)


def _learn(cfg: RaceConfig, chosen, mdp, shown: Demonstrations, ctx: Context, stages: Stages) -> list[PolicyRun]:
    """Stage 4: the chosen method and, unless it is the same, Monte Carlo MMP beside it."""
    learners = [("learned", chosen)]
    if cfg.compare and chosen.key != COMPARED:
        learners.append((COMPARED, registry.COMPARED))
    runs = []
    with stages.stage("learn", len(learners)) as st:
        for slot, m in learners:
            t0, c0 = time.perf_counter(), time.process_time()
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", learning.TrustWarning)
                out = m.learn(mdp, shown.pairs, ctx, registry.learner_options(m.name, cfg.unvisited_cost))
            seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
            for w in caught:  # pass the other warnings on; the trust report is judged again below
                if not issubclass(w.category, learning.TrustWarning):
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            trust, messages = learned_trust(out, mdp, shown.pairs, m.key)
            runs.append(PolicyRun(slot, out.policy, {
                "method": m.name, "key": m.key, "label": m.label, "learn_seconds": seconds, "learn_cpu_seconds": cpu,
                "weights": None if out.weights is None else [float(x) for x in out.weights],
                "agreement": trust.agreement, "explained_agreement": trust.explained_agreement,
                "value_agreement": trust.value_agreement, "trust_warnings": messages,
                "learner_trust_warnings": [str(w.message) for w in caught
                                           if issubclass(w.category, learning.TrustWarning)]}))
            st.advance()
    return runs


def learned_trust(out: "registry.Learned", mdp, demos, learner: str) -> tuple[learning.Trust, list[str]]:
    """A method's trust report judged by what the model can tell apart
    (:func:`learning.trust.reassess`: the value agreement of a learned reward, else the
    explained agreement of the policy, instead of the bare action agreement, which a
    discretised continuous command makes ambiguous), and its warning lines (none if trusted)."""
    first = out.trust if out.trust is not None else assess(float("nan"), True, policy_agreement(mdp, demos, out.policy))
    trust = reassess(first, mdp, demos, out.policy, out.weights)
    return trust, [untrusted_message(trust, learner)] if trust.reasons else []


def _race(cfg: RaceConfig, env, disc, runs: list[PolicyRun], recorder, stages: Stages) -> None:
    """Stage 5: every policy over the same seeded episodes (common random numbers), each
    recorded under its own label (``/runs/<slot>/<episode>``)."""
    with stages.stage("race in MuJoCo", cfg.episodes * len(runs)) as st:
        for run in runs:
            ctl = abstraction.TablePolicy(run.policy, disc, mode=cfg.policy_mode, seed=cfg.seed)
            run.episodes = sim.drive(env, _Counting(ctl, st), episodes=cfg.episodes, seed=cfg.seed,
                                     recorder=recorder, label=run.slot, discretizer=disc)
            st.advance()


def _record_results(recorder, results: dict[str, Any], runs: list[PolicyRun], domain) -> None:
    """The results table, every learner's weights and, as a heat map per road cell, the
    value at rest of its policy under its learned reward (Eq. 1 with w's reward)."""
    from experiments.mujoco.summary import summary_markdown
    from learning.domains.racetrack import N_VELOCITIES, velocity_index

    recorder.log_table(summary_markdown(results))
    at_rest = np.arange(domain.states.n_cells) * N_VELOCITIES + int(velocity_index(0, 0))
    for run in runs:
        weights = (run.learning or {}).get("weights")
        if weights is not None:
            recorder.log_weights(run.slot, weights, names=FEATURE_NAMES)
            values = learning.evaluate(domain.mdp, greedy(run.policy), np.asarray(weights))
            recorder.log_cell_values(run.slot, domain.states.cells, values[at_rest])


def _evaluate(cfg: RaceConfig, env, domain, run: PolicyRun, expert_rps: float | None) -> dict[str, Any]:
    """One policy's results.json block: the model's predictions beside the MuJoCo measurements."""
    executed = greedy(run.policy) if cfg.policy_mode == "greedy" else run.policy
    pred = predict_episode(domain, executed, horizon=cfg.max_steps, gamma=cfg.gamma)
    meas = measure_episodes(run.episodes, gamma=cfg.gamma)
    block = _figures(pred, meas, expert_rps)
    # the same prediction with the visited pairs re-estimated from the visited states
    on_policy, n_pairs = on_policy_model(env, domain, run.episodes, seed=cfg.seed + 7, jobs=cfg.jobs,
                                         resolution=cfg.resolution)
    onp = predict_episode(on_policy, executed, horizon=cfg.max_steps, gamma=cfg.gamma)
    block["on_policy_predicted_value"] = float(onp.race_value)
    block["on_policy_value_error"] = float((onp.race_value - meas.race_value) / abs(meas.race_value)) \
        if meas.race_value else float("nan")
    block["on_policy_pairs"] = n_pairs
    block.update(run.learning or {"method": "optimal policy of the estimated model under (5, 0, 200)"})
    return block


def _replay(recorder, env, traj, episode: int, disc) -> None:
    """Log a recorded demonstration (from a file) as the run ``/runs/demonstration/<i>``."""
    run = recorder.begin_run("demonstration", episode)
    states = disc.states_of(traj.states)
    run.log_state(step=0, sim_time=float(traj.time[0]), state=traj.states[0], cell=tuple(traj.cells[0]),
                  discrete_state=int(states[0]))
    frames_per_step = len(traj.frame_time) // max(traj.steps, 1) if traj.steps else 0
    discrete = traj.commands.ndim == 1
    for t in range(traj.steps):
        lo, hi = t * frames_per_step, (t + 1) * frames_per_step
        events = tuple(e for e, on in (("wall_contact", traj.wall_contact[t]), ("finish", traj.finish[t])) if on)
        run.log_step(step=t + 1, sim_time=float(traj.time[t + 1]), state=traj.states[t + 1],
                     frames=traj.frame_states[lo:hi], frame_times=traj.frame_time[lo:hi], reward=float(traj.rewards[t]),
                     events=events, cell=tuple(traj.cells[t + 1]), action=int(traj.commands[t]) if discrete else None,
                     discrete_state=int(states[t + 1]))
    run.end(traj)


def diagnose(results: dict, slots: list[str], tolerance: float = 0.05) -> dict[str, Any]:
    """Where the predicted value misses the MuJoCo measurement by more than ``tolerance``,
    name the part of the abstraction the figures point at."""
    out: dict[str, Any] = {"tolerance": tolerance}
    model = results["model"]
    for slot in slots:
        r = results[slot]
        err = r["value_error"]
        notes = []
        onp = r.get("on_policy_value_error", float("nan"))
        if not np.isfinite(err) or abs(err) <= tolerance:
            out[slot] = {"within_tolerance": True, "value_error": err, "on_policy_value_error": onp}
            continue
        if np.isfinite(onp) and abs(onp) <= tolerance:
            notes.append(f"the sampler: re-estimated from the continuous states this policy visits, the visited pairs "
                         f"predict within {abs(onp):.1%}; the in-cell start distribution of estimate_model (uniform "
                         "position, velocity box) is what misses")
        elif np.isfinite(onp):
            notes.append(f"the discretisation: even rows re-estimated from the visited continuous states miss by "
                         f"{onp:+.1%}, so the discrete state does not carry what decides the outcome (not Markov)")
        if abs(r["predicted_finish_rate"] - r["finish_rate"]) > 0.05:
            notes.append("finish rate: the model's P(finish) along this policy's path differs from MuJoCo's "
                         "(transition rows of the visited pairs)")
        if abs(r["predicted_wall_contacts_per_step"] - r["wall_contacts_per_step"]) > 0.02:
            notes.append("wall contacts: the sampler's positions inside a cell (uniform, wall margin) do not match "
                         "where this policy's car actually is, so P(off-road) of the visited pairs is off")
        if abs(r["predicted_steps_to_finish"] - r["steps_to_finish"]) > 0.1 * max(r["steps_to_finish"], 1):
            notes.append("lap length: the velocity spread / position sampling changes how far a period moves the car")
        if model.get("holdout_tv_mean", 0) > 1.25 * model.get("holdout_tv_floor_estimate_mean", 1):
            notes.append(f"estimation: held-out TV {model['holdout_tv_mean']:.3f} exceeds what a perfect estimate from "
                         f"as many samples would show ({model['holdout_tv_floor_estimate_mean']:.3f}): the rollouts "
                         "disagree beyond sampling noise")
        elif model.get("samples_per_pair", 0) < 50:
            notes.append(f"estimation noise: {model['samples_per_pair']} samples per pair leave a held-out TV of "
                         f"{model['holdout_tv_mean']:.3f} (an exact model: {model['holdout_tv_floor_mean']:.3f}); "
                         "more samples per pair would shrink it")
        out[slot] = {"within_tolerance": False, "value_error": err, "on_policy_value_error": onp, "suspects": notes}
    return out
