"""Rerun recordings of racetrack runs (an ``.rrd`` file; no viewer is spawned).

Entity layout (positions in world metres, scalars in track units):

    /track/road, /track/walls, /track/start, /track/finish   static Boxes3D
    /runs                                      static AnnotationContext: the five actions
    /runs/<label>/<episode>/car                Transform3D at every physics step (the
                                               reset state first); the drawn chassis
                                               turns to the direction of motion
    /runs/<label>/<episode>/car/body           static Boxes3D, the car, in the label's colour
    /runs/<label>/<episode>/car/action         Points3D above the car, class id = the action
    /runs/<label>/<episode>/trail              LineStrips3D, the path so far, the label's colour
    /runs/<label>/<episode>/path               static LineStrips3D, the whole path (at episode end)
    /runs/<label>/<episode>/scalars/<name>     Scalars: vx, vy, speed, reward, return
    /runs/<label>/<episode>/action             StateChange: the action's name
    /runs/<label>/<episode>/events             TextLog: wall_contact / finish, episode summary
    /runs/<label>/<episode>/lookup             TextLog: the discrete state, cell and velocity
                                               level the policy decided in, and its action
    /runs/<label>/<episode>/discrete/<name>    Scalars: cell (road cell index), action,
                                               state (when a discretiser is given)
    /results/table                             TextDocument (Markdown): the results table
    /results/weights/<label>                   BarChart: a learner's reward weights
    /results/value/<label>                     static Boxes3D, a heat map per road cell

Timelines: ``step`` (decision step, a sequence) and ``sim_time`` (simulated seconds,
the default).  ``close()`` sends a blueprint made for the runs the file holds
(``sim.recording_layout``): the 3D track, a comparison of the labels, per-label time
series, the events and the results.  Open it with ``rerun runs/drive.rrd``.  The file
is written to a temporary path and renamed into place by ``close()``, so a crashed run
leaves no half-written ``.rrd``.
"""

from __future__ import annotations

import os
import tempfile
import uuid
from pathlib import Path
from typing import Sequence

import numpy as np
import rerun as rr

from .actions import ACTION_NAMES, velocity_levels
from .files import publish
from .recording_layout import RecordingContents, recording_blueprint, run_path
from .world import World

CAR_HALF_SIZE = (0.8, 0.55, 0.35)  # the chassis of models/car.xml, for display
CAR_HEIGHT = 0.45

# Colours of the labels the project uses; other labels take the palette in order.
LABEL_COLOURS = {
    "expert": (40, 170, 70),
    "demonstration": (40, 120, 230),
    "learned": (245, 150, 20),
    "monte_carlo_mmp": (170, 70, 200),
    "centerline": (240, 210, 40),
}
PALETTE = ((230, 60, 60), (30, 190, 190), (200, 200, 200), (140, 90, 40), (250, 120, 190), (120, 200, 60))
ACTION_COLOURS = ((160, 160, 160), (230, 80, 60), (120, 40, 30), (60, 120, 230), (30, 50, 120))
VX_COLOUR, VY_COLOUR = (90, 180, 250), (250, 110, 110)


HEAT_ANCHORS = np.array([(40, 30, 110), (40, 110, 160), (40, 170, 120), (170, 210, 60), (250, 230, 40)], dtype=float)


def heat_colours(u: np.ndarray) -> np.ndarray:
    """RGB uint8 colours of values in [0, 1] (a viridis-like ramp)."""
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0) * (len(HEAT_ANCHORS) - 1)
    i = np.minimum(u.astype(int), len(HEAT_ANCHORS) - 2)
    f = (u - i)[:, None]
    return ((1 - f) * HEAT_ANCHORS[i] + f * HEAT_ANCHORS[i + 1]).round().astype(np.uint8)


def action_context() -> rr.AnnotationContext:
    """Class descriptions of the five discrete actions (id, name, colour)."""
    return rr.AnnotationContext([rr.ClassDescription(info=rr.AnnotationInfo(id=i, label=name, color=ACTION_COLOURS[i]))
                                 for i, name in enumerate(ACTION_NAMES)])


