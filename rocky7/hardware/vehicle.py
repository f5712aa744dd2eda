"""Rocky 7's planar kinematics: four-wheel Ackermann steering on a six-wheel rocker-bogie.

Paper section 2 and 4.5: Rocky 7 has six wheels on a rocker-bogie, steering
on two corners only ("driving like a car or fork-lift"), the two wheels of
each bogie moved close together (the "double wheel pairs").  It cannot turn
in place about its centre; "the nominal rotation axis for Rocky 7 is located
mid-way between the double wheel pairs".  Section 3: "Rocky 7 can move any
increment in distance and turn without slippage about any radius" (variable
speed motor controllers).

The planar model (rover frame: x forward, y left, origin at the vehicle
centre on the ground, the centre of the 61 x 49 cm footprint of Table 1):

    steered corner wheels            double wheel pair (bogie)
    x = +S*0.24 (front steering)     x = -S*0.09 and -S*0.24
                     nominal rotation axis  x = -S*0.165, y = 0

with S = +1 when the steered wheels are at the +x end ("front steering",
like a car) and S = -1 when they are at the -x end ("rear steering", like a
fork-lift).  Every motion is a rotation about an instantaneous centre on
the line through the double wheel pairs' midpoints (the "fixed axle"), as
for a car's rear axle: a straight line, an arc of radius R measured at the
nominal axis point, or a rotation about the nominal axis itself (R = 0).

Dimensions (project choices from Table 1, which gives only the overall
61 x 49 cm and the 13 cm wheels):
- wheel centres 0.24 m either side of the centre along x: the 61 cm length
  less one wheel diameter (0.61 - 0.13 = 0.48 m between the outermost wheel
  centres);
- bogie wheel spacing 0.15 m: one wheel diameter plus 2 cm, "moved close
  together" (section 2), so the bogie wheels are at 0.24 and 0.09 m;
- wheelbase (steered wheels to the nominal axis) L = 0.24 + 0.165 = 0.405 m;
- track (left to right wheel centres) 0.41 m: the 49 cm width less an 8 cm
  wheel width (the paper does not give the wheel width).

What "turn in place" physically is on Rocky 7: a rotation about the nominal
axis.  The two steered corner wheels are set tangent to the circle about the
axis (+-63.2 deg, toed in: atan(L / (t/2))), the double wheel pairs roll
left and right in opposite directions at +-t/2 per radian, and the vehicle
centre swings on a circle of radius 0.165 m about the axis point.  The two
wheels of each double pair sit +-7.5 cm off the axis line, so they scrub
sideways by 7.5 cm per radian (unavoidable with fixed wheels; small, as the
paper intends).  The "tank steering" alternative that the paper mentions
(and rejects for its slip) is not modelled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Union

import numpy as np

from rocky7.constants import MAX_SPEED, VEHICLE_LENGTH, VEHICLE_WIDTH, WHEEL_DIAMETER

WHEEL_X_OUTER = (VEHICLE_LENGTH - WHEEL_DIAMETER) / 2.0  # [m] 0.24, project choice from Table 1 (see module doc)
BOGIE_SPACING = WHEEL_DIAMETER + 0.02  # [m] 0.15, project choice: double wheels "moved close together" (section 2)
WHEEL_WIDTH = 0.08  # [m] project choice (not in the paper)
TRACK = VEHICLE_WIDTH - WHEEL_WIDTH  # [m] 0.41, left-right wheel centre distance, project choice from Table 1

WHEEL_NAMES: tuple[str, ...] = (
    "left_steer", "left_middle", "left_end", "right_steer", "right_middle", "right_end",
)  # wheel order in every (6,) array of this package
STEERED_WHEELS = (0, 3)
LEFT_WHEELS = (0, 1, 2)
RIGHT_WHEELS = (3, 4, 5)

Steering = Literal["front", "rear"]


# --- motion commands ------------------------------------------------------------------------

@dataclass(frozen=True)
class Straight:
    """Move straight; ``distance`` [m] signed, + forward (rover +x), - backward."""

    distance: float


@dataclass(frozen=True)
class Arc:
    """Drive on an arc.

    ``radius`` [m] signed, measured at the nominal rotation axis point: + turns left
    (counter-clockwise), - right; ``distance`` [m] signed path length of the axis
    point, + forward.  ``abs(radius)`` must be > 0 (use :class:`Turn` for 0).
    """

    radius: float
    distance: float


@dataclass(frozen=True)
class Turn:
    """Rotate about the nominal axis (Rocky 7's "turn in place"); ``angle`` [rad], + left (CCW)."""

    angle: float


Motion = Union[Straight, Arc, Turn]


def describe(m: Motion) -> str:
    """One line for event logs."""
    if isinstance(m, Straight):
        return f"straight {m.distance:+.3f} m"
    if isinstance(m, Arc):
        return f"arc radius {m.radius:+.3f} m for {m.distance:+.3f} m"
    return f"turn {math.degrees(m.angle):+.1f} deg about the nominal axis"


def scaled(m: Motion, f: float) -> Motion:
    """The motion ``m`` times ``f``: its first fraction ``f`` (0 < f <= 1); a negative ``f`` undoes that part of it
    (a straight or an arc driven back, a turn the other way)."""
    if isinstance(m, Straight):
        return Straight(m.distance * f)
    if isinstance(m, Arc):
        return Arc(m.radius, m.distance * f)
    return Turn(m.angle * f)


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi if isinstance(a, np.ndarray) else \
        (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class Pose:
    """Planar pose of the vehicle centre in the site frame: x, y [m], heading [rad] from +x CCW."""

    x: float
    y: float
    heading: float

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.heading], dtype=float)

    @classmethod
    def from_array(cls, a: np.ndarray) -> "Pose":
        return cls(float(a[0]), float(a[1]), float(a[2]))


