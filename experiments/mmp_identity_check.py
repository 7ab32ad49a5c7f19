"""Are MMP's outputs unchanged? Runs bootstrapped and Monte Carlo MMP (the DCA defaults) on a
fixed set of inputs and stores or compares what they return.

    python -m experiments.mmp_identity_check --write REF.npz      # on the reference code
    python -m experiments.mmp_identity_check --compare REF.npz    # after a change

The inputs: the six gridworld rows of ``experiments.bench --only learners`` (seed 0, 10
trajectories of 50 steps, the feature scale computed in the run); one 20-step demonstration
of each driving style on racetrack-1 with the rich basis (as ``--only styles``); and the
learn stage of ``apprentice race`` (racetrack-1, one demonstration, its demonstration-aware
estimated model, loaded from the model cache of ``$APPRENTICE_CACHE_DIR``). For each run it
keeps the weights, the policy (and its Q values), the rho chosen, the number of exact plans
and of DCA iterations, and the agreement of every rho tried. ``--compare`` fails (exit 1)
when a weight differs by more than 1e-9, a count or a choice differs at all, or the policy
differs in a state other than an exact tie: a state whose old and new actions have the same
Q value (to 1e-9 of the value scale) under the weights, where the greedy plan's choice is
decided by rounding (several wall-bound racetrack actions lead to equally valued cells). It
prints the CPU seconds of every run beside the reference's and the tied states that differ.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

TOL = 1e-9
GRID_ROWS = ((16, 16), (16, 64), (16, 256), (24, 64), (24, 144), (24, 576))
PARTS = ("grid", "styles", "race")


class _Captured(Exception):
    """Stops a race once its learn stage's inputs are known."""


def _race_inputs():
    """The learn stage's (mdp, demonstrated pairs) of ``apprentice race --episodes 1 --no-compare``."""
    from experiments.mujoco import job

    seen = {}

    def capture(cfg, chosen, mdp, shown, ctx, stages):
        seen["mdp"], seen["demos"] = mdp, shown.pairs
        raise _Captured

    original = job._learn
    job._learn = capture
    try:
        with tempfile.TemporaryDirectory() as tmp:
            cfg = job.RaceConfig(episodes=1, compare=False, jobs=1, rerun=Path(tmp) / "race.rrd")
            try:
                job.run_race(cfg)
            except _Captured:
                pass
    finally:
        job._learn = original
    return seen["mdp"], seen["demos"]


def cases(parts):
    """(name, mdp, demos) of every input, built lazily per part."""
    import learning
    from learning.domains import gridworld

    if "grid" in parts:
        for size, regions in GRID_ROWS:
            d = gridworld(size, regions, seed=0)
            expert = learning.plan(d.mdp, d.weights)
            yield f"grid{size}x{size}/{regions}", d.mdp, learning.sample_trajectories(d.mdp, expert, 10, 50, seed=10_000)
    if "styles" in parts:
        import models
        from experiments.styles.demonstrator import style_domain, style_plan
        from learning.domains.racetrack import racetrack
        from learning.domains.racetrack_styles import load_style, style_names

        base = racetrack(models.load_track("racetrack-1"))
        for name in style_names():
            dom = style_domain(base, load_style(name))
            yield f"style-{name}", dom.mdp, learning.sample_trajectories(dom.mdp, style_plan(dom), 1, 20, seed=0)
    if "race" in parts:
        mdp, demos = _race_inputs()
        yield "race", mdp, demos


