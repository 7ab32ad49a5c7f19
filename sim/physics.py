"""The car's dynamics over one decision period: grip, slip events and the drive servos.

Stochastic mechanism (the physical stand-in for the paper's 0.9 / 0.5 success
probabilities): the drive servos' force limit is the tyre grip.  At the start of every
decision period a *slip event* happens with a probability that rises with the car's
speed ``s`` (cells per decision period, at the start of the period)::

    p_slip(s) = p_low + (p_high - p_low) * clip(s - 1, 0, 1)

i.e. ``p_low`` up to the low speed level (1 cell/period), rising linearly to ``p_high``
at the high level (2 cells/period) and above.  During a slip event the grip, and so the
force limit of both drive servos, drops for the whole period to a fraction
``g ~ Uniform(0, slip_grip_max)`` of its normal value (quantised to ``grip_bins`` levels,
because MuJoCo keeps force limits in the model: each level is a model copy, and the
batched rollouts pick the copy per rollout).  With normal grip (8 m/s^2) a one-level
velocity change takes half a period; with little grip it does not complete, and the
velocity ends nearer the old level.  Nothing here fixes discrete outcomes: whether a
command "succeeds" is whatever the physics gives (``abstraction.estimate_model`` measures it).

The draws come from a numpy Generator (the env's seeded ``np_random``, or a seeded
generator for the batched rollouts): two uniforms per decision step, always both, so
the random stream does not depend on the outcome.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Callable

import mujoco
import numpy as np

from .actions import target_levels, velocity_levels
from .errors import SimulationError
from .world import World

# States beyond these are physically impossible for this car: a sign of instability.
MAX_SPEED_MPS = 100.0
# A wall touch is a bumper contact force above this (newtons; 10% of the car's weight).
# An impact gives 5-20 kN and a push against the wall with full grip 8 kN, while a car
# that stopped pushing is eased off the wall by a decaying force that starts below
# ~700 N (contacts are soft at the 0.2 s timestep): that release must not count as
# touching the wall for the next two decision steps.
TOUCH_FORCE = 1000.0


# MuJoCo warnings that mean the physics blew up.
_INSTABILITY_WARNINGS = tuple(int(w) for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
                                              mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADCTRL))


def touching(net_force: np.ndarray) -> np.ndarray | bool:
    """Whether the wall sensor's net force (``(..., 3)``) is a touch."""
    touch = np.abs(np.asarray(net_force)).sum(axis=-1) > TOUCH_FORCE
    return bool(touch) if np.ndim(touch) == 0 else touch


@dataclass(frozen=True)
class SlipModel:
    """Random slip events whose probability rises with speed (see the module docstring)."""

    p_low: float = 0.16
    p_high: float = 0.88
    slip_grip_max: float = 0.4
    grip_bins: int = 16

    def __post_init__(self) -> None:
        if not (0 <= self.p_low <= 1 and 0 <= self.p_high <= 1):
            raise ValueError(f"slip probabilities must be in [0, 1], got {self.p_low}, {self.p_high}")
        if not 0 < self.slip_grip_max <= 1 or self.grip_bins < 1:
            raise ValueError("need 0 < slip_grip_max <= 1 and grip_bins >= 1")

    @property
    def grips(self) -> np.ndarray:
        """Grip factor of each grip index: index 0 is full grip, 1.. are slip levels."""
        slip = (np.arange(self.grip_bins) + 0.5) / self.grip_bins * self.slip_grip_max
        return np.concatenate([[1.0], slip])

    def probability(self, speed: np.ndarray) -> np.ndarray:
        """Slip probability at speeds in cells per decision period."""
        ramp = np.clip(np.asarray(speed, dtype=np.float64) - 1.0, 0.0, 1.0)
        return self.p_low + (self.p_high - self.p_low) * ramp

    def draw(self, rng: np.random.Generator, speeds: np.ndarray) -> np.ndarray:
        """Grip indices for a batch of speeds (``(N,)``), two uniforms per entry."""
        speeds = np.atleast_1d(np.asarray(speeds, dtype=np.float64))
        u = rng.random((speeds.shape[0], 2))
        slipped = u[:, 0] < self.probability(speeds)
        level = 1 + np.minimum((u[:, 1] * self.grip_bins).astype(np.int64), self.grip_bins - 1)
        return np.where(slipped, level, 0)


def physics_model(world: World) -> mujoco.MjModel:
    """The world without what only the eye needs: the same dynamics, fewer geoms per step.

    Drops the world body's visual geoms (ground, road tiles: no contacts, no mass) and
    the start/finish sites, which MuJoCo would otherwise place at every step.  The car,
    walls, actuators and sensors are untouched (the car's visual geoms carry its mass).
    """
    spec = world.spec.copy()
    for geom in list(spec.worldbody.geoms):
        if geom.contype == 0 and geom.conaffinity == 0:
            spec.delete(geom)
    for site in list(spec.worldbody.sites):
        spec.delete(site)
    model = spec.compile()  # the spec carries build_track's servo gains
    if (model.nq, model.nv, model.nu, model.nsensordata) != (world.model.nq, world.model.nv, world.model.nu,
                                                               world.model.nsensordata):
        raise ValueError("the physics model lost a joint, actuator or sensor")
    return model