# --- the vehicle --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Vehicle:
    """Rocky 7's wheel geometry and planar kinematics (see the module docstring)."""

    steering: Steering = "front"
    wheel_x_outer: float = WHEEL_X_OUTER  # [m]
    bogie_spacing: float = BOGIE_SPACING  # [m]
    track: float = TRACK  # [m]
    wheel_diameter: float = WHEEL_DIAMETER  # [m] Table 1
    max_speed: float = MAX_SPEED  # [m/s] Table 1

    def __post_init__(self) -> None:
        if self.steering not in ("front", "rear"):
            raise ValueError(f"steering must be 'front' or 'rear', not {self.steering!r}")

    @property
    def sign(self) -> float:
        """+1 when the steered wheels are at the +x end, -1 when at the -x end."""
        return 1.0 if self.steering == "front" else -1.0

    @property
    def axis_x(self) -> float:
        """[m] x of the nominal rotation axis in the rover frame (mid-way between the double pairs)."""
        return -self.sign * (self.wheel_x_outer - self.bogie_spacing / 2.0)

    @property
    def wheelbase(self) -> float:
        """[m] distance along x from the nominal axis to the steered wheels."""
        return self.wheel_x_outer + abs(self.axis_x)

    @property
    def wheel_positions(self) -> np.ndarray:
        """(6, 2) float [m] wheel centres in the rover frame, order :data:`WHEEL_NAMES`."""
        s, xo, b, h = self.sign, self.wheel_x_outer, self.bogie_spacing, self.track / 2.0
        xs = np.array([s * xo, -s * (xo - b), -s * xo])
        return np.array([[xs[0], h], [xs[1], h], [xs[2], h], [xs[0], -h], [xs[1], -h], [xs[2], -h]])

    @property
    def turning_envelope(self) -> float:
        """[m] radius swept by the footprint's farthest corner when rotating about the nominal axis
        (the "turning circle" of Fig. 7a)."""
        return math.hypot(VEHICLE_LENGTH / 2.0 + abs(self.axis_x), VEHICLE_WIDTH / 2.0)

    # -- steering -------------------------------------------------------------------------------
    def ackermann_angles(self, radius: float) -> tuple[float, float]:
        """Steering angles (left, right) [rad] of the steered wheels, + = wheel turned left,
        for an arc of signed ``radius`` [m] at the nominal axis (+ left turn); ``math.inf`` is straight,
        0 is the rotation about the nominal axis.

        With the instantaneous centre at (axis_x, R): delta_i = atan((x_s - axis_x) / (R - y_i)), so for
        front steering and a left turn the inner (left) wheel is atan(L / (R - t/2)) and the outer
        atan(L / (R + t/2)); rear steering turns them the opposite way.
        """
        if math.isinf(radius):
            return (0.0, 0.0)
        dx = self.wheelbase * self.sign
        h = self.track / 2.0
        out = []
        for y in (h, -h):
            den = radius - y
            out.append(math.copysign(math.pi / 2.0, dx) if den == 0.0 else math.atan(dx / den))
        return (out[0], out[1])

    def steer_angles(self, m: Motion) -> tuple[float, float]:
        """Steering angles (left, right) [rad] that a motion needs."""
        if isinstance(m, Straight):
            return (0.0, 0.0)
        if isinstance(m, Turn):
            return self.ackermann_angles(0.0)
        return self.ackermann_angles(m.radius)

    # -- geometry of a motion ----------------------------------------------------------------
    @staticmethod
    def _validate(m: Motion) -> None:
        if isinstance(m, Arc) and (m.radius == 0.0 or not math.isfinite(m.radius)):
            raise ValueError(f"arc radius must be finite and non-zero, got {m.radius}")

    def rotation(self, m: Motion) -> float:
        """[rad] heading change of a motion."""
        self._validate(m)
        if isinstance(m, Straight):
            return 0.0
        if isinstance(m, Turn):
            return float(m.angle)
        return float(m.distance / m.radius)

    def icr(self, m: Motion) -> np.ndarray | None:
        """(2,) [m] instantaneous centre of rotation in the rover frame, None for a straight line."""
        if isinstance(m, Straight):
            return None
        if isinstance(m, Turn):
            return np.array([self.axis_x, 0.0])
        return np.array([self.axis_x, m.radius])

    def wheel_paths(self, m: Motion) -> tuple[np.ndarray, np.ndarray]:
        """Per wheel for one motion: (rolling, scrub), each (6,) float [m].

        ``rolling`` is the signed distance each wheel rolls (+ forward along its steered direction
        when the vehicle moves forward); the steered wheels roll the whole path of their centre,
        the fixed wheels the component along x.  ``scrub`` is the unsigned sideways slide of the
        fixed wheels (non-zero only for the double pairs' offset from the axis line).
        """
        self._validate(m)
        w = self.wheel_positions
        if isinstance(m, Straight):
            return np.full(6, float(m.distance)), np.zeros(6)
        dth = self.rotation(m)
        c = self.icr(m)
        rel = w - c  # (6, 2)
        # displacement direction of a point under rotation dth about c: dth * (-rel_y, rel_x)
        roll = -dth * rel[:, 1]  # x component: rolling of fixed wheels
        scrub = np.abs(dth * rel[:, 0])
        steered = list(STEERED_WHEELS)
        # steered wheels roll the whole arc length of their centre; the sign follows the x motion
        full = np.abs(dth) * np.hypot(rel[steered, 0], rel[steered, 1])
        sgn = np.sign(-dth * rel[steered, 1])
        if isinstance(m, Arc):
            sgn = np.where(sgn == 0, np.sign(m.distance), sgn)
        roll[steered] = sgn * full
        scrub[steered] = 0.0
        return roll, scrub

    def duration(self, m: Motion, speed: float | None = None) -> float:
        """[s] time for a motion with the fastest wheel at ``speed`` (default the 30 cm/s maximum)."""
        v = self.max_speed if speed is None else min(speed, self.max_speed)
        if v <= 0:
            raise ValueError("speed must be positive")
        roll, scrub = self.wheel_paths(m)
        return float(np.max(np.hypot(roll, scrub)) / v)

    def body_twist(self, m: Motion, duration: float) -> tuple[float, float, float]:
        """Constant body-frame velocity of the vehicle centre (vx, vy [m/s], omega [rad/s]) that
        performs ``m`` in ``duration`` seconds."""
        if duration <= 0:
            return (0.0, 0.0, 0.0)
        if isinstance(m, Straight):
            return (m.distance / duration, 0.0, 0.0)
        om = self.rotation(m) / duration
        c = self.icr(m)
        # velocity of the origin (0, 0) rotating about c: om * (-(0 - c_y), 0 - c_x)
        return (float(om * c[1]), float(-om * c[0]), float(om))

    # -- poses ------------------------------------------------------------------------------------
    def apply(self, pose: Pose, m: Motion) -> Pose:
        """The pose after an exact (slip-free) motion."""
        return Pose.from_array(self.sample(pose, m, 2)[-1])

    def sample(self, pose: Pose | np.ndarray, m: Motion, n: int) -> np.ndarray:
        """(n, 3) poses [m, m, rad] along the exact motion from its start (row 0) to its end
        (row n-1), equally spaced in motion parameter; vectorised."""
        if n < 2:
            raise ValueError("n must be >= 2")
        p0 = pose.as_array() if isinstance(pose, Pose) else np.asarray(pose, float)
        t = np.linspace(0.0, 1.0, n)
        x0, y0, h0 = p0
        if isinstance(m, Straight):
            d = t * m.distance
            return np.column_stack([x0 + d * math.cos(h0), y0 + d * math.sin(h0), np.full(n, h0)])
        dth = self.rotation(m) * t
        c = self.icr(m)
        ch, sh = math.cos(h0), math.sin(h0)
        cx = x0 + ch * c[0] - sh * c[1]  # ICR in the site frame
        cy = y0 + sh * c[0] + ch * c[1]
        rx, ry = x0 - cx, y0 - cy
        cd, sd = np.cos(dth), np.sin(dth)
        return np.column_stack([cx + cd * rx - sd * ry, cy + sd * rx + cd * ry, h0 + dth])

    def samples_for(self, m: Motion, spacing: float = 0.01) -> int:
        """Number of samples so that no wheel moves more than ``spacing`` [m] between samples."""
        roll, scrub = self.wheel_paths(m)
        return max(2, int(math.ceil(float(np.max(np.hypot(roll, scrub))) / spacing)) + 1)

    def wheel_world_positions(self, poses: np.ndarray) -> np.ndarray:
        """(n, 6, 2) [m] wheel centres in the site frame for (n, 3) poses."""
        poses = np.atleast_2d(poses)
        w = self.wheel_positions
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        x = poses[:, 0:1] + c * w[None, :, 0] - s * w[None, :, 1]
        y = poses[:, 1:2] + s * w[None, :, 0] + c * w[None, :, 1]
        return np.stack([x, y], axis=-1)


