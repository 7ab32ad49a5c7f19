"""The MuJoCo reproduction's target checks, its bootstrapped-LPAL explanation, the demonstration
benches' finish-or-warn verdicts and the unusual demonstrators, on known answers."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.mujoco import figure
from experiments.mujoco.lpal_failure import LpalCounts, lpal_finding


def _row(method, seed, n, finish, rps, weights="1 0 200"):
    return dict(track="racetrack-1", method=method, label=method, seed=seed, n_trajectories=n, learn_cpu_seconds=1.0,
                reward_per_step=rps, steps_to_finish=25.0, wall_contacts_per_step=0.1, finish_rate=finish,
                predicted_reward_per_step=rps, predicted_finish_rate=finish, weights=weights)


def _expert():
    return dict(_row("expert", "", "", 1.0, 12.0, ""), learn_cpu_seconds="")


def test_targets_name_each_n_that_misses_and_zero_weight_runs():
    boot = figure.BOOT_MMP
    rows = [_row(boot, s, 1, 1.0, 11.9) for s in range(2)]
    rows += [_row(boot, 0, 2, 1.0, 11.9), _row(boot, 1, 2, 0.0, 1.0, "0 0 0")]  # n = 2: one seed stands still
    rows.append(_expert())
    text = "\n".join(figure._targets(figure.summarise(rows), rows[-1], rows))
    assert "| 1 | 2 | 1.000 | 1.00 | met | 0.992 | met |" in text
    assert "| 2 | 2 | 0.500 | 0.00 | NOT met | 0.537 | NOT met |" in text
    assert "NOT met at n = 2." in text
    assert "n = 2 (6.45 per step) not below n = 1 (11.90): NOT met" in text
    assert "No run with w = 0 (to the learners' precision, `learning.mmp.ZERO_REWARD`): NOT met (1 of 4 runs)" in text
    # 1e-8 is the zero reward to the learners' precision, with the model's feature scale
    rows[3]["weights"] = "1e-08 -2e-08 1e-07"
    scale = np.array([1.0, 1.0, 0.04])
    assert "NOT met (1 of 4 runs)" in "\n".join(figure._targets(figure.summarise(rows), rows[-1], rows, "", scale))
    assert "met (0 of 4 runs)" in "\n".join(figure._targets(figure.summarise(rows), rows[-1], rows))


def test_targets_met_when_every_n_finishes_near_the_expert():
    boot = figure.BOOT_MMP
    rows = [_row(boot, s, n, 1.0, 11.5 + 0.1 * n) for s in range(3) for n in (1, 2, 3)] + [_expert()]
    text = "\n".join(figure._targets(figure.summarise(rows), rows[-1], rows))
    assert "* Every n: met." in text and "not below n = 1 (11.60): met;" in text and "(0 of 9 runs)" in text


def test_read_rows_rejects_a_file_that_is_not_a_mujoco_csv(tmp_path):
    bad = tmp_path / "x.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="not a mujoco.csv"):
        figure.read_rows(bad)


def _counts(n, bounds, learned, free=None):
    learned = np.array(learned)
    return LpalCounts(n, np.array(bounds), np.array([0.82, 0.15, 0.035]),
                      {"nonnegative": learned, "free": learned if free is None else np.array(free)},
                      {"nonnegative": -0.47, "free": -0.47})


def test_lpal_finding_reads_the_worst_feature_from_the_counts():
    text = lpal_finding([_counts(1, [0.995, 0.951, 0.036], [0.52, 0.48, 0.0])], "a test model")
    assert "the worst shortfall is the on-road feature's (0.475)" in text
    assert "no policy comes within 0.473 of both" in text
    assert "indifferent to finishing" in text and "reaches the same margin and counts" in text
    # a case where the finish is the worst feature is not explained by the trade-off
    other = lpal_finding([_counts(1, [0.6, 0.5, 0.9], [0.55, 0.45, 0.0], free=[0.5, 0.5, 0.1])], "a test model")
    assert "does not explain every case" in other and "reaches margin" in other


def test_finish_or_warn_counts_silent_failures_by_seed():
    from experiments.bench import bench_demonstrations as b

    rows = [dict(n=1, seed=100, aware_finish=1.0, aware_warnings=[]),
            dict(n=1, seed=101, aware_finish=0.0, aware_warnings=["it earns 2.00 reward per step"]),
            dict(n=10, seed=100, aware_finish=0.5, aware_warnings=[])]
    text = b._finish_or_warn(rows)
    assert "1 demonstration(s): 1/2 seeds finish >= 0.99, 1 warn instead, 0 neither" in text
    assert "10 demonstration(s): 0/1 seeds finish >= 0.99, 0 warn instead, 1 neither (seeds 100)" in text
    assert "(misses)" in text
    assert "(meets)" in b._finish_or_warn(rows[:2])


def test_demonstrators_report_flags_a_silent_case():
    from experiments.bench import bench_demonstrators as b

    base = dict(n=1, demo_finished=1, own_rps=10.0, own_finish=1.0, learned_finish=1.0, weights=None,
                expert_rps=12.0, learn_seconds=1.0, agreement=(0.3, 0.4, 1.0), learner_warned=True)
    rows = [dict(base, demonstrator="a", learned_rps=11.0, warnings=[], verdict="meets"),
            dict(base, demonstrator="b", learned_rps=9.0, warnings=[], verdict="SILENT")]
    text = b._report(rows, 20, 0.0, 0.0)
    assert "1 meet, 0 warn, 1 silent (misses)" in text
    assert "1 meet, 0 warn, 0 silent (meets)" in b._report(rows[:1], 20, 0.0, 0.0)
    assert "| 0.30 / 0.40 / 1.00 | yes |" in text
    assert "action-agreement warning fires on 2/2 cases; the race's trust warning (value agreement) on 0/2" in text


def test_unusual_drivers_finish_and_repeat_with_the_seed():
    import sim
    from experiments.unusual_drivers import NoisyDriver, ZigZagDriver
    from sim.controllers import CenterlineDriver

    env = sim.RacetrackEnv("racetrack-1", action_mode="continuous")
    try:
        for driver in (NoisyDriver(CenterlineDriver(env.track, continuous=True), sigma=0.3), ZigZagDriver(env.track)):
            a, b = (sim.drive(env, driver, episodes=2, seed=5) for _ in range(2))
            assert all(t.finished for t in a)
            assert [t.steps for t in a] == [t.steps for t in b]
            assert np.array_equal(a[0].commands, b[0].commands)
        straight = sim.drive(env, CenterlineDriver(env.track, continuous=True), episodes=1, seed=5)[0]
        weaving = sim.drive(env, ZigZagDriver(env.track), episodes=1, seed=5)[0]
        assert weaving.steps > straight.steps  # the weave costs time: it is not the centerline driver
    finally:
        env.close()
    with pytest.raises(ValueError, match="sigma"):
        NoisyDriver(None, sigma=-1)
    with pytest.raises(ValueError, match="period"):
        ZigZagDriver(env.track, period=0)


def test_paired_difference_between_n_has_a_t_interval():
    boot = figure.BOOT_MMP
    rows = [_row(boot, s, n, 1.0, 12.0 + (0.1 * s if n == 10 else 0.0)) for s in range(4) for n in (1, 10)]
    text = figure._paired(rows, 1, 10)
    # differences 0, 0.1, 0.2, 0.3: mean 0.15, sd 0.129, t(0.975, 3) = 3.182 -> half width 0.205
    assert "paired over 4 seeds: +0.15 per step, 95 % interval [-0.06, +0.36] (includes 0)" in text
    assert figure._paired(rows[:2], 1, 10) == ""
