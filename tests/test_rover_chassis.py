"""Rocker-bogie settling, step and high-centring limits, slip (rocky7/world/chassis.py).

Hand-worked geometry: wheels at x = +0.24 (steered), -0.09, -0.24; track 0.41 m; the bogie pivot
mid-way between the double wheels at x = -0.165, the body pivot at x = 0.
"""

import math

import numpy as np
import pytest

from rocky7.hardware.vehicle import Arc, Straight, Turn
from rocky7.world.chassis import Chassis, SlipModel


def flat(x, y):
    return np.zeros_like(np.asarray(x, float))


def box(x0, x1, y0, y1, h):
    def f(x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        return np.where((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1), h, 0.0)
    return f


NO_NOISE = SlipModel(noise=0.0)
RNG = np.random.default_rng(0)


def test_flat_ground_is_level():
    cp = Chassis(flat).settle(np.array([[1.0, 2.0, 0.3]]))
    assert cp.z[0] == 0.0 and cp.pitch[0] == 0.0 and cp.roll[0] == 0.0
    assert cp.belly_margin[0] == pytest.approx(0.16)


def test_plane_slope_pitch_and_roll():
    g = 0.2
    ch = Chassis(lambda x, y: g * np.asarray(x, float))
    cp = ch.settle(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, math.pi / 2]]))
    assert cp.pitch[0] == pytest.approx(math.atan(g))  # nose up facing uphill
    assert cp.roll[0] == pytest.approx(0.0)
    assert cp.pitch[1] == pytest.approx(0.0, abs=1e-12)
    assert cp.roll[1] == pytest.approx(-math.atan(g))  # facing north, the left (west) side is down
    # the wheels rest on the uphill edge of their 8 cm width: 0.2 * 0.04 = 8 mm
    assert cp.z[1] == pytest.approx(0.008)


def test_one_wheel_on_a_block_through_rocker_and_bogie():
    # a 10 cm block under the left steered wheel only (wheel centre (0.24, 0.205))
    ch = Chassis(box(0.15, 0.33, 0.12, 0.29, 0.10))
    cp = ch.settle(np.array([[0.0, 0.0, 0.0]]))
    assert cp.wheel_z[0] == pytest.approx([0.1, 0, 0, 0, 0, 0])
    # left rocker: from the bogie pivot (x -0.165, z 0) to the wheel (0.24, 0.1); body pivot at x = 0
    zl = 0.1 * 0.165 / 0.405
    assert cp.z[0] == pytest.approx(zl / 2)
    assert cp.pitch[0] == pytest.approx(math.atan(0.1 / 0.405) / 2)  # the differential averages
    assert cp.roll[0] == pytest.approx(math.atan(zl / 0.41))


def test_step_too_high_stops_the_front_wheels():
    ch = Chassis(box(1.0, 9.0, -9.0, 9.0, 0.25), slip_model=SlipModel(base=0.0, noise=0.0))
    res = ch.drive(np.zeros(3), Straight(1.0), RNG)
    assert not res.completed and res.events[0].kind == "step"
    # the wheels' front edge (0.24 + 0.065 = 0.305 ahead of the centre) meets the wall at x = 0.695
    assert 0.68 <= res.final[0] <= 0.72
    assert res.wheel_rolling == pytest.approx(np.full(6, res.duration / (1.0 / 0.3)), rel=1e-9)


def test_climbable_step_is_climbed():
    ch = Chassis(box(1.0, 9.0, -9.0, 9.0, 0.15), slip_model=NO_NOISE)
    res = ch.drive(np.zeros(3), Straight(1.5), RNG)
    assert res.completed and res.events == []
    assert res.chassis.pitch.max() > 0.1  # tilted while climbing
    assert res.chassis.z[-1] == pytest.approx(0.15)  # all six wheels on top at x = 1.47


