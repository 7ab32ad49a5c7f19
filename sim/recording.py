"""Rerun recordings of racetrack runs (an ``.rrd`` file; no viewer is spawned).

Entity layout (positions in world metres, scalars in track units):

    /track/road, /track/walls, /track/start, /track/finish   static Boxes3D
    /runs/<label>/<episode>/car                Transform3D, one row per decision step
                                               (the reset state is step 0); the drawn
                                               chassis turns to the direction of motion
    /runs/<label>/<episode>/car/body           static Boxes3D, the car's shape
    /runs/<label>/<episode>/trail              LineStrips3D, the path so far (physics frames)
    /runs/<label>/<episode>/scalars/<name>     Scalars: vx, vy, speed, reward, return
    /runs/<label>/<episode>/events             TextLog: wall_contact / finish
    /runs/<label>/<episode>/discrete/<name>    Scalars: cell (road cell index), action,
                                               state (when a discretiser is given)

Timelines: ``step`` (decision step, a sequence) and ``sim_time`` (simulated seconds).
The file carries a default blueprint: the 3D track view, the continuous time series
(velocity, reward, return), the discrete ones (cell, action, state) and the event log.
Open it with ``rerun runs/drive.rrd``.  The file is written to a temporary path and
renamed into place by ``close()``, so a crashed run leaves no half-written ``.rrd``.
"""

from __future__ import annotations

import os
import tempfile
import uuid
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .world import World

CAR_HALF_SIZE = (0.8, 0.55, 0.35)  # the chassis of models/car.xml, for display
CAR_HEIGHT = 0.45


