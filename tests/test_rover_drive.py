"""Closing the loop: Rocky 3 navigation + ORACLE perception + chassis/pymunk world + sensors + estimator,
on terrain files with explicit rocks (tests/data/terrains/).

The small driver loop below is how the executive wires the parts: the navigator's requests are
answered from the estimator (Localize: a lander fix), the oracle (DetectObstacles: classification
from the terrain's ground truth, labelled "oracle") and the world (Move: chassis + pymunk drive,
encoders and gyro into the estimator).  The navigator sees only the estimate and the classification.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rocky7.rover.estimation import StateEstimator
from rocky7.rover.navigation import (
    Arrived, CameraEnd, Classified, DetectObstacles, Failed, Localize, Localized, Move, Moved, NavState,
    Rocky3Navigator,
)
from rocky7.hardware.vehicle import Pose, Straight, Turn, Vehicle
from rocky7.world.chassis import Chassis, SlipModel
from rocky7.world.contact import ContactWorld, obstacles_from_rocks
from rocky7.world.oracle import OraclePerception
from rocky7.world.readings import Fix
from rocky7.world.sensors import LanderCamera, RateGyro, SensorFaults, WheelEncoders
from rocky7.world.terrain import load_terrain

DATA = Path(__file__).parent / "data" / "terrains"
S = NavState


def terrain(name, start):
    return load_terrain(DATA / f"{name}.toml", 0, lander=(0.5, 0.5), start=start)


def closed_loop(T, start, goal, seed=0, faults=None, max_requests=3000):
    rng = np.random.default_rng(seed)
    faults = faults or SensorFaults()
    veh = Vehicle()
    chassis = Chassis(T.height_at, veh, SlipModel())
    contact = ContactWorld(obstacles_from_rocks(T.rocks), veh)
    oracle = OraclePerception(T.height_at, bounds=(0.0, 0.0, T.width, T.length))
    enc, gyro = WheelEncoders(), RateGyro(rng)
    lander = LanderCamera(position=T.lander)
    true = np.array(start, float)
    est = StateEstimator(Pose(*start), veh)
    est.set_encoder_reference(enc.counts(), enc.metres_per_tick)
    est.calibrate_gyro(gyro.measure(np.zeros(200)))
    nav = Rocky3Navigator(goal=goal)
    log = {"motions": [], "events": [], "true": [true.copy()], "est": [est.pose], "faults": [], "fixes": 0}
    req = nav.start()
    for _ in range(max_requests):
        if isinstance(req, (Arrived, Failed)):
            break
        if isinstance(req, Localize):
            f = lander.measure(true[0], true[1], T.height_at, rng, faults)
            if isinstance(f, Fix):
                est.update_fix(f)
                log["fixes"] += 1
            req = nav.feed(Localized(est.pose))
        elif isinstance(req, DetectObstacles):
            req = nav.feed(Classified(oracle.classify(true[0], true[1], true[2], req.cameras.value)))
        elif isinstance(req, Move):
            r = chassis.drive(true, req.motion, rng, contact=contact, stalled_wheel=faults.stalled_wheel)
            true = r.final.copy()
            enc.rotate(r.wheel_rolling, faults)
            msg = est.propagate(req.motion, enc.counts(), gyro.measure(r.yaw_rates, faults))
            if msg:
                log["faults"].append(msg)
            log["motions"].append((req.motion, req.cameras, r.completed))
            log["events"].extend(r.events)
            log["true"].append(true.copy())
            log["est"].append(est.pose)
            req = nav.feed(Moved(est.pose, r.completed, r.events[0].detail if r.events else None))
    log["true"] = np.array(log["true"])
    return req, nav, log


def passes_between(track, a, b):
    """Does the (n, 2+) track cross the segment a-b between its ends?"""
    a, b = np.asarray(a, float), np.asarray(b, float)

    def cross(u, v):
        return u[0] * v[1] - u[1] * v[0]

    for p, q in zip(track[:-1, :2], track[1:, :2]):
        d = q - p
        den = cross(b - a, d)
        if den == 0:
            continue
        t = cross(p - a, d) / den
        s = cross(p - a, b - a) / den
        if 0 < t < 1 and 0 <= s <= 1:
            return True
    return False


def test_clear_straight_run_on_flat():
    T = terrain("rover_one_rock", (2.0, 3.5))
    req, nav, log = closed_loop(T, (1.0, 3.5, 0.0), (4.0, 3.5))
    assert isinstance(req, Arrived)
    assert all(isinstance(m, (Straight, Turn)) for m, _, _ in log["motions"])
    assert S.THREAD_THE_NEEDLE not in [e.target for e in nav.events]
    assert math.hypot(log["true"][-1, 0] - 4.0, log["true"][-1, 1] - 3.5) < 0.3
    assert log["events"] == [] and log["fixes"] == 1


def test_one_rock_dead_ahead_is_avoided():
    T = terrain("rover_one_rock", (2.0, 2.0))
    req, nav, log = closed_loop(T, (2.0, 2.0, 0.0), (4.5, 2.0))
    assert isinstance(req, Arrived)
    views = [e.reason for e in nav.events if e.target is S.TURN_IN_PLACE]
    assert any("centre blocked" in v for v in views)  # the rock was seen dead ahead
    assert log["motions"][3][0] == Turn(-0.5)  # two nominal moves, then turned nominal rotation right
    assert log["events"] == []  # no collision
    assert math.hypot(log["true"][-1, 0] - 4.5, log["true"][-1, 1] - 2.0) < 0.3
    # went round it: somewhere beside the rock, more than its radius plus half the vehicle off its line
    near = log["true"][np.abs(log["true"][:, 0] - 3.3) < 0.3]
    assert np.all(np.abs(near[:, 1] - 2.0) > 0.3)


def test_fig7a_threads_the_needle_between_two_rocks():
    T = terrain("rover_fig7a", (2.0, 2.0))
    a, b = (T.rocks[0].x, T.rocks[0].y), (T.rocks[1].x, T.rocks[1].y)
    gap = math.hypot(a[0] - b[0], a[1] - b[1]) - 0.4
    assert 0.49 < gap < 2 * Vehicle().turning_envelope  # wider than the vehicle, inside the turning circle
    req, nav, log = closed_loop(T, (2.0, 2.0, 0.0), (5.5, 1.7))
    assert isinstance(req, Arrived)
    moves = [m for m, _, _ in log["motions"]]
    # left seen: nominal rotation right; right seen: half back left; then into the needle
    assert moves[1:3] == [Turn(-0.5), Turn(0.25)]
    assert S.THREAD_THE_NEEDLE in [e.target for e in nav.events]
    assert passes_between(log["true"], a, b)
    assert log["events"] == []


def test_dead_end_alley_backs_out_the_whole_length_and_resumes_turning():
    T = terrain("rover_dead_end", (2.0, 3.0))
    req, nav, log = closed_loop(T, (2.0, 3.0, 0.0), (6.5, 3.0))
    moves = log["motions"]
    back = [i for i, (m, _, _) in enumerate(moves) if isinstance(m, Straight) and m.distance < 0]
    assert len(back) == 1
    k = back[0]
    forward = 0
    j = k - 1
    while isinstance(moves[j][0], Straight) and moves[j][0].distance > 0:
        forward += 1
        j -= 1
    # backs out exactly what it drove into the alley, with the rear cameras, then resumes turning right
    assert forward >= 3
    assert moves[k][0].distance == pytest.approx(-0.25 * forward)
    assert moves[k][1] is CameraEnd.REAR
    assert moves[k + 1][0] == Turn(-0.5)
    assert "dead-end" in " ".join(e.reason for e in nav.events)
    # came back to the alley mouth
    mouth = log["true"][j + 1]
    assert np.hypot(*(log["true"][k + 1][:2] - mouth[:2])) < 0.05
    assert len(nav.dead_ends) == 1
    assert isinstance(req, Arrived) and log["events"] == []


def test_goal_beside_a_rock():
    T = terrain("rover_one_rock", (2.0, 2.0))
    req, nav, log = closed_loop(T, (2.0, 2.6, 0.0), (3.3, 2.55))
    assert isinstance(req, Arrived)
    assert math.hypot(log["true"][-1, 0] - 3.3, log["true"][-1, 1] - 2.55) < 0.3
    assert log["events"] == []


def test_runs_are_deterministic_from_the_seed():
    T = terrain("rover_fig7a", (2.0, 2.0))
    _, _, a = closed_loop(T, (2.0, 2.0, 0.0), (5.5, 1.7), seed=3)
    _, _, b = closed_loop(T, (2.0, 2.0, 0.0), (5.5, 1.7), seed=3)
    assert a["true"].tobytes() == b["true"].tobytes()
    _, _, c = closed_loop(T, (2.0, 2.0, 0.0), (5.5, 1.7), seed=4)
    assert c["true"].tobytes() != a["true"].tobytes()


def test_faults_stalled_wheel_and_lost_fix_are_recorded():
    T = terrain("rover_one_rock", (2.0, 3.5))
    req, nav, log = closed_loop(T, (1.0, 3.5, 0.0), (3.0, 3.5), faults=SensorFaults(stalled_wheel=1))
    assert log["faults"] and log["faults"][0] == "wheel stalled: left_middle"
    req, nav, log = closed_loop(T, (1.0, 3.5, 0.0), (3.0, 3.5), faults=SensorFaults(lander_fix_lost=True))
    assert log["fixes"] == 0 and isinstance(req, Arrived)  # dead reckoning from the start pose


def test_gyro_bias_jump_bends_the_true_path():
    T = terrain("rover_one_rock", (2.0, 3.5))
    _, _, ok = closed_loop(T, (1.0, 3.5, 0.0), (4.0, 3.5))
    _, _, bad = closed_loop(T, (1.0, 3.5, 0.0), (4.0, 3.5), faults=SensorFaults(gyro_bias_jump=math.radians(5)))
    # a +5 deg/s bias makes the rover think it turns left: it steers right of the line, away from the goal
    err_ok = abs(ok["true"][-1, 1] - 3.5)
    err_bad = np.max(np.abs(bad["true"][:, 1] - 3.5))
    assert err_bad > err_ok + 0.1
