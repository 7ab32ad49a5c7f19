"""MuJoCo racetrack speed: env decision steps per second and batched one-step rollouts.

What is measured:

* ``RacetrackEnv.step``: one decision period = ``substeps`` ``mujoco.mj_step`` calls on
  the env's own MjData from Python, plus the slip draw, the wall/finish tests and the
  checks; random discrete actions, racetrack-1, one env, one thread.
* ``sim.rollout.step_batch`` on 10,000 start states (random road positions, velocity
  near a random level, random actions): ``mujoco.rollout`` runs the ``substeps`` physics
  steps of every rollout in C++ on a thread pool (one MjData per thread, the grip
  variant model chosen per rollout); the Python side only builds the initial states and
  controls and post-processes the (N, substeps, state) output.  Measured with 2 threads
  and with 1.
* The same 10,000 rollouts by plain stepping: a Python loop that sets the state and
  calls ``mj_step`` ``substeps`` times per rollout on one MjData (what ``step_batch``
  would cost without ``mujoco.rollout``).

Wall-clock times are the best of a few repeats; the machine's load average is printed
because other jobs sharing the 2 cores slow every number down.
"""

from __future__ import annotations

import os
import time

import mujoco
import numpy as np

TITLE = "MuJoCo racetrack simulation (issue 5)"
TARGET_ROLLOUTS = 20_000  # one-step rollouts per second: the simulation's speed target
ESTIMATE_ROLLOUTS = 5900 * 5 * 20  # rollouts of racetrack-1's model estimation (target: <= 60 s)


