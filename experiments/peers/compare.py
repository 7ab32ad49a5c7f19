"""Our learners on the benchmark's files, beside imitation's results: writes ``docs/peers.md``.

``python -m experiments.peers.compare`` (our env), after ``export`` and ``run_imitation.py``.
Every learner sees the same MDP (rebuilt from the file's dense T), the same 10
demonstrations and is scored on the same true reward, by the same measure: the exact average
reward per step over the demonstration horizon from the start (``learning.average_reward``),
as a fraction of the expert's. Times are CPU seconds of the learner's call (single-threaded
BLAS on both sides, set by ``make bench-peers``), wall seconds beside.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np
import scipy

from experiments import registry
from experiments.output import atomic_write_text, markdown_table, stamp
from experiments.peers.cases import CASES, DRAWS, RUN_DIR, Case, demo_path, peer_path
from learning import MDP, average_reward, bootstrapped_maxent_irl, feature_expectations, maxent_irl

PEER_CONFIGS = {"issue": "imitation MCE-IRL, issue settings", "defaults": "imitation MCE-IRL, its defaults"}


class Problem(NamedTuple):
    mdp: MDP
    weights: np.ndarray
    demos: list
    coordinates: np.ndarray
    horizon: int
    expert_value: float


def load_problem(path: Path) -> Problem:
    d = np.load(path)
    mdp = MDP(d["T"], d["features"], d["initial"], float(d["gamma"]))
    size = int(d["size"])
    xs, ys = np.meshgrid(np.arange(size), np.arange(size))  # state s = y * size + x
    demos = [list(zip(s[:-1].tolist(), a.tolist())) for s, a in zip(d["demo_states"], d["demo_actions"])]
    return Problem(mdp, d["weights"], demos, np.stack([xs.ravel(), ys.ravel()], 1).astype(float),
                   int(d["horizon"]), float(d["expert_value"]))


def run_ours(case: Case, seed: int, run_dir: Path) -> dict[str, dict]:
    p = load_problem(demo_path(case, seed, run_dir))
    out = {}
    context = registry.Context(coordinates=p.coordinates)
    for entry in registry.PEERS:  # each call timed whole, generaliser included
        wall, cpu = time.perf_counter(), time.process_time()
        policy = entry.learn(p.mdp, p.demos, context).policy
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        value = average_reward(p.mdp, policy, p.weights, p.horizon)
        out[entry.key] = {"fraction": value / p.expert_value, "cpu_seconds": cpu, "seconds": wall}
    return out


def profile_ours(case: Case, run_dir: Path) -> list[object]:
    """Where bootstrapped_maxent_irl's time goes on one draw: a cProfile split."""
    import cProfile
    import pstats

    p = load_problem(demo_path(case, 0, run_dir))
    prof = cProfile.Profile()
    prof.enable()
    res = bootstrapped_maxent_irl(p.mdp, p.demos, policy="greedy")
    prof.disable()
    st = pstats.Stats(prof).stats  # (file, line, name) -> (cc, nc, tottime, cumtime, callers)
    total = sum(v[2] for v in st.values())

    def own(fragment: str) -> float:  # self time of functions whose name contains fragment
        return sum(v[2] for k, v in st.items() if fragment in k[2]) / total

    def cumulative(module: str, name: str) -> float:
        return sum(v[3] for k, v in st.items() if k[0].endswith(module) and k[2] == name) / total

    parts = {
        "LU factorisations (SuperLU gstrf)": own("gstrf"),
        "LU triangular solves": own("method 'solve' of"),
        "building P_pi = Pi T (sparse products)": cumulative("flow.py", "policy_transitions"),
        "greedy planning (policy iteration)": cumulative("planning.py", "solve"),
    }
    row = [case.name, res.iterations, res.info["soft_solves"]] + [f"{100 * v:.0f}%" for v in parts.values()]
    return row + [f"{100 * (1 - sum(parts.values())):.0f}%"]


PROFILE_HEADERS = ["case (draw 0)", "L-BFGS iterations", "sparse LU factorisations", "LU factorisations (SuperLU gstrf)",
                   "LU triangular solves", "building P_pi = Pi T (sparse products)",
                   "greedy planning (policy iteration)", "rest (softmax, occupancy, L-BFGS, Python)"]


def load_peer(case: Case, seed: int, config: str, run_dir: Path) -> dict | None:
    path = peer_path(case, seed, config, run_dir)
    return json.loads(path.read_text()) if path.exists() else None