def test_high_centring_between_the_wheels():
    # an 18 cm ridge |y| <= 0.10 m between the wheels (their inner edges at +-0.165 m): no wheel touches it
    ch = Chassis(box(0.5, 0.6, -0.10, 0.10, 0.18), slip_model=SlipModel(base=0.0, noise=0.0))
    res = ch.drive(np.zeros(3), Straight(1.0), RNG)
    assert not res.completed and res.events[0].kind == "high-centre"
    # the belly's front edge (0.205 m ahead) reaches the ridge at x = 0.295
    assert 0.28 <= res.final[0] <= 0.30
    # a 15 cm ridge passes under the 16 cm clearance
    ok = Chassis(box(0.5, 0.6, -0.10, 0.10, 0.15), slip_model=NO_NOISE).drive(np.zeros(3), Straight(1.0), RNG)
    assert ok.completed


def test_slip_on_flat_uphill_downhill():
    res = Chassis(flat, slip_model=NO_NOISE).drive(np.zeros(3), Straight(1.0), RNG)
    assert res.final[0] == pytest.approx(0.98)  # 2 % base slip
    assert res.wheel_rolling == pytest.approx(np.ones(6))  # the encoders see the commanded metre
    a = math.radians(10)
    up = Chassis(lambda x, y: math.tan(a) * np.asarray(x, float), slip_model=NO_NOISE)
    r = up.drive(np.zeros(3), Straight(1.0), RNG)
    assert r.slip == pytest.approx(0.02 + 1.2 * math.sin(a))
    assert r.final[0] == pytest.approx(1 - 0.02 - 1.2 * math.sin(a))
    r = up.drive(np.array([0.0, 0.0, math.pi]), Straight(1.0), RNG)  # facing downhill
    assert r.slip == pytest.approx(0.02 - 0.4 * math.sin(a))
    # backing up the hill (facing downhill, moving backward) is uphill travel
    r = up.drive(np.array([0.0, 0.0, math.pi]), Straight(-1.0), RNG)
    assert r.slip == pytest.approx(0.02 + 1.2 * math.sin(a))


def test_side_slope_creeps_downhill():
    a = math.radians(10)
    ch = Chassis(lambda x, y: math.tan(a) * np.asarray(y, float), slip_model=SlipModel(base=0.0, noise=0.0))
    r = ch.drive(np.zeros(3), Straight(1.0), RNG)  # facing east, the slope rises to the north (left)
    assert r.final[1] == pytest.approx(-0.3 * math.sin(a), rel=1e-3)  # creeps south, downhill


def test_loose_soil_and_noise_draw_from_the_generator():
    ch = Chassis(flat, slip_model=SlipModel(loose=0.1, noise=0.02))
    a = ch.drive(np.zeros(3), Straight(1.0), np.random.default_rng(5))
    b = ch.drive(np.zeros(3), Straight(1.0), np.random.default_rng(5))
    assert a.final[0] == b.final[0]
    assert 0.8 < a.final[0] < 0.95


def test_turn_scrub_and_yaw_rates():
    ch = Chassis(flat, slip_model=NO_NOISE)
    r = ch.drive(np.zeros(3), Turn(1.0), RNG)
    assert r.final[2] == pytest.approx(0.97)  # 3 % of a rotation about the axis lost to scrub
    # the gyro's true rates integrate to the heading change
    assert np.sum(r.yaw_rates) / 100.0 == pytest.approx(0.97, abs=2e-3)
    r = ch.drive(np.zeros(3), Arc(1.0, 0.5), RNG)
    assert r.final[2] == pytest.approx(0.5 * 0.98)


def test_stalled_wheel_drags_and_yaws():
    ch = Chassis(flat, slip_model=NO_NOISE)
    r = ch.drive(np.zeros(3), Straight(1.0), RNG, stalled_wheel=4)  # right middle wheel
    assert r.final[0] < 0.83  # slip 0.02 + 1/6
    assert r.final[2] < 0  # dragged on the right: yaws right


def test_zero_and_long_motions():
    ch = Chassis(flat, slip_model=NO_NOISE)
    for m in (Straight(0.0), Turn(0.0)):
        r = ch.drive(np.array([1.0, 1.0, 0.5]), m, RNG)
        assert r.completed and r.final == pytest.approx([1.0, 1.0, 0.5]) and r.duration == 0.0
    r = ch.drive(np.zeros(3), Straight(-6.0), RNG)  # 20 s backward, 2,000 samples
    assert r.completed and r.final[0] == pytest.approx(-6.0 * 0.98)
    assert r.yaw_rates.shape == (2000,)
