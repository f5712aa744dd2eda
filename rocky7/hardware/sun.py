"""The sun's direction over the site at a given local solar time.

A standard spherical-astronomy model on Mars: the solar declination follows
from the areocentric solar longitude L_s and Mars' obliquity, the hour angle
from the local (true) solar time, 15 deg per Mars hour.  The site frame is
x east, y north, z up (LANGUAGE.md).  The site's latitude and season are
project settings, not facts of the paper: by default the Mars Pathfinder
landing site (Ares Vallis, 19.1 deg N) near its landing season, the nearest
real context for a 1997 Rocky 7 test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MARS_OBLIQUITY = math.radians(25.19)  # [rad] Mars' axial tilt (standard value)
SOLAR_IRRADIANCE_MARS = 590.0  # [W/m^2] mean solar constant at Mars, 1361 W/m^2 / 1.524^2 AU^2
DEFAULT_LATITUDE = math.radians(19.13)  # [rad] Pathfinder landing site, Ares Vallis (project choice)
DEFAULT_SOLAR_LONGITUDE = math.radians(142.7)  # [rad] L_s at Pathfinder's landing (project choice)


@dataclass(frozen=True)
class SunModel:
    latitude: float = DEFAULT_LATITUDE  # [rad] planetocentric latitude of the site
    solar_longitude: float = DEFAULT_SOLAR_LONGITUDE  # [rad] areocentric L_s (season)

    @property
    def declination(self) -> float:
        """[rad] solar declination: sin(delta) = sin(obliquity) * sin(L_s)."""
        return math.asin(math.sin(MARS_OBLIQUITY) * math.sin(self.solar_longitude))

    def direction(self, local_solar_time: float) -> np.ndarray:
        """Unit vector (3,) from the ground toward the sun in the site frame (x east, y north, z up).

        ``local_solar_time`` is in seconds after local midnight (a Mars "hour" is
        1/24 of a sol).  Below the horizon the z component is negative.
        """
        h = (local_solar_time / 3600.0 - 12.0) * math.radians(15.0)  # hour angle [rad]
        d, p = self.declination, self.latitude
        east = -math.cos(d) * math.sin(h)
        north = math.cos(p) * math.sin(d) - math.sin(p) * math.cos(d) * math.cos(h)
        up = math.sin(p) * math.sin(d) + math.cos(p) * math.cos(d) * math.cos(h)
        v = np.array([east, north, up], dtype=float)
        return v / np.linalg.norm(v)

    def elevation(self, local_solar_time: float) -> float:
        """[rad] sun elevation above the horizon."""
        return math.asin(float(np.clip(self.direction(local_solar_time)[2], -1.0, 1.0)))

    def azimuth(self, local_solar_time: float) -> float:
        """[rad] direction of the sun in the ground plane, from +x (east) counter-clockwise,
        the same convention as the rover's heading."""
        v = self.direction(local_solar_time)
        return math.atan2(v[1], v[0])
