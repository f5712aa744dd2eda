"""Rocky 7's navigation sensors (Table 3): the truth the world knows, turned into what the rover sees.

Each sensor has a documented noise model and draws only from the
``numpy.random.Generator`` it is given.  Numbers that the paper does not
give (it names the parts only) are project choices of the order of the
parts' data sheets, and say so.

Frames: the body-to-site rotation is ``rocky7.hardware.vehicle.body_to_site``,
R = Rz(heading) Ry(-pitch) Rx(roll) (z up, x forward, y left); ``pitch`` > 0 is
nose up, ``roll`` > 0 is left side up.  The readings the rover receives
(``Fix``, ``BeaconReading``) and the rover-side maths on them
(``tilt_from_accel``, ``heading_from_sun``) live on the rover side
(``rocky7/rover/estimation.py``) and are re-exported here.

Fault injection (for tests and the executive's fault runs): :class:`SensorFaults`
- ``stalled_wheel``: that wheel's motor does not turn: its encoder stops counting;
- ``gyro_bias_jump``: a step added to the gyro bias [rad/s];
- ``lander_fix_lost``: the lander's camera never reports a fix;
- ``beacon_lost``, ``sun_sensor_failed``: no reading.
(Blinding a camera belongs to the stereo cameras.)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rocky7.constants import ACCEL_RANGE, GYRO_RANGE, LANDER_FIX_RANGE, MARS_GRAVITY, WHEEL_DIAMETER
from rocky7.hardware.sun import SunModel
from rocky7.hardware.vehicle import body_to_site
from rocky7.world.readings import BeaconReading, Fix, Unavailable

HeightFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass
class SensorFaults:
    stalled_wheel: int | None = None  # index into rocky7.hardware.vehicle.WHEEL_NAMES
    gyro_bias_jump: float = 0.0  # [rad/s] added to the bias from now on
    lander_fix_lost: bool = False
    beacon_lost: bool = False
    sun_sensor_failed: bool = False


# --- wheel encoders -------------------------------------------------------------------------------

ENCODER_COUNTS_PER_MOTOR_REV = 2048  # project choice: 512-line quadrature encoder on the Maxon RE025 (Table 3)
WHEEL_GEAR_RATIO = 150.0  # project choice: 30 cm/s at ~6,600 motor rpm with 13 cm wheels


@dataclass
class WheelEncoders:
    """Six wheel encoders (Table 3: Maxon RE025 motor/encoder on each wheel).

    Model: each counter accumulates floor(wheel rotation / tick) exactly - the encoder measures the
    *wheel's* rotation, so slip (the wheel turning without the ground moving) goes straight into the
    odometry, as the paper warns; no other noise (optical encoders do not miss counts).  A stalled
    wheel does not turn, so its counter stops.
    """

    counts_per_rev: float = ENCODER_COUNTS_PER_MOTOR_REV * WHEEL_GEAR_RATIO
    wheel_diameter: float = WHEEL_DIAMETER  # [m] Table 1
    _angle: np.ndarray = field(default_factory=lambda: np.zeros(6))  # true wheel rotation [rev]

    @property
    def metres_per_tick(self) -> float:
        return math.pi * self.wheel_diameter / self.counts_per_rev

    def rotate(self, rolling: np.ndarray, faults: SensorFaults | None = None) -> None:
        """The wheels turned by ``rolling`` (6,) [m of wheel circumference] since the last call."""
        r = np.asarray(rolling, float).copy()
        if faults is not None and faults.stalled_wheel is not None:
            r[faults.stalled_wheel] = 0.0
        self._angle = self._angle + r / (math.pi * self.wheel_diameter)

    def counts(self) -> np.ndarray:
        """(6,) int64 counter values."""
        return np.floor(self._angle * self.counts_per_rev).astype(np.int64)


# --- rate gyro ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class GyroModel:
    """Yaw rate gyro (Table 3: Systron Donner QRS11, +-100 deg/s).

    measured = clip(true + b(t) + n, +-range), quantised to ``resolution``;
    b(0) ~ N(0, bias_sigma), db = bias_walk * sqrt(dt) * N(0, 1) per sample (rate random walk),
    n ~ N(0, noise_rms) white per sample at ``rate_hz``.
    Values are project choices of the order of the QRS11 data sheet: 0.01 deg/s rms output noise
    (DC-100 Hz), turn-on bias within 0.05 deg/s, short-term bias stability 0.002 deg/s.
    """

    range: float = GYRO_RANGE  # [rad/s] Table 3
    bias_sigma: float = math.radians(0.05)  # [rad/s]
    bias_walk: float = math.radians(0.002)  # [rad/s/sqrt(s)]
    noise_rms: float = math.radians(0.01)  # [rad/s] per sample
    rate_hz: float = 100.0  # [Hz] sampling (project choice)
    resolution: float = GYRO_RANGE / 32768.0  # [rad/s] 16-bit A/D over +-range (project choice: Table 2
    # names the VADC-20 A/D, not its bits; 16 bits keep the step below the noise, so averaging works)


class RateGyro:
    def __init__(self, rng: np.random.Generator, model: GyroModel | None = None) -> None:
        self.model = model or GyroModel()
        self.rng = rng
        self.bias = float(rng.normal(0.0, self.model.bias_sigma))  # [rad/s] true current bias

    def measure(self, true_rates: np.ndarray, faults: SensorFaults | None = None) -> np.ndarray:
        """(n,) measured yaw rates [rad/s] for (n,) true rates sampled at ``rate_hz``; vectorised."""
        m = self.model
        w = np.asarray(true_rates, float)
        dt = 1.0 / m.rate_hz
        walk = np.cumsum(self.rng.normal(0.0, m.bias_walk * math.sqrt(dt), w.shape))
        bias = self.bias + walk
        if w.size:
            self.bias = float(bias[-1])
        jump = faults.gyro_bias_jump if faults is not None else 0.0
        out = w + bias + jump + self.rng.normal(0.0, m.noise_rms, w.shape)
        out = np.clip(out, -m.range, m.range)
        return np.round(out / m.resolution) * m.resolution


# --- accelerometers ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class AccelerometerModel:
    """Three accelerometers on the body axes (Table 3: Lucas Schaevitz LSMP-2, +-2 g).

    measured = clip(R^T (0, 0, g) + a_body + n, +-range), n ~ N(0, noise_rms) per axis; at rest (the
    rover moves at 30 cm/s at most, accelerations are negligible) they give the tilt.  Noise 0.002 g
    rms is a project choice of the order of a servo inclinometer's.
    """

    range: float = ACCEL_RANGE  # [m/s^2] Table 3
    noise_rms: float = 0.002 * 9.80665  # [m/s^2]
    gravity: float = MARS_GRAVITY  # [m/s^2]


class Accelerometers:
    def __init__(self, rng: np.random.Generator, model: AccelerometerModel | None = None) -> None:
        self.model = model or AccelerometerModel()
        self.rng = rng

    def measure(self, pitch: float, roll: float, n: int = 1) -> np.ndarray:
        """(n, 3) specific force [m/s^2] in the body frame, at rest."""
        r = body_to_site(0.0, pitch, roll)
        f = r.T @ np.array([0.0, 0.0, self.model.gravity])
        out = f[None, :] + self.rng.normal(0.0, self.model.noise_rms, (n, 3))
        return np.clip(out, -self.model.range, self.model.range)


# --- sun sensor -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SunSensorModel:
    """The sun position sensor (Table 3: Lockheed Martin WASS prototype): absolute heading (section 3).

    It measures the sun's unit vector in the body frame, each of two angles perturbed by
    N(0, noise); the rover levels it with the accelerometers' tilt and compares its azimuth with the
    ephemeris.  Unavailable (project choices) when the sun is less than ``min_elevation`` above the
    sensor's plane (outside its wide-angle field of view and through the dusty low atmosphere), or
    more than ``max_elevation`` (near the zenith the azimuth, hence the heading, is undefined: its
    error grows as noise / cos(elevation)).
    """

    noise: float = math.radians(0.5)  # [rad] per axis
    min_elevation: float = math.radians(15.0)  # [rad]
    max_elevation: float = math.radians(80.0)  # [rad]


class SunSensor:
    def __init__(self, rng: np.random.Generator, sun: SunModel | None = None,
                 model: SunSensorModel | None = None) -> None:
        self.rng = rng
        self.sun = sun or SunModel()
        self.model = model or SunSensorModel()

    def measure(self, heading: float, pitch: float, roll: float, local_solar_time: float,
                faults: SensorFaults | None = None) -> np.ndarray | Unavailable:
        """(3,) unit sun vector in the body frame, or :class:`Unavailable`."""
        if faults is not None and faults.sun_sensor_failed:
            return Unavailable("sun sensor failed")
        s_site = self.sun.direction(local_solar_time)
        s_body = body_to_site(heading, pitch, roll).T @ s_site
        el = math.asin(float(np.clip(s_body[2], -1, 1)))
        if el < self.model.min_elevation:
            return Unavailable(f"sun {math.degrees(el):.0f} deg above the sensor: too low")
        if el > self.model.max_elevation:
            return Unavailable(f"sun {math.degrees(el):.0f} deg above the sensor: too high for a heading")
        az = math.atan2(s_body[1], s_body[0]) + self.rng.normal(0.0, self.model.noise) / math.cos(el)
        el += self.rng.normal(0.0, self.model.noise)
        return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


# --- the lander's position fix -------------------------------------------------------------------------

@dataclass(frozen=True)
class LanderCamera:
    """The lander sees a coloured cylinder on the rover (section 4.3, step 1, ref. [8]).

    Project choices: the lander's stereo camera on a mast 1.5 m above the ground (the height of
    Pathfinder's deployed IMP); the cylinder 0.45 m above the rover's ground point (above the 31 cm
    body); the fix is the cylinder's position from stereo ranging with a 15 cm baseline and
    1 mrad pixels: range error 1-sigma = ``range_coeff`` * r^2 (stereo depth error grows with the
    square of range), cross-range error = ``bearing_sigma`` * r; no fix beyond ``max_range`` (the
    cylinder too small to find) or when the terrain hides the cylinder (line of sight over the height
    field, sampled every ``los_step`` metres).
    """

    position: tuple[float, float]  # [m] lander camera mast foot in the site frame
    mast_height: float = 1.5  # [m]
    target_height: float = 0.45  # [m]
    max_range: float = LANDER_FIX_RANGE  # [m] (rocky7/constants.py)
    range_coeff: float = 0.002  # [1/m]
    bearing_sigma: float = 0.002  # [rad] two 1 mrad pixels
    los_step: float = 0.02  # [m]
    clear_margin: float = 0.35  # [m] ignore terrain this near the rover centre (the rover itself)

    def measure(self, x: float, y: float, height_at: HeightFn, rng: np.random.Generator,
                faults: SensorFaults | None = None) -> Fix | Unavailable:
        if faults is not None and faults.lander_fix_lost:
            return Unavailable("lander fix lost")
        lx, ly = self.position
        r = math.hypot(x - lx, y - ly)
        if r > self.max_range:
            return Unavailable(f"rover {r:.1f} m from the lander, beyond the {self.max_range:.0f} m fix range")
        if not self.visible(x, y, height_at):
            return Unavailable("rover hidden from the lander by terrain")
        bearing = math.atan2(y - ly, x - lx)
        sr = self.range_coeff * r * r
        sb = self.bearing_sigma * r
        dr, dc = rng.normal(0.0, sr), rng.normal(0.0, sb)
        ex = dr * math.cos(bearing) - dc * math.sin(bearing)
        ey = dr * math.sin(bearing) + dc * math.cos(bearing)
        return Fix(x + ex, y + ey, math.hypot(sr, sb) / math.sqrt(2.0) + 1e-3, "lander")

    def visible(self, x: float, y: float, height_at: HeightFn) -> bool:
        """Line of sight from the lander camera to the rover's cylinder over the height field."""
        lx, ly = self.position
        r = math.hypot(x - lx, y - ly)
        z0 = float(np.asarray(height_at(np.array([lx]), np.array([ly])))[0]) + self.mast_height
        z1 = float(np.asarray(height_at(np.array([x]), np.array([y])))[0]) + self.target_height
        n = max(2, int(r / self.los_step))
        t = np.linspace(0.0, 1.0, n)
        keep = t * r < r - self.clear_margin
        t = t[keep & (t > 0)]
        if t.size == 0:
            return True
        px, py = lx + t * (x - lx), ly + t * (y - ly)
        line = z0 + t * (z1 - z0)
        return bool(np.all(np.asarray(height_at(px, py)) < line))