@dataclass(frozen=True)
class PeriodResult:
    """One decision period simulated in an env's MjData."""

    wall_contact: bool
    finished: bool
    frames: np.ndarray  # (substeps, 4) car state after every physics step, metres and m/s


@dataclass(eq=False)  # identity semantics: used as a cache key
class CarPhysics:
    """A world plus its grip variants: what both the env and the batched rollouts step."""

    world: World
    slip: SlipModel = field(default_factory=SlipModel)

    def __post_init__(self) -> None:
        base = physics_model(self.world)
        nominal = base.actuator_forcerange.copy()
        self.models: list[mujoco.MjModel] = []
        for grip in self.slip.grips:
            m = copy.deepcopy(base)
            m.actuator_forcerange[:] = nominal * grip
            self.models.append(m)
        self.max_accel = float(nominal[0, 1]) / self.world.car_mass

    def settings(self) -> dict[str, float | int | str]:
        """Everything that determines the dynamics: world settings plus the slip model."""
        return {
            **self.world.settings(),
            "p_low": self.slip.p_low,
            "p_high": self.slip.p_high,
            "slip_grip_max": self.slip.slip_grip_max,
            "grip_bins": self.slip.grip_bins,
        }

    @property
    def model(self) -> mujoco.MjModel:
        """The full-grip physics model (for a new MjData; ``world.model`` is for viewers)."""
        return self.models[0]

    def grip(self, index: int) -> float:
        return float(self.slip.grips[index])

    # -- commands ----------------------------------------------------------------------
    def discrete_targets(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Target velocities (m/s, ``(N, 2)``) of discrete actions from track-unit states."""
        states = np.atleast_2d(states)
        levels = velocity_levels(states[:, 2:4])
        return target_levels(levels, np.atleast_1d(actions)) * self.world.geometry.speed_unit

    def continuous_targets(self, targets_cells: np.ndarray) -> np.ndarray:
        """Target velocities in m/s of continuous commands in cells per period (clipped to +-2)."""
        return np.clip(np.atleast_2d(np.asarray(targets_cells, dtype=np.float64)), -2.0, 2.0) * self.world.geometry.speed_unit

    # -- checks ------------------------------------------------------------------------
    def check_frames(self, frames_m: np.ndarray, start_track: np.ndarray, what: str = "") -> None:
        """Raise SimulationError unless every frame is finite, plausible and on the road.

        ``frames_m``: ``(N, substeps, 4)`` metric states; ``start_track``: ``(N, 4)``.
        """
        geo = self.world.geometry
        finite = np.isfinite(frames_m).all(axis=(1, 2))
        fast = (np.abs(np.nan_to_num(frames_m[..., 2:4], nan=0.0)) > MAX_SPEED_MPS).any(axis=(1, 2))
        on_road = geo.on_road_track(np.nan_to_num(frames_m[..., :2]) / geo.cell_size).all(axis=1)
        bad = ~finite | fast | ~on_road
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            reason = ("non-finite state" if not finite[i] else
                      f"speed above {MAX_SPEED_MPS} m/s" if fast[i] else "the car centre left the road (through a wall)")
            raise SimulationError(f"unstable simulation{what}: {reason}", start_track[i])

    # -- one env period ----------------------------------------------------------------
    def simulate_period(self, data: mujoco.MjData, target_mps: np.ndarray, grip_index: int,
                        start_track: np.ndarray, control: Callable[[int, np.ndarray], np.ndarray] | None = None
                        ) -> PeriodResult:
        """Step ``data`` through one decision period with the servo targets held fixed.

        The same computation as the batched rollouts (``sim.rollout``): ``mj_step`` with
        the grip variant's model, the wall sensor read after every step and the finish
        tested on the car centre after every step. ``control(k, state_m)``, if given, sets
        the servo targets (m/s) before physics step k >= 1 from the metric state after step
        k - 1 (a controller at the physics rate; step 0 uses ``target_mps``).
        """
        model = self.models[grip_index]
        world = self.world
        substeps = world.substeps
        frames = np.empty((substeps, 4))
        contact = False
        adr = world.wall_sensor
        warnings = data.warning
        bad_before = sum(int(warnings[w].number) for w in _INSTABILITY_WARNINGS)
        data.ctrl[:] = target_mps
        sensor = data.sensordata
        for k in range(substeps):
            if control is not None and k > 0:
                data.ctrl[:] = control(k, frames[k - 1])
            mujoco.mj_step(model, data)
            # Plain float arithmetic: this loop is the env's hot path.
            if not contact and abs(sensor[adr]) + abs(sensor[adr + 1]) + abs(sensor[adr + 2]) > TOUCH_FORCE:
                contact = True
            frames[k, :2] = data.qpos
            frames[k, 2:] = data.qvel
        if sum(int(warnings[w].number) for w in _INSTABILITY_WARNINGS) > bad_before:
            names = ", ".join(mujoco.mjtWarning(w).name for w in _INSTABILITY_WARNINGS if warnings[w].number)
            raise SimulationError(f"MuJoCo warning ({names}) during the decision step", start_track)
        self.check_frames(frames[None], np.atleast_2d(start_track))
        finished = bool(world.geometry.in_finish_track(frames[:, :2] / world.cell_size).any())
        return PeriodResult(wall_contact=contact, finished=finished, frames=frames)
