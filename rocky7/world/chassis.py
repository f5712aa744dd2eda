"""Rocky 7's rocker-bogie on the height field: body pose, step and high-centring limits, wheel slip.

World side (ground truth): given ``height_at(x, y)`` (vectorised, e.g.
``Terrain.height_at``) and planar poses, the chassis settles on its six
wheels and a commanded motion becomes a true motion.

Rocker-bogie settling (quasi-static, planar per side; paper section 2):
- each wheel rests on the highest point under it: its contact height is
  max over its footprint of z(s) + sqrt(r^2 - ds^2) - r (the rolling
  envelope of a wheel of radius r over the terrain profile, sampled at
  ``FOOTPRINT_ALONG`` points along and ``FOOTPRINT_ACROSS`` across the wheel);
- a bogie carries the two close wheels (the "double wheel pair"): its pivot
  sits at the mean of their contact heights, mid-way between them;
- a rocker joins the steered corner wheel and the bogie pivot; the body's
  pivot on it (at x = 0, project choice) lies on the line between them;
- the differential averages the two rockers: body pitch is the mean of
  their angles, roll follows from the two pivot heights across the track;
  body height is the mean pivot height.
Heights are of the ground reference under the vehicle centre (the rover
frame's origin "on the ground").

Limits, as detectable events (``ChassisEvent``):
- "step": a wheel's contact rises more than ``STEP_CLIMB`` (about 1.5 wheel
  diameters, section 2) within one wheel diameter of travel;
- "high-centre": terrain under the chassis belly (41 x 27 cm, Table 1)
  stands higher than ``GROUND_CLEARANCE`` (16 cm, Table 1) above the plane
  of the wheels.

Slip model (project choice, documented here; the paper only warns that slip
corrupts odometry, section 4.3 and section 2 on tank steering).  The wheels
turn as commanded (the encoders count it); the ground moves less:
- longitudinal slip i = base + loose + uphill_gain * max(0, sin a) -
  downhill_gain * max(0, -sin a) + N(0, noise), clipped to [-0.3, 0.9], with
  a the slope along the direction of travel at the motion's start; the true
  path has the commanded shape, its length (or rotation) scaled by 1 - i
  (slip of 10-40 % on 10-20 degree slopes in loose soil, the order measured
  for Mars rovers);
- side creep: lateral_gain * sin(roll) * |path| downhill, across the slope;
- a rotation about the nominal axis loses ``turn_scrub`` of its angle (the
  double pairs scrub, section 2);
- a stalled wheel (fault) is dragged: slip + 1/6 and a yaw toward its side
  of ``stall_yaw`` rad per metre.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rocky7.constants import CHASSIS_LENGTH, CHASSIS_WIDTH, GROUND_CLEARANCE, STEP_CLIMB, WHEEL_DIAMETER
from rocky7.hardware.vehicle import LEFT_WHEELS, WHEEL_WIDTH, Arc, Motion, Straight, Turn, Vehicle

HeightFn = Callable[[np.ndarray, np.ndarray], np.ndarray]

FOOTPRINT_ALONG = 7  # samples along a wheel's contact (project choice)
FOOTPRINT_ACROSS = 3  # samples across its width
BELLY_NX, BELLY_NY = 9, 5  # belly sample grid
BODY_PIVOT_X = 0.0  # [m] rocker-to-body pivot along x (project choice: the vehicle centre)


@dataclass(frozen=True)
class ChassisEvent:
    kind: str  # "step", "high-centre", "collision"
    time: float  # [s] from the motion's start
    x: float  # [m] where (site frame)
    y: float
    detail: str
    touching: tuple[str, ...] = ()  # a collision's parts of the vehicle against the rock: wheel names
    # (rocky7.hardware.vehicle.WHEEL_NAMES) and/or "chassis" (rocky7/world/contact.py)


@dataclass(frozen=True)
class ChassisPose:
    """Arrays over n poses: z, pitch, roll (n,) [m, rad, rad]; wheel_z (n, 6) contact heights [m];
    belly_margin (n,) [m] clearance left under the belly (negative: high-centred)."""

    z: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    wheel_z: np.ndarray
    belly_margin: np.ndarray


@dataclass(frozen=True)
class SlipModel:
    base: float = 0.02  # firm flat ground
    loose: float = 0.0  # extra slip of loose soil (a terrain property; 0.1 for drift sand)
    uphill_gain: float = 1.2  # per unit sin(slope)
    downhill_gain: float = 0.4
    lateral_gain: float = 0.3  # side creep per metre per unit sin(cross slope)
    turn_scrub: float = 0.03  # fraction of a rotation about the nominal axis lost to scrub
    noise: float = 0.01  # 1-sigma random slip per motion
    stall_yaw: float = 0.15  # [rad/m] yaw toward a stalled wheel's side

    def slip(self, slope_along: float, rng: np.random.Generator, stalled: bool = False) -> float:
        s = math.sin(slope_along)
        i = self.base + self.loose + self.uphill_gain * max(0.0, s) - self.downhill_gain * max(0.0, -s)
        i += float(rng.normal(0.0, self.noise))
        if stalled:
            i += 1.0 / 6.0
        return float(np.clip(i, -0.3, 0.9))


@dataclass(frozen=True)
class DriveResult:
    """What really happened during one commanded motion.

    poses (n, 3) true poses [m, m, rad]; times (n,) [s]; chassis: ChassisPose over the poses;
    wheel_rolling (6,) [m] how far each wheel turned (what the encoders count); yaw_rates (m,) true
    yaw rate [rad/s] at ``rate_hz``; events; completed False when an event stopped the motion;
    slip the longitudinal slip applied.
    """

    poses: np.ndarray
    times: np.ndarray
    chassis: ChassisPose
    wheel_rolling: np.ndarray
    yaw_rates: np.ndarray
    events: list[ChassisEvent]
    completed: bool
    slip: float
    duration: float

    @property
    def final(self) -> np.ndarray:
        return self.poses[-1]


@dataclass
class Chassis:
    """The rocker-bogie on a height field, and the true execution of commanded motions."""

    height_at: HeightFn
    vehicle: Vehicle = field(default_factory=Vehicle)
    slip_model: SlipModel = field(default_factory=SlipModel)
    step_limit: float = STEP_CLIMB  # [m] section 2
    clearance: float = GROUND_CLEARANCE  # [m] Table 1
    sample_spacing: float = 0.01  # [m] wheel travel between path samples
    rate_hz: float = 100.0  # [Hz] yaw-rate samples for the gyro

    def __post_init__(self) -> None:
        r = self.vehicle.wheel_diameter / 2.0
        ds = np.linspace(-r, r, FOOTPRINT_ALONG)
        dw = np.linspace(-WHEEL_WIDTH / 2.0, WHEEL_WIDTH / 2.0, FOOTPRINT_ACROSS)
        a, w = np.meshgrid(ds, dw, indexing="ij")
        self._foot = np.column_stack([a.ravel(), w.ravel()])  # (k, 2) offsets in the rover frame
        self._lift = np.sqrt(np.maximum(r * r - self._foot[:, 0] ** 2, 0.0)) - r  # (k,)
        bx = np.linspace(-CHASSIS_LENGTH / 2.0, CHASSIS_LENGTH / 2.0, BELLY_NX)
        by = np.linspace(-CHASSIS_WIDTH / 2.0, CHASSIS_WIDTH / 2.0, BELLY_NY)
        gx, gy = np.meshgrid(bx, by, indexing="ij")
        self._belly = np.column_stack([gx.ravel(), gy.ravel()])  # (b, 2)

    # -- settling ---------------------------------------------------------------------------------
    def _points(self, poses: np.ndarray, local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        x = poses[:, 0:1] + c * local[None, :, 0] - s * local[None, :, 1]
        y = poses[:, 1:2] + s * local[None, :, 0] + c * local[None, :, 1]
        return x, y

    def settle(self, poses: np.ndarray) -> ChassisPose:
        """Body height, pitch, roll, wheel contacts and belly margin for (n, 3) poses; vectorised."""
        poses = np.atleast_2d(np.asarray(poses, float))
        n = poses.shape[0]
        w = self.vehicle.wheel_positions  # (6, 2)
        local = (w[:, None, :] + self._foot[None, :, :]).reshape(-1, 2)  # (6k, 2)
        x, y = self._points(poses, local)
        z = np.asarray(self.height_at(x.ravel(), y.ravel()), float).reshape(n, 6, -1)
        wheel_z = np.max(z + self._lift[None, None, :], axis=2)  # (n, 6)
        xs = w[:, 0]
        pivots, rockers = [], []
        for side in (0, 3):  # left, right
            zs, zm, ze = wheel_z[:, side], wheel_z[:, side + 1], wheel_z[:, side + 2]
            xb = 0.5 * (xs[side + 1] + xs[side + 2])
            zb = 0.5 * (zm + ze)
            frac = (BODY_PIVOT_X - xb) / (xs[side] - xb)
            pivots.append(zb + frac * (zs - zb))
            rockers.append(np.arctan((zs - zb) / (xs[side] - xb)))
        zl, zr = pivots
        body_z = 0.5 * (zl + zr)
        pitch = 0.5 * (rockers[0] + rockers[1])
        roll = np.arctan((zl - zr) / self.vehicle.track)
        bx, by = self._points(poses, self._belly)
        tb = np.asarray(self.height_at(bx.ravel(), by.ravel()), float).reshape(n, -1)
        plane = body_z[:, None] + self._belly[None, :, 0] * np.tan(pitch)[:, None] \
            + self._belly[None, :, 1] * np.tan(roll)[:, None]
        margin = self.clearance - np.max(tb - plane, axis=1)
        return ChassisPose(body_z, pitch, roll, wheel_z, margin)

    # -- limits -------------------------------------------------------------------------------------
    def first_limit(self, poses: np.ndarray, cp: ChassisPose, times: np.ndarray) -> ChassisEvent | None:
        """The first step or high-centring event along sampled poses, or None."""
        n = poses.shape[0]
        # wheel travel between samples; window of one wheel diameter
        wxy = self.vehicle.wheel_world_positions(poses)  # (n, 6, 2)
        step_len = np.linalg.norm(np.diff(wxy, axis=0), axis=2)  # (n-1, 6)
        travel = np.vstack([np.zeros((1, 6)), np.cumsum(step_len, axis=0)])  # (n, 6)
        rise_at = None
        if n > 1:
            # for each sample k, the lowest contact within the last wheel diameter of travel (trailing
            # window; the samples are evenly spaced in time, so a fixed window length per wheel)
            rise = np.zeros_like(cp.wheel_z)
            for wi in range(6):
                per = travel[-1, wi] / (n - 1)
                wlen = int(min(n, max(1, math.ceil(WHEEL_DIAMETER / per) + 1))) if per > 0 else 1
                padded = np.concatenate([np.full(wlen - 1, cp.wheel_z[0, wi]), cp.wheel_z[:, wi]])
                low = np.lib.stride_tricks.sliding_window_view(padded, wlen).min(axis=1)
                rise[:, wi] = cp.wheel_z[:, wi] - low
            bad = np.argwhere(rise > self.step_limit)
            if bad.size:
                k = int(bad[:, 0].min())
                wi = int(bad[bad[:, 0] == k][0, 1])
                rise_at = (k, f"wheel {wi} meets a {rise[k, wi]:.3f} m step (limit {self.step_limit:.3f} m)")
        hc = np.flatnonzero(cp.belly_margin < 0)
        hc_at = (int(hc[0]), f"terrain {self.clearance - cp.belly_margin[hc[0]]:.3f} m under the belly "
                 f"(clearance {self.clearance:.2f} m)") if hc.size else None
        cands = ([(rise_at[0], "step", rise_at[1])] if rise_at else []) + \
                ([(hc_at[0], "high-centre", hc_at[1])] if hc_at else [])
        if not cands:
            return None
        k, kind, detail = min(cands, key=lambda c: c[0])
        return ChassisEvent(kind, float(times[k]), float(poses[k, 0]), float(poses[k, 1]), detail)

    # -- driving ------------------------------------------------------------------------------------
    def true_motion(self, start: np.ndarray, m: Motion, rng: np.random.Generator,
                    stalled_wheel: int | None = None) -> tuple[Motion, float, np.ndarray, float]:
        """The slipped motion: (true motion, slip, creep (2,) [m] site-frame side creep, yaw [rad])."""
        cp = self.settle(start[None, :])
        pitch, roll = float(cp.pitch[0]), float(cp.roll[0])
        direction = 1.0
        if isinstance(m, Straight):
            direction = math.copysign(1.0, m.distance)
        elif isinstance(m, Arc):
            direction = math.copysign(1.0, m.distance)
        slope_along = pitch * direction  # uphill when moving toward the raised end
        stalled = stalled_wheel is not None
        i = self.slip_model.slip(slope_along, rng, stalled)
        yaw = 0.0
        if isinstance(m, Straight):
            path = abs(m.distance)
            tm: Motion = Straight(m.distance * (1.0 - i))
        elif isinstance(m, Arc):
            path = abs(m.distance)
            tm = Arc(m.radius, m.distance * (1.0 - i))
        else:
            path = abs(m.angle) * abs(self.vehicle.axis_x)
            lost = self.slip_model.turn_scrub + (1.0 / 6.0 if stalled else 0.0)
            tm = Turn(m.angle * (1.0 - lost))
            i = lost
        if stalled:
            side = 1.0 if stalled_wheel in LEFT_WHEELS else -1.0  # dragged wheel on the left yaws left
            yaw = side * self.slip_model.stall_yaw * path * (1.0 if direction > 0 else -1.0)
        # side creep downhill across the slope: roll > 0 (left side up) creeps toward the right
        h = float(start[2])
        creep_mag = self.slip_model.lateral_gain * math.sin(roll) * path
        creep = np.array([math.sin(h), -math.cos(h)]) * creep_mag
        return tm, i, creep, yaw

    def drive(self, start: np.ndarray, m: Motion, rng: np.random.Generator, contact=None,
              stalled_wheel: int | None = None) -> DriveResult:
        """Execute commanded motion ``m`` from true pose ``start`` (3,).

        The motion lasts its commanded duration (wheels at their commanded speeds).  With a
        :class:`rocky7.world.contact.ContactWorld`, the true path is integrated by pymunk and a rock
        contact stops it; then the chassis settles along the path and the first step or
        high-centring limit stops it too.
        """
        start = np.asarray(start, float)
        v = self.vehicle
        duration = v.duration(m)
        tm, slip, creep, yaw = self.true_motion(start, m, rng, stalled_wheel)
        n = max(v.samples_for(m, self.sample_spacing), int(math.ceil(duration * self.rate_hz)) + 1, 2)
        times = np.linspace(0.0, duration, n)
        t01 = times / duration if duration > 0 else np.zeros(n)
        events: list[ChassisEvent] = []
        if contact is not None and duration > 0:
            vx, vy, om = v.body_twist(tm, duration)
            cr = contact.drive(start, (vx, vy, om), duration, creep=creep / duration, yaw_rate=yaw / duration)
            poses = cr.poses
            times = cr.times
            events.extend(cr.events)
            t01 = times / duration
        else:
            poses = v.sample(start, tm, n)
            poses[:, 0:2] += t01[:, None] * creep[None, :]
            poses[:, 2] += t01 * yaw
        cp = self.settle(poses)
        lim = self.first_limit(poses, cp, times)
        if lim is not None:
            k = max(int(np.searchsorted(times, lim.time)) - 1, 0)
            keep = slice(0, k + 1)
            poses, times = poses[: k + 1], times[: k + 1]
            cp = ChassisPose(cp.z[keep], cp.pitch[keep], cp.roll[keep], cp.wheel_z[keep], cp.belly_margin[keep])
            events = [e for e in events if e.time <= lim.time] + [lim]
        completed = not events
        frac = float(times[-1] / duration) if duration > 0 else 1.0
        roll_cmd, _ = v.wheel_paths(m)
        rolling = roll_cmd * frac
        # yaw rates for the gyro at rate_hz over the time actually driven
        m_rates = max(int(round(times[-1] * self.rate_hz)), 0)
        if m_rates > 0:
            tq = (np.arange(m_rates) + 0.5) / self.rate_hz
            hq = np.interp(np.concatenate([tq - 0.5 / self.rate_hz, tq + 0.5 / self.rate_hz]), times,
                           np.unwrap(poses[:, 2]))
            yaw_rates = (hq[m_rates:] - hq[:m_rates]) * self.rate_hz
        else:
            yaw_rates = np.zeros(0)
        return DriveResult(poses, times, cp, rolling, yaw_rates, events, completed, slip, float(times[-1]))
