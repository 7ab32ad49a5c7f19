"""One BLAS thread for the test run, as the `apprentice` command uses: importing ``experiments``
sets it (experiments/__init__.py), and must come before numpy's import."""

import experiments  # noqa: F401

import pytest


@pytest.fixture(scope="module")
def tiny_plan():
    """The tiny track in continuous mode, its discretiser and the paper expert's plan there
    (the plan trackers' tests)."""
    import abstraction
    import learning
    import sim
    from learning.domains.racetrack import racetrack

    env = sim.RacetrackEnv("tiny", action_mode="continuous", max_steps=60)
    disc = abstraction.Discretizer.for_env(env)
    dom = racetrack(env.track)
    return env, disc, learning.plan(dom.mdp, dom.weights)
