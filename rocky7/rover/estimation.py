"""The rover's estimate of its own pose (paper Fig. 4, "Vehicle State" data flow; section 4.3 step 1).

Dead reckoning between fixes: the distance from the wheel encoders, the
heading change from the rate gyro (bias estimated while the rover stands
still: at the start and at every stereo look), the absolute heading from the sun sensor when it has one, the tilt
from the accelerometers.  Each lander fix (or radio beacon range and bearing
with the heading) resets the position, as the paper's localization step does.

Uses only sensor readings and the rover's own knowledge (its geometry, the
sun's ephemeris, where the lander and the beacon stand); never the terrain.

Uncertainty is carried as two scalars, a 1-sigma heading error and a
1-sigma position error per axis, grown by a simple documented model
(project choice; good enough to weigh the sun sensor and to report):
- heading variance += (gyro noise)^2 * dt_total + (residual bias * T)^2 per motion;
- position sigma += slip_fraction * |distance| + |distance| * heading sigma (linear growth:
  slip and heading errors add systematically along a drive, not as a random walk).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rocky7.hardware.vehicle import (
    LEFT_WHEELS, RIGHT_WHEELS, WHEEL_NAMES, Motion, Pose, Turn, Vehicle, body_to_site, wrap_angle,
)
from rocky7.hardware.sun import SunModel
from rocky7.world.readings import BeaconReading, Fix


# --- readings the rover receives, and the maths on them ----------------------------------------

def tilt_from_accel(f: np.ndarray) -> tuple[float, float]:
    """(pitch, roll) [rad] from a (3,) (or (n, 3), averaged) body-frame specific force at rest."""
    f = np.atleast_2d(np.asarray(f, float)).mean(axis=0)
    pitch = math.atan2(f[0], math.hypot(f[1], f[2]))
    roll = math.atan2(f[1], f[2])
    return pitch, roll


def heading_from_sun(sun_body: np.ndarray, pitch: float, roll: float, sun_site: np.ndarray) -> float:
    """[rad] heading from a body-frame sun vector, the tilt, and the sun's site direction (ephemeris)."""
    lev = body_to_site(0.0, pitch, roll) @ np.asarray(sun_body, float)  # levelled, heading still unknown
    return float(math.atan2(sun_site[1], sun_site[0]) - math.atan2(lev[1], lev[0]))


# --- the estimator -------------------------------------------------------------------------------

@dataclass(frozen=True)
class EstimatorSettings:
    slip_fraction: float = 0.05  # expected odometry error per metre driven (project choice, cf. chassis slip)
    gyro_noise: float = math.radians(0.01)  # [rad/s] per-sample noise the estimator assumes
    gyro_rate_hz: float = 100.0  # [Hz]
    residual_bias: float = math.radians(0.005)  # [rad/s] bias left after a stationary calibration
    sun_sigma: float = math.radians(0.7)  # [rad] heading error of one sun-sensor reading
    stall_ratio: float = 0.2  # a wheel counting less than this fraction of its commanded turn is stalled
    stall_min_distance: float = 0.02  # [m] only judge wheels commanded to roll at least this


@dataclass
class EstimateRecord:
    time: float
    pose: Pose
    sigma_xy: float
    sigma_heading: float
    source: str  # "dead-reckoning", "sun", "lander", "beacon"


