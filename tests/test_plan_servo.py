"""PlanServo: a discrete plan tracked with continuous commands at every physics step."""

import numpy as np
import pytest

import abstraction
import sim
from sim.actions import target_levels, velocity_levels
from sim.controllers import PlanServo, PlanTracker


class _Counting(PlanServo):
    calls: list

    def substep(self, k, state):
        self.calls.append(k)
        return super().substep(k, state)


def test_commands_every_physics_step_and_drives_the_plan(tiny_plan):
    env, disc, plan = tiny_plan
    servo = _Counting(plan, disc)
    servo.calls = []
    trajs = sim.drive(env, servo, episodes=3, seed=0, discretizer=disc)
    assert all(t.finished for t in trajs)
    steps = sum(t.steps for t in trajs)
    substeps = env.world.substeps
    assert servo.calls == [k for _ in range(steps) for k in range(1, substeps)]
    assert env.substep_controller is None  # drive leaves the env as it found it
    # the decision-time command still names the plan's action
    pairs = abstraction.discretize_demonstrations(trajs, disc)
    greedy = np.argmax(plan, axis=1)
    lv = [(velocity_levels(np.array(disc.states.velocity_of(s))), a, greedy[s]) for d in pairs for s, a in d]
    assert np.mean([np.array_equal(target_levels(v, a), target_levels(v, g)) for v, a, g in lv]) == 1.0


def test_starts_like_the_period_tracker_then_drives_otherwise(tiny_plan):
    env, disc, plan = tiny_plan
    servo = sim.drive(env, PlanServo(plan, disc), episodes=1, seed=3, discretizer=disc)[0]
    period = sim.drive(env, PlanTracker(plan, disc), episodes=1, seed=3, discretizer=disc)[0]
    # the same first command, so the same first physics step; the servo then re-commands
    np.testing.assert_allclose(servo.commands[0], period.commands[0])
    np.testing.assert_allclose(servo.frame_states[0], period.frame_states[0])
    n = min(len(servo.frame_states), len(period.frame_states))
    assert not np.allclose(servo.frame_states[:n], period.frame_states[:n])


def test_needs_a_continuous_env_and_a_decision_first(tiny_plan):
    _, disc, plan = tiny_plan
    with pytest.raises(ValueError, match="continuous-action env"):
        sim.drive(sim.RacetrackEnv("tiny"), PlanServo(plan, disc), episodes=1)
    with pytest.raises(RuntimeError, match="before a decision-time command"):
        PlanServo(plan, disc).substep(1, np.zeros(4))