def load_probe(case: Case, config: str, run_dir: Path) -> dict | None:
    """The peer's per-iteration timing on the case's first draw (``run_imitation.py --probe``)."""
    path = run_dir / f"{case.name}-seed0-imitation-{config}-probe.json"
    return json.loads(path.read_text()) if path.exists() else None


def probe_table(peers: dict, probes: dict) -> str:
    """Per-iteration CPU cost of imitation x 1000 iterations, beside its measured full runs."""
    rows = []
    for case in CASES:
        for config, label in PEER_CONFIGS.items():
            probe = probes[case.name].get(config)
            if probe is None:
                continue
            per_it = probe["cpu_seconds_per_step"]
            full = [r["cpu_seconds"] for r in (peers[case.name][s].get(config) for s in peers[case.name]) if r]
            rows.append([case.name, label, f'{probe["steps"]} and {2 * probe["steps"]}', per_it, 1000 * per_it,
                         _mean(full) if full else "not finished", len(full)])
    if not rows:
        return ""
    return "\n".join(["imitation's cost per Adam step, timed over a short run of the first draw "
                      "(`run_imitation.py --probe N`: runs of N and 2N steps, their difference over N), times its 1000 steps, beside its measured full runs:", "",
                      markdown_table(["case", "peer", "probe runs (steps)", "CPU s per step", "x 1000 steps",
                                      "measured CPU s per full run (mean)", "full runs"], rows), ""])


def _mean(xs: list[float]) -> float:
    return float(np.mean(xs)) if xs else float("nan")


def _case_table(case: Case, ours: dict, peers: dict, draws: int) -> tuple[list[list], dict, dict]:
    """One case's rows (our learners, then the peer's configurations), our (fraction, CPU s)
    per learner, and the peer's (fraction, CPU s, draws) per finished configuration."""
    rows = []
    stats = {}
    for name in (e.key for e in registry.PEERS):
        fr = [ours[s][name]["fraction"] for s in range(draws)]
        cpu = [ours[s][name]["cpu_seconds"] for s in range(draws)]
        wall = [ours[s][name]["seconds"] for s in range(draws)]
        stats[name] = (_mean(fr), _mean(cpu))
        rows.append([name, _mean(fr), float(np.min(fr)), _mean(cpu), _mean(wall), draws])
    peer_stats = {}
    for config, label in PEER_CONFIGS.items():
        found = {s: r for s in range(draws) if (r := peers[case.name][s].get(config)) is not None}
        if not found:
            rows.append([label, "missing", "", "", "", 0])
            continue
        fr = [r["fraction"] for r in found.values()]
        cpu = [r["cpu_seconds"] for r in found.values()]
        peer_stats[config] = (_mean(fr), _mean(cpu), sorted(found))
        rows.append([label, _mean(fr), float(np.min(fr)), _mean(cpu),
                     _mean([r["seconds"] for r in found.values()]), len(found)])
        frg = [r["fraction_greedy"] for r in found.values()]
        rows.append([f"{label} (greedy on its learned reward; not its output)", _mean(frg), float(np.min(frg)),
                     "", "", len(found)])
    return rows, stats, peer_stats


def _maxent_pairs() -> list[tuple[str, str, str]]:
    """(output kind, bootstrapped key, plain key) for each output of the MaxEnt IRL entries of
    ``registry.PEERS`` (the kind is the parenthesis of the key, e.g. "soft policy")."""
    plain = {e.options.get("policy"): e.key for e in registry.PEERS if e.method is registry.MAXENT_IRL}
    return [(e.key[e.key.index("(") + 1:-1], e.key, plain[e.options.get("policy")])
            for e in registry.PEERS if e.method is registry.BOOTSTRAPPED_MAXENT_IRL]