@dataclass
class StateEstimator:
    """Pose estimate of the vehicle centre in the site frame."""

    pose: Pose
    vehicle: Vehicle = field(default_factory=Vehicle)
    settings: EstimatorSettings = field(default_factory=EstimatorSettings)
    sun: SunModel = field(default_factory=SunModel)
    sigma_xy: float = 0.0  # [m]
    sigma_heading: float = 0.0  # [rad]

    def __post_init__(self) -> None:
        self.gyro_bias = 0.0  # [rad/s] estimated
        self.pitch = 0.0
        self.roll = 0.0
        self.history: list[EstimateRecord] = []
        self._last_counts: np.ndarray | None = None
        self.metres_per_tick: float | None = None

    # -- stationary ------------------------------------------------------------------------
    def calibrate_gyro(self, rates: np.ndarray) -> None:
        """Estimate the gyro bias from (n,) rates [rad/s] taken while the rover stands still."""
        if len(rates):
            self.gyro_bias = float(np.mean(rates))

    def track_gyro_bias(self, rates: np.ndarray) -> None:
        """Re-estimate the gyro bias from (n,) rates [rad/s] read standing still during the mission (each stereo
        look reads the gyro for ``executive.GYRO_CHECK_TIME``; the caller has judged them free of a bias jump).
        The bias wanders (a rate random walk: ``world.sensors.GyroModel``); the bias of the start's calibration
        alone turned the heading estimate up to 10 deg off over a 700 s mission (issue 13, the product batch's
        tuning runs), and each turn then placed the hazards seen before it off by as much.  The still period's
        mean replaces the estimate: one second's mean has 0.001 deg/s of noise (0.01 deg/s per sample at 100 Hz),
        less than the walk between two looks."""
        self.calibrate_gyro(rates)

    def set_encoder_reference(self, counts: np.ndarray, metres_per_tick: float) -> None:
        self._last_counts = np.asarray(counts, np.int64).copy()
        self.metres_per_tick = metres_per_tick

    def update_tilt(self, accel: np.ndarray) -> tuple[float, float]:
        self.pitch, self.roll = tilt_from_accel(accel)
        return self.pitch, self.roll

    # -- dead reckoning ------------------------------------------------------------------------
    def propagate(self, commanded: Motion, counts: np.ndarray, gyro_rates: np.ndarray,
                  time: float = 0.0) -> str | None:
        """Dead-reckon one motion from the encoder counters (6,) after it and the gyro rates (n,)
        sampled during it.  Returns a fault message when an encoder disagrees with the command
        (a stalled wheel), else None."""
        if self._last_counts is None or self.metres_per_tick is None:
            raise RuntimeError("set_encoder_reference() first")
        counts = np.asarray(counts, np.int64)
        roll = (counts - self._last_counts) * self.metres_per_tick  # (6,) [m]
        self._last_counts = counts.copy()
        expected, _ = self.vehicle.wheel_paths(commanded)
        fault = None
        judged = np.abs(expected) >= self.settings.stall_min_distance
        ratio = np.where(judged, roll / np.where(judged, expected, 1.0), 1.0)
        stalled = np.flatnonzero(judged & (ratio < self.settings.stall_ratio))
        if stalled.size:
            fault = "wheel stalled: " + ", ".join(WHEEL_NAMES[i] for i in stalled)
        # distance of the nominal axis point: mean of the fixed (bogie) wheels of each side, leaving out
        # a stalled wheel (both wheels of a bogie roll the same distance in the planar model)
        def side(idx: tuple[int, ...]) -> float:
            good = [i for i in idx[1:] if i not in stalled]
            return float(np.mean(roll[good])) if good else 0.0

        s = 0.5 * (side(LEFT_WHEELS) + side(RIGHT_WHEELS))
        dt = 1.0 / self.settings.gyro_rate_hz
        rates = np.asarray(gyro_rates, float)
        dth = float(np.sum(rates - self.gyro_bias) * dt)
        t_total = rates.size * dt
        h0 = self.pose.heading
        a = self.vehicle.axis_x
        px = self.pose.x + a * math.cos(h0)
        py = self.pose.y + a * math.sin(h0)
        chord = s * (math.sin(dth / 2) / (dth / 2) if abs(dth) > 1e-9 else 1.0)
        hm = h0 + dth / 2
        px += chord * math.cos(hm)
        py += chord * math.sin(hm)
        h1 = float(wrap_angle(h0 + dth))
        self.pose = Pose(px - a * math.cos(h1), py - a * math.sin(h1), h1)
        st = self.settings
        self.sigma_heading = math.sqrt(self.sigma_heading ** 2 + st.gyro_noise ** 2 * dt * rates.size
                                       + (st.residual_bias * t_total) ** 2)
        dist = abs(s) + (abs(dth) * abs(a) if isinstance(commanded, Turn) else 0.0)
        self.sigma_xy += st.slip_fraction * dist + dist * self.sigma_heading
        self.history.append(EstimateRecord(time, self.pose, self.sigma_xy, self.sigma_heading, "dead-reckoning"))
        return fault

    # -- absolute updates --------------------------------------------------------------------
    def update_sun(self, sun_body: np.ndarray, local_solar_time: float, time: float = 0.0) -> float:
        """Blend a sun-sensor heading into the estimate (a 1-D Kalman update); returns the measured heading.
        The body-frame sun vector is levelled with the tilt of the last :meth:`update_tilt` (accelerometers),
        so call that first when the rover stands on a slope."""
        meas = heading_from_sun(sun_body, self.pitch, self.roll, self.sun.direction(local_solar_time))
        p, r = self.sigma_heading ** 2, self.settings.sun_sigma ** 2
        k = p / (p + r) if p + r > 0 else 0.0
        h = float(wrap_angle(self.pose.heading + k * float(wrap_angle(meas - self.pose.heading))))
        self.pose = Pose(self.pose.x, self.pose.y, h)
        self.sigma_heading = math.sqrt(p * r / (p + r)) if p + r > 0 else 0.0
        self.history.append(EstimateRecord(time, self.pose, self.sigma_xy, self.sigma_heading, "sun"))
        return float(wrap_angle(meas))

    def update_fix(self, fix: Fix, time: float = 0.0) -> None:
        """Reset the position to a lander fix (section 4.3 step 1)."""
        self.pose = Pose(fix.x, fix.y, self.pose.heading)
        self.sigma_xy = fix.sigma
        self.history.append(EstimateRecord(time, self.pose, self.sigma_xy, self.sigma_heading, fix.source))

    def update_beacon(self, reading: BeaconReading, beacon_xy: tuple[float, float],
                      range_sigma: float, bearing_sigma: float, time: float = 0.0) -> Fix:
        """Position from the beacon's range and bearing and the current (sun-corrected) heading; resets like
        a lander fix.  Returns the fix it made."""
        ang = self.pose.heading + reading.bearing
        x = beacon_xy[0] - reading.range * math.cos(ang)
        y = beacon_xy[1] - reading.range * math.sin(ang)
        cross = reading.range * math.hypot(bearing_sigma, self.sigma_heading)
        fix = Fix(x, y, math.hypot(range_sigma, cross) / math.sqrt(2.0), "beacon")
        self.update_fix(fix, time)
        return fix

