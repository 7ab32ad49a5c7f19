"""PlanTracker: a discrete plan driven with continuous commands in MuJoCo."""

import numpy as np
import pytest

import abstraction
import sim
from sim.actions import CONTINUOUS_SCALE, target_levels, velocity_levels
from sim.controllers import PlanTracker


def test_commands_round_to_the_planned_level(tiny_plan):
    env, disc, plan = tiny_plan
    tracker = PlanTracker(plan, disc)
    rng = np.random.default_rng(0)
    obs = disc.sample(rng.integers(0, disc.n_states, 200), rng)
    obs = obs[~disc.states.is_finish_cell[disc.states_of(obs) // 25]]
    for o in obs:
        cmd = tracker(o) * CONTINUOUS_SCALE
        want = target_levels(velocity_levels(o[2:4]), int(np.argmax(plan[disc(o)])))
        np.testing.assert_array_equal(velocity_levels(cmd), want)


def test_drives_the_plan_to_the_finish(tiny_plan):
    env, disc, plan = tiny_plan
    trajs = sim.drive(env, PlanTracker(plan, disc), episodes=3, seed=0, discretizer=disc)
    assert all(t.finished for t in trajs)
    assert trajs[0].commands.ndim == 2  # continuous commands
    pairs = abstraction.discretize_demonstrations(trajs, disc)
    greedy = np.argmax(plan, axis=1)
    target = [(velocity_levels(np.array(disc.states.velocity_of(s))), a, greedy[s]) for d in pairs for s, a in d]
    same = [np.array_equal(target_levels(lv, a), target_levels(lv, g)) for lv, a, g in target]
    assert np.mean(same) == 1.0  # the discretised demonstration aims where the plan aims


def test_bad_plans_are_refused(tiny_plan):
    _, disc, _ = tiny_plan
    with pytest.raises(ValueError, match="one action"):
        PlanTracker(np.array([7]), disc)
    with pytest.raises(ValueError, match="max_correction"):
        PlanTracker(np.zeros(3, dtype=int), disc, max_correction=0.6)
