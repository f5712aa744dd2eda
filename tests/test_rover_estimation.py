"""State estimation (Fig. 4 vehicle state): dead reckoning grows error with slip and drift, fixes reset it.

The world here is the real chassis model and sensors on a flat height field; the truth is
the chassis' true pose, independent of the estimator.
"""

import math

import numpy as np
import pytest

from rocky7.rover.estimation import StateEstimator
from rocky7.hardware.vehicle import Arc, Pose, Straight, Turn
from rocky7.world.chassis import Chassis, SlipModel
from rocky7.world.readings import BeaconReading
from rocky7.world.sensors import GyroModel, LanderCamera, RadioBeacon, RateGyro, SensorFaults, SunSensor, WheelEncoders
from rocky7.hardware.sun import SunModel


def flat(x, y):
    return np.zeros_like(np.asarray(x, float))


class World:
    def __init__(self, slip=SlipModel(base=0.0, noise=0.0), gyro=GyroModel(bias_sigma=0, bias_walk=0, noise_rms=0),
                 seed=0, faults=None):
        self.rng = np.random.default_rng(seed)
        self.chassis = Chassis(flat, slip_model=slip)
        self.enc = WheelEncoders()
        self.gyro = RateGyro(self.rng, gyro)
        self.faults = faults or SensorFaults()
        self.true = np.zeros(3)
        self.est = StateEstimator(Pose(0, 0, 0))
        self.est.set_encoder_reference(self.enc.counts(), self.enc.metres_per_tick)

    def move(self, m):
        stalled = self.faults.stalled_wheel
        r = self.chassis.drive(self.true, m, self.rng, stalled_wheel=stalled)
        self.true = r.final.copy()
        self.enc.rotate(r.wheel_rolling, self.faults)
        rates = self.gyro.measure(r.yaw_rates, self.faults)
        return self.est.propagate(m, self.enc.counts(), rates)

    def error(self):
        p = self.est.pose
        return math.hypot(p.x - self.true[0], p.y - self.true[1])

    def heading_error(self):
        return abs((self.est.pose.heading - self.true[2] + math.pi) % (2 * math.pi) - math.pi)


def test_dead_reckoning_is_exact_without_slip_or_drift():
    w = World()
    for m in (Straight(0.5), Turn(0.7), Arc(1.5, 0.6), Arc(-0.8, 0.4), Straight(-0.3), Turn(-1.2)):
        assert w.move(m) is None
    # left only with the encoder tick (4 um) and the gyro's sampling of the heading
    assert w.error() < 2e-3 and w.heading_error() < 2e-3
    assert w.true[2] == pytest.approx(0.7 * 0.97 - 1.2 * 0.97 + 0.6 / 1.5 - 0.4 / 0.8, abs=1e-3)


@pytest.mark.parametrize("slip", [0.05, 0.1, 0.2])
def test_position_error_grows_with_slip(slip):
    w = World(slip=SlipModel(base=slip, noise=0.0, turn_scrub=0.0))
    for _ in range(10):
        w.move(Straight(0.25))
    # the encoders count 2.5 m; the ground moved (1 - slip) of it
    assert w.error() == pytest.approx(slip * 2.5, rel=0.01)
    assert w.est.sigma_xy > 0.05 * 2.5 * 0.99


def test_heading_error_grows_with_gyro_bias_unless_calibrated():
    bias = math.radians(0.05)
    w = World(gyro=GyroModel(bias_sigma=0, bias_walk=0, noise_rms=0))
    w.gyro.bias = bias
    for _ in range(8):
        w.move(Straight(0.25))  # 8 x 0.833 s
    t = 8 * 0.25 / 0.3
    assert w.heading_error() == pytest.approx(bias * t, rel=0.05)
    # calibrated while standing still: the bias is estimated and removed
    w2 = World(gyro=GyroModel(bias_sigma=0, bias_walk=0, noise_rms=0))
    w2.gyro.bias = bias
    w2.est.calibrate_gyro(w2.gyro.measure(np.zeros(500)))
    for _ in range(8):
        w2.move(Straight(0.25))
    assert w2.heading_error() < bias * t / 20


def test_lander_fix_resets_the_position():
    w = World(slip=SlipModel(base=0.15, noise=0.0))
    for _ in range(12):
        w.move(Straight(0.25))
    before = w.error()
    assert before > 0.4
    cam = LanderCamera(position=(-1.0, 0.0))
    fix = cam.measure(w.true[0], w.true[1], flat, np.random.default_rng(9))
    w.est.update_fix(fix)
    assert w.error() < 3 * math.sqrt(2) * fix.sigma
    assert w.est.sigma_xy == fix.sigma
    # and grows again
    for _ in range(4):
        w.move(Straight(0.25))
    assert w.error() > 0.1


def test_beacon_and_sun_give_a_fix_out_of_the_landers_view():
    w = World(slip=SlipModel(base=0.15, noise=0.0))
    for _ in range(4):
        w.move(Turn(0.3))
        w.move(Straight(0.5))
    t = 9.5 * 3600
    sun = SunSensor(np.random.default_rng(1), SunModel())
    w.est.sigma_heading = math.radians(5)
    reading = sun.measure(w.true[2], 0.0, 0.0, t)
    w.est.update_sun(reading, t)
    assert w.heading_error() < math.radians(2)
    beacon = RadioBeacon(position=(20.0, 5.0))
    b = beacon.measure(w.true[0], w.true[1], w.true[2], np.random.default_rng(2))
    assert isinstance(b, BeaconReading)
    fix = w.est.update_beacon(b, beacon.position, *beacon.sigma(b.range))
    assert fix.source == "beacon"
    assert w.error() < 0.5  # ~20 m away: 0.15 m range, 0.7 m cross-range at 2 deg
    assert w.error() < 3 * math.sqrt(2) * fix.sigma


def test_stalled_wheel_is_reported():
    w = World(faults=SensorFaults(stalled_wheel=1))
    msg = w.move(Straight(0.5))
    assert msg == "wheel stalled: left_middle"
    # the estimate uses the bogie's other wheel, so the distance is still the commanded one
    assert w.est.pose.x == pytest.approx(0.5, abs=1e-3)
