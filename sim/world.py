"""Build the MuJoCo world of a racetrack map with ``mujoco.MjSpec``.

The world: a ground plane, one thin visual tile per run of road cells, a wall box on
the off-road side of every road/off-road border (the map boundary counts as off-road,
so the map is closed), start and finish cells as sites, and the car of
``models/car.xml`` attached at the first start cell.  Only the walls and the car's
bumper collide.

Two cameras: ``follow`` tracks the car from behind and above, ``overview`` looks down
on the whole map (``RacetrackEnv(render_mode="rgb_array", camera=...)`` renders either).

The compiled world can be written as MJCF (``World.save_xml``) and opened with
``python -m mujoco.viewer --mjcf=world.xml``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

import models
from models import Track

from .files import atomic_write_text
from .geometry import TrackGeometry

# Defaults: a 4 m cell, a 1 s decision period (so velocity level 1 = 4 m/s, level 2 =
# 8 m/s) and 5 physics steps of 0.2 s per decision: few steps, because the batched
# rollouts of the model estimation are the hot loop.  A step at top speed (8 m/s per
# axis, 11.3 m/s diagonally) then moves the car further than its 1 m bumper radius, so
# plain contacts would let it cut through a convex wall corner between two steps;
# MuJoCo's speculative contacts (enabled below) predict the impact within the step and
# stop the car on the wall surface instead.  Measured: a head-on hit at 8 m/s
# penetrates the wall by ~0.3 m for one step, then the contact pushes the car back.
CELL_SIZE = 4.0
DECISION_PERIOD = 1.0
SUBSTEPS = 5
WALL_THICKNESS = 0.5
WALL_HEIGHT = 1.0
COLLIDE_BIT = 2  # contype/conaffinity bit shared by walls and the car bumper only

ROAD_RGBA = (0.35, 0.35, 0.38, 1.0)
WALL_RGBA = (0.75, 0.2, 0.15, 1.0)
START_RGBA = (0.1, 0.8, 0.2, 0.6)
FINISH_RGBA = (0.95, 0.95, 0.95, 0.8)
GROUND_RGBA = (0.25, 0.5, 0.2, 1.0)
FOLLOW_CAMERA = "follow"  # behind and above the car, moving with it
OVERVIEW_CAMERA = "overview"  # fixed, the whole map from above
OFFSCREEN_SIZE = (1280, 960)  # the largest image the env can render


@dataclass(frozen=True)
class Box:
    """An axis-aligned box: centre and half-sizes in metres."""

    centre: tuple[float, float, float]
    half_size: tuple[float, float, float]


def wall_boxes(track: Track, cell_size: float, thickness: float = WALL_THICKNESS, height: float = WALL_HEIGHT) -> list[Box]:
    """Wall boxes along every road/off-road border, merged into straight runs.

    Each wall lies wholly on the off-road side of its border, so the road keeps its full
    width; walls of neighbouring borders meet at the cell corners, which closes the
    diagonal gaps between road cells that touch only by a corner.
    """
    road = np.zeros((track.height + 2, track.width + 2), dtype=bool)  # padded: outside = off-road
    road[1:-1, 1:-1] = track.road
    t, h = thickness, height
    boxes: list[Box] = []
    # Horizontal borders (line b between map rows b-1 and b), then vertical ones (the same
    # scan of the transposed map: line a between map columns a-1 and a).
    for horizontal, grid in ((True, road), (False, road.T)):
        for line, start, end, side in _border_runs(grid):
            length = (end - start) * cell_size
            mid = (start + end) / 2 * cell_size
            offset = line * cell_size + side * t / 2
            if horizontal:
                boxes.append(Box((mid, offset, h / 2), (length / 2, t / 2, h / 2)))
            else:
                boxes.append(Box((offset, mid, h / 2), (t / 2, length / 2, h / 2)))
    return boxes


def _border_runs(road: np.ndarray) -> list[tuple[int, int, int, int]]:
    """``(line, start, end, side)`` for every straight run of walls between consecutive rows
    of the padded ``road`` map: cells ``start..end-1`` along the line, ``side`` +1 when the
    off-road cell is on the higher row (the wall sits on the off-road side), -1 otherwise."""
    runs = []
    for line in range(road.shape[0] - 1):
        lower, upper = road[line, 1:-1], road[line + 1, 1:-1]
        sides = np.where(lower != upper, np.where(lower, 1, -1), 0)
        edges = np.flatnonzero(np.diff(np.r_[0, sides, 0]))  # where the side changes: runs' ends
        runs += [(line, int(s), int(e), int(sides[s])) for s, e in zip(edges[:-1], edges[1:]) if sides[s]]
    return runs


def road_tiles(track: Track, cell_size: float) -> list[Box]:
    """Thin visual boxes covering the road, one per horizontal run of road cells."""
    tiles = []
    for y in range(track.height):
        x = 0
        while x < track.width:
            if not track.road[y, x]:
                x += 1
                continue
            x0 = x
            while x < track.width and track.road[y, x]:
                x += 1
            tiles.append(Box(((x0 + x) / 2 * cell_size, (y + 0.5) * cell_size, 0.005), ((x - x0) / 2 * cell_size, cell_size / 2, 0.005)))
    return tiles


@dataclass(eq=False)  # identity semantics: used as a cache key
class World:
    """A compiled racetrack world: the MjSpec, the MjModel and the map geometry.

    ``model`` has ``nq = nv = nu = 2`` (car x, y); ``qpos`` is the car centre in world
    metres, ``ctrl`` the target velocity of the drive servos in m/s, and
    ``sensordata[wall_sensor:wall_sensor + 3]`` the net contact force on the bumper
    (walls are the only thing it touches).
    """

    track: Track
    geometry: TrackGeometry
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    substeps: int
    walls: list[Box]
    tiles: list[Box]
    start_centre: np.ndarray  # metres, the car's attachment point
    wall_sensor: int  # index into sensordata of the 3 net-force values
    car_mass: float  # kg
    bumper_radius: float  # metres: the car centre stays this far from a wall face
    _xml: str | None = field(default=None, repr=False)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def decision_period(self) -> float:
        return self.geometry.decision_period

    @property
    def cell_size(self) -> float:
        return self.geometry.cell_size

    def cell_of(self, position_m: np.ndarray) -> tuple[int, int] | None:
        return self.geometry.cell_of(position_m)

    def cell_centre(self, cell: tuple[int, int]) -> np.ndarray:
        return self.geometry.cell_centre(cell)

    def settings(self) -> dict[str, float | int | str]:
        """The simulator settings that determine the dynamics (a cache key for users)."""
        return {
            "track": self.track.name,
            "map": "\n".join(self.track.lines()),
            "cell_size": self.cell_size,
            "decision_period": self.decision_period,
            "substeps": self.substeps,
            "car_mass": self.car_mass,
            "bumper_radius": self.bumper_radius,
            "servo_kv": float(self.model.actuator_gainprm[0, 0]),
            "force_limit": float(self.model.actuator_forcerange[0, 1]),
            "mujoco": mujoco.__version__,
        }

    def to_xml(self) -> str:
        """The compiled world as MJCF text (openable by ``python -m mujoco.viewer``)."""
        if self._xml is None:
            self._xml = self.spec.to_xml()
        return self._xml

    def save_xml(self, path: str | Path) -> Path:
        """Write the MJCF to ``path`` atomically (temporary file, then rename)."""
        return atomic_write_text(path, self.to_xml())


def build_track(
    track: Track | str,
    *,
    cell_size: float = CELL_SIZE,
    decision_period: float = DECISION_PERIOD,
    substeps: int = SUBSTEPS,
    car_xml: str | Path | None = None,
    servo_ratio: float = 0.8,
) -> World:
    """Build the MuJoCo world of a map (a ``Track`` or a track name / path).

    ``cell_size`` is in metres; the physics timestep is ``decision_period / substeps``.
    The drive servos' gain is set from the timestep: ``kv = servo_ratio * mass / dt``
    (explicit Euler makes the servo dead-beat at 1 and unstable at 2).
    """
    if isinstance(track, (str, Path)):
        track = models.load_track(track)
    if cell_size < 3.0:
        # The car's bumper has a 1 m radius: a narrower cell would not let it pass a
        # one-cell corridor with room to steer.
        raise ValueError(f"cell_size must be >= 3.0 m for the 2 m wide car, got {cell_size}")
    if decision_period <= 0 or substeps < 1:
        raise ValueError(f"need decision_period > 0 and substeps >= 1, got {decision_period}, {substeps}")
    cs = float(cell_size)
    spec = _spec(track, cs, decision_period / substeps)
    tiles, walls = _add_scenery(spec.worldbody, track, cs)
    start = _attach_car(spec, track, cs, car_xml)
    _add_cameras(spec, track, cs)
    model, mass = _compile_with_servos(spec, servo_ratio)
    sensor_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "car/wall_contact")
    if sensor_id < 0:
        raise ValueError("the car model has no 'wall_contact' sensor")
    return World(
        track=track,
        geometry=TrackGeometry(track, cs, float(decision_period)),
        spec=spec,
        model=model,
        substeps=int(substeps),
        walls=walls,
        tiles=tiles,
        start_centre=start,
        wall_sensor=int(model.sensor_adr[sensor_id]),
        car_mass=mass,
        bumper_radius=float(model.geom_size[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "car/bumper"), 0]),
    )


def _spec(track: Track, cs: float, timestep: float) -> mujoco.MjSpec:
    """An empty world with the solver options the rollouts rely on."""
    spec = mujoco.MjSpec()
    spec.modelname = f"racetrack_{track.name}"
    spec.option.timestep = timestep
    # Explicit Euler: with kv * dt / m = 1 the velocity servo is dead-beat; joint damping
    # is integrated implicitly by Euler anyway.
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    # No warm start: a step then depends on (state, control) only, so batched rollouts
    # from a saved state reproduce the env's own stepping bit for bit.  No auto-reset:
    # an instability must surface as NaN/huge values we detect, not as a silent reset.
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_WARMSTART | mujoco.mjtDisableBit.mjDSBL_AUTORESET
    # Speculative contacts: no tunnelling through walls with the large timestep.
    spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SPECULATIVE
    spec.stat.center = [track.width * cs / 2, track.height * cs / 2, 0]
    spec.stat.extent = max(track.width, track.height) * cs
    return spec


def _add_scenery(world, track: Track, cs: float) -> tuple[list[Box], list[Box]]:
    """Light, ground, road tiles, walls, start and finish sites; returns (tiles, walls)."""
    # A directional sun lights the whole map evenly (a spot light at this height lights one patch).
    world.add_light(pos=[track.width * cs / 2, track.height * cs / 2, 40], dir=[0.3, 0.4, -1], diffuse=[0.7, 0.7, 0.7],
                    type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, castshadow=False)
    world.add_geom(
        name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[track.width * cs, track.height * cs, 0.1],
        pos=[track.width * cs / 2, track.height * cs / 2, 0], rgba=GROUND_RGBA, contype=0, conaffinity=0,
    )
    tiles = road_tiles(track, cs)
    for i, tile in enumerate(tiles):
        world.add_geom(name=f"road_{i}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=tile.centre, size=tile.half_size,
                       rgba=ROAD_RGBA, contype=0, conaffinity=0)
    walls = wall_boxes(track, cs)
    for i, wall in enumerate(walls):
        world.add_geom(name=f"wall_{i}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=wall.centre, size=wall.half_size,
                       rgba=WALL_RGBA, contype=COLLIDE_BIT, conaffinity=COLLIDE_BIT, friction=[0.3, 0.005, 0.0001])
    for kind, cells, rgba in (("start", track.start_cells, START_RGBA), ("finish", track.finish_cells, FINISH_RGBA)):
        for x, y in cells:
            world.add_site(name=f"{kind}_{x}_{y}", type=mujoco.mjtGeom.mjGEOM_BOX,
                           pos=[(x + 0.5) * cs, (y + 0.5) * cs, 0.02], size=[cs / 2, cs / 2, 0.01], rgba=rgba)
    return tiles, walls


def _attach_car(spec: mujoco.MjSpec, track: Track, cs: float, car_xml: str | Path | None) -> np.ndarray:
    """Attach the car at the centre of the first start cell; returns that centre (x, y)."""
    start = np.array([(track.start_cells[0][0] + 0.5) * cs, (track.start_cells[0][1] + 0.5) * cs])
    car = mujoco.MjSpec.from_file(str(car_xml or models.CAR_XML))
    frame = spec.worldbody.add_frame(pos=[start[0], start[1], 0.0])
    spec.attach(car, prefix="car/", frame=frame)
    # With ref = the attachment point, qpos of the slide joints is the world position.
    spec.joint("car/x").ref = float(start[0])
    spec.joint("car/y").ref = float(start[1])
    return start


def _add_cameras(spec: mujoco.MjSpec, track: Track, cs: float) -> None:
    """The ``follow`` camera on the car and the ``overview`` camera above the map."""
    spec.visual.global_.offwidth, spec.visual.global_.offheight = OFFSCREEN_SIZE
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    # A tracking camera keeps its offset to the car in world axes (the car has no yaw):
    # 9 m south of it and 7.5 m up, looking north and down at 40 degrees.
    spec.body("car/car").add_camera(name=FOLLOW_CAMERA, mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACK, pos=[0.0, -9.0, 7.5],
                                    xyaxes=[1.0, 0.0, 0.0, 0.0, 0.64, 0.77], fovy=60.0)
    # Straight down from a height at which a 45-degree field of view holds the whole map.
    height = max(track.width * cs, track.height * cs * 4 / 3)
    spec.worldbody.add_camera(name=OVERVIEW_CAMERA, pos=[track.width * cs / 2, track.height * cs / 2, height],
                              xyaxes=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0], fovy=45.0)


def _compile_with_servos(spec: mujoco.MjSpec, servo_ratio: float) -> tuple[mujoco.MjModel, float]:
    """Compile once for the car's mass, set the servo gain ``kv = servo_ratio * mass / dt``,
    compile again and check the car's joints; returns (model, car mass)."""
    model = spec.compile()
    car_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "car/car")
    mass = float(model.body_subtreemass[car_body])
    kv = servo_ratio * mass / spec.option.timestep
    for actuator in spec.actuators:
        # A velocity servo is force = kv * ctrl - kv * qvel: gain and velocity bias.
        actuator.gainprm[0] = kv
        actuator.biasprm[2] = -kv
    model = spec.compile()
    if model.nq != 2 or model.nv != 2 or model.nu != 2:
        raise ValueError(f"the car model must have exactly two slide joints and two actuators (nq={model.nq}, nu={model.nu})")
    return model, mass
