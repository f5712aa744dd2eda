"""The World: the simulated MarsYard with the true Rocky 7 in it.  Ground truth stays on this side.

The executive (``rocky7/rover/executive.py``) decides at the rover's control
rate - one motion, one stereo look, one fix per decision - and calls this
object's actuator and sensor API; the world turns each call into simulated
time, true motion, sensor readings and energy:

- **motion** (``drive``): the commanded :class:`~rocky7.hardware.vehicle.Motion` is
  slipped (:class:`~rocky7.world.chassis.SlipModel`), integrated by pymunk at
  the fixed ``PHYSICS_STEP`` (10 ms, i.e. ~80 steps per nominal 25 cm move;
  :class:`~rocky7.world.contact.ContactWorld`) against the rocks the wheels
  cannot climb (a contact stops the motors and is a collision), then the
  rocker-bogie settles on the six wheel contacts along the path
  (:class:`~rocky7.world.chassis.Chassis`) and the first step or high-centring
  limit stops the motion too.  The encoders count the wheels' rotation (slip
  included), the gyro samples the true yaw rate at 100 Hz.
- **sensors** (Table 3, ``rocky7/world/sensors.py``): encoders, rate gyro,
  accelerometers, sun sensor at the mission's local solar time, the lander's
  position fix, the radio beacon, and the stereo pairs rendered from the true
  3-D pose (``rocky7/world/camera.py``).  Every random draw of a run comes from
  the one ``numpy.random.Generator`` the world is given (derived from the run
  seed), in the order the executive asks.
- **power** (``rocky7/hardware/power.py``): every call that takes time is charged to
  the running command's label (``world.label``): 48 W with the motors, 40 W
  without (Table 1), less the solar panel's collection at the sun of that time.
- **ORACLE perception** (``oracle_classification``): hazards from the true
  terrain, only for runs that ask for it (``--perception oracle``).

Fault injection (:class:`FaultInjection`, the ``faults=`` option of the world and
of ``rocky7.harness.run.run_mission``), each active from ``after`` seconds of
simulated time on:

- ``stalled_wheel``: index into ``WHEEL_NAMES``; the wheel's motor does not turn
  (its encoder stops, the vehicle is dragged: more slip and a yaw);
- ``gyro_bias_jump``: [rad/s] a step in the gyro bias;
- ``lander_fix_lost``: the lander never reports a fix;
- ``beacon_lost``: the radio beacon gives nothing;
- ``blind_camera``: ``"front"`` or ``"rear"``: that pair sees only glare (every
  pixel saturated, e.g. the sun in the lens or a dust-covered window).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from rocky7.commands import RockTarget, Settings
from rocky7.hardware.vehicle import Motion, Straight, Vehicle
from rocky7.world.chassis import Chassis, ChassisEvent, SlipModel
from rocky7.world.contact import PHYSICS_STEP, ContactWorld, obstacles_from_rocks
from rocky7.world.sensors import (
    Accelerometers, LanderCamera, RadioBeacon, RateGyro, SensorFaults, SunSensor, WheelEncoders,
)
from rocky7.world.readings import BeaconReading, Fix, Unavailable
from rocky7.hardware.vehicle import body_to_site
from rocky7.hardware.sun import SunModel

ACCEL_SAMPLES = 10  # accelerometer samples averaged per tilt reading (project choice)
SHADING_QUANTUM = 60.0  # [s] the camera renderer's sun is that of the current minute (project choice)


@dataclass(frozen=True)
class FaultInjection:
    """Faults to inject into a run (module docstring); all off by default."""

    stalled_wheel: int | None = None
    gyro_bias_jump: float = 0.0  # [rad/s]
    lander_fix_lost: bool = False
    beacon_lost: bool = False
    blind_camera: str | None = None  # "front" | "rear"
    after: float = 0.0  # [s] simulated time from which the faults are active

    def __post_init__(self) -> None:
        if self.stalled_wheel is not None and not (0 <= int(self.stalled_wheel) < 6):
            raise ValueError(f"stalled_wheel must be 0..5, got {self.stalled_wheel!r}")
        if self.blind_camera not in (None, "front", "rear"):
            raise ValueError(f"blind_camera must be 'front' or 'rear', got {self.blind_camera!r}")
        if not (math.isfinite(self.gyro_bias_jump) and math.isfinite(self.after) and self.after >= 0):
            raise ValueError("gyro_bias_jump and after must be finite, after >= 0")

    @property
    def any(self) -> bool:
        return (self.stalled_wheel is not None or self.gyro_bias_jump != 0.0 or self.lander_fix_lost
                or self.beacon_lost or self.blind_camera is not None)

    def to_dict(self) -> dict[str, Any]:
        return {"stalled_wheel": self.stalled_wheel, "gyro_bias_jump": self.gyro_bias_jump,
                "lander_fix_lost": self.lander_fix_lost, "beacon_lost": self.beacon_lost,
                "blind_camera": self.blind_camera, "after": self.after}

    @classmethod
    def parse(cls, text: str) -> "FaultInjection":
        """From ``"stalled_wheel=1,after=30"``-style text (the CLI's ``--fault``)."""
        kw: dict[str, Any] = {}
        names = {"stalled_wheel", "gyro_bias_jump", "lander_fix_lost", "beacon_lost", "blind_camera", "after"}
        for part in filter(None, (p.strip() for p in text.split(","))):
            k, _, v = part.partition("=")
            k = k.strip()
            if k not in names:
                raise ValueError(f"unknown fault {k!r} (known: {', '.join(sorted(names))})")
            if k in kw:
                raise ValueError(f"{k} is given twice")
            v = v.strip()
            if k == "stalled_wheel":
                try:
                    kw[k] = int(v)
                except ValueError:
                    raise ValueError(f"stalled_wheel must be 0..5, got {v[:40]!r}") from None
            elif k in ("gyro_bias_jump", "after"):
                try:
                    kw[k] = float(v)
                except ValueError:
                    raise ValueError(f"{k} must be a number ({'rad/s' if k == 'gyro_bias_jump' else 's'}), "
                                     f"got {v[:40]!r}") from None
            elif k == "blind_camera":
                kw[k] = v or "front"
            elif v.lower() in ("", "1", "true", "yes"):
                kw[k] = True
            elif v.lower() in ("0", "false", "no"):
                kw[k] = False
            else:  # was quietly False: lander_fix_lost=on injected nothing
                raise ValueError(f"{k} takes no value, or one of 1, true, yes, 0, false, no; got {v[:40]!r}")
        return cls(**kw)


@dataclass(frozen=True)
class TrueState:
    """The true vehicle: planar pose [m, m, rad], body height [m], pitch and roll [rad], tilt [rad]."""

    x: float
    y: float
    heading: float
    z: float
    pitch: float
    roll: float

    @property
    def tilt(self) -> float:
        return math.acos(max(-1.0, min(1.0, math.cos(self.pitch) * math.cos(self.roll))))


@dataclass(frozen=True)
class DriveReport:
    """What the rover gets back from one motion: its sensors, and whether the motors ran to the end.

    counts (6,) int64 encoder counters after the motion; gyro_rates (n,) [rad/s] measured at 100 Hz
    during it; completed False when a contact, a step or high-centring stopped the motors (``reason``);
    events the world's record of it (collisions etc., for the event log); duration [s]."""

    counts: np.ndarray
    gyro_rates: np.ndarray
    completed: bool
    reason: str | None
    events: list[ChassisEvent]
    duration: float
    stalled: tuple[str, ...] = ()  # a contact's parts whose motor controllers stalled first: the wheels (WHEEL_NAMES)
    # against the rock (each wheel has its own LM629 controller, Table 3), "chassis" when the body met it


class World:
    """The simulated site and the true vehicle (module docstring)."""

    def __init__(self, terrain: Any, settings: Settings, rng: np.random.Generator, *,
                 faults: FaultInjection | None = None, vehicle: Vehicle | None = None,
                 slip: SlipModel | None = None, physics_step: float = PHYSICS_STEP,
                 sun: SunModel | None = None) -> None:
        from rocky7.hardware.power import PowerSystem

        self.terrain = terrain
        self.settings = settings
        self.rng = rng
        self.faults = faults or FaultInjection()
        self.vehicle = vehicle or Vehicle()
        self.sun = sun or SunModel()
        self.chassis = Chassis(terrain.height_at, self.vehicle, slip or SlipModel())
        self.contact = ContactWorld(obstacles_from_rocks(terrain.rocks), self.vehicle, physics_step)
        self.encoders = WheelEncoders()
        self.gyro = RateGyro(rng)
        self.accel = Accelerometers(rng)
        self.sun_sensor_device = SunSensor(rng, self.sun)
        self.lander_camera = LanderCamera(tuple(settings.lander))
        self.beacon_device = RadioBeacon(tuple(settings.lander))
        self.power = PowerSystem(sun=self.sun)
        self.time = 0.0  # [s] since the mission started
        self.label = "start"  # the command the energy is charged to
        self.pose = np.array([settings.start[0], settings.start[1], settings.start_heading], float)
        cp = self.chassis.settle(self.pose[None, :])
        self._z, self._pitch, self._roll = float(cp.z[0]), float(cp.pitch[0]), float(cp.roll[0])
        self.distance = 0.0  # [m] driven by the vehicle centre
        self.collisions = 0
        self.max_tilt = self.truth().tilt
        self.events: list[ChassisEvent] = []
        self.bounds = (0.0, 0.0, float(terrain.width), float(terrain.length))
        self._oracle = None
        self._science: Any = None
        # the operators' designation errors: a child stream of the run's generator (spawning draws nothing from
        # it, so no other draw moves), one (dx, dy) [m] per rock target at its first designation
        self.designation_rng = rng.spawn(1)[0]
        self._designations: dict[Any, tuple[float, float]] = {}

    # -- the science hardware ------------------------------------------------------------------------------
    @property
    def science(self) -> Any:
        """The arm's end effector, the spectrometer and the seismometer in this world
        (:class:`rocky7.world.science.ScienceWorld`: GROUND TRUTH, with the record the judge reads), made on
        first use."""
        if self._science is None:
            from rocky7.world.science import ScienceActuators, ScienceWorld

            self._science = ScienceWorld(self.terrain, sun=self.sun, lander=tuple(self.settings.lander))
            self._instruments = ScienceActuators(self._science, self.world_from_rover)
        return self._science

    @property
    def has_science(self) -> bool:
        """Whether a science operation has used the science hardware yet."""
        return self._science is not None

    @property
    def instruments(self) -> Any:
        """What the rover commands of the science hardware (:class:`rocky7.world.science.ScienceActuators`):
        joint angles, a dig depth, a release in; what it could measure or see out; the true pose used inside."""
        self.science
        return self._instruments

    # -- clock, power -----------------------------------------------------------------------------------
    @property
    def local_solar_time(self) -> float:
        """[s] after local midnight: the mission's ``time`` setting plus the time elapsed."""
        return float(self.settings.local_time) + self.time

    @property
    def energy_used_Wh(self) -> float:
        return self.power.energy_used / 3600.0

    def _spend(self, duration: float, motors_on: bool) -> None:
        if duration <= 0:
            return
        self.power.consume(self.label, duration, motors_on, self.local_solar_time, self.pose[2], self._pitch,
                           self._roll)
        self.time += duration

    def idle(self, duration: float, what: str = "", motors_on: bool = False) -> None:
        """Let ``duration`` [s] pass standing still (``motors_on`` for the arm, panel or steering)."""
        if duration < 0 or not math.isfinite(duration):
            raise ValueError(f"duration must be finite and >= 0, got {duration}")
        self._spend(float(duration), motors_on)

    def set_panel(self, track: bool, tilt: float | None = None) -> None:
        self.power.track_sun = bool(track)
        if not track and tilt is not None:
            lim = self.power.panel.tilt_limit if self.power.panel is not None else math.pi / 2
            self.power.tilt = float(np.clip(tilt, -lim, lim))

    def _sensor_faults(self) -> SensorFaults | None:
        f = self.faults
        if not f.any or self.time < f.after:
            return None
        return SensorFaults(f.stalled_wheel, f.gyro_bias_jump, f.lander_fix_lost, f.beacon_lost, False)

    # -- truth ------------------------------------------------------------------------------------------------
    def truth(self) -> TrueState:
        return TrueState(float(self.pose[0]), float(self.pose[1]), float(self.pose[2]), self._z, self._pitch,
                         self._roll)

    def true_xy(self) -> tuple[float, float]:
        return float(self.pose[0]), float(self.pose[1])

    def world_from_rover(self) -> np.ndarray:
        """(4, 4) the true 3-D pose of the rover frame (origin on the ground under the vehicle centre)."""
        T = np.eye(4)
        T[:3, :3] = body_to_site(float(self.pose[2]), self._pitch, self._roll)
        T[:3, 3] = (self.pose[0], self.pose[1], self._z)
        return T

    def designation(self, target: Any) -> Any:
        """The operators' designation of a target (:class:`rocky7.world.readings.Designation`): for a
        ``RockTarget`` the rock they pick in the lander's images (``rocky7.world.science.designate``), its
        position as the lander's stereo measures it -- the true centre moved along the line of sight from the
        lander's camera by the range error of :func:`rocky7.world.science.designation_sigma`, drawn once per
        target from this run's designation stream -- its size and height; None when there is none.  A
        ``PointTarget`` is the mission's own point (already the lander stereo's estimate when planned in the
        browser)."""
        from rocky7.commands import RockTarget
        from rocky7.world.science import designate, designation_error

        d = designate(self.terrain, target)
        if d is None or not isinstance(target, RockTarget):
            return d
        if target not in self._designations:
            self._designations[target] = designation_error(d, tuple(self.settings.lander), self.terrain,
                                                           self.designation_rng)
        dx, dy = self._designations[target]
        return replace(d, x=d.x + dx, y=d.y + dy)

    def designate_rock(self, target: RockTarget) -> tuple[float, float, float] | None:
        """(x, y, diameter) [m] of the rock a ``RockTarget`` names, as designated (:meth:`designation`)."""
        d = self.designation(target)
        return None if d is None else (float(d.x), float(d.y), float(d.diameter))

    # -- actuators ----------------------------------------------------------------------------------------------
    def drive(self, motion: Motion) -> DriveReport:
        """Execute one commanded motion (module docstring); time, distance, energy and sensors advance."""
        sf = self._sensor_faults()
        stalled = sf.stalled_wheel if sf is not None else None
        r = self.chassis.drive(self.pose, motion, self.rng, contact=self.contact, stalled_wheel=stalled)
        d = np.diff(r.poses[:, :2], axis=0)
        self.distance += float(np.sum(np.hypot(d[:, 0], d[:, 1])))
        self.pose = np.array(r.final, float)
        self.pose[2] = float((self.pose[2] + math.pi) % (2 * math.pi) - math.pi)
        self._z, self._pitch, self._roll = float(r.chassis.z[-1]), float(r.chassis.pitch[-1]), \
            float(r.chassis.roll[-1])
        tilts = np.arccos(np.clip(np.cos(r.chassis.pitch) * np.cos(r.chassis.roll), -1.0, 1.0))
        self.max_tilt = max(self.max_tilt, float(tilts.max()) if tilts.size else 0.0)
        self.encoders.rotate(r.wheel_rolling, sf)
        rates = self.gyro.measure(r.yaw_rates, sf)
        # the motors ran for the commanded duration when stopped early they stop at the event
        self._spend(r.duration, True)
        for ev in r.events:
            if ev.kind == "collision":
                self.collisions += 1
        self.events.extend(r.events)
        reason = None
        if not r.completed and r.events:
            e = r.events[-1]
            reason = f"{e.kind}: {e.detail}"
        stalled: tuple[str, ...] = ()
        if not r.completed and r.events and r.events[-1].kind == "collision":
            stalled = r.events[-1].touching
        return DriveReport(self.encoders.counts(), rates, r.completed, reason, list(r.events), r.duration, stalled)

    # -- sensors ---------------------------------------------------------------------------------------------------
    @property
    def metres_per_tick(self) -> float:
        return self.encoders.metres_per_tick

    def encoder_counts(self) -> np.ndarray:
        return self.encoders.counts()

    def gyro_still(self, duration: float) -> np.ndarray:
        """(n,) gyro rates [rad/s] at 100 Hz over ``duration`` [s] standing still (time passes)."""
        n = int(round(duration * self.gyro.model.rate_hz))
        rates = self.gyro.measure(np.zeros(n), self._sensor_faults())
        self._spend(n / self.gyro.model.rate_hz, False)
        return rates

    def accelerometers(self, n: int = ACCEL_SAMPLES) -> np.ndarray:
        """(n, 3) body-frame specific force [m/s^2] standing still."""
        return self.accel.measure(self._pitch, self._roll, n)

    def sun_sensor(self) -> np.ndarray | Unavailable:
        return self.sun_sensor_device.measure(float(self.pose[2]), self._pitch, self._roll, self.local_solar_time,
                                              self._sensor_faults())

    def lander_fix(self) -> Fix | Unavailable:
        return self.lander_camera.measure(float(self.pose[0]), float(self.pose[1]), self.terrain.height_at,
                                          self.rng, self._sensor_faults())

    def beacon(self) -> BeaconReading | Unavailable:
        return self.beacon_device.measure(float(self.pose[0]), float(self.pose[1]), float(self.pose[2]), self.rng,
                                          self._sensor_faults())

    def stereo_capture(self, end: str):
        """Render the ``end`` pair from the true 3-D pose (``StereoCapture``), or None outside the site.
        A blinded pair (fault) returns saturated images."""
        from rocky7.world.camera import IMAGE_HEIGHT, IMAGE_WIDTH, StereoCapture, capture_stereo, in_site

        x, y = float(self.pose[0]), float(self.pose[1])
        if not in_site(self.terrain, x, y):
            return None
        T = self.world_from_rover()
        f = self.faults
        if f.blind_camera == end and self.time >= f.after:
            glare = np.full((IMAGE_HEIGHT, IMAGE_WIDTH), 255, np.uint8)
            inf = np.full((IMAGE_HEIGHT, IMAGE_WIDTH), np.inf, np.float32)
            return StereoCapture(end, glare, glare.copy(), inf, inf.copy(), T)
        # the shading uses the sun of the minute (it moves 0.25 deg a minute): the renderer then reuses its
        # shaded terrain for every frame of that minute instead of re-shading the whole site per frame
        sun_time = math.floor(self.local_solar_time / SHADING_QUANTUM) * SHADING_QUANTUM
        return capture_stereo(self.terrain, T, end=end, rng=self.rng, sun_time=sun_time,  # type: ignore[arg-type]
                              sun=self.sun)

    def oracle_classification(self, end: str, depth: float | None = None):
        """ORACLE: the hazard classification from the true terrain (``rocky7/world/oracle.py``)."""
        from rocky7.world.oracle import OraclePerception

        if self._oracle is None:
            self._oracle = OraclePerception(self.terrain.height_at, bounds=self.bounds,
                                           obstacles=self.contact.obstacles)
        return self._oracle.classify(float(self.pose[0]), float(self.pose[1]), float(self.pose[2]), end, depth)


__all__ = ["World", "FaultInjection", "TrueState", "DriveReport", "Straight"]
