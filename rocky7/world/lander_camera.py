"""The lander's stereo camera: a pointable stereo head on a mast at the lander, and its panorama.

The paper's operators designate way-points and targets "via interactive stereo correlation of a pair of
lander images" (section 4.2, Fig. 5).  The model is Mars Pathfinder's lander camera, IMP (NSSDC
experiment 1996-068A-01; P. H. Smith, "Imager for Mars Pathfinder experiment", Proc. SPIE 3295, 1998):

* ``LANDER_BASELINE = 0.15 m``: IMP's two eyes "separated by 15.0 cm" (NSSDC);
* ``LANDER_IMAGE = 256 x 248`` px, 14.4 deg x 14.0 deg: IMP's "two square 256 x 256 pixel frames",
  "field of view for each eye 14.4 degrees by 14.0 degrees", 0.98 mrad per pixel (NSSDC).  We keep
  the 0.98 mrad pixel and the 14.4 deg width; 14.0 deg at 0.98 mrad is 248 rows (IMP's active rows);
* ``LANDER_MAST_HEIGHT = 1.5 m`` above the ground: NSSDC's "approximately 150 cm above the surface" for
  the deployed mast (Smith 1998 gives 1.85 m for the deployed head; we take the lower, documented
  figure: it is the more pessimistic for far ranges, where grazing views limit the images);
* pointable in azimuth and elevation (IMP: stepper motors, 178 deg azimuth, +83 to -72 deg elevation);
  the pointing is known exactly (project choice: the head's steppers are counted; the lander does not
  move).

Lens: IMP's optics are a long, narrow-field lens with little distortion; we keep the project's lens
model (``rocky7.world.camera.FisheyeCamera``, Kannala-Brandt) with a small k1 only, and per-camera
manufacturing offsets (focal length, principal point, the right eye slightly misaligned) that the
off-line calibration must find, as for the rover's cameras.  The renderer is the project's
(``rocky7.world.camera.render``), with the lens's own pixel angle for its internal panorama.

The panorama (``PANORAMA``): frames every 13 deg in azimuth (1.4 deg of overlap) over the half plane
the yard lies in, seen from the lander at the yard's south edge, in three elevation tiers centred at
-9, -22 and -35 deg: from 1.7 m (the bottom of the lowest tier) out to the horizon.  That is 16 x 3 = 48
stereo frames, 96 images; rendered in a few seconds (the count IMP needed for a downward hemisphere was
about 120 per colour: Smith 1998).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rocky7.world.camera import (
    FisheyeCamera,
    StereoPairTruth,
    render,
    rot_x,
    rot_y,
    rot_z,
    transform,
)

LANDER_BASELINE = 0.15  # [m] IMP, NSSDC 1996-068A-01: eyes separated by 15.0 cm
LANDER_WIDTH = 256  # [px] IMP frame width (NSSDC)
LANDER_HEIGHT = 248  # [px] 14.0 deg at 0.98 mrad (IMP's active rows)
LANDER_HFOV = math.radians(14.4)  # [rad] IMP, NSSDC: 14.4 x 14.0 deg per eye
LANDER_MAST_HEIGHT = 1.5  # [m] above the ground, IMP deployed: "approximately 150 cm above the surface" (NSSDC)
LANDER_K = (-0.004, 0.0, 0.0, 0.0)  # project choice: a narrow lens with little barrel distortion
LANDER_MODEL_PATH = Path(__file__).resolve().parent.parent / "data" / "lander_camera_model.json"

# the panorama (module docstring): azimuth step and elevation tiers [rad]
PANO_AZ_STEP = math.radians(13.0)
PANO_TIERS = (math.radians(-9.0), math.radians(-22.0), math.radians(-35.0))


def _lens(df: float, dcx: float, dcy: float) -> FisheyeCamera:
    half = LANDER_HFOV / 2.0
    k1 = LANDER_K[0]
    f = (LANDER_WIDTH / 2.0) / (half * (1 + k1 * half * half)) * (1 + df)
    return FisheyeCamera(LANDER_WIDTH, LANDER_HEIGHT, f, f * 1.001, (LANDER_WIDTH - 1) / 2 + dcx,
                         (LANDER_HEIGHT - 1) / 2 + dcy, LANDER_K)


def head_from_camera(side: str) -> np.ndarray:
    """Nominal ``head_from_camera`` (4, 4): the head frame is x along the view, y left, z up, at the
    pan/tilt centre; the camera frame OpenCV's (x right, y down, z optical axis)."""
    R = np.stack([np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0])], axis=1)
    y = LANDER_BASELINE / 2.0 * (1.0 if side == "left" else -1.0)
    return transform(R, np.array([0.0, y, 0.0]))