def _states(world, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    cells = np.array(world.track.road_cells)[rng.integers(len(world.track.road_cells), size=n)]
    margin = world.bumper_radius / world.cell_size  # where the car centre can physically be
    pos = cells + margin + (1 - 2 * margin) * rng.random((n, 2))
    vel = rng.integers(-2, 3, (n, 2)) + rng.uniform(-0.2, 0.2, (n, 2))
    return np.concatenate([pos, vel], axis=1), rng.integers(0, 5, n)


def _best(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


RELIABILITY_CASES = [((0, 0), 1), ((1, 0), 1), ((1, 0), 2), ((2, 0), 2), ((-1, 0), 2),
                     ((1, 1), 1), ((1, 1), 4), ((2, 1), 4), ((0, 0), 0), ((2, 0), 0)]


def reliability_table(n: int) -> str:
    """One-step command outcomes on an open straight (no wall within reach)."""
    import models
    import sim
    from experiments.output import markdown_table
    from sim.actions import target_levels, velocity_levels

    width = 24
    track = models.parse_track("\n".join(["#" * width, "#" + "." * (width - 3) + "F#", "#S" + "." * (width - 3) + "#",
                                          "#" + "." * (width - 2) + "#", "#" * width]), "straight")
    world = sim.build_track(track)
    rows = []
    for level, action in RELIABILITY_CASES:
        states = np.tile([6.5, 2.5, level[0], level[1]], (n, 1))
        out = sim.step_batch(world, states, np.full(n, action), seed=0)
        if out.wall_contact.any():
            raise RuntimeError("the reliability straight is too short: a rollout touched a wall")
        got = velocity_levels(out.next_states[:, 2:])
        target = target_levels(np.array(level), action)
        rows.append([str(level), f"{action} ({sim.ACTION_NAMES[action]})", str(tuple(target.tolist())),
                     f"{np.mean((got == target).all(axis=1)):.3f}", f"{np.mean((got == np.array(level)).all(axis=1)):.3f}"])
    return markdown_table(["start level (x, y)", "action", "target level", "P(next level = target)", "P(unchanged)"], rows)


def _env_step_seconds(env, actions: np.ndarray, repeat: int) -> float:
    """Best wall time of ``RacetrackEnv.step`` over ``actions`` (Python, one env)."""
    def env_steps():
        env.reset(seed=0)
        for a in actions:
            _, _, term, trunc, _ = env.step(int(a))
            if term or trunc:
                env.reset()

    env.reset(seed=0)
    return _best(env_steps, repeat)


def _rollout_seconds(env, states: np.ndarray, acts: np.ndarray) -> tuple[float, float, float]:
    """``step_batch`` on 2 and 1 threads: best wall seconds of each and CPU seconds per rollout."""
    from sim.rollout import step_batch

    step_batch(env, states[:100], acts[:100], seed=0)  # warm the thread pool
    t_roll2 = _best(lambda: step_batch(env, states, acts, seed=1, nthread=2), 3)
    cpu0 = time.process_time()  # CPU seconds of all this process's threads
    step_batch(env, states, acts, seed=1, nthread=2)
    cpu_per_rollout = (time.process_time() - cpu0) / len(states)
    t_roll1 = _best(lambda: step_batch(env, states, acts, seed=1, nthread=1), 2)
    step_batch(env, states[:10], acts[:10], seed=0, nthread=2)  # back to the default pool
    return t_roll2, t_roll1, cpu_per_rollout


def _plain_seconds(env, states: np.ndarray, acts: np.ndarray, m_plain: int) -> float:
    """The same rollouts stepped by ``mj_step`` in Python, scaled from ``m_plain`` of them."""
    world, physics = env.world, env.physics
    metric = world.geometry.state_to_metres(states)
    targets = physics.discrete_targets(states, acts)
    grips = physics.slip.draw(np.random.default_rng(1), np.linalg.norm(states[:, 2:], axis=1))
    data = mujoco.MjData(physics.model)

    def plain():
        for i in range(m_plain):
            model = physics.models[grips[i]]
            data.qpos[:] = metric[i, :2]
            data.qvel[:] = metric[i, 2:]
            data.ctrl[:] = targets[i]
            for _ in range(world.substeps):
                mujoco.mj_step(model, data)

    return _best(plain, 2) * len(states) / m_plain


def run(quick: bool = False) -> str:
    import sim
    from experiments.output import markdown_table

    rng = np.random.default_rng(0)
    env = sim.RacetrackEnv("racetrack-1", max_steps=10**9)
    world = env.world
    load_before = os.getloadavg()[0]
    n_steps = 300 if quick else 3000
    t_env = _env_step_seconds(env, rng.integers(0, 5, n_steps), 2 if quick else 3)
    n = 1000 if quick else 10_000
    states, acts = _states(world, n, rng)
    t_roll2, t_roll1, cpu_per_rollout = _rollout_seconds(env, states, acts)
    t_plain = _plain_seconds(env, states, acts, n if quick else 2000)
    load_after = os.getloadavg()[0]
    env.close()

    rate2, rate1, rate_plain = n / t_roll2, n / t_roll1, n / t_plain
    rows = [
        ["RacetrackEnv.step (1 env, Python)", f"{n_steps} steps", f"{n_steps / t_env:,.0f} decision steps/s",
         f"{n_steps * world.substeps / t_env:,.0f} physics steps/s"],
        ["step_batch, mujoco.rollout, 2 threads", f"{n:,} rollouts", f"{rate2:,.0f} rollouts/s",
         f"{ESTIMATE_ROLLOUTS / rate2:.0f} s for racetrack-1's 590,000"],
        ["step_batch, mujoco.rollout, 1 thread", f"{n:,} rollouts", f"{rate1:,.0f} rollouts/s",
         f"{ESTIMATE_ROLLOUTS / rate1:.0f} s for 590,000"],
        ["plain mj_step loop in Python, 1 thread", f"{n:,} rollouts", f"{rate_plain:,.0f} rollouts/s",
         f"{ESTIMATE_ROLLOUTS / rate_plain:.0f} s for 590,000"],
    ]
    best, best_threads = max((rate2, 2), (rate1, 1))
    verdict = "meets" if best >= TARGET_ROLLOUTS else "misses"
    lines = [
        f"Racetrack-1, default settings: cell {world.cell_size:g} m, decision period {world.decision_period:g} s, "
        f"{world.substeps} physics steps of {world.timestep:g} s (speculative contacts on). "
        f"One rollout = one decision period = {world.substeps} `mj_step` calls.",
        "",
        markdown_table(["what", "size", "speed", "note"], rows),
        "",
        f"Target: >= {TARGET_ROLLOUTS:,} one-step rollouts/s on 2 cores; best measured {best:,.0f}/s with "
        f"`step_batch(..., nthread={best_threads})` ({verdict} it; on a loaded machine one thread can beat two). "
        f"`mujoco.rollout` runs the physics loop in C++ without the GIL and splits the batch over the threads; "
        f"plain stepping pays the Python call overhead of every `mj_step` and runs on one core.",
        f"Machine load average (1 min) {load_before:.1f} before, {load_after:.1f} after the measurement "
        f"(2 cores: above 2, other jobs were competing for them). The CPU time of `step_batch` was "
        f"{cpu_per_rollout * 1e6:.0f} µs per rollout (both threads summed), i.e. about "
        f"{2 / cpu_per_rollout:,.0f} rollouts/s if both cores were free (an estimate, not a measurement).",
        "",
        f"One-step command reliability (the slip events of `sim.SlipModel`; {500 if quick else 5000} rollouts per row "
        "from the exact level on an open straight; the next level is the rounded final velocity). The paper "
        "assumes 0.9 at low speed and 0.5 at high speed:",
        "",
        reliability_table(500 if quick else 5000),
    ]
    return "\n".join(lines)
