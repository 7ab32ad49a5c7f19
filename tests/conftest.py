"""One BLAS thread for the test run, as the `apprentice` command uses (see experiments/__init__.py)."""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import pytest  # noqa: E402  (after the thread setting, which must precede numpy's import)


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