def _case_claims(case: Case, ours: dict, stats: dict, peer_stats: dict, probes: dict, draws: int
                 ) -> tuple[list[list], list[str], list[str]]:
    """One case's summary rows, the claims that hold and those that do not."""
    summary_rows: list[list] = []
    passes: list[str] = []
    failures: list[str] = []
    best = max(stats, key=lambda n: stats[n][0])
    for config, (p_frac, p_cpu, seeds) in peer_stats.items():
        # Paired: our best learner on exactly the draws the peer has results for.
        b_frac = _mean([ours[s][best]["fraction"] for s in seeds])
        b_cpu = _mean([ours[s][best]["cpu_seconds"] for s in seeds])
        speed = p_cpu / b_cpu if b_cpu > 0 else float("inf")
        summary_rows.append([case.name, PEER_CONFIGS[config], len(seeds), p_frac, p_cpu, best, b_frac, b_cpu,
                             b_frac / p_frac, speed])
        if b_frac > p_frac and speed >= 50:
            passes.append(f"{case.name}, {config} ({len(seeds)} draws): {best} {b_frac:.4f} vs {p_frac:.4f} "
                          f"of the expert, {speed:.0f}x less CPU time")
        if not b_frac > p_frac:
            failures.append(f"{case.name}: our best ({best}, {b_frac:.4f}) does not beat {config} ({p_frac:.4f})")
        if not speed >= 50:
            failures.append(f"{case.name}: our best ({best}) is only {speed:.1f}x faster than {config}")
        if len(seeds) < draws:
            failures.append(f"{case.name}: imitation ({config}) has {len(seeds)} of {draws} draws")
    for config in [c for c in PEER_CONFIGS if c not in peer_stats]:
        probe = probes[case.name].get(config)
        if probe is None:
            failures.append(f"{case.name}: imitation ({config}) results missing")
            continue
        projected = 1000 * probe["cpu_seconds_per_step"]
        b_cpu = stats[best][1]
        summary_rows.append([case.name, PEER_CONFIGS[config], 0, "not finished", f"{projected:.0f} (projected)",
                             best, stats[best][0], b_cpu, "unknown", f"{projected / b_cpu:.0f} (projected)"])
        failures.append(f"{case.name}: imitation ({config}) did not finish a run here, so its fraction is "
                        f"unknown; its projected time is {projected:.0f} CPU s per run "
                        f"({projected / b_cpu:.0f}x ours)")
    for kind, boot_key, plain_key in _maxent_pairs():
        boot, plain = stats[boot_key][0], stats[plain_key][0]
        if boot > plain:
            passes.append(f"{case.name}: bootstrapped_maxent_irl beats maxent_irl ({kind}): {boot:.4f} vs {plain:.4f}")
        else:
            failures.append(f"{case.name}: bootstrapped_maxent_irl ({kind}) {boot:.4f} <= maxent_irl {plain:.4f}")
    return summary_rows, passes, failures


def summarise(results: dict, peers: dict, probes: dict, draws: int) -> tuple[str, list[str]]:
    """The Markdown body and the list of failed claims."""
    lines: list[str] = []
    failures: list[str] = []
    passes: list[str] = []
    summary_rows = []
    for case in CASES:
        ours = results[case.name]
        rows, stats, peer_stats = _case_table(case, ours, peers, draws)
        lines += [f"### {case.size}x{case.size}, {case.regions} regions, demonstrations 10 x {case.horizon}", "",
                  markdown_table(["learner", "mean fraction of expert", "worst draw", "CPU s (mean)", "wall s (mean)",
                                  "draws"], rows), ""]
        case_rows, case_passes, case_failures = _case_claims(case, ours, stats, peer_stats, probes, draws)
        summary_rows += case_rows
        passes += case_passes
        failures += case_failures
    total_peer = sum(r["cpu_seconds"] for by_seed in peers.values() for by_config in by_seed.values()
                     for r in by_config.values() if r)
    total_ours = sum(r["cpu_seconds"] for by_seed in results.values() for by_name in by_seed.values()
                     for r in by_name.values())
    head = ["## Summary", "",
            f"CPU time of all runs: imitation {total_peer / 3600:.2f} h, all eight of our learners together "
            f"{total_ours:.0f} s.", "",
            "Our best learner is the one with the highest mean fraction over all draws of the case; "
            "it is compared with the peer on the same draws (`draws`).", "",
            markdown_table(["case", "peer", "draws", "peer fraction", "peer CPU s", "our best learner", "its fraction",
                            "its CPU s", "fraction ratio (ours / peer)", "speed-up (peer s / our s)"], summary_rows), ""]
    head = ["## Claims that hold", ""] + [f"- {p}" for p in passes] + [""] + head
    return "\n".join(head + ["## Per case", ""] + lines), failures


