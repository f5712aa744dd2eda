"""Benchmark of the rover's standalone parts (issue 5): kinematics, chassis settling and slip, pymunk contact,
oracle perception, estimation, and whole Rocky 3 way-point episodes with ORACLE perception on mars_nominal.

    .venv/bin/python bench/bench_rover.py [--seeds N] [--out bench/RESULTS-rover.md]

Prints and writes medians (of repeated runs, measured in this run) and the episode outcomes.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from rocky7.rover.estimation import StateEstimator
from rocky7.rover.navigation import (
    Arrived, Classified, DetectObstacles, Failed, Localize, Localized, Move, Moved, NavState, Rocky3Navigator,
)
from rocky7.hardware.vehicle import Arc, Pose, Straight, Turn, Vehicle
from rocky7.world.chassis import Chassis
from rocky7.world.contact import ContactWorld, obstacles_from_rocks
from rocky7.world.oracle import OraclePerception
from rocky7.world.readings import Fix
from rocky7.world.sensors import LanderCamera, RateGyro, WheelEncoders
from rocky7.world.terrain import load_terrain

os.environ["ROCKY7_TERRAIN_CACHE"] = "off"  # runs generate their terrains, as the figures recorded before the cache did


def median_time(fn, repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def episode(T, chassis, contact, oracle, start, goal, seed):
    """One way-point with oracle perception; returns (outcome, simulated s, wall s, motions, collisions,
    stops, final true-goal distance, final localization error, time split)."""
    rng = np.random.default_rng(seed)
    veh = chassis.vehicle
    enc, gyro = WheelEncoders(), RateGyro(rng)
    lander = LanderCamera(position=T.lander)
    true = np.array(start, float)
    est = StateEstimator(Pose(*start), veh)
    est.set_encoder_reference(enc.counts(), enc.metres_per_tick)
    est.calibrate_gyro(gyro.measure(np.zeros(200)))
    nav = Rocky3Navigator(goal=goal)
    sim = 0.0
    split = {"drive": 0.0, "perceive": 0.0, "estimate": 0.0, "navigate": 0.0}
    collisions = stops = motions = 0
    t_start = time.perf_counter()
    t = time.perf_counter()
    req = nav.start()
    split["navigate"] += time.perf_counter() - t
    while not isinstance(req, (Arrived, Failed)):
        if isinstance(req, Localize):
            t = time.perf_counter()
            f = lander.measure(true[0], true[1], T.height_at, rng)
            if isinstance(f, Fix):
                est.update_fix(f)
            split["estimate"] += time.perf_counter() - t
            resp = Localized(est.pose)
        elif isinstance(req, DetectObstacles):
            t = time.perf_counter()
            resp = Classified(oracle.classify(true[0], true[1], true[2], req.cameras.value))
            split["perceive"] += time.perf_counter() - t
        else:
            assert isinstance(req, Move)
            t = time.perf_counter()
            r = chassis.drive(true, req.motion, rng, contact=contact)
            split["drive"] += time.perf_counter() - t
            t = time.perf_counter()
            true = r.final.copy()
            enc.rotate(r.wheel_rolling)
            est.propagate(req.motion, enc.counts(), gyro.measure(r.yaw_rates))
            split["estimate"] += time.perf_counter() - t
            sim += r.duration
            motions += 1
            collisions += sum(e.kind == "collision" for e in r.events)
            stops += not r.completed
            resp = Moved(est.pose, r.completed, r.events[0].detail if r.events else None)
        t = time.perf_counter()
        req = nav.feed(resp)
        split["navigate"] += time.perf_counter() - t
    wall = time.perf_counter() - t_start
    err = math.hypot(est.pose.x - true[0], est.pose.y - true[1])
    dist = math.hypot(goal[0] - true[0], goal[1] - true[1])
    outcome = "arrived" if isinstance(req, Arrived) else f"failed: {req.reason}"
    return outcome, sim, wall, motions, collisions, stops, dist, err, split


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5, help="terrain seeds for the episodes (default 5)")
    ap.add_argument("--out", default="bench/RESULTS-rover.md")
    args = ap.parse_args(argv)
    lines: list[str] = []

    def say(s=""):
        print(s)
        lines.append(s)

    veh = Vehicle()
    t0 = time.perf_counter()
    T = load_terrain("mars_nominal", 0)
    t_load = time.perf_counter() - t0
    chassis = Chassis(T.height_at, veh)
    contact = ContactWorld(obstacles_from_rocks(T.rocks), veh)
    oracle = OraclePerception(T.height_at, bounds=(0.0, 0.0, T.width, T.length))
    rng = np.random.default_rng(0)
    start = np.array([T.start[0], T.start[1], math.pi / 2])
    say("# Rover standalone parts: benchmark (issue 5)")
    say()
    say(f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, numpy {np.__version__}.  Command: `.venv/bin/python bench/bench_rover.py "
        f"--seeds {args.seeds}`.")
    say()
    say(f"mars_nominal seed 0 ({len(T.rocks)} rocks, {len(contact.obstacles)} taller than the 19.5 cm step as "
        f"pymunk obstacles) generated in {t_load:.2f} s (not part of the figures below).")
    say()
    say("| operation | median |")
    say("|---|---|")
    rows = [
        ("kinematics: Vehicle.apply(Arc) ", lambda: veh.apply(Pose(1, 2, 0.3), Arc(1.0, 0.25)), 2000),
        ("chassis settle, 100 poses (6 wheels x 21 footprint + 45 belly samples each)",
         lambda: chassis.settle(np.column_stack([np.linspace(5, 6, 100), np.full(100, 5.0), np.zeros(100)])), 50),
        ("chassis.drive Straight(0.25) without contact (slip, settle, limits, 100 Hz yaw)",
         lambda: chassis.drive(start, Straight(0.25), rng), 50),
        ("chassis.drive Straight(0.25) with pymunk contact (84 steps of 10 ms)",
         lambda: chassis.drive(start, Straight(0.25), rng, contact=contact), 50),
        ("chassis.drive Turn(0.5) with pymunk contact", lambda: chassis.drive(start, Turn(0.5), rng, contact=contact), 50),
        ("oracle classify (front, 2 cm samples)", lambda: oracle.classify(*start), 200),
    ]
    for name, fn, rep in rows:
        say(f"| {name} | {median_time(fn, rep) * 1e3:.3f} ms |")
    say()
    say("## Way-point episodes with ORACLE perception (navigation + world, no stereo)")
    say()
    say("From the start (7.5, 2.5) facing north to a goal 8 m north (7.5, 10.5) and to one 6 m north-east "
        "(11.5, 7.0), mars_nominal seeds 0..N-1, run seed = terrain seed.")
    say()
    say("| seed | goal | outcome | motions | simulated [s] | wall [s] | real-time factor | collisions | stops "
        "| goal distance [m] | localization error [m] |")
    say("|---|---|---|---|---|---|---|---|---|---|---|")
    total_sim = total_wall = 0.0
    arrived = n = 0
    split_sum = {"drive": 0.0, "perceive": 0.0, "estimate": 0.0, "navigate": 0.0}
    for seed in range(args.seeds):
        T = load_terrain("mars_nominal", seed)
        chassis = Chassis(T.height_at, veh)
        contact = ContactWorld(obstacles_from_rocks(T.rocks), veh)
        oracle = OraclePerception(T.height_at, bounds=(0.0, 0.0, T.width, T.length))
        for goal in ((7.5, 10.5), (11.5, 7.0)):
            out, sim, wall, mot, col, stp, dist, err, split = episode(
                T, chassis, contact, oracle, (T.start[0], T.start[1], math.pi / 2), goal, seed)
            for k in split_sum:
                split_sum[k] += split[k]
            total_sim += sim
            total_wall += wall
            n += 1
            arrived += out == "arrived"
            say(f"| {seed} | {goal} | {out} | {mot} | {sim:.0f} | {wall:.2f} | {sim / wall:.0f}x | {col} | {stp} "
                f"| {dist:.2f} | {err:.3f} |")
    say()
    say(f"Arrived {arrived}/{n}.  Overall real-time factor (simulated driving time / wall time, oracle "
        f"perception, no stereo, no perception time simulated): {total_sim / total_wall:.0f}x.")
    tot = sum(split_sum.values())
    say("Where the wall time goes: " + ", ".join(f"{k} {100 * v / tot:.0f} %" for k, v in split_sum.items()) + ".")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