def default_blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="/", name="track"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/runs", contents="+ /runs/**/scalars/**", name="velocity, reward, return"),
                rrb.TimeSeriesView(origin="/runs", contents="+ /runs/**/discrete/**", name="discrete cell, action, state"),
                rrb.TextLogView(origin="/runs", name="events"),
                row_shares=[3, 2, 1],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class RunLogger:
    """Logs one episode under ``/runs/<label>/<episode>`` (made by ``Recorder.begin_run``)."""

    def __init__(self, recorder: "Recorder", path: str) -> None:
        self.rec = recorder.rec
        self.world = recorder.world
        self.path = path
        self.ret = 0.0
        self.heading = 0.0
        self.trail: list[np.ndarray] = []
        self.rec.log(f"{path}/car/body", rr.Boxes3D(half_sizes=[CAR_HALF_SIZE], colors=[(220, 30, 30)], fill_mode="solid"), static=True)

    def _metres(self, positions_cells: np.ndarray) -> np.ndarray:
        xy = np.atleast_2d(positions_cells)[:, :2] * self.world.cell_size
        return np.column_stack([xy, np.full(len(xy), CAR_HEIGHT)])

    def _time(self, step: int, sim_time: float) -> None:
        self.rec.set_time("step", sequence=int(step))
        self.rec.set_time("sim_time", duration=float(sim_time))

    def log_state(self, *, step: int, sim_time: float, state: np.ndarray, cell=None, discrete_state: int | None = None) -> None:
        """The car pose and velocity scalars at a decision boundary."""
        self._time(step, sim_time)
        p = self._metres(state[:2])[0]
        self.trail.append(p[None])
        speed = float(np.hypot(state[2], state[3]))
        if speed > 0.1:  # the car has no yaw joint: point the drawn chassis along its motion
            self.heading = float(np.arctan2(state[3], state[2]))
        self.rec.log(f"{self.path}/car", rr.Transform3D(
            translation=p, rotation_axis_angle=rr.RotationAxisAngle(axis=(0.0, 0.0, 1.0), radians=self.heading)))
        self.rec.log(f"{self.path}/scalars/vx", rr.Scalars(float(state[2])))
        self.rec.log(f"{self.path}/scalars/vy", rr.Scalars(float(state[3])))
        self.rec.log(f"{self.path}/scalars/speed", rr.Scalars(speed))
        if cell is not None and self.world.track.is_road(*cell):
            self.rec.log(f"{self.path}/discrete/cell", rr.Scalars(float(self.world.track.cell_index(tuple(cell)))))
        if discrete_state is not None and discrete_state >= 0:
            self.rec.log(f"{self.path}/discrete/state", rr.Scalars(float(discrete_state)))

    def log_step(self, *, step: int, sim_time: float, state: np.ndarray, reward: float, events=(),
                 frames: np.ndarray | None = None, frame_times: np.ndarray | None = None, cell=None,
                 action: int | None = None, discrete_state: int | None = None) -> None:
        """One decision step: the action taken, its physics frames, reward and events.

        The action is logged at the time of the step it led to (``step``), as are the
        reward and the events of that step.
        """
        if frames is not None and len(frames):
            self.trail.append(self._metres(frames))
        self.log_state(step=step, sim_time=sim_time, state=state, cell=cell, discrete_state=discrete_state)
        self.ret += float(reward)
        self.rec.log(f"{self.path}/scalars/reward", rr.Scalars(float(reward)))
        self.rec.log(f"{self.path}/scalars/return", rr.Scalars(self.ret))
        self.rec.log(f"{self.path}/trail", rr.LineStrips3D([np.concatenate(self.trail)], colors=[(250, 200, 40)]))
        if action is not None:
            self.rec.log(f"{self.path}/discrete/action", rr.Scalars(float(action)))
        if events:
            level = "WARN" if "wall_contact" in events else "INFO"
            self.rec.log(f"{self.path}/events", rr.TextLog(", ".join(events), level=level))

    def end(self, trajectory=None) -> None:
        """Close the episode (logs a summary line)."""
        if trajectory is not None:
            text = (f"{'finished' if trajectory.finished else 'not finished'} after {trajectory.steps} steps, "
                    f"return {trajectory.total_reward:g}, {trajectory.wall_contacts} wall contacts")
            self.rec.log(f"{self.path}/events", rr.TextLog(text, level="INFO"))


class Recorder:
    """A Rerun recording written to ``path``; several labelled runs per recording.

    Use as a context manager, or call ``close()``: the ``.rrd`` appears at ``path`` only
    then.  ``world`` (optional here, required before the first run) logs the track.
    """

    def __init__(self, path: str | Path, world: World | None = None, *, application_id: str = "apprentice",
                 recording_id: str | None = None) -> None:
        self.path = Path(path)
        if str(path).strip() in ("", ".") or self.path.is_dir():
            raise ValueError(f"recording path {str(path)!r} is a directory, not a file name")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent)
        os.close(fd)
        self._tmp = Path(tmp)
        self.rec = rr.RecordingStream(application_id, recording_id=recording_id or str(uuid.uuid4()))
        self.rec.save(self._tmp, default_blueprint=default_blueprint())
        self.world: World | None = None
        self.runs: list[str] = []
        self._closed = False
        if world is not None:
            self.log_track(world)

    def log_track(self, world: World) -> None:
        """The track as static boxes (once per recording)."""
        if self.world is not None:
            if self.world.track.name != world.track.name:
                raise ValueError("a recording holds one track")
            return
        self.world = world
        cs = world.cell_size

        def boxes(items, color):
            return rr.Boxes3D(centers=[b.centre for b in items], half_sizes=[b.half_size for b in items],
                              colors=[color], fill_mode="solid")

        self.rec.log("/track/road", boxes(world.tiles, (90, 90, 100)), static=True)
        self.rec.log("/track/walls", boxes(world.walls, (190, 50, 40)), static=True)
        for kind, cells, color in (("start", world.track.start_cells, (30, 200, 60)),
                                   ("finish", world.track.finish_cells, (240, 240, 240))):
            centres = [((x + 0.5) * cs, (y + 0.5) * cs, 0.03) for x, y in cells]
            self.rec.log(f"/track/{kind}", rr.Boxes3D(centers=centres, half_sizes=[(cs / 2, cs / 2, 0.02)],
                                                      colors=[color], fill_mode="solid"), static=True)

    def begin_run(self, label: str, episode: int) -> RunLogger:
        """Start logging episode ``episode`` of run ``label`` (``/runs/<label>/<episode>``)."""
        if self.world is None:
            raise ValueError("log_track(world) must come before the first run")
        if self._closed:
            raise ValueError("the recording is closed")
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in label) or "run"
        path = f"/runs/{safe}/{int(episode)}"
        self.runs.append(path)
        return RunLogger(self, path)

    def close(self) -> Path:
        """Flush, finish the file and move it to ``path``."""
        if self._closed:
            return self.path
        try:
            self.rec.flush()
            self.rec.disconnect()  # finishes the file sink (footer included)
            os.replace(self._tmp, self.path)
        except BaseException:
            self.abort()  # still open: abort removes the temporary file
            raise
        self._closed = True
        return self.path

    def abort(self) -> None:
        """Drop the recording (no file at ``path``)."""
        if not self._closed:
            self._closed = True
            try:
                self.rec.disconnect()
            finally:
                self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