def run(parts) -> dict[str, np.ndarray]:
    import learning
    from learning import margin

    out = {}
    for name, mdp, demos in cases(parts):
        for key, learner in (("boot", learning.bootstrapped_mmp), ("mc", learning.mmp)):
            margin._SCALES.clear()
            margin._SCALES_BY_CONTENT.clear()
            c0 = time.process_time()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", learning.TrustWarning)
                res = learner(mdp, demos)
            cpu = time.process_time() - c0
            tag = f"{name}/{key}"
            out[f"{tag}/weights"] = np.asarray(res.weights, dtype=float)
            out[f"{tag}/policy"] = np.asarray(res.policy, dtype=float)
            out[f"{tag}/Q"] = learning.solve(mdp, res.weights).Q
            out[f"{tag}/counts"] = np.array([res.info["rho"], res.info["plans"], res.iterations, len(res.info["path"])],
                                            dtype=float)
            out[f"{tag}/agreements"] = np.array([p["agreement"] for p in res.info["path"]], dtype=float)
            out[f"{tag}/cpu"] = np.array(cpu)
            print(f"{tag}: rho {res.info['rho']:g}, {res.info['plans']} plans, {res.iterations} iterations, "
                  f"{cpu:.3f} s CPU", flush=True)
    return out


def _tied(ref: dict, new: dict, key: str) -> tuple[int, bool]:
    """(states whose policy rows differ, whether all of them are exact ties of Q)."""
    old, value = ref[key], new[key]
    states = np.flatnonzero(np.abs(old - value).max(axis=1) > TOL)
    Q = ref.get(key[:-len("policy")] + "Q", new[key[:-len("policy")] + "Q"])
    a_old, a_new = old[states].argmax(axis=1), value[states].argmax(axis=1)
    gap = np.abs(Q[states, a_old] - Q[states, a_new])
    return states.size, bool(np.all(gap <= TOL * max(1.0, float(np.abs(Q).max()))))


def compare(ref: dict, new: dict) -> tuple[list[str], list[str]]:
    """(the differences beyond TOL, counts and choices: any difference; the policy rows that
    differ only at exact ties of Q)."""
    bad, ties = [], []
    for key, value in new.items():
        if key.endswith("/cpu") or key.endswith("/Q"):
            continue
        if key not in ref:
            bad.append(f"{key}: not in the reference")
            continue
        old = ref[key]
        if old.shape != value.shape:
            bad.append(f"{key}: shape {value.shape} against {old.shape}")
        elif key.endswith("/counts"):
            if not np.array_equal(old, value):
                bad.append(f"{key}: {value.tolist()} against {old.tolist()}")
        elif key.endswith("/policy") and float(np.max(np.abs(old - value))) > TOL:
            n, tied = _tied(ref, new, key)
            (ties if tied else bad).append(f"{key}: {n} states differ" + (", all exact ties of Q" if tied else ""))
        else:
            diff = float(np.max(np.abs(old - value))) if value.size else 0.0
            if diff > TOL:
                bad.append(f"{key}: max |difference| {diff:.3g}")
    return bad, ties


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.mmp_identity_check", description=__doc__.split("\n\n")[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", type=Path, help="store the outputs in this .npz")
    g.add_argument("--compare", type=Path, help="compare the outputs with this .npz")
    p.add_argument("--only", choices=PARTS, action="append", help="run only these inputs (repeatable)")
    args = p.parse_args(argv)

    parts = tuple(args.only or PARTS)
    new = run(parts)
    if args.write:
        tmp = args.write.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, **new)
        tmp.replace(args.write)
        print(f"wrote {args.write}")
        return 0
    with np.load(args.compare) as f:
        ref = {k: f[k] for k in f.files}
    print("run | reference CPU s | this CPU s")
    for key in new:
        if key.endswith("/cpu") and key in ref:
            print(f"{key[:-4]} | {float(ref[key]):.3f} | {float(new[key]):.3f}")
    bad, ties = compare(ref, new)
    diffs = [float(np.max(np.abs(ref[k] - v))) for k, v in new.items() if k.endswith("/weights") and k in ref
             and ref[k].shape == v.shape]
    print(f"largest |weight difference|: {max(diffs, default=0.0):.3g}")
    for line in ties:
        print("TIE:", line)
    for line in bad:
        print("DIFFERS:", line)
    print(("identical within 1e-9 (counts equal" + (", policies up to exact ties)" if ties else ")"))
          if not bad else f"{len(bad)} differences")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