def to_site(pose: Pose, local: np.ndarray) -> np.ndarray:
    """(n, 2) rover-frame points [m] to the site frame."""
    c, s = math.cos(pose.heading), math.sin(pose.heading)
    local = np.atleast_2d(local)
    return np.column_stack([pose.x + c * local[:, 0] - s * local[:, 1], pose.y + s * local[:, 0] + c * local[:, 1]])


def to_rover(pose: Pose, site: np.ndarray) -> np.ndarray:
    """(n, 2) site-frame points [m] to the rover frame."""
    c, s = math.cos(pose.heading), math.sin(pose.heading)
    site = np.atleast_2d(site)
    dx, dy = site[:, 0] - pose.x, site[:, 1] - pose.y
    return np.column_stack([c * dx + s * dy, -s * dx + c * dy])


def body_to_site(heading: float, pitch: float, roll: float) -> np.ndarray:
    """(3, 3) rotation taking body-frame vectors to the site frame: R = Rz(heading) Ry(-pitch) Rx(roll);
    ``pitch`` > 0 nose up, ``roll`` > 0 left side up (z up, x forward, y left)."""
    ch, sh = math.cos(heading), math.sin(heading)
    cp, sp = math.cos(-pitch), math.sin(-pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    rz = np.array([[ch, -sh, 0], [sh, ch, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx
