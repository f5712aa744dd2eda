"""Rocky 7's point spectrometer as an instrument model (Table 3, sections 2 and 5, Fig. 10).

An Ocean Optics S1000 in the chassis, 360-850 nm (Table 3), fed by a fibre from the end effector:
light enters through the hub holes when the scoops are at the aperture angle, a 45 deg mirror in the
hub and a second mirror on the scoop axis send it into the fibre (section 2).  The model:

* **Field of view and spot** (:func:`spot_on_plane`): the fibre's cone, full angle 25.4 deg (project
  choice: a bare fused-silica fibre of numerical aperture 0.22, the common Ocean Optics fibre,
  accepts 2 asin(0.22) = 25.4 deg), from the ~1 mm aperture.  On a plane at distance d the spot is
  an ellipse: minor diameter aperture + 2 d tan(FOV/2), major = minor / cos(emission angle).  The 680 nm
  laser (Table 3, section 5) marks the spot's centre.
* **Illumination**: direct sun on the target, cos(incidence) = max(0, sun . n) with ``SunModel`` at the
  mission's local solar time, plus a small diffuse sky term (Mars' dusty sky, project choice
  ``SKY_DIFFUSE``).  No reading when the sun is down.
* **Signal and noise** (:class:`SpectrometerConfig`): electrons per band
  N = N_full * response(lambda) * illumination / illumination_at_calibration * R(lambda) plus a dark
  signal; shot noise (variance = electrons) and read noise, averaged over ``scans``.  ``snr`` fixes
  N_full: the white reference at the detector's peak has that signal-to-noise ratio (the integration
  time is set on the white target, as an operator of an S1000 does).  ``response`` is the relative
  product of the solar photon spectrum (5778 K black body) and a silicon CCD's quantum efficiency
  (a smooth stand-in, project choice): low at 360 nm and at 850 nm, so the band ends are noisier.
* **Calibration**: a dark reference with the aperture closed, a white reference on the deployed white
  target (reflectance 0.99, Spectralon-like, project choice), then reflectance =
  R_white * (signal - dark) / (white - dark) (:func:`measure`).  A reading without a calibration, with
  the aperture closed, with the target still deployed or with a calibration older than
  ``max_calibration_age`` is a :class:`SpectrometerFault`.
* **Dust coating / soil mixing**: the target's true reflectance is the area mix of the materials in
  the spot, then (1 - f) * that + f * soil with f the terrain's ``dust_coating`` fraction.

Reflectance is "apparent": the calibration does not know the target's tilt, so a target lit at a
different incidence than the white target comes out scaled by the ratio of the illuminations.  The
matcher uses scale-free scores for that reason.  Every random draw comes from the
``numpy.random.Generator`` handed in.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from rocky7.hardware.scoops import ScoopState
from rocky7.science.library import SpectralLibrary

FIBRE_FOV_FULL = 2.0 * math.asin(0.22)  # [rad] 25.4 deg, bare fibre NA 0.22 (project choice)
APERTURE_DIAMETER = 0.001  # [m] hub hole (project choice, ~1 mm)
SKY_DIFFUSE = 0.15  # diffuse sky irradiance as a fraction of the direct sun at normal incidence (project choice)
WHITE_REFLECTANCE = 0.99  # white target reflectance, flat (Spectralon-like, project choice)
SOLAR_TEMPERATURE = 5778.0  # [K] effective temperature of the Sun (standard value)
DEFAULT_SNR = 250.0  # S1000/S2000-class spec sheet, "250:1 at full signal" (project choice of citation)
DEFAULT_READ_NOISE = 30.0  # [e-] rms per band and scan (project choice)
DEFAULT_DARK = 400.0  # [e-] dark signal per band and scan (project choice)
DEFAULT_MAX_CALIBRATION_AGE = 1800.0  # [s] half a Mars hour: the sun moves ~7 deg (project choice)


class SpectrometerFaultReason(str, Enum):
    NOT_CALIBRATED = "not calibrated"
    STALE_CALIBRATION = "calibration is stale"
    APERTURE_CLOSED = "aperture closed"
    APERTURE_OPEN = "aperture open"
    TARGET_DEPLOYED = "calibration target deployed"
    TARGET_NOT_DEPLOYED = "calibration target not deployed"
    NO_SUNLIGHT = "no sunlight"


class SpectrometerFault(Exception):
    def __init__(self, reason: SpectrometerFaultReason, detail: str) -> None:
        super().__init__(f"{reason.value}: {detail}")
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True)
class SpectrometerConfig:
    snr: float = DEFAULT_SNR  # white reference SNR at the detector's peak, one scan
    read_noise: float = DEFAULT_READ_NOISE  # [e-]
    dark: float = DEFAULT_DARK  # [e-]
    scans: int = 1  # scans averaged per spectrum
    fov_full_angle: float = FIBRE_FOV_FULL  # [rad]
    aperture_diameter: float = APERTURE_DIAMETER  # [m]
    max_calibration_age: float = DEFAULT_MAX_CALIBRATION_AGE  # [s]

    def __post_init__(self) -> None:
        if not (self.snr > 0 and self.scans >= 1 and self.read_noise >= 0 and self.dark >= 0):
            raise ValueError(f"bad spectrometer settings: {self}")

    @property
    def full_signal(self) -> float:
        """[e-] white-reference peak electrons that give ``snr``: N / sqrt(N + dark + read^2) = snr."""
        s2 = self.snr ** 2
        return 0.5 * (s2 + math.sqrt(s2 * s2 + 4.0 * s2 * (self.dark + self.read_noise ** 2)))


def instrument_response(wavelengths_nm: np.ndarray) -> np.ndarray:
    """Relative response (n,) in (0, 1], peak 1: solar photon flux (5778 K) x silicon CCD QE (stand-in)."""
    lam = np.asarray(wavelengths_nm, dtype=float) * 1e-9
    hc_k = 6.62607015e-34 * 2.99792458e8 / 1.380649e-23
    photons = lam ** -4 / np.expm1(hc_k / (lam * SOLAR_TEMPERATURE))  # photon radiance, arbitrary units
    qe = np.exp(-0.5 * ((wavelengths_nm - 550.0) / 170.0) ** 2)  # smooth Si CCD stand-in (project choice)
    r = photons * qe
    return r / r.max()


@dataclass(frozen=True)
class Spot:
    """Where the spectrometer looks: the laser-marked centre and the FOV footprint on the target plane."""

    centre: np.ndarray  # (3,) [m] site frame, where the 680 nm laser spot is
    distance: float  # [m] aperture to centre along the line of sight
    minor_diameter: float  # [m]
    major_diameter: float  # [m] stretched by the emission angle
    emission_angle: float  # [rad] line of sight vs the surface normal

    @property
    def area(self) -> float:
        return math.pi * self.minor_diameter * self.major_diameter / 4.0


def spot_on_plane(aperture: np.ndarray, line_of_sight: np.ndarray, plane_point: np.ndarray,
                  plane_normal: np.ndarray, fov_full_angle: float = FIBRE_FOV_FULL,
                  aperture_diameter: float = APERTURE_DIAMETER) -> Spot:
    """The spot on the target plane seen from the aperture (e.g. the arm's tool point and approach).

    Raises ValueError when the line of sight does not hit the plane's front side.
    """
    o, v = np.asarray(aperture, float), np.asarray(line_of_sight, float)
    v = v / np.linalg.norm(v)
    n = np.asarray(plane_normal, float)
    n = n / np.linalg.norm(n)
    denom = float(v @ n)
    if denom >= -1e-9:
        raise ValueError("the line of sight does not face the target surface")
    t = float((np.asarray(plane_point, float) - o) @ n) / denom
    if t < 0:
        raise ValueError("the target surface is behind the aperture")
    cos_e = -denom
    minor = aperture_diameter + 2.0 * t * math.tan(fov_full_angle / 2.0)
    return Spot(centre=o + t * v, distance=t, minor_diameter=minor, major_diameter=minor / cos_e,
                emission_angle=math.acos(min(1.0, cos_e)))


def illumination(sun_direction: np.ndarray, normal: np.ndarray) -> float:
    """Relative irradiance on a surface: max(0, cos incidence) + SKY_DIFFUSE; 0 when the sun is down."""
    s = np.asarray(sun_direction, float)
    s = s / np.linalg.norm(s)
    if s[2] <= 0.0:
        return 0.0
    n = np.asarray(normal, float)
    return max(0.0, float(s @ (n / np.linalg.norm(n)))) + SKY_DIFFUSE


@dataclass(frozen=True)
class Target:
    """What the spot covers (given by the world from the terrain's truth; the rover never sees it).

    materials : area fractions by library name (normalised here); dust_coating : f in [0, 1];
    normal : (3,) surface normal in the site frame.
    """

    materials: Mapping[str, float]
    dust_coating: float = 0.0
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def reflectance(self, library: SpectralLibrary) -> np.ndarray:
        """True reflectance (n_bands,): area mix, then (1 - f) * mix + f * soil."""
        total = sum(self.materials.values())
        if total <= 0 or not 0.0 <= self.dust_coating <= 1.0:
            raise ValueError(f"bad target {self}")
        mix = sum(w / total * library.spectrum(name) for name, w in self.materials.items())
        return (1.0 - self.dust_coating) * mix + self.dust_coating * library.spectrum("soil")


@dataclass(frozen=True)
class Calibration:
    dark: np.ndarray  # (n_bands,) [e-] mean dark scan
    white: np.ndarray  # (n_bands,) [e-] white-target scan (dark included)
    illumination: float  # relative irradiance on the white target when it was taken
    time: float  # [s] local solar time of the white reference


@dataclass(frozen=True)
class Reading:
    wavelengths: np.ndarray  # (n_bands,) [nm]
    reflectance: np.ndarray  # (n_bands,) apparent reflectance, calibrated
    signal: np.ndarray = field(repr=False)  # (n_bands,) [e-] raw target scan
    illumination: float = 1.0  # relative irradiance on the target
    spot: Spot | None = None


class Spectrometer:
    """The instrument: raw scans with noise, references, calibrated readings."""

    def __init__(self, library: SpectralLibrary, config: SpectrometerConfig = SpectrometerConfig()) -> None:
        self.library = library
        self.config = config
        self.response = instrument_response(library.wavelengths)

    # ---- raw scans ---------------------------------------------------------------------------
    def scan(self, electrons: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy mean of ``scans`` scans of mean signal ``electrons`` (..., n_bands) [e-] (dark included)."""
        c = self.config
        mean = np.asarray(electrons, dtype=float)
        sd = np.sqrt(np.maximum(mean, 0.0) + c.read_noise ** 2) / math.sqrt(c.scans)
        return mean + sd * rng.standard_normal(mean.shape)

    def electrons(self, reflectance: np.ndarray, illum: float, illum_cal: float) -> np.ndarray:
        """Mean electrons (..., n_bands) for a surface of ``reflectance`` lit at ``illum``; the integration
        time was set on the white target lit at ``illum_cal``."""
        c = self.config
        return c.dark + c.full_signal * self.response * np.asarray(reflectance) * (illum / illum_cal) \
            / WHITE_REFLECTANCE

    # ---- references and readings -----------------------------------------------------------
    def dark_reference(self, scoops: ScoopState, rng: np.random.Generator) -> np.ndarray:
        """Dark scan (n_bands,) [e-]: needs the aperture closed (the hub holes out of line)."""
        if scoops.aperture_open:
            raise SpectrometerFault(SpectrometerFaultReason.APERTURE_OPEN, "close the aperture for a dark reference")
        return self.scan(np.full(self.library.wavelengths.shape, self.config.dark), rng)

    def calibrate(self, scoops: ScoopState, dark: np.ndarray, sun_direction: np.ndarray, tool_axis: np.ndarray,
                  time: float, rng: np.random.Generator) -> Calibration:
        """White reference on the deployed target; the target faces the aperture, normal = -tool axis."""
        if not scoops.target_deployed:
            raise SpectrometerFault(SpectrometerFaultReason.TARGET_NOT_DEPLOYED,
                                    "deploy the white target (turn both scoops through 360 deg) first")
        if not scoops.aperture_open:
            raise SpectrometerFault(SpectrometerFaultReason.APERTURE_CLOSED, "open the aperture for the white reference")
        illum = illumination(sun_direction, -np.asarray(tool_axis, float))
        if illum <= 0.0:
            raise SpectrometerFault(SpectrometerFaultReason.NO_SUNLIGHT, "the sun is below the horizon")
        white = self.scan(self.electrons(np.full(self.response.shape, WHITE_REFLECTANCE), illum, illum), rng)
        return Calibration(dark=np.asarray(dark, float), white=white, illumination=illum, time=float(time))

    def measure(self, scoops: ScoopState, calibration: Calibration | None, target: Target,
                sun_direction: np.ndarray, time: float, rng: np.random.Generator,
                spot: Spot | None = None) -> Reading:
        """A calibrated reading of ``target`` at local solar time ``time`` [s]."""
        if calibration is None:
            raise SpectrometerFault(SpectrometerFaultReason.NOT_CALIBRATED,
                                    "take a dark and a white reference (calibrate) before a reading")
        if time - calibration.time > self.config.max_calibration_age:
            raise SpectrometerFault(SpectrometerFaultReason.STALE_CALIBRATION,
                                    f"the white reference is {time - calibration.time:.0f} s old "
                                    f"(limit {self.config.max_calibration_age:.0f} s); calibrate again")
        if scoops.target_deployed:
            raise SpectrometerFault(SpectrometerFaultReason.TARGET_DEPLOYED, "stow the white target before a reading")
        if not scoops.aperture_open:
            raise SpectrometerFault(SpectrometerFaultReason.APERTURE_CLOSED, "the scoops are not at the aperture angle")
        illum = illumination(sun_direction, target.normal)
        if illum <= 0.0:
            raise SpectrometerFault(SpectrometerFaultReason.NO_SUNLIGHT, "the sun is below the horizon")
        signal = self.scan(self.electrons(target.reflectance(self.library), illum, calibration.illumination), rng)
        refl = WHITE_REFLECTANCE * (signal - calibration.dark) / (calibration.white - calibration.dark)
        return Reading(wavelengths=self.library.wavelengths, reflectance=refl, signal=signal,
                       illumination=illum, spot=spot)

    def simulate_readings(self, true_reflectance: np.ndarray, n: int, rng: np.random.Generator,
                          illum: float = 1.0, illum_cal: float = 1.0) -> np.ndarray:
        """``n`` independent calibrated readings (n, n_bands), each with its own dark and white reference:
        the same model as calibrate + measure, vectorised for accuracy studies."""
        shape = (n, self.response.size)
        dark = self.scan(np.full(shape, self.config.dark), rng)
        white = self.scan(np.broadcast_to(self.electrons(np.full(self.response.shape, WHITE_REFLECTANCE),
                                                         illum_cal, illum_cal), shape), rng)
        sig = self.scan(np.broadcast_to(self.electrons(true_reflectance, illum, illum_cal), shape), rng)
        return WHITE_REFLECTANCE * (sig - dark) / (white - dark)


def calibration_sequence(spectrometer: Spectrometer, scoops: ScoopState, sun_direction: np.ndarray,
                         tool_axis: np.ndarray, time: float, rng: np.random.Generator) -> tuple[ScoopState, Calibration]:
    """The whole calibration as the end effector does it (section 2): close the aperture and take the dark
    reference; turn both scoops through 360 deg to deploy the white target; open the aperture and take the
    white reference; turn back through -360 deg to stow the target.  Returns the scoops (aperture open,
    target stowed: ready for :meth:`Spectrometer.measure`) and the calibration.  Needs empty scoops
    (a :class:`~rocky7.hardware.scoops.ScoopFault` otherwise)."""
    s = scoops.close_aperture()
    dark = spectrometer.dark_reference(s, rng)
    s = s.deploy_target().open_aperture()
    cal = spectrometer.calibrate(s, dark, sun_direction, tool_axis, time, rng)
    return s.stow_target(), cal


def disc_overlap_fraction(spot_centre: np.ndarray, spot_diameter: float, rock_centre: np.ndarray,
                          rock_diameter: float) -> float:
    """Fraction of a circular spot (seen from above) that falls on a circular rock outline, in [0, 1].

    For the world to build a :class:`Target` when the spot is larger than a small rock or straddles
    its edge: ``{rock.material: f, "soil": 1 - f}``.  Exact circle-circle intersection area.
    """
    r1, r2 = spot_diameter / 2.0, rock_diameter / 2.0
    d = float(np.linalg.norm(np.asarray(spot_centre, float)[:2] - np.asarray(rock_centre, float)[:2]))
    if r1 <= 0:
        raise ValueError("spot diameter must be positive")
    if r2 <= 0 or d >= r1 + r2:
        return 0.0
    if d <= abs(r1 - r2):
        return 1.0 if r2 >= r1 else (r2 / r1) ** 2
    a1 = r1 * r1 * math.acos((d * d + r1 * r1 - r2 * r2) / (2 * d * r1))
    a2 = r2 * r2 * math.acos((d * d + r2 * r2 - r1 * r1) / (2 * d * r2))
    tri = 0.5 * math.sqrt(max(0.0, (-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2)))
    return (a1 + a2 - tri) / (math.pi * r1 * r1)
