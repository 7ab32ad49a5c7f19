"""RacetrackEnv's gymnasium conventions: rendering, time limit, ended episodes, info keys."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim
from sim import RacetrackEnv


@pytest.fixture(scope="module")
def world():
    return sim.build_track("tiny")


def test_make_renders_rgb_array_through_the_follow_camera():
    env = gym.make(sim.ENV_ID, track="tiny", render_mode="rgb_array", width=160, height=120)
    assert env.metadata["render_fps"] == 1 and "rgb_array" in env.metadata["render_modes"]
    env.reset(seed=0)
    base = env.unwrapped
    cam = base.world.model.camera("follow").id

    def camera_offset():
        return base._render_data.cam_xpos[cam] - np.append(base.data.qpos, 0.0)

    first = env.render()
    assert first.shape == (120, 160, 3) and first.dtype == np.uint8
    assert first.reshape(-1, 3).std(axis=0).min() > 10  # a scene, not a blank image
    offset = camera_offset()
    for _ in range(3):
        env.step(1)  # accelerate +x
    moved = env.render()
    np.testing.assert_allclose(camera_offset(), offset, atol=1e-9)  # the camera moved with the car
    assert np.abs(first.astype(int) - moved.astype(int)).mean() > 1  # the track moved behind it
    frames = env.unwrapped.render_frames()
    assert len(frames) == env.unwrapped.world.substeps
    env.close()


def test_check_env_passes_with_rgb_array():
    env = gym.make(sim.ENV_ID, track="tiny", render_mode="rgb_array", width=64, height=48)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_registered_time_limit_truncates():
    env = gym.make(sim.ENV_ID, track="tiny")
    assert env.spec.max_episode_steps == sim.MAX_STEPS
    assert env.unwrapped.max_steps is None  # the TimeLimit wrapper does the truncation
    env = gym.make(sim.ENV_ID, track="tiny", max_episode_steps=4)
    env.reset(seed=0)
    results = [env.step(0) for _ in range(4)]
    assert [r[3] for r in results] == [False, False, False, True] and not any(r[2] for r in results)


def test_stepping_an_ended_episode_raises(world):
    env = RacetrackEnv(world=world)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(0)
    fx, fy = world.track.finish_cells[0]
    env.reset(seed=0, options={"state": (fx - 0.5, fy + 0.5, 1.0, 0.0)})
    assert env.step(0)[2]  # terminated at the finish
    with pytest.raises(gym.error.ResetNeeded, match="reset"):
        env.step(0)
    env.reset(seed=0)
    env.step(0)  # a reset starts a new episode


def test_reset_and_step_give_the_same_info_keys(world):
    env = RacetrackEnv(world=world)
    _, info0 = env.reset(seed=0)
    _, _, _, _, info1 = env.step(1)
    assert set(info0) == set(info1)
    assert info0["grip"] == 1.0 and info0["slip"] is False and info0["events"] == ()


def test_bad_render_settings_are_named(world):
    with pytest.raises(ValueError, match="render_mode"):
        RacetrackEnv(world=world, render_mode="depth")
    with pytest.raises(ValueError, match="camera 'top'"):
        RacetrackEnv(world=world, camera="top")
    with pytest.raises(ValueError, match="render size"):
        RacetrackEnv(world=world, width=5000)


def test_record_video_writes_an_mp4(tmp_path):
    pytest.importorskip("moviepy")
    env = gym.make(sim.ENV_ID, track="tiny", render_mode="rgb_array", width=160, height=128, max_episode_steps=5)
    env = gym.wrappers.RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        *_, term, trunc, _ = env.step(1)
        done = term or trunc
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_record_episode_renders_every_physics_step(world, tmp_path):
    pytest.importorskip("moviepy")
    from sim.video import record_episode

    env = RacetrackEnv(world=world, max_steps=3, render_mode="rgb_array", width=96, height=64)
    clip = record_episode(env, lambda obs: 1, tmp_path / "ep.mp4", seed=0)
    assert clip["steps"] == 3 and clip["frames"] == 1 + 3 * world.substeps
    assert clip["path"].stat().st_size > 500 and not list(tmp_path.glob(".*"))
    with pytest.raises(ValueError, match="rgb_array"):
        record_episode(RacetrackEnv(world=world), lambda obs: 1, tmp_path / "x.mp4")
