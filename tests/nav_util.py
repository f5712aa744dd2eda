"""Helpers of the navigation tests: drive a navigator with exact kinematics, without the simulator."""

from __future__ import annotations

from collections.abc import Callable

from rocky7.hardware.vehicle import Pose, Turn, Vehicle
from rocky7.rover.navigation import (
    Arrived, Classified, DetectObstacles, Failed, Localize, Localized, Move, Moved, Request, Rocky3Navigator,
)
from rocky7.world.readings import ObstacleClassification

VEH = Vehicle()


def scripted(nav: Rocky3Navigator, pose: Pose, view: Callable[[Pose, DetectObstacles], ObstacleClassification],
             limit: int = 400,
             refuse: Callable[[Pose, Move], str | None] | None = None,
             made: Callable[[Pose, Move], None] | None = None,
             stop: Callable[[Pose, Move], str | None] | None = None) -> tuple[Request, list[float], Pose, int, list[Pose]]:
    """Drive ``nav`` from ``pose``: ``view(pose, request)`` is the classification the requested look gives there; ``refuse(pose, move)``
    (optional), the hazard check: the reason the motion is not made, or None; ``made(pose, move)`` (optional) is
    told of each motion made, from the pose it started at; ``stop(pose, move)`` (optional), the world: why the
    wheels stop where the motion starts (the motion not made, reported stopped), or None.  Returns the final
    request, the turns made [rad], the final pose, the number of refusals and the poses the vehicle stood at."""
    req = nav.start()
    turns: list[float] = []
    refusals = 0
    stood = [pose]
    for _ in range(limit):
        if isinstance(req, (Arrived, Failed)):
            break
        if isinstance(req, Localize):
            req = nav.feed(Localized(pose))
        elif isinstance(req, DetectObstacles):
            req = nav.feed(Classified(view(pose, req)))
        else:
            assert isinstance(req, Move)
            why = refuse(pose, req) if refuse is not None else None
            if why is not None:
                refusals += 1
                req = nav.feed(Moved(pose, False, why, refused=True))
                continue
            stopped = stop(pose, req) if stop is not None else None
            if stopped is not None:
                req = nav.feed(Moved(pose, False, stopped))
                continue
            if made is not None:
                made(pose, req)
            if isinstance(req.motion, Turn):
                turns.append(req.motion.angle)
            pose = VEH.apply(pose, req.motion)
            stood.append(pose)
            req = nav.feed(Moved(pose))
    return req, turns, pose, refusals, stood
