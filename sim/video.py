"""An MP4 of one episode, rendered at every physics step (for users without Rerun).

gymnasium's ``RecordVideo`` works on the env too (one frame per decision step, at
``metadata["render_fps"]``); this writer renders every physics frame of every step, so
the car moves smoothly, and plays the episode ``speedup`` times faster than simulated
time.  The file is written to a temporary path and renamed into place.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .files import publish


def record_episode(env, controller: Callable[[np.ndarray], Any], path: str | Path, *, seed: int = 0,
                   options: dict | None = None, speedup: float = 2.0) -> dict[str, Any]:
    """Drive one episode of ``controller`` in ``env`` (``render_mode="rgb_array"``) into ``path`` (.mp4).

    Returns ``{"path", "frames", "fps", "steps", "return"}``.
    """
    from moviepy import ImageSequenceClip  # an optional heavy import: only for videos

    base = getattr(env, "unwrapped", env)
    if base.render_mode != "rgb_array":
        raise ValueError(f"record_episode needs an env made with render_mode='rgb_array', got {base.render_mode!r}")
    if speedup <= 0:
        raise ValueError(f"speedup must be > 0, got {speedup}")
    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise ValueError(f"the video file must end in .mp4, got {path}")
    obs, _ = env.reset(seed=seed, options=options)
    if hasattr(controller, "reset"):
        controller.reset(seed)
    frames = [env.render()]
    total, steps, done = 0.0, 0, False
    previous = base.substep_controller
    base.substep_controller = getattr(controller, "substep", None) or previous  # physics-rate controllers, as sim.drive
    try:
        while not done:
            obs, reward, terminated, truncated, _ = env.step(controller(obs))
            frames.extend(base.render_frames())
            total += float(reward)
            steps += 1
            done = terminated or truncated
    finally:
        base.substep_controller = previous
    fps = speedup * base.world.substeps / base.world.decision_period
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(prefix=f".{path.stem}.", suffix=".mp4", dir=path.parent, delete=False) as fh:
        tmp = Path(fh.name)
    try:
        ImageSequenceClip(frames, fps=fps).write_videofile(str(tmp), codec="libx264", audio=False, logger=None)
        publish(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return {"path": path, "frames": len(frames), "fps": fps, "steps": steps, "return": total}
