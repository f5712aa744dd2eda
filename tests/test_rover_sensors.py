"""Sensor noise models and fault hooks (rocky7/world/sensors.py)."""

import math

import numpy as np
import pytest

from rocky7.world.sensors import (
    AccelerometerModel, Accelerometers, GyroModel, LanderCamera, RadioBeacon, RateGyro, SensorFaults, SunSensor,
    WheelEncoders,
)
from rocky7.world.readings import BeaconReading, Fix, Unavailable
from rocky7.hardware.vehicle import body_to_site
from rocky7.rover.estimation import heading_from_sun, tilt_from_accel
from rocky7.hardware.sun import SunModel


def flat(x, y):
    return np.zeros_like(np.asarray(x, float))


def test_body_to_site_conventions():
    r = body_to_site(0.0, math.radians(30), 0.0)  # nose up 30 deg
    assert r @ np.array([1.0, 0, 0]) == pytest.approx([math.cos(math.radians(30)), 0, 0.5])
    r = body_to_site(0.0, 0.0, math.radians(30))  # left side up
    assert r @ np.array([0, 1.0, 0]) == pytest.approx([0, math.cos(math.radians(30)), 0.5])
    r = body_to_site(math.pi / 2, 0.0, 0.0)
    assert r @ np.array([1.0, 0, 0]) == pytest.approx([0, 1, 0], abs=1e-12)


def test_encoders_count_wheel_turns_and_a_stall_stops_one():
    enc = WheelEncoders()
    assert enc.counts_per_rev == 2048 * 150
    circ = math.pi * 0.13
    enc.rotate(np.full(6, circ))
    assert list(enc.counts()) == [307200] * 6
    enc.rotate(np.full(6, circ / 2), SensorFaults(stalled_wheel=2))
    assert list(enc.counts()) == [460800, 460800, 307200, 460800, 460800, 460800]


def test_gyro_saturates_at_100_deg_per_s_and_quantises():
    g = RateGyro(np.random.default_rng(0), GyroModel(bias_sigma=0, bias_walk=0, noise_rms=0))
    out = g.measure(np.array([3.0, -3.0, 0.5]))
    assert out[0] == pytest.approx(math.radians(100)) and out[1] == pytest.approx(-math.radians(100))
    res = math.radians(100) / 32768
    assert out[2] == pytest.approx(0.5, abs=res / 2) and (out[2] / res) == pytest.approx(round(out[2] / res))


def test_gyro_bias_and_bias_jump():
    g = RateGyro(np.random.default_rng(1), GyroModel(bias_walk=0.0))
    still = g.measure(np.zeros(20000))
    # mean of 20,000 samples with 0.01 deg/s noise: the bias to 1e-7 rad/s
    assert still.mean() == pytest.approx(g.bias, abs=2e-6)
    jump = g.measure(np.zeros(20000), SensorFaults(gyro_bias_jump=math.radians(1.0)))
    assert jump.mean() - still.mean() == pytest.approx(math.radians(1.0), abs=4e-6)


def test_gyro_bias_random_walk_spreads_as_sqrt_time():
    # 200 gyros, 100 s each: the bias spread grows to bias_walk * sqrt(100 s)
    m = GyroModel(bias_sigma=0.0, noise_rms=0.0)
    ends = []
    for s in range(200):
        g = RateGyro(np.random.default_rng(s), m)
        g.measure(np.zeros(10000))
        ends.append(g.bias)
    assert np.std(ends) == pytest.approx(m.bias_walk * 10.0, rel=0.2)


def test_accelerometers_give_tilt():
    acc = Accelerometers(np.random.default_rng(2))
    f = acc.measure(math.radians(10), math.radians(-5), n=400)
    # at rest the x axis reads g sin(pitch)
    assert f[:, 0].mean() == pytest.approx(3.71 * math.sin(math.radians(10)), abs=0.01)
    pitch, roll = tilt_from_accel(f)
    assert pitch == pytest.approx(math.radians(10), abs=math.radians(0.1))
    assert roll == pytest.approx(math.radians(-5), abs=math.radians(0.1))
    big = Accelerometers(np.random.default_rng(2), AccelerometerModel(gravity=30.0)).measure(0.0, 0.0)
    assert big[0, 2] == pytest.approx(2 * 9.80665)  # saturates at +2 g


