"""Rocky 7's power: loads (Table 1), NiCad batteries (Table 4), the one-axis pointable solar panel (section 2).

Loads, Table 1: computer 28 W, sensors 6 W, motors 8 W nominal, power
conditioning 6 W (48 W in all).  The computer, sensors and conditioning run
all the time the rover is awake; the motors draw their nominal 8 W while
wheels, steering or arm move (project reading of "nominal": the paper gives
no motor power curve).

Battery (Table 4: Panasonic P-120AS 4/5Af NiCad cells; project choices
beside each number): 1.2 V and 1.2 Ah per cell (the "120" of the part:
1200 mAh nominal); 12 cells in series (14.4 V, above the 12 and 15 V rails
of the DC/DC converters, Table 4) and 4 strings in parallel: 48 cells of
about 30 g, 1.5 kg, with wiring and case the 2 kg of Table 1.  Capacity
4.8 Ah x 14.4 V = 69 Wh; usable down to 20 % state of charge; charge
efficiency 0.8 (NiCad's coulombic losses).

Solar panel (section 2: "tilted to the average sun angle in the sky", one
d.o.f.; Table 1 lists an optional 2 kg panel).  Project choices: 0.22 m^2
(the size of Sojourner's panel, a rover of the same size), cell efficiency
0.17 (GaAs cells of the era); the tilt axis is the rover's y axis (the
panel normal turns in the rover's x-z plane), tilt 0 = normal straight up,
+ tilts the normal forward, range +-60 deg.  Irradiance at the ground:
SOLAR_IRRADIANCE_MARS (590 W/m^2 at the mean distance) times the direct
beam transmission exp(-tau / sin(elevation)) with the optical depth
tau = 0.5 (Pathfinder measured about 0.5 at its landing season), plus a
diffuse sky term of ``diffuse_fraction`` of the lost beam spread
isotropically (project choice 0.5: Mars' dust forward-scatters much of the
light it removes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rocky7.constants import POWER_COMPUTER, POWER_CONDITIONING, POWER_MOTORS_NOMINAL, POWER_SENSORS
from rocky7.hardware.vehicle import body_to_site
from rocky7.hardware.sun import SOLAR_IRRADIANCE_MARS, SunModel

CELL_VOLTAGE = 1.2  # [V] NiCad nominal
CELL_CAPACITY = 1.2  # [Ah] P-120AS (project reading of the part number)
CELLS_SERIES = 12  # project choice (see module doc)
STRINGS_PARALLEL = 4  # project choice
BATTERY_ENERGY = CELL_VOLTAGE * CELL_CAPACITY * CELLS_SERIES * STRINGS_PARALLEL * 3600.0  # [J] 69.1 Wh
PANEL_AREA = 0.22  # [m^2] project choice (Sojourner's panel size)
PANEL_EFFICIENCY = 0.17  # project choice
OPTICAL_DEPTH = 0.5  # Pathfinder's measured tau near landing (project choice)
PANEL_TILT_LIMIT = math.radians(60.0)  # [rad] project choice


@dataclass(frozen=True)
class Loads:
    computer: float = POWER_COMPUTER  # [W] Table 1
    sensors: float = POWER_SENSORS  # [W] Table 1
    motors: float = POWER_MOTORS_NOMINAL  # [W] Table 1, nominal
    conditioning: float = POWER_CONDITIONING  # [W] Table 1

    def power(self, motors_on: bool) -> float:
        """[W] total draw."""
        return self.computer + self.sensors + self.conditioning + (self.motors if motors_on else 0.0)


@dataclass(frozen=True)
class SolarPanel:
    area: float = PANEL_AREA  # [m^2]
    efficiency: float = PANEL_EFFICIENCY
    optical_depth: float = OPTICAL_DEPTH
    diffuse_fraction: float = 0.5
    tilt_limit: float = PANEL_TILT_LIMIT  # [rad]

    def normal(self, tilt: float, heading: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
        """(3,) panel normal in the site frame for a ``tilt`` [rad] about the rover's y axis."""
        n_body = np.array([math.sin(tilt), 0.0, math.cos(tilt)])
        return body_to_site(heading, pitch, roll) @ n_body

    def irradiance(self, sun_dir: np.ndarray, normal: np.ndarray) -> float:
        """[W/m^2] on a surface with site-frame unit ``normal``, sun toward unit ``sun_dir``."""
        el_sin = float(sun_dir[2])
        if el_sin <= 0.0:
            return 0.0
        direct = SOLAR_IRRADIANCE_MARS * math.exp(-self.optical_depth / max(el_sin, 0.05))
        lost = SOLAR_IRRADIANCE_MARS * el_sin - direct * el_sin  # beam removed from a level surface
        diffuse = self.diffuse_fraction * max(lost, 0.0) * (1.0 + float(normal[2])) / 2.0  # isotropic sky
        return direct * max(0.0, float(np.dot(sun_dir, normal))) + diffuse

    def power(self, sun_dir: np.ndarray, tilt: float, heading: float, pitch: float = 0.0, roll: float = 0.0) -> float:
        """[W] electrical power collected."""
        t = float(np.clip(tilt, -self.tilt_limit, self.tilt_limit))
        return self.area * self.efficiency * self.irradiance(sun_dir, self.normal(t, heading, pitch, roll))

    def best_tilt(self, sun_dir: np.ndarray, heading: float, pitch: float = 0.0, roll: float = 0.0) -> float:
        """[rad] the tilt that points the normal closest to the sun (within the limits): the sun's
        direction in the rover's x-z plane."""
        s = body_to_site(heading, pitch, roll).T @ np.asarray(sun_dir, float)
        return float(np.clip(math.atan2(s[0], s[2]), -self.tilt_limit, self.tilt_limit))