def _truth() -> StereoPairTruth:
    left = _lens(0.003, 1.3, -0.8)
    right = _lens(-0.002, -0.9, 1.1)
    # the right eye's misalignment in its own frame (project choice: fractions of a milliradian, 0.3 mm)
    err = transform(rot_y(0.0004) @ rot_x(-0.0003) @ rot_z(0.0006), np.array([0.0003, 0.0002, -0.0001]))
    return StereoPairTruth(left, right, head_from_camera("left"), head_from_camera("right") @ err)


# The TRUE lander pair (``rover_from_*`` are its mounts in the head frame); fixed, so that the
# calibrated model file stays valid.
TRUE_LANDER_PAIR = _truth()


def site_from_head(lander: tuple[float, float, float], azimuth: float, elevation: float) -> np.ndarray:
    """(4, 4) head pose: at ``lander`` = (x, y, ground z) [m] plus the mast; ``azimuth`` [rad] from the
    site's +x (east) counter-clockwise, as the mission language's headings; ``elevation`` [rad], up > 0."""
    x, y, z = lander
    return transform(rot_z(azimuth) @ rot_y(-elevation), np.array([x, y, z + LANDER_MAST_HEIGHT]))


def lander_ground(terrain: Any) -> tuple[float, float, float]:
    """(x, y, z) [m] of the ground at the lander's centre."""
    lx, ly = float(terrain.lander[0]), float(terrain.lander[1])
    return lx, ly, float(terrain.height_at(lx, ly))


@dataclass(frozen=True)
class LanderFrame:
    """One stereo exposure of the lander's camera, and its truth (for evaluation only)."""

    index: int
    azimuth: float  # [rad]
    elevation: float  # [rad]
    site_from_head: np.ndarray = field(repr=False)  # (4, 4) known (the head's pointing)
    left: np.ndarray = field(repr=False)  # (H, W) uint8
    right: np.ndarray = field(repr=False)
    depth_left: np.ndarray = field(repr=False)  # (H, W) float32 [m] truth: range along the optical axis


def capture(terrain: Any, azimuth: float, elevation: float, *, rng: np.random.Generator | None,
            index: int = 0, sun_time: float | None = None, pair: StereoPairTruth = TRUE_LANDER_PAIR) -> LanderFrame:
    """Render both eyes pointed at (``azimuth``, ``elevation``) through the TRUE lenses and mounts."""
    H = site_from_head(lander_ground(terrain), azimuth, elevation)
    kw: dict[str, Any] = {"rng": rng, "pixel_angle": LANDER_HFOV / LANDER_WIDTH}
    if sun_time is not None:
        kw["sun_time"] = sun_time
    lft = render(terrain, pair.left, H @ pair.rover_from_left, **kw)
    rgt = render(terrain, pair.right, H @ pair.rover_from_right, **kw)
    return LanderFrame(index, azimuth, elevation, H, lft.image, rgt.image, lft.depth)


def panorama_pointings(terrain: Any) -> list[tuple[float, float]]:
    """(azimuth, elevation) [rad] of every frame of the panorama: for each tier, azimuths every
    ``PANO_AZ_STEP`` from the direction of the site's south-east corner counter-clockwise to its
    south-west corner (the yard lies north of the lander, which stands near its south edge)."""
    lx, ly, _ = lander_ground(terrain)
    lo = math.atan2(-ly, terrain.width - lx)
    hi = math.atan2(-ly, -lx)
    if hi < lo:
        hi += 2 * math.pi
    n = max(1, int(math.ceil((hi - lo - LANDER_HFOV) / PANO_AZ_STEP)) + 1)
    centre = (lo + hi) / 2.0
    azs = centre + (np.arange(n) - (n - 1) / 2.0) * PANO_AZ_STEP
    return [(float(math.remainder(a, 2 * math.pi)), float(e)) for e in PANO_TIERS for a in azs]


def capture_panorama(terrain: Any, *, rng: np.random.Generator | None, sun_time: float | None = None,
                     pointings: list[tuple[float, float]] | None = None) -> list[LanderFrame]:
    """Every frame of the panorama in ``panorama_pointings``' order (or of ``pointings``), the noise
    drawn from ``rng`` in that order."""
    todo = panorama_pointings(terrain) if pointings is None else pointings
    return [capture(terrain, a, e, rng=rng, index=i, sun_time=sun_time) for i, (a, e) in enumerate(todo)]