def _peer_versions(peers: dict) -> str:
    for by_seed in peers.values():
        for by_config in by_seed.values():
            for r in by_config.values():
                if r:
                    v = r["versions"]
                    return ", ".join(f"{k} {v[k]}" for k in ("imitation", "seals", "torch", "numpy", "python"))
    return "no peer results found"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", type=Path, default=RUN_DIR)
    ap.add_argument("--draws", type=int, default=DRAWS)
    ap.add_argument("--out", type=Path, default=Path("docs/peers.md"))
    ap.add_argument("--reuse", action="store_true",
                    help="take our results from the last run's ours.json (re-read the peer's files only)")
    args = ap.parse_args(argv)
    saved = args.dir / "ours.json"
    if args.reuse:
        results = {c: {int(s): r for s, r in by_seed.items()} for c, by_seed in json.loads(saved.read_text()).items()}
    else:
        results = {}
        for case in CASES:
            results[case.name] = {s: run_ours(case, s, args.dir) for s in range(args.draws)}
            print(f"{case.name}: done", flush=True)
        atomic_write_text(saved, json.dumps(results, indent=1))
    peers = {case.name: {s: {c: load_peer(case, s, c, args.dir) for c in PEER_CONFIGS} for s in range(args.draws)}
             for case in CASES}
    probes = {case.name: {c: load_probe(case, c, args.dir) for c in PEER_CONFIGS} for case in CASES}
    body, failures = summarise(results, peers, probes, args.draws)
    profile = markdown_table(PROFILE_HEADERS, [profile_ours(case, args.dir) for case in CASES])
    missing_cpu = 0.0
    for case in CASES:
        for config in PEER_CONFIGS:
            n_missing = sum(peers[case.name][s].get(config) is None for s in range(args.draws))
            probe = probes[case.name].get(config)
            if n_missing and probe:
                missing_cpu += n_missing * 1000 * probe["cpu_seconds_per_step"]
    walls = [r["seconds"] for by_seed in peers.values() for by_config in by_seed.values() for r in by_config.values()
             if r and r["seconds"] > 0]
    notes = []
    if missing_cpu:
        notes.append(
            f"Why runs are missing: imitation's runs are CPU-bound for minutes each and this machine was shared "
            f"(its slowest finished run took {max(walls) / 60:.0f} min of wall time); the missing runs need about "
            f"{missing_cpu / 3600:.1f} more CPU hours: `make bench-peers` (PEER_JOBS cores) completes them, "
            f"resuming from the finished ones")
    verdict = (["All claims hold: on every case our best learner has a higher mean fraction of the expert than "
                "both imitation configurations, at least 50x faster (CPU), and bootstrapped_maxent_irl beats "
                "maxent_irl (both outputs)."] if not failures else ["Claims that do **not** hold:", ""]
               + [f"- {f}" for f in failures]) + ([""] + notes if notes else [])
    doc = "\n".join([
        "# Side by side: our learners vs imitation's MCE-IRL",
        "",
        stamp("make bench-peers"),
        "",
        f"Ours: numpy {np.__version__}, scipy {scipy.__version__}, Python {platform.python_version()}. "
        f"Peer: {_peer_versions(peers)} (in `.venv-peers`).",
        "",
        *verdict,
        "",
        METHOD,
        body,
        "## Where the time goes",
        "",
        "`bootstrapped_maxent_irl` (greedy output) under cProfile, shares of its own time:",
        "",
        profile,
        "",
        probe_table(peers, probes),
        peer_cost_note(CASES[-1]),
        DIFFERENCES,
    ])
    atomic_write_text(args.out, doc + "\n")
    print(f"wrote {args.out}" + (f" ({len(failures)} claims fail)" if failures else ""))


