"""MMP's Eq. 9 margin off the demonstrated states: unvisited_cost 0, 1 and "auto"."""

from types import SimpleNamespace

import numpy as np
import pytest

import learning
from learning import bootstrapped_mmp, mmp, plan, sample_trajectories
from learning.domains import gridworld


def _case(seed=0, n=2, horizon=30):
    d = gridworld(8, 4, seed=seed)
    pE = plan(d.mdp, d.weights)
    return d, pE, sample_trajectories(d.mdp, pE, n, horizon, seed=seed + 1000)


@pytest.mark.filterwarnings("ignore::learning.TrustWarning")
@pytest.mark.parametrize("learner", [bootstrapped_mmp, mmp])
def test_auto_keeps_the_fit_that_agrees_best_with_the_demonstrations(learner):
    d, _, demos = _case()
    fits = {c: learner(d.mdp, demos, unvisited_cost=c) for c in (0.0, 1.0)}
    auto = learner(d.mdp, demos, unvisited_cost="auto")
    agreements = auto.info["unvisited_agreement"]
    chosen = next(p for p in fits[auto.info["unvisited_cost"]].info["path"]
                  if p["rho"] == fits[auto.info["unvisited_cost"]].info["rho"])
    assert agreements[auto.info["unvisited_cost"]] == chosen["agreement"]
    assert agreements[auto.info["unvisited_cost"]] == max(agreements.values())
    for c, f in fits.items():  # each candidate is exactly the fit of that cost alone
        p = next(p for p in f.info["path"] if p["rho"] == f.info["rho"])
        assert agreements[c] == p["agreement"]
    np.testing.assert_array_equal(auto.policy, fits[auto.info["unvisited_cost"]].policy)
    np.testing.assert_array_equal(auto.weights, fits[auto.info["unvisited_cost"]].weights)
    assert auto.info["plans"] == fits[0.0].info["plans"] + fits[1.0].info["plans"] - 1


def test_unvisited_cost_one_charges_every_action_off_the_demonstrations():
    from learning.mdp import empirical_policy
    from learning.mmp import deviation_cost

    d, _, demos = _case()
    _, visited = empirical_policy(d.mdp, demos)
    l0, l1 = deviation_cost(d.mdp, demos, unvisited=0.0), deviation_cost(d.mdp, demos)
    off = np.setdiff1d(np.arange(d.mdp.n_states), visited)
    assert off.size and np.all(l0[off] == 0.0) and np.all(l1[off] == 1.0)
    np.testing.assert_array_equal(l0[visited], l1[visited])


def test_auto_is_checked_before_any_work():
    d, _, demos = _case()
    with pytest.raises(ValueError, match="needs optimizer='dca'"):
        bootstrapped_mmp(d.mdp, demos, unvisited_cost="auto", optimizer="subgradient")
    with pytest.raises(ValueError, match="a number or 'auto'"):
        mmp(d.mdp, demos, unvisited_cost="sometimes")


def test_auto_learns_the_cautious_style_from_one_demonstration():
    """Known answer on the discrete racetrack: one 20-step demonstration of the cautious style
    (the first of ``reproduce styles``' seed 0). With no margin off the demonstrated states the
    fit prefers a reward that leads both policies off them (below 0 of the demonstrator when this
    test was written); charging those steps (auto picks 1 here, by agreement alone) recovers the style."""
    import models
    from experiments.styles.demonstrator import style_domain, style_plan
    from experiments.styles.reproduce import DEMO_SEED
    from learning.domains.racetrack import racetrack
    from learning.domains.racetrack_styles import load_style

    dom = style_domain(racetrack(models.load_track("racetrack-1")), load_style("cautious"))
    style = style_plan(dom)
    demos = sample_trajectories(dom.mdp, style, 10, 20, seed=DEMO_SEED)[:1]
    auto = bootstrapped_mmp(dom.mdp, demos, unvisited_cost="auto")
    best = learning.policy_value(dom.mdp, style, dom.weights)
    assert auto.info["unvisited_cost"] == 1.0
    assert auto.info["unvisited_agreement"][1.0] > auto.info["unvisited_agreement"][0.0]
    assert learning.policy_value(dom.mdp, auto.policy, dom.weights) / best >= 0.9