def test_sun_sensor_heading_and_availability():
    sun = SunModel()
    ss = SunSensor(np.random.default_rng(3), sun)
    t = 9.0 * 3600  # 09:00 local solar time: the sun ~35 deg up in the east
    errs = []
    for h in np.linspace(-3, 3, 25):
        v = ss.measure(h, math.radians(8), math.radians(-4), t)
        assert not isinstance(v, Unavailable)
        est = heading_from_sun(v, math.radians(8), math.radians(-4), sun.direction(t))
        errs.append((est - h + math.pi) % (2 * math.pi) - math.pi)
    assert np.std(errs) < math.radians(1.5) and abs(np.mean(errs)) < math.radians(0.5)
    # at noon the sun is 90 - (19.13 - 14.95) = 85.8 deg up: above the 80 deg limit
    noon = ss.measure(0.0, 0.0, 0.0, 12 * 3600)
    assert isinstance(noon, Unavailable) and "too high" in noon.reason
    dawn = ss.measure(0.0, 0.0, 0.0, 6.5 * 3600)
    assert isinstance(dawn, Unavailable) and "too low" in dawn.reason
    assert isinstance(ss.measure(0, 0, 0, t, SensorFaults(sun_sensor_failed=True)), Unavailable)


def test_lander_fix_error_grows_with_range():
    cam = LanderCamera(position=(0.0, 0.0))
    rng = np.random.default_rng(4)
    for r, expect in ((2.0, math.hypot(0.002 * 4, 0.004)), (8.0, math.hypot(0.002 * 64, 0.016))):
        fx = [cam.measure(r, 0.0, flat, rng) for _ in range(400)]
        assert all(isinstance(f, Fix) for f in fx)
        err = np.array([[f.x - r, f.y] for f in fx])
        # radial (x) error 1-sigma 0.002 r^2, cross-range (y) 0.002 r
        assert np.std(err[:, 0]) == pytest.approx(0.002 * r * r, rel=0.15)
        assert np.std(err[:, 1]) == pytest.approx(0.002 * r, rel=0.15)
        assert fx[0].sigma == pytest.approx(expect / math.sqrt(2) + 1e-3)


def test_lander_fix_unavailable_beyond_range_hidden_or_lost():
    cam = LanderCamera(position=(0.0, 0.0))
    rng = np.random.default_rng(5)
    far = cam.measure(10.5, 0.0, flat, rng)
    assert isinstance(far, Unavailable) and "range" in far.reason

    def wall(x, y):  # a 1 m high wall at x in [3, 3.5]: the line of sight at x = 3 is at 1.5 - 1.05 * 3/6 ~ 0.98 m
        x = np.asarray(x, float)
        return np.where((x >= 3.0) & (x <= 3.5), 1.0, 0.0)

    hid = cam.measure(6.0, 0.0, wall, rng)
    assert isinstance(hid, Unavailable) and "hidden" in hid.reason
    low = lambda x, y: 0.5 * wall(x, y)  # noqa: E731  a 0.5 m wall is seen over
    assert isinstance(cam.measure(6.0, 0.0, low, rng), Fix)
    assert isinstance(cam.measure(2.0, 0.0, flat, rng, SensorFaults(lander_fix_lost=True)), Unavailable)


def test_beacon_range_and_bearing():
    b = RadioBeacon(position=(10.0, 0.0))
    rng = np.random.default_rng(6)
    rs = [b.measure(0.0, 0.0, math.pi / 2, rng) for _ in range(500)]
    assert all(isinstance(r, BeaconReading) for r in rs)
    # the beacon is east; the rover faces north: it is at -90 deg in the rover frame
    assert np.mean([r.bearing for r in rs]) == pytest.approx(-math.pi / 2, abs=0.01)
    assert np.std([r.range for r in rs]) == pytest.approx(0.05 + 0.005 * 10, rel=0.15)
    assert isinstance(b.measure(0, 0, 0, rng, SensorFaults(beacon_lost=True)), Unavailable)
    assert isinstance(RadioBeacon(position=(200.0, 0.0)).measure(0, 0, 0, rng), Unavailable)