class RunLogger:
    """Logs one episode under ``/runs/<label>/<episode>`` (made by ``Recorder.begin_run``)."""

    def __init__(self, recorder: "Recorder", label: str, episode: int, colour: tuple[int, int, int]) -> None:
        self.recorder = recorder
        self.world = recorder.world
        self.label, self.episode = label, int(episode)
        self.path = run_path(label, episode)
        self.colour = colour
        self.ret = 0.0
        self.heading = 0.0
        self.trail: list[np.ndarray] = []
        self._decided: tuple | None = None  # (discrete state, cell, velocity level) of the last state logged
        # Scalars and poses are buffered and sent as one column per entity when the episode
        # ends: a row per rr.log call would make thousands of tiny chunks, slow to load.
        self._step, self._t = 0, 0.0
        self._series: dict[str, list[tuple[int, float, float]]] = {}
        self._poses: list[tuple[int, float, np.ndarray, float]] = []
        self._flushed = False
        p = self.path
        self._log(f"{p}/car/body", rr.Boxes3D(half_sizes=[CAR_HALF_SIZE], colors=[colour], fill_mode="solid"), static=True)
        name = f"{label} {episode}"
        for series, c in (("vx", VX_COLOUR), ("vy", VY_COLOUR), ("speed", colour), ("return", colour)):
            self._log(f"{p}/scalars/{series}", rr.SeriesLines(colors=[c], names=[f"{name} {series}"]), static=True)
        self._log(f"{p}/scalars/reward", rr.SeriesPoints(colors=[colour], names=[f"{name} reward"], marker_sizes=[3.0]),
                     static=True)
        for series in ("cell", "state", "action"):
            self._log(f"{p}/discrete/{series}", rr.SeriesPoints(names=[f"{name} {series}"], marker_sizes=[2.0]),
                         static=True)

    def _log(self, entity: str, archetype, static: bool = False) -> None:
        self.recorder.log(entity, archetype, static=static)

    def _metres(self, positions_cells: np.ndarray) -> np.ndarray:
        xy = np.atleast_2d(positions_cells)[:, :2] * self.world.cell_size
        return np.column_stack([xy, np.full(len(xy), CAR_HEIGHT)])

    def _time(self, step: int, sim_time: float) -> None:
        self._step, self._t = int(step), float(sim_time)
        self.recorder.rec.set_time("step", sequence=self._step)
        self.recorder.rec.set_time("sim_time", duration=self._t)

    def _scalar(self, name: str, value: float) -> None:
        self._series.setdefault(f"{self.path}/{name}", []).append((self._step, self._t, float(value)))

    def _pose(self, position_m: np.ndarray, velocity: np.ndarray) -> None:
        if float(np.hypot(velocity[0], velocity[1])) > 0.1:  # no yaw joint: point the chassis along its motion
            self.heading = float(np.arctan2(velocity[1], velocity[0]))
        self._poses.append((self._step, self._t, np.asarray(position_m, dtype=np.float64), self.heading))

    def flush(self) -> None:
        """Send the buffered scalars and poses (``end`` does; the recorder does for open runs)."""
        if self._flushed:
            return
        self._flushed = True
        self.recorder.contents.end_times[self.path] = self._t

        def indexes(steps, times):
            return [rr.TimeColumn("step", sequence=np.asarray(steps, dtype=np.int64)),
                    rr.TimeColumn("sim_time", duration=np.asarray(times, dtype=np.float64))]

        for entity, rows in self._series.items():
            steps, times, values = zip(*rows)
            self.recorder.send_columns(entity, indexes(steps, times), rr.Scalars.columns(scalars=np.asarray(values)))
        if self._poses:
            steps, times, positions, headings = zip(*self._poses)
            half = np.asarray(headings) / 2
            quaternions = np.column_stack([np.zeros_like(half), np.zeros_like(half), np.sin(half), np.cos(half)])
            self.recorder.send_columns(f"{self.path}/car", indexes(steps, times),
                                       rr.Transform3D.columns(translation=np.stack(positions), quaternion=quaternions))

    def log_state(self, *, step: int, sim_time: float, state: np.ndarray, cell=None, discrete_state: int | None = None) -> None:
        """The car pose and velocity scalars at a decision boundary."""
        self._time(step, sim_time)
        p = self._metres(state[:2])[0]
        self.trail.append(p[None])
        self._pose(p, state[2:])
        speed = float(np.hypot(state[2], state[3]))
        self._scalar("scalars/vx", state[2])
        self._scalar("scalars/vy", state[3])
        self._scalar("scalars/speed", speed)
        if cell is not None and self.world.track.is_road(*cell):
            self._scalar("discrete/cell", self.world.track.cell_index(tuple(cell)))
        if discrete_state is not None and discrete_state >= 0:
            self._scalar("discrete/state", discrete_state)
        level = velocity_levels(np.asarray(state[2:4]))
        self._decided = (discrete_state if discrete_state is not None and discrete_state >= 0 else None,
                         tuple(int(c) for c in cell) if cell is not None else None, (int(level[0]), int(level[1])))

    def log_step(self, *, step: int, sim_time: float, state: np.ndarray, reward: float, events=(),
                 frames: np.ndarray | None = None, frame_times: np.ndarray | None = None, cell=None,
                 action: int | None = None, discrete_state: int | None = None) -> None:
        """One decision step: the action taken, the car at each physics frame, reward and events.

        The action is logged at the start of the step (where the policy looked it up),
        the frames at their own simulated times, and the reward, the events and the
        state reached at the end of the step (``step``).
        """
        decided = self._decided
        if action is not None:
            a = int(action)
            self._log(f"{self.path}/action", rr.StateChange(state=[ACTION_NAMES[a]]))
            self._log(f"{self.path}/car/action", rr.Points3D([(0.0, 0.0, 1.0)], class_ids=[a], radii=[0.45]))
            if decided is not None and decided[0] is not None:
                state_text, cell_text, level = decided
                self._log(f"{self.path}/lookup", rr.TextLog(
                    f"state {state_text} (cell {cell_text}, velocity level {level}) -> {ACTION_NAMES[a]}", level="DEBUG"))
        if frames is not None and len(frames):
            frames = np.asarray(frames)
            metres = self._metres(frames)
            times = np.asarray(frame_times) if frame_times is not None and len(frame_times) == len(frames) else None
            # The pose at every physics step: the car moves smoothly on the sim_time timeline.
            for k in range(len(frames) - 1):
                if times is not None:
                    self._t = float(times[k])
                self._pose(metres[k], frames[k, 2:])
            self.trail.append(metres)
        self.log_state(step=step, sim_time=sim_time, state=state, cell=cell, discrete_state=discrete_state)
        self.ret += float(reward)
        self._scalar("scalars/reward", reward)
        self._scalar("scalars/return", self.ret)
        self._log(f"{self.path}/trail", rr.LineStrips3D([np.concatenate(self.trail)], colors=[self.colour], radii=[0.15]))
        if action is not None:
            self._scalar("discrete/action", action)
        if events:
            level = "WARN" if "wall_contact" in events else "INFO"
            self._log(f"{self.path}/events", rr.TextLog(", ".join(events), level=level))

    def end(self, trajectory=None) -> None:
        """Close the episode: the buffered series, the whole path as a static line (visible at
        any time) and a summary."""
        self.flush()
        if self.trail:
            self._log(f"{self.path}/path", rr.LineStrips3D([np.concatenate(self.trail)], colors=[self.colour], radii=[0.12]),
                      static=True)
        if trajectory is not None:
            text = (f"{self.label} {self.episode}: {'finished' if trajectory.finished else 'not finished'} after "
                    f"{trajectory.steps} steps, return {trajectory.total_reward:g}, {trajectory.wall_contacts} wall contacts")
            self._log(f"{self.path}/events", rr.TextLog(text, level="INFO"))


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
        self.world: World | None = None
        self.runs: list[str] = []
        self.contents = RecordingContents()
        self._colours: dict[str, tuple[int, int, int]] = {}
        self._loggers: list[RunLogger] = []
        self._closed = False
        self.rec = None
        # a caller gets no Recorder to abort() if this fails (a SIGTERM while Rerun starts its
        # file sink, on a busy machine), so the temporary file is removed here
        try:
            self.rec = rr.RecordingStream(application_id, recording_id=recording_id or str(uuid.uuid4()))
            self.rec.save(self._tmp)
            self.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            self.log("/runs", action_context(), static=True)
            if world is not None:
                self.log_track(world)
        except BaseException:
            self.abort()
            raise

    def log(self, entity: str, archetype, *, static: bool = False) -> None:
        """``rr.log`` on this recording, noting the entity for the blueprint."""
        self.rec.log(entity, archetype, static=static)
        self.contents.logged.add(entity)

    def send_columns(self, entity: str, indexes, columns) -> None:
        """``rr.send_columns`` on this recording, noting the entity for the blueprint."""
        self.rec.send_columns(entity, indexes=indexes, columns=columns)
        self.contents.logged.add(entity)

    def colour(self, label: str) -> tuple[int, int, int]:
        """The label's colour (fixed for the project's labels, else the next of the palette)."""
        if label not in self._colours:
            others = [c for l, c in self._colours.items() if l not in LABEL_COLOURS]
            self._colours[label] = LABEL_COLOURS.get(label, PALETTE[len(others) % len(PALETTE)])
        return self._colours[label]

    def log_track(self, world: World) -> None:
        """The track as static boxes (once per recording)."""
        if self.world is not None:
            if self.world.track.name != world.track.name:
                raise ValueError("a recording holds one track")
            return
        self.world = world
        cs = world.cell_size
        t = world.track
        self.contents.track_centre = (t.width * cs / 2, t.height * cs / 2)
        self.contents.track_size = (t.width * cs, t.height * cs)

        def boxes(items, color):
            return rr.Boxes3D(centers=[b.centre for b in items], half_sizes=[b.half_size for b in items],
                              colors=[color], fill_mode="solid")

        self.log("/track/road", boxes(world.tiles, (90, 90, 100)), static=True)
        self.log("/track/walls", boxes(world.walls, (190, 50, 40)), static=True)
        for kind, cells, color in (("start", world.track.start_cells, (30, 200, 60)),
                                   ("finish", world.track.finish_cells, (240, 240, 240))):
            centres = [((x + 0.5) * cs, (y + 0.5) * cs, 0.03) for x, y in cells]
            self.log(f"/track/{kind}", rr.Boxes3D(centers=centres, half_sizes=[(cs / 2, cs / 2, 0.02)],
                                                      colors=[color], fill_mode="solid"), static=True)

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError("the recording is closed")

    def begin_run(self, label: str, episode: int) -> RunLogger:
        """Start logging episode ``episode`` of run ``label`` (``/runs/<label>/<episode>``)."""
        if self.world is None:
            raise ValueError("log_track(world) must come before the first run")
        self._check_open()
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in label) or "run"
        logger = RunLogger(self, safe, episode, self.colour(safe))
        self.runs.append(logger.path)
        self._loggers.append(logger)
        self.contents.runs.setdefault(safe, []).append(int(episode))
        return logger

    def log_table(self, markdown: str) -> None:
        """The results table (Markdown) as ``/results/table``."""
        self._check_open()
        self.log("/results/table", rr.TextDocument(markdown, media_type=rr.MediaType.MARKDOWN), static=True)

    def log_weights(self, label: str, weights: Sequence[float], names: Sequence[str] | None = None) -> None:
        """A learner's reward weights as a bar chart ``/results/weights/<label>`` (names in the series)."""
        self._check_open()
        values = np.asarray(weights, dtype=np.float64).ravel()
        if not np.all(np.isfinite(values)):
            raise ValueError(f"weights of {label!r} are not finite: {values}")
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in label) or "weights"
        self.log(f"/results/weights/{safe}", rr.BarChart(values, color=self.colour(safe)), static=True)
        if names is not None and len(names) != len(values):
            raise ValueError(f"{len(names)} weight names for {len(values)} weights")

    def log_cell_values(self, label: str, cells, values, *, what: str = "value") -> None:
        """A heat map on the track: one flat box per road cell ``(x, y)``, coloured by ``values``
        (low dark blue, high yellow), as ``/results/<what>/<label>``."""
        self._check_open()
        if self.world is None:
            raise ValueError("log_track(world) must come before a heat map")
        cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        values = np.asarray(values, dtype=np.float64).ravel()
        if len(cells) != len(values):
            raise ValueError(f"{len(cells)} cells for {len(values)} values")
        finite = np.isfinite(values)
        lo, hi = (values[finite].min(), values[finite].max()) if finite.any() else (0.0, 1.0)
        u = np.where(finite, (values - lo) / (hi - lo if hi > lo else 1.0), 0.0)
        colours = heat_colours(u)
        cs = self.world.cell_size
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in label) or "values"
        self.log(f"/results/{what}/{safe}", rr.Boxes3D(
            centers=np.column_stack([(cells + 0.5) * cs, np.full(len(cells), 0.05)]),
            half_sizes=[(cs / 2 * 0.95, cs / 2 * 0.95, 0.04)], colors=colours, fill_mode="solid",
            labels=[f"{v:.4g}" for v in values], show_labels=False), static=True)

    def blueprint(self):
        """The blueprint ``close()`` sends (see ``sim.recording_layout``)."""
        return recording_blueprint(self.contents)

    def close(self) -> Path:
        """Send the blueprint, flush, finish the file and move it to ``path``."""
        if self._closed:
            return self.path
        for logger in self._loggers:
            logger.flush()  # a run that was never ended still gets its series
        try:
            self.rec.send_blueprint(self.blueprint(), make_active=True, make_default=True)
            self.rec.flush()
            self.rec.disconnect()  # finishes the file sink (footer included)
            publish(self._tmp, self.path)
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
                if self.rec is not None:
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
