"""Chassis contact with the rocks the vehicle cannot climb, in pymunk (2-D, the ground plane).

The vehicle is one dynamic pymunk body (11.5 kg, Table 1) with seven box
shapes: the 41 x 27 cm chassis (Table 1) and six 13 x 8 cm wheels at their
positions (rocky7/hardware/vehicle.py).  The rocks that stop it are the
obstacles of the one rule in ``rocky7/obstacles.py`` (taller than
``OBSTACLE_HEIGHT`` = 16 cm above the soil: Table 1's clearance, below the
step climb of about 1.5 wheel diameters of section 2), the very rocks that
ORACLE perception reports: static polygons, the outline of each rock's part
above the soil.  Lower rocks are crossed (the chassis model settles over them
and still detects a step or high-centring on the ground they make).

The motion is velocity-controlled, as the LM629 motor controllers hold wheel
speeds (section 3): before each fixed step (10 ms, several per control
decision; pymunk's ``Space.step`` wants a fixed step) the body's velocity
is set from the commanded body-frame twist.  The first contact with a rock
is recorded as a collision event (pymunk 7 ``Space.on_collision``; its
``pre_solve`` callback sees every touching pair at every step, and a contact
counts when the commanded motion pushes into the rock, so resting against a
rock and backing away from it is not a collision, nor is the slope's side
creep (``rocky7/world/chassis.py``) against a rock beside the vehicle: the rock
holds the vehicle back and the wheels drive on along it) and stops the motors.  The
event names the vehicle's parts that pushed into the rock (``touching``: the
wheels of ``WHEEL_NAMES``, "chassis"): each wheel has its own motor controller
(an LM629 per wheel, Table 3), and the one whose wheel is held stalls first -
what the rover is told (``rocky7/world/sim.py`` ``DriveReport.stalled``).
With ``stop_on_contact=False`` the vehicle is deflected instead: the
component of its velocity into the rock's face is removed, so it slides
along an oblique face and stalls against a square one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pymunk

from rocky7.constants import CHASSIS_LENGTH, CHASSIS_WIDTH, MASS, WHEEL_DIAMETER
from rocky7.obstacles import Obstacle, above_ground_outline, obstacles_from_rocks, outline_from_vertices
from rocky7.hardware.vehicle import WHEEL_NAMES, WHEEL_WIDTH, Vehicle
from rocky7.world.chassis import ChassisEvent

__all__ = ["Obstacle", "above_ground_outline", "obstacles_from_rocks", "outline_from_vertices", "ContactWorld",
           "ContactResult", "PHYSICS_STEP"]

ROVER_TYPE = 1
ROCK_TYPE = 2
PHYSICS_STEP = 0.01  # [s] fixed pymunk step (project choice: 3 mm of travel at 30 cm/s)


@dataclass(frozen=True)
class ContactResult:
    poses: np.ndarray  # (n, 3) [m, m, rad]
    times: np.ndarray  # (n,) [s]
    events: list[ChassisEvent]


@dataclass
class ContactWorld:
    """pymunk space with the obstacles and the vehicle's body."""

    obstacles: list[Obstacle]
    vehicle: Vehicle = field(default_factory=Vehicle)
    step: float = PHYSICS_STEP  # [s]

    def __post_init__(self) -> None:
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.iterations = 20
        for ob in self.obstacles:
            shape = pymunk.Poly(self.space.static_body, [tuple(map(float, p)) for p in ob.outline])
            shape.collision_type = ROCK_TYPE
            shape.friction = 0.6
            shape.elasticity = 0.0
            shape.rock_id = ob.rock_id  # type: ignore[attr-defined]
            self.space.add(shape)
        self.body = pymunk.Body()
        self.space.add(self.body)
        boxes = [(0.0, 0.0, CHASSIS_LENGTH, CHASSIS_WIDTH)]
        boxes += [(float(wx), float(wy), WHEEL_DIAMETER, WHEEL_WIDTH) for wx, wy in self.vehicle.wheel_positions]
        total_area = sum(lx * ly for _, _, lx, ly in boxes)
        for part, (cx, cy, lx, ly) in zip(("chassis",) + WHEEL_NAMES, boxes):
            verts = [(cx - lx / 2, cy - ly / 2), (cx + lx / 2, cy - ly / 2), (cx + lx / 2, cy + ly / 2),
                     (cx - lx / 2, cy + ly / 2)]
            s = pymunk.Poly(self.body, verts)
            s.mass = MASS * (lx * ly) / total_area  # Table 1: 11.5 kg
            s.collision_type = ROVER_TYPE
            s.part = part  # type: ignore[attr-defined]
            s.friction = 0.6
            s.elasticity = 0.0
            self.space.add(s)
        self.body.center_of_gravity = (0.0, 0.0)  # the pose is of the vehicle centre; twists act there
        self._hits: list[tuple[pymunk.Vec2d, pymunk.Vec2d, int, str]] = []
        self.space.on_collision(ROVER_TYPE, ROCK_TYPE, pre_solve=self._touch)

    def _touch(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        """Called every step for every touching rover-rock pair: keep point, normal, rock."""
        cps = arbiter.contact_point_set
        p = cps.points[0].point_b if cps.points else arbiter.shapes[0].body.position
        rock = next((getattr(s, "rock_id", -1) for s in arbiter.shapes if s.collision_type == ROCK_TYPE), -1)
        part = next((getattr(s, "part", "chassis") for s in arbiter.shapes if s.collision_type == ROVER_TYPE),
                    "chassis")
        self._hits.append((pymunk.Vec2d(p.x, p.y), cps.normal, rock, part))

    def drive(self, start: np.ndarray, twist: tuple[float, float, float], duration: float,
              creep: np.ndarray | None = None, yaw_rate: float = 0.0, stop_on_contact: bool = True) -> ContactResult:
        """Integrate a constant body-frame twist (vx, vy [m/s], omega [rad/s]) for ``duration`` [s] from
        pose ``start`` (3,), plus a site-frame ``creep`` velocity (2,) [m/s] and extra ``yaw_rate``.
        Returns the poses at every physics step (row 0 the start) and the collision events."""
        b = self.body
        b.position = (float(start[0]), float(start[1]))
        b.angle = float(start[2])
        b.velocity = (0.0, 0.0)
        b.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(b)
        self._hits.clear()
        vx, vy, om = twist
        cv = np.zeros(2) if creep is None else np.asarray(creep, float)
        steps = max(1, int(math.ceil(duration / self.step - 1e-9)))
        dt_last = duration - (steps - 1) * self.step
        poses = [np.array([b.position.x, b.position.y, b.angle])]
        times = [0.0]
        events: list[ChassisEvent] = []
        t = 0.0
        pushing: list[pymunk.Vec2d] = []  # normals of the rocks pushed against in the last step
        for k in range(steps):
            dt = self.step if k < steps - 1 else dt_last
            c, s = math.cos(b.angle), math.sin(b.angle)
            cmd = (c * vx - s * vy, s * vx + c * vy)  # the wheels' own motion: what the motors push with
            vel = total = (cmd[0] + cv[0], cmd[1] + cv[1])  # with the slope's creep (and slip's yaw below)
            w = om + yaw_rate
            for nrm in pushing:  # deflect: slide along the rock's face (drop the push into it)
                into = vel[0] * nrm.x + vel[1] * nrm.y
                if into > 0:
                    vel = (vel[0] - into * nrm.x, vel[1] - into * nrm.y)
            b.velocity = vel
            b.angular_velocity = w
            self._hits.clear()
            self.space.step(dt)
            t += dt
            poses.append(np.array([b.position.x, b.position.y, b.angle]))
            times.append(t)
            # a collision: a touching rock the commanded motion pushes into (the normal points from the
            # rover to the rock); resting against a rock while moving away from it is not one, and neither is
            # the slope's creep (or the slip's yaw) into a rock beside the vehicle: the rock holds the vehicle
            # back from it (the velocity's part into its face is dropped at the next step) while the wheels
            # drive on along it
            hit = None
            pushing = []
            parts: list[str] = []  # the vehicle's parts the wheels' own motion pushes into a rock in this step
            for p, nrm, r, part in self._hits:
                rx, ry = p.x - b.position.x, p.y - b.position.y
                if (total[0] - w * ry) * nrm.x + (total[1] + w * rx) * nrm.y > 1e-4:
                    pushing.append(nrm)
                if (cmd[0] - om * ry) * nrm.x + (cmd[1] + om * rx) * nrm.y > 1e-4:
                    if part not in parts:
                        parts.append(part)
                    if hit is None:
                        hit = (p, r)
            if hit is not None and not events or (hit is not None and stop_on_contact):
                p, r = hit
                events.append(ChassisEvent("collision", t, float(p.x), float(p.y), f"chassis hit rock {r}",
                                           tuple(parts)))
                if stop_on_contact:
                    break
        b.velocity = (0.0, 0.0)
        b.angular_velocity = 0.0
        return ContactResult(np.array(poses), np.array(times), events)