def test_reproduce_styles_passes_the_cost_to_the_mmp_learners_only():
    from experiments.styles import seed_cache
    from experiments.registry import learner_options

    assert learner_options("bootstrapped-mmp", "auto") == {"unvisited_cost": "auto"}
    assert learner_options("mmp", "1") == {"unvisited_cost": 1.0}
    assert learner_options("bootstrapped-maxent-irl", "1") == {}
    assert learner_options("mmp", None) == {}
    args = SimpleNamespace(track="racetrack-1", methods=["mmp"], demo_length=None, unvisited_cost=None)
    plain = seed_cache.options_tag(args, "racetrack", [1])
    assert seed_cache.options_tag(SimpleNamespace(**{**vars(args), "unvisited_cost": "1"}), "racetrack", [1]) != plain


def _styles_csv(path, ratios, *, method="bootstrapped-mmp", warnings=0):
    from experiments.output import csv_text
    from experiments.styles.reproduce import FIELDS

    rows = [{"setting": "mujoco", "style": "racer", "method": method, "n": 1, "seed": s, "ratio": r, "value": 1.0,
             "demonstrator_value": 1.0, "feature_distance": 0.0, "learn_seconds": 1.0, "learn_cpu_seconds": 1.0,
             "finish_rate": 1.0 if r > 0.5 else 0.0, "fit_p_value": float("nan"), "trust_warnings": warnings,
             "race_warnings": 0, "trust_reasons": ""} for s, r in enumerate(ratios)]
    path.write_text("# a test\n" + csv_text(rows, FIELDS))
    return path


def test_option_ablation_pairs_the_variant_with_the_default_by_seed(tmp_path, capsys):
    from experiments.styles.option_ablation import main

    base = _styles_csv(tmp_path / "base.csv", [0.2, 0.4, 0.3], warnings=1)
    var = _styles_csv(tmp_path / "var.csv", [0.9, 1.0, 0.95, 0.7])  # seed 3 has no baseline: left out
    out = tmp_path / "ablation.md"
    assert main(["--baseline", str(base), "--variant", str(var), "--option", "--unvisited-cost auto",
                 "--output", str(out)]) == 0
    text = out.read_text()
    assert "| mujoco | racer | 1 | bootstrapped MMP | 3 | 0.300 | 0.950 | +0.700, +0.600, +0.650 | +0.650 [" in text
    assert "| yes | 0.00 / 1.00 | 3 / 0 |" in text
    again = _styles_csv(tmp_path / "again.csv", [0.1])  # another demonstrator's run of seed 0
    assert main(["--baseline", str(base), "--variant", str(var), str(again), "--option", "x"]) == 2
    assert "two runs of mujoco racer bootstrapped-mmp n=1 seed 0" in capsys.readouterr().err
    other = _styles_csv(tmp_path / "other.csv", [0.5], method="mmp")
    assert main(["--baseline", str(other), "--variant", str(var), "--option", "x"]) == 2
    assert "share no" in capsys.readouterr().err


def test_style_fit_diagnostics_take_the_margin_reading_and_refuse_auto():
    import models
    from experiments.styles import basins
    from experiments.styles.demonstrator import style_domain, style_plan
    from learning.domains.racetrack import racetrack
    from learning.domains.racetrack_styles import load_style
    from learning.mdp import empirical_policy

    dom = style_domain(racetrack(models.load_track("tiny")), load_style("cautious"))
    trajs = dom.mdp.check_demonstrations(basins.one_demonstration(dom.mdp, style_plan(dom), 0))
    _, visited = empirical_policy(dom.mdp, trajs)
    off = np.setdiff1d(np.arange(dom.mdp.n_states), visited)
    for given, expected in ((None, 1.0), ("0", 0.0), ("1", 1.0)):
        l = basins._problem(dom.mdp, trajs, given).l.reshape(dom.mdp.n_states, -1)
        assert np.all(l[off] == expected)
    with pytest.raises(SystemExit):
        basins.style_arguments("x", "y", mmp="fit").parse_args(["--unvisited-cost", "auto"])
    assert basins.style_arguments("x", "y", mmp="learner").parse_args(["--unvisited-cost", "auto"]).unvisited_cost == "auto"