METHOD = """## Setup

- Cases: the section 7.1 gridworlds 16x16 / 16 regions, 24x24 / 64, 32x32 / 64 (failure 0.3,
  gamma 0.99, start (0, 0)); reward draws seeds 0-4 (weights 0 w.p. 0.9, else U(0, 1)); the
  expert is the optimal deterministic policy; 10 demonstrations of 50 steps (100 on 32x32)
  sampled from the start. `experiments/peers/export.py` writes each draw to one `.npz` that
  both sides read: the same T, features, demonstrations and true reward.
- Score: the learned policy's exact expected average reward per step over the demonstration
  horizon from the start (state distribution propagated, no sampling), divided by the
  expert's. imitation's policy is time-dependent; the peer script propagates it step by step.
- Time: CPU seconds of the learner's call alone (building the model and scoring excluded),
  BLAS and torch single-threaded on both sides (`OMP_NUM_THREADS=1` etc. in
  `make bench-peers`); the machine is shared, so wall seconds (also shown) include waiting.
- imitation, "issue settings": `MCEIRL(discount=0.99)` with a linear reward on the region
  features (`BasicRewardNet(hid_sizes=())`, state only), `train(max_iter=1000)` (Adam,
  lr 1e-2), horizon = the demonstration length. "its defaults": `MCEIRL`'s defaults
  (discount 1.0, Adam lr 1e-2, `linf_eps` 1e-3, `grad_l2_eps` 1e-4, 1000 iterations) and
  `BasicRewardNet`'s MLP (32, 32) on the same observations. Its output policy is the soft
  (MCE) policy `pi[t, s, a]`; the row "greedy on its learned reward" (the argmax of that
  policy at each step) is shown for reference only, it is not what imitation returns.
- Ours: `maxent_irl` / `bootstrapped_maxent_irl` with their defaults (temperature 1, L2 1e-3,
  L-BFGS, tolerance 1e-5 on the per-step feature-frequency gradient); "soft policy" is the
  learned soft-optimal policy (their default output), "greedy" plans on the learned reward
  (`policy="greedy"`), as `bootstrapped_mmp` does. `bootstrapped_mmp` with the lead's
  defaults; LPAL fed the Eq. 5 counts of a generalised policy (section 7.2): Euclidean k-NN,
  Manhattan k-NN (graph distance), regression LP. The soft local homomorphism generaliser is
  left out: the paper's Table 3 has it 100x slower than k-NN and no better on open grids.
"""

def peer_cost_note(case: Case, actions: int = 4) -> str:
    """The peer's arithmetic per Adam step, from the case's shapes."""
    S, H = case.size * case.size, case.horizon
    per_step = 2 * H * S * S * actions
    return f"""imitation's MCE-IRL does, per Adam step, H dense soft backups `T @ V` of an
(S, A, S) tensor and H more products for the visitation (`mce_occupancy_measures` loops over
t and a with dense (S,) x (S, S) products): about 2 H S^2 A multiply-adds, 1000 times. On
{case.name} (S = {S}, A = {actions}, H = {H}) that is {per_step:.1e} per step, {1000 * per_step:.1e} per run,
on a tensor of {S * actions * S * 8 / 2**20:.0f} MiB that does not stay in cache. Ours never forms a dense
matrix: the gridworld's T has at most 5 non-zeros per row.
"""


DIFFERENCES = """## What differs between the two MaxEnt IRLs

- **Horizon.** imitation's MCE-IRL is finite-horizon: soft value iteration backwards over
  H steps (H = the demonstration length here), a time-dependent policy, and it matches the
  demonstrations' (discounted) state visitation over those H + 1 steps. Ours is the
  discounted infinite-horizon problem (Ziebart 2010, discounted form): one stationary policy,
  exact occupancies (Eq. 5) of mass 1 / (1 - gamma). The Monte Carlo counts of Eq. 13 only
  cover H steps, so `maxent_irl` rescales them to the occupancy's mass (`expert_scale=
  "occupancy"`): it then matches feature *frequencies*, but the demonstrations' frequencies
  over their first H steps (the walk to the reward included) are not those of the expert's
  infinite-horizon occupancy - the horizon bias of section 3.4, which is what
  `bootstrapped_maxent_irl` removes by computing the expert side exactly (Eqs. 17-18).
- **Solver.** imitation runs H dense backups (S x A x S tensor products) per gradient step
  for 1000 Adam steps. Ours solves the soft Bellman equation by soft policy iteration
  (Newton: a sparse LU of I - gamma P_pi per step, 1-3 steps when warm-started from the
  previous weights), reuses that LU for the occupancy (transpose solve), and minimises the
  convex dual (or, bootstrapped, the difference of two soft values) by L-BFGS in tens of
  iterations.
- **Output policy.** Both MaxEnt IRLs return, by default, the soft policy of the learned
  reward: it keeps entropy wherever the learned reward leaves actions nearly tied, and
  `maxent_irl`'s weights, fitted to frequencies that include the demonstrations' walk to the
  reward, leave many such ties; planning greedily on the same weights (`policy="greedy"`)
  recovers most of the value. The bootstrapped weights are sharp enough for either output.
- **Reward.** imitation learns r(s) from the observations (here the region indicators;
  linear or an MLP); ours learns the weights of Eq. 1 on the same features.
"""


if __name__ == "__main__":
    main()
