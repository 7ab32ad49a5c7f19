"""Run imitation's MCE-IRL on the benchmark's demonstration files (run in the peer's env).

``.venv-peers/bin/python experiments/peers/run_imitation.py [--configs issue,defaults]``

Standalone on purpose: it imports nothing of ours (our env and the peer's cannot be one),
only numpy, torch, seals and imitation. For each ``runs/peers/*.npz`` written by
``experiments.peers.export`` and each configuration it builds the seals tabular model
(dense T, the region features as observations, horizon H = the demonstration length),
trains ``imitation.algorithms.mce_irl.MCEIRL`` on the same 10 demonstrations, and writes
one JSON with the learned policy's exact average reward per step and the seconds.

Configurations:
- ``issue``: linear reward on the region features (``hid_sizes=()``), discount 0.99,
  1000 Adam steps (lr 1e-2, imitation's default): the settings the comparison specifies.
- ``defaults``: imitation's defaults: MCEIRL's (discount 1.0, Adam lr 1e-2, linf_eps 1e-3,
  grad_l2_eps 1e-4, ``train()``'s 1000 iterations) and BasicRewardNet's (MLP (32, 32)) on
  the same observations (state only: MCEIRL's reward is a function of observations).

imitation's MCE-IRL is finite-horizon: its policy pi[t, s, a] depends on the time step and
is soft-optimal for the H remaining steps; ours is the discounted infinite-horizon problem.
Evaluation is the one of ``learning.average_reward``: propagate the state distribution from
the start for H steps under the (here time-dependent) policy and average the expected reward.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

CONFIGS = ("issue", "defaults")


def _load_atomic_writes():
    # This runner lives in the peers' own venv, where the project (and gymnasium, which
    # ``import sim`` pulls in) is not installed: load sim/files.py by path instead.
    spec = importlib.util.spec_from_file_location("_atomic_files", Path(__file__).resolve().parents[2] / "sim" / "files.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.atomic_write_text


atomic_write_text = _load_atomic_writes()


def average_reward_time_dependent(T: np.ndarray, pi: np.ndarray, r_state: np.ndarray, initial: np.ndarray) -> float:
    """(1/H) sum_{t<H} d_t . r with d_0 = alpha and d_{t+1}(s') = sum_{s,a} d_t(s) pi_t(s,a) T(s,a,s')."""
    H, S, A = pi.shape
    T_flat = T.reshape(S * A, S)
    d = initial.copy()
    total = 0.0
    for t in range(H):
        total += float(d @ r_state)
        d = (d[:, None] * pi[t]).reshape(-1) @ T_flat
    return total / H


def run_one(path: Path, config: str, max_iter: int = 1000) -> dict:
    import imitation
    import seals
    import torch as th
    from imitation.algorithms import mce_irl
    from imitation.data import types
    from imitation.rewards import reward_nets
    from seals import base_envs

    data = np.load(path)
    T, features = data["T"], data["features"].astype(np.float32)
    initial, weights = data["initial"], data["weights"]
    H = int(data["horizon"])
    S, A, _ = T.shape
    r_true = data["features"] @ weights
    # The env's reward matrix is only used by imitation's own evaluation helpers: give it the
    # true reward so a reader who inspects the env sees the real task.
    env = base_envs.TabularModelPOMDP(
        transition_matrix=T, observation_matrix=features, reward_matrix=r_true,
        horizon=H, initial_state_dist=initial,
    )
    trajs = [
        types.Trajectory(obs=s.astype(np.int64), acts=a.astype(np.int64), infos=None, terminal=True)
        for s, a in zip(data["demo_states"], data["demo_actions"])
    ]
    rng = np.random.default_rng(int(data["seed"]))
    th.manual_seed(int(data["seed"]))
    # Wall and CPU time of the learner alone (model building and evaluation excluded); CPU
    # time is what the comparison uses: on a shared 2-core machine it does not count waiting.
    start, cpu_start = time.perf_counter(), time.process_time()
    if config == "issue":
        net = reward_nets.BasicRewardNet(env.observation_space, env.action_space, hid_sizes=(),
                                         use_action=False, use_next_state=False, use_done=False)
        algo = mce_irl.MCEIRL(trajs, env, net, rng=rng, discount=float(data["gamma"]), log_interval=None)
    elif config == "defaults":
        net = reward_nets.BasicRewardNet(env.observation_space, env.action_space, use_action=False)
        algo = mce_irl.MCEIRL(trajs, env, net, rng=rng, log_interval=None)
    else:
        raise ValueError(f"unknown config {config!r}")
    algo.train(max_iter=max_iter)
    seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - cpu_start
    pi = algo.policy.pi  # (H, S, A), time-dependent
    value = average_reward_time_dependent(T, pi, r_true, initial)
    # Also the greedy policy of the learned reward (argmax of the soft Q at each step: the
    # hard finite-horizon optimum is the argmax of the same recursion without the entropy
    # term, so this is close to planning on the learned reward), reported beside.
    greedy = np.zeros_like(pi)
    np.put_along_axis(greedy, pi.argmax(axis=2)[:, :, None], 1.0, axis=2)
    value_greedy = average_reward_time_dependent(T, greedy, r_true, initial)
    with th.no_grad():
        learned = net(th.as_tensor(features), None, None, None).reshape(-1).numpy().astype(float)
    expert = float(data["expert_value"])
    return {
        "file": path.name, "config": config, "size": int(data["size"]), "regions": int(data["regions"]),
        "seed": int(data["seed"]), "horizon": H, "value": value, "expert_value": expert,
        "fraction": value / expert if expert else float("nan"),
        "value_greedy": value_greedy, "fraction_greedy": value_greedy / expert if expert else float("nan"),
        "learned_reward": learned.tolist(), "seconds": seconds,
        "cpu_seconds": cpu_seconds, "iterations_cap": max_iter,
        "versions": {"imitation": imitation.__version__, "seals": seals.__version__, "torch": th.__version__,
                     "numpy": np.__version__, "python": platform.python_version()},
        "torch_threads": th.get_num_threads(),
    }


def _claim(marker: Path) -> bool:
    """Atomically claim a job (several copies of this script may share the work)."""
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        return True
    except FileExistsError:
        return False


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="imitation's MCE-IRL on the benchmark's demonstration files")
    ap.add_argument("--dir", type=Path, default=Path("runs/peers"))
    ap.add_argument("--configs", default=",".join(CONFIGS))
    ap.add_argument("--only", default="", help="substring of the file names to run (e.g. 16x16)")
    ap.add_argument("--force", action="store_true", help="rerun cases whose JSON exists")
    ap.add_argument("--probe", type=int, default=0, metavar="N",
                    help="only time N training iterations of each case's first draw (per-iteration cost)")
    args = ap.parse_args(argv)
    files = [p for p in args.dir.glob("*.npz") if args.only in p.name]
    if not files:
        sys.exit(f"no demonstration files in {args.dir}: run `python -m experiments.peers.export` first")
    configs = args.configs.split(",")
    if args.probe:
        # Two short runs, N and 2N steps: their difference is the cost of N steps, without the
        # one-off costs (torch's first backward, the final policy) that a short run inflates;
        # a first, discarded one-step run pays the process's own one-off costs (lazy imports).
        run_one(min(files), configs[0], max_iter=1)
        for path in sorted(p for p in files if p.stem.endswith("seed0")):
            for config in configs:
                short, long = run_one(path, config, max_iter=args.probe), run_one(path, config, max_iter=2 * args.probe)
                per_step = (long["cpu_seconds"] - short["cpu_seconds"]) / args.probe
                out = path.with_name(f"{path.stem}-imitation-{config}-probe.json")
                atomic_write_text(out, json.dumps({"config": config, "file": path.name, "steps": args.probe,
                                                   "cpu_seconds_short": short["cpu_seconds"],
                                                   "cpu_seconds_long": long["cpu_seconds"],
                                                   "cpu_seconds_per_step": per_step}, indent=1))
                print(f"{out.name}: {per_step:.4f} CPU s per step", flush=True)
        return
    # Smaller grids first, then config by config, then draw by draw: a partial run has whole
    # cases. Copies of this script started side by side split the jobs through claim files.
    jobs = sorted(((int(np.load(p)["size"]), i, int(np.load(p)["seed"]), p, c) for p in files for i, c in enumerate(configs)),
                  key=lambda j: j[:3])
    for _, _, _, path, config in jobs:
        out = path.with_name(f"{path.stem}-imitation-{config}.json")
        marker = out.with_suffix(".running")
        if (out.exists() and not args.force) or not _claim(marker):
            continue
        try:
            result = run_one(path, config)
            atomic_write_text(out, json.dumps(result, indent=1))
        finally:
            marker.unlink()
        print(f"{out.name}: {result['fraction']:.3f} of the expert in {result['seconds']:.1f} s", flush=True)


if __name__ == "__main__":
    main()