# --- radio beacon -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class RadioBeacon:
    """The paper's planned alternative for driving out of the lander's view (section 4.3): a radio
    beacon at the lander gives range and bearing; with the sun sensor's heading, a position.

    Project choices: range 1-sigma 0.05 m + 0.5 % of range (two-way timing), bearing 1-sigma 2 deg
    (a small direction-finding antenna on a 49 cm vehicle), 100 m range, no line of sight needed.
    """

    position: tuple[float, float]  # [m]
    max_range: float = 100.0  # [m]
    range_sigma0: float = 0.05  # [m]
    range_sigma_rel: float = 0.005
    bearing_sigma: float = math.radians(2.0)  # [rad]

    def measure(self, x: float, y: float, heading: float, rng: np.random.Generator,
                faults: SensorFaults | None = None) -> BeaconReading | Unavailable:
        if faults is not None and faults.beacon_lost:
            return Unavailable("radio beacon lost")
        bx, by = self.position
        r = math.hypot(bx - x, by - y)
        if r > self.max_range:
            return Unavailable(f"beacon {r:.0f} m away, beyond its {self.max_range:.0f} m range")
        b = math.atan2(by - y, bx - x) - heading
        return BeaconReading(
            max(0.0, r + rng.normal(0.0, self.range_sigma0 + self.range_sigma_rel * r)),
            float((b + rng.normal(0.0, self.bearing_sigma) + math.pi) % (2 * math.pi) - math.pi),
        )

    def sigma(self, r: float) -> tuple[float, float]:
        """(range sigma [m], bearing sigma [rad]) at range ``r``."""
        return self.range_sigma0 + self.range_sigma_rel * r, self.bearing_sigma