@dataclass
class Battery:
    energy: float = BATTERY_ENERGY  # [J] capacity
    charge: float = BATTERY_ENERGY  # [J] stored now
    min_state: float = 0.2  # usable down to this state of charge
    charge_efficiency: float = 0.8

    @property
    def state_of_charge(self) -> float:
        return self.charge / self.energy

    @property
    def usable(self) -> float:
        """[J] left above the minimum state of charge."""
        return max(0.0, self.charge - self.min_state * self.energy)

    def step(self, load: float, solar: float, dt: float) -> float:
        """Run ``dt`` [s] at ``load`` [W] with ``solar`` [W] collected; returns the net energy [J] drawn."""
        net = (load - solar) * dt
        if net >= 0:
            self.charge -= net
        else:
            self.charge = min(self.energy, self.charge - net * self.charge_efficiency)
        return net


@dataclass(frozen=True)
class EnergyRecord:
    command: str  # what ran (the executive's command label, with its source line)
    duration: float  # [s]
    load: float  # [J] drawn by the loads
    solar: float  # [J] collected
    state_of_charge: float  # after


@dataclass
class PowerSystem:
    """Energy accounting per command: ``consume(label, duration, motors_on, ...)``."""

    loads: Loads = field(default_factory=Loads)
    panel: SolarPanel | None = field(default_factory=SolarPanel)
    battery: Battery = field(default_factory=Battery)
    sun: SunModel = field(default_factory=SunModel)
    track_sun: bool = True  # point the panel at its best tilt for each command

    def __post_init__(self) -> None:
        self.records: list[EnergyRecord] = []
        self.tilt = 0.0

    @property
    def energy_used(self) -> float:
        """[J] drawn by the loads so far."""
        return sum(r.load for r in self.records)

    def consume(self, command: str, duration: float, motors_on: bool, local_solar_time: float,
                heading: float = 0.0, pitch: float = 0.0, roll: float = 0.0) -> EnergyRecord:
        """Account for one command lasting ``duration`` [s] starting at ``local_solar_time`` [s]; the sun is
        taken at the command's mid-time (commands last minutes, the sun moves 0.25 deg/min)."""
        if duration < 0:
            raise ValueError("duration must be >= 0")
        load_w = self.loads.power(motors_on)
        solar_w = 0.0
        if self.panel is not None:
            s = self.sun.direction(local_solar_time + duration / 2.0)
            if self.track_sun:
                self.tilt = self.panel.best_tilt(s, heading, pitch, roll)
            solar_w = self.panel.power(s, self.tilt, heading, pitch, roll)
        self.battery.step(load_w, solar_w, duration)
        rec = EnergyRecord(command, duration, load_w * duration, solar_w * duration, self.battery.state_of_charge)
        self.records.append(rec)
        return rec

    def exhausted(self) -> bool:
        return self.battery.usable <= 0.0
