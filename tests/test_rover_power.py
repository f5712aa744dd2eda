"""Power: Table 1 loads, NiCad battery, the one-axis pointable solar panel (rocky7/hardware/power.py)."""

import math

import numpy as np
import pytest

from rocky7.hardware.power import BATTERY_ENERGY, Battery, Loads, PowerSystem, SolarPanel


def test_table1_loads():
    assert Loads().power(motors_on=True) == 48.0
    assert Loads().power(motors_on=False) == 40.0


def test_battery_capacity_from_the_cell_choice():
    # 48 cells of 1.2 V, 1.2 Ah: 69.12 Wh
    assert BATTERY_ENERGY == pytest.approx(69.12 * 3600)


def test_panel_power_with_the_sun_overhead():
    p = SolarPanel()
    sun = np.array([0.0, 0.0, 1.0])
    direct = 590 * math.exp(-0.5)
    diffuse = 0.5 * (590 - direct)
    assert p.irradiance(sun, np.array([0, 0, 1.0])) == pytest.approx(direct + diffuse)
    assert p.power(sun, 0.0, heading=1.0) == pytest.approx(0.22 * 0.17 * (direct + diffuse))


def test_tilting_toward_a_low_sun_collects_more():
    p = SolarPanel()
    el = math.radians(40)
    sun = np.array([0.0, math.cos(el), math.sin(el)])  # due north, 40 deg up
    # rover facing north: the best tilt points the normal 50 deg forward (to the sun)
    assert p.best_tilt(sun, heading=math.pi / 2) == pytest.approx(math.radians(50))
    flat_w = p.power(sun, 0.0, heading=math.pi / 2)
    best = p.power(sun, math.radians(50), heading=math.pi / 2)
    direct = 590 * math.exp(-0.5 / math.sin(el))
    assert flat_w == pytest.approx(0.22 * 0.17 * (direct * math.sin(el) + 0.5 * (590 - direct) * math.sin(el)))
    # pointed at the sun: the whole beam, and the diffuse sky seen by a 50 deg tilted panel
    lost = 590 * math.sin(el) - direct * math.sin(el)
    assert best == pytest.approx(0.22 * 0.17 * (direct + 0.5 * lost * (1 + math.cos(math.radians(50))) / 2))
    assert best > flat_w * 1.25
    # facing east, tilting about the y axis cannot reach a northern sun: best tilt 0
    assert p.best_tilt(sun, heading=0.0) == pytest.approx(0.0, abs=1e-12)
    assert p.power(np.array([0, 0.6, -0.8]), 0.0, 0.0) == 0.0  # night


def test_energy_per_command_and_battery():
    ps = PowerSystem(panel=None)
    r = ps.consume("goto (1, 2) line 3", 100.0, motors_on=True, local_solar_time=10 * 3600)
    assert r.load == pytest.approx(4800.0) and r.solar == 0.0
    assert ps.battery.charge == pytest.approx(BATTERY_ENERGY - 4800.0)
    ps.consume("image line 4", 50.0, motors_on=False, local_solar_time=10 * 3600)
    assert ps.energy_used == pytest.approx(6800.0)
    assert [x.command for x in ps.records] == ["goto (1, 2) line 3", "image line 4"]


def test_solar_charging_with_efficiency_and_exhaustion():
    b = Battery(charge=0.5 * BATTERY_ENERGY)
    b.step(load=10.0, solar=20.0, dt=100.0)  # 1000 J surplus at 80 % charge efficiency
    assert b.charge == pytest.approx(0.5 * BATTERY_ENERGY + 800.0)
    ps = PowerSystem(panel=None, battery=Battery(charge=0.2 * BATTERY_ENERGY + 100.0))
    assert not ps.exhausted()
    ps.consume("drive", 10.0, True, 0.0)
    assert ps.exhausted()


def test_panel_tracks_the_sun_during_the_day():
    ps = PowerSystem()
    r = ps.consume("wait", 600.0, motors_on=False, local_solar_time=9 * 3600, heading=0.0)
    assert r.solar > 0 and ps.tilt > 0  # morning sun in the east, rover facing east: tilted forward
    night = ps.consume("wait", 600.0, motors_on=False, local_solar_time=0.0)
    assert night.solar == 0.0
