"""Rocky 7's four cameras: lens model, mounting on the vehicle, and the renderer.

Paper facts: four B/W CCD cameras (Table 3, Super Circuits PC-8P), 120 deg field
of view, a stereo pair with a 5 cm baseline at each end of the vehicle for
bi-directional driving (section 4.4).  Everything else here is a project choice,
with its reason:

Mounting (rover frame: x forward, y left, z up, origin at the vehicle centre on
the ground; Table 1 gives the 61 x 49 x 31 cm envelope):

* height ``CAMERA_HEIGHT = 0.30 m``: just under the 31 cm top of the envelope, the
  highest point the vehicle offers, so the cameras look over rocks near the wheels;
* ``CAMERA_X = 0.28 m`` from the centre, 2.5 cm behind each end face (half length
  0.305 m), so the body does not appear in the images;
* tilt ``CAMERA_TILT = 40 deg`` below horizontal: the optical axis meets flat
  ground 0.36 m ahead of the lens, in the middle of the centre region (the 50 cm
  in front of the vehicle, Fig. 6); with the 90 deg vertical field of view the
  image spans +5 deg above the horizon (the horizon stays in view) down to 85 deg
  below it (ground 2.6 cm ahead of the lens, i.e. the vehicle's end face).
* the pair's baseline lies along the rover's y axis, centred on it.

Resolution ``320 x 240`` (4:3, the aspect of the PC-8P's analog NTSC video): the
onboard pipeline rectifies it and processes pyramid level 1 (160 x 120), as the
paper's pipeline works on low-resolution pyramid images; that keeps one whole
perception step (render both, rectify, match, map, classify) within 50 ms
(measured median 37 ms on the 2-core test machine when quiet; see bench/RESULTS-stereo.md).

Lens: a 120 deg horizontal field of view is beyond what a pinhole-plus-polynomial
(Brown) model represents well: the normalised radius tan(60 deg) = 1.73 at the
image edge, tan(75 deg) = 3.7 in the corners, where Brown's polynomial is not
monotonic.  The true lens is therefore the equidistant fisheye with Kannala-Brandt
radial distortion, theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 +
k4 theta^8), pixel radius = f * theta_d: the model of ``cv2.fisheye``, so the
off-line calibration (``rocky7.rover.calibration``) can recover it.  Each camera
of the truth has its own focal length, principal point and distortion, and the
right camera of each pair is slightly misaligned (fractions of a degree, 0.2 mm):
manufacturing tolerances that the calibration must find.

Renderer (compiled, rocky7/world/render_kernel.py; no Python loop over pixels): a height-field
"voxel-space" ray caster.  Rays through the camera centre that share an azimuth lie in one vertical
plane, so for each azimuth column of a small equirectangular panorama around the camera the terrain
profile is sampled once along range (bilinear heights at geometric range steps, until the ray leaves
the site), the running maximum of its elevation is kept, and every elevation row of that column finds
its first hit as the horizon rises past it (exact linear intersection between the two range samples):
O(steps + rows) per column.  Only the panorama rows the lens resampling reads are shaded (about two
thirds of the panorama's bounding box).  The panorama of hit points is shaded (Lambert on the
height-field normals times albedo, plus an ambient sky term; cast shadows are not modelled) and
resampled into the camera's pixels through the true lens with ``cv2.remap``; then sensor noise and
8-bit quantisation.  ``render_reference`` is the same algorithm in NumPy and ``cv2.remap`` (the renderer
before issue 17): statistically the same images (tests/test_render_kernel.py; bench/RESULTS-render.md:
about 1 pixel in 10,000 one DN apart), 3x slower.  The true depth (range along the optical axis) is
returned for evaluation, ``inf`` where a pixel sees sky or nothing.  Below the
horizon with no terrain (the camera is outside the site) pixels are black.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Literal

import cv2
import numpy as np

from rocky7 import constants as C
from rocky7.hardware.frames import invert, rot_x, rot_y, rot_z, transform
from rocky7.hardware.sun import SunModel
from rocky7.threads import pool

End = Literal["front", "rear"]

CAMERA_HEIGHT = 0.30  # [m] project choice: top of the 31 cm envelope (Table 1), see module docstring
CAMERA_X = 0.28  # [m] project choice: 2.5 cm behind each end face (61 cm long, Table 1)
CAMERA_TILT = math.radians(40.0)  # [rad] project choice: optical axis meets the ground in the centre region
IMAGE_WIDTH = 320  # [px] project choice, see module docstring
IMAGE_HEIGHT = 240  # [px]
DEFAULT_SUN_TIME = 36000.0  # [s] local solar time 10:00
AMBIENT = 0.25  # project choice: sky (diffuse) irradiance as a fraction of the direct sun on a level surface
EXPOSURE = 420.0  # [DN per unit radiance] project choice: soil of albedo 0.3 in sun ~ 110 DN of 255
SKY_DN = 175.0  # [DN] project choice: bright, featureless Mars sky
READ_NOISE_DN = 1.2  # [DN] project choice: CCD read noise (std)
TEXTURE_SLIDE = (0.6, 0.35)  # [m/m] project choice: texture lookup shift per metre of height (rock faces)
ELECTRONS_PER_DN = 60.0  # [e-/DN] project choice: shot-noise variance [DN^2] = DN / ELECTRONS_PER_DN


# ----------------------------------------------------------------------------- lens


@dataclass(frozen=True)
class FisheyeCamera:
    """Equidistant fisheye with Kannala-Brandt radial distortion (``cv2.fisheye``'s model).

    Camera frame (OpenCV): x right, y down, z along the optical axis.  Pixel
    centres at integer coordinates.  ``fx, fy, cx, cy`` in pixels; ``k`` the four
    radial coefficients (dimensionless, theta in radians).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    k: tuple[float, float, float, float]

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def D(self) -> np.ndarray:
        return np.array(self.k, dtype=float).reshape(4, 1)

    def distort_theta(self, theta: np.ndarray) -> np.ndarray:
        t2 = theta * theta
        k1, k2, k3, k4 = self.k
        return theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))

    def undistort_theta(self, theta_d: np.ndarray) -> np.ndarray:
        """Invert ``distort_theta`` by Newton's method (vectorised)."""
        k1, k2, k3, k4 = self.k
        theta = np.array(theta_d, dtype=float, copy=True)
        for _ in range(12):
            t2 = theta * theta
            f = theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))) - theta_d
            df = 1.0 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
            theta = theta - f / df
        return theta

    def project(self, pts: np.ndarray) -> np.ndarray:
        """Camera-frame points ``(..., 3) [m]`` to pixels ``(..., 2) [px]``; NaN behind the lens' 180 deg."""
        pts = np.asarray(pts, dtype=float)
        x, y, z = pts[..., 0], pts[..., 1], pts[..., 2]
        r = np.hypot(x, y)
        theta = np.arctan2(r, z)
        scale = np.where(r > 1e-12, self.distort_theta(theta) / np.maximum(r, 1e-12), 1.0 / np.maximum(z, 1e-12))
        u = self.fx * scale * x + self.cx
        v = self.fy * scale * y + self.cy
        out = np.stack([u, v], axis=-1)
        out[theta >= math.pi / 2 * 1.15] = np.nan
        return out

    def unproject(self, uv: np.ndarray) -> np.ndarray:
        """Pixels ``(..., 2)`` to unit ray directions ``(..., 3)`` in the camera frame."""
        uv = np.asarray(uv, dtype=float)
        mx = (uv[..., 0] - self.cx) / self.fx
        my = (uv[..., 1] - self.cy) / self.fy
        theta_d = np.hypot(mx, my)
        theta = self.undistort_theta(theta_d)
        s = np.where(theta_d > 1e-12, np.sin(theta) / np.maximum(theta_d, 1e-12), 1.0)
        return np.stack([mx * s, my * s, np.cos(theta)], axis=-1)

    def rays(self) -> np.ndarray:
        """Unit rays of every pixel, ``(height, width, 3)``, camera frame (cached)."""
        return _pixel_rays(self)

    def horizontal_fov(self) -> float:
        """[rad] full horizontal field of view through the principal point."""
        left = self.unproject(np.array([-0.5, self.cy]))
        right = self.unproject(np.array([self.width - 0.5, self.cy]))
        return float(math.atan2(-left[0], left[2]) + math.atan2(right[0], right[2]))


@lru_cache(maxsize=16)
def _pixel_rays(cam: FisheyeCamera) -> np.ndarray:
    u, v = np.meshgrid(np.arange(cam.width, dtype=float), np.arange(cam.height, dtype=float))
    rays = cam.unproject(np.stack([u, v], axis=-1))
    rays.setflags(write=False)
    return rays


def nominal_focal(width: int = IMAGE_WIDTH, k: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)) -> float:
    """[px] focal length giving the 120 deg horizontal field of view (Table 3) across ``width`` pixels."""
    half = C.CAMERA_FOV / 2.0
    k1, k2, k3, k4 = k
    t2 = half * half
    theta_d = half * (1 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
    return (width / 2.0) / theta_d


# ----------------------------------------------------------------------------- geometry


def camera_mount(end: End, side: Literal["left", "right"], *, tilt: float = CAMERA_TILT) -> np.ndarray:
    """Nominal ``rover_from_camera`` (4, 4) of one camera: the design drawing, known to the rover.

    The camera frame is OpenCV's (x right, y down, z optical axis).  "left" is the
    camera on the left when looking in that end's direction of view.
    """
    if end not in ("front", "rear"):
        raise ValueError(f"end must be 'front' or 'rear', not {end!r}")
    # looking along +x, tilted down by `tilt`: z_cam = (cos t, 0, -sin t), x_cam = -y_rover (right)
    z_cam = np.array([math.cos(tilt), 0.0, -math.sin(tilt)])
    x_cam = np.array([0.0, -1.0, 0.0])
    y_cam = np.cross(z_cam, x_cam)
    R = np.stack([x_cam, y_cam, z_cam], axis=1)
    y_off = C.STEREO_BASELINE / 2.0 * (1.0 if side == "left" else -1.0)
    t = np.array([CAMERA_X, y_off, CAMERA_HEIGHT])
    T = transform(R, t)
    if end == "rear":
        T = transform(rot_z(math.pi), np.zeros(3)) @ T
    return T


def travel_from_rover(end: End) -> np.ndarray:
    """(4, 4) from the rover frame to the frame of the direction of travel (identity for "front";
    for "rear" a half turn about z, so x points the way the rear end looks)."""
    return np.eye(4) if end == "front" else transform(rot_z(math.pi), np.zeros(3))


@dataclass(frozen=True)
class StereoPairTruth:
    """The TRUE cameras of one pair: lenses and ``rover_from_camera`` mounts (with misalignment)."""

    left: FisheyeCamera
    right: FisheyeCamera
    rover_from_left: np.ndarray = field(repr=False)
    rover_from_right: np.ndarray = field(repr=False)

    @property
    def right_from_left(self) -> np.ndarray:
        return invert(self.rover_from_right) @ self.rover_from_left

    @property
    def baseline(self) -> float:
        return float(np.linalg.norm(self.right_from_left[:3, 3]))


def _truth_pair(end: End, seed_offsets: tuple[float, ...]) -> StereoPairTruth:
    (dfl, dfr, dcxl, dcyl, dcxr, dcyr, yaw, pitch, roll, db) = seed_offsets
    k_left = (-0.020, 0.0040, -0.0010, 0.0)
    k_right = (-0.017, 0.0030, -0.0008, 0.0)
    f_l = nominal_focal(IMAGE_WIDTH, k_left) * (1 + dfl)
    f_r = nominal_focal(IMAGE_WIDTH, k_right) * (1 + dfr)
    cx0, cy0 = (IMAGE_WIDTH - 1) / 2.0, (IMAGE_HEIGHT - 1) / 2.0
    left = FisheyeCamera(IMAGE_WIDTH, IMAGE_HEIGHT, f_l, f_l * 1.002, cx0 + dcxl, cy0 + dcyl, k_left)
    right = FisheyeCamera(IMAGE_WIDTH, IMAGE_HEIGHT, f_r, f_r * 0.999, cx0 + dcxr, cy0 + dcyr, k_right)
    m_left = camera_mount(end, "left")
    m_right = camera_mount(end, "right")
    # misalignment of the right camera in its own frame: small rotation + baseline error along x_cam
    err = transform(rot_y(yaw) @ rot_x(pitch) @ rot_z(roll), np.array([db, 0.0003, -0.0002]))
    return StereoPairTruth(left, right, m_left, m_right @ err)


# The truth of the four cameras (project choice: plausible tolerances, fixed so the
# calibrated model file stays valid).  Offsets: focal [-], principal point [px],
# right camera yaw/pitch/roll [rad], baseline error [m].
TRUE_PAIRS: dict[str, StereoPairTruth] = {
    "front": _truth_pair("front", (0.004, -0.003, 1.6, -1.1, -1.3, 0.9, 0.006, -0.004, 0.003, 0.0002)),
    "rear": _truth_pair("rear", (-0.002, 0.005, -0.9, 1.4, 1.1, -0.7, -0.005, 0.003, -0.002, -0.0003)),
}


def camera_pose(world_from_rover: np.ndarray, end: End, side: Literal["left", "right"],
                pairs: dict[str, StereoPairTruth] | None = None) -> np.ndarray:
    """``world_from_camera`` (4, 4) of one TRUE camera, from the rover's pose ``world_from_rover`` (4, 4)
    (any pitch and roll; see :func:`rover_pose`, :func:`rover_pose_on_terrain`)."""
    pair = (pairs or TRUE_PAIRS)[end]
    return np.asarray(world_from_rover) @ (pair.rover_from_left if side == "left" else pair.rover_from_right)


def rover_pose(x: float, y: float, heading: float, z: float = 0.0) -> np.ndarray:
    """``world_from_rover`` (4, 4) for a level rover at site position (x, y, z) [m], heading [rad]."""
    return transform(rot_z(heading), np.array([x, y, z], dtype=float))


def rover_pose_on_terrain(terrain: Any, x: float, y: float, heading: float, body_height: float = 0.0) -> np.ndarray:
    """``world_from_rover`` standing level on the terrain: z = mean ground height under the six
    wheels (the rover frame's origin is on the ground) + ``body_height`` [m].  Points outside the
    site take the height of the nearest edge cell."""
    c, s = math.cos(heading), math.sin(heading)
    half_l, half_w = C.VEHICLE_LENGTH / 2 - C.WHEEL_DIAMETER / 2, C.VEHICLE_WIDTH / 2 - 0.03
    wx = np.array([half_l, half_l, 0.0, 0.0, -half_l, -half_l])
    wy = np.array([half_w, -half_w, half_w, -half_w, half_w, -half_w])
    px = np.clip(x + c * wx - s * wy, 0.0, terrain.width - 1e-6)
    py = np.clip(y + s * wx + c * wy, 0.0, terrain.length - 1e-6)
    z = float(np.mean(terrain.height_at(px, py))) + body_height
    return rover_pose(x, y, heading, z)


def in_site(terrain: Any, x: float, y: float) -> bool:
    return bool(0.0 <= x <= terrain.width and 0.0 <= y <= terrain.length)


# ----------------------------------------------------------------------------- renderer


@dataclass(frozen=True)
class Rendered:
    image: np.ndarray  # (H, W) uint8 [DN]
    depth: np.ndarray  # (H, W) float32 [m] range along the optical axis; inf where sky / nothing


@dataclass(frozen=True)
class StereoCapture:
    """One exposure of a pair: the images the rover gets, and the truth for evaluation."""

    end: str
    left: np.ndarray  # (H, W) uint8
    right: np.ndarray  # (H, W) uint8
    depth_left: np.ndarray  # (H, W) float32 [m]
    depth_right: np.ndarray  # (H, W) float32 [m]
    world_from_rover: np.ndarray  # (4, 4)


_RADIANCE_CACHE: dict[tuple, tuple[Any, Any]] = {}  # (terrain, version, sun) -> (terrain, (base, detail))
_SUNLESS_CACHE: dict[tuple, tuple[Any, Any]] = {}  # (terrain, version) -> (terrain, _sunless_grids' grids)


def _kept(cache: dict[tuple, tuple[Any, Any]], key: tuple, terrain: Any, size: int, make: Any) -> Any:
    """``cache[key]``'s value, made by ``make()`` and kept (the oldest of ``size`` entries dropped) when missing;
    an entry counts only for the very ``terrain`` object it was made from (``id`` may be reused)."""
    hit = cache.get(key)
    if hit is not None and hit[0] is terrain:
        return hit[1]
    value = make()
    if len(cache) >= size:
        cache.pop(next(iter(cache)))
    cache[key] = (terrain, value)
    return value


def invalidate_render_cache() -> None:
    """Forget shaded terrains.  Not needed after digging: the cache key follows the terrain's
    ``version`` attribute if it has one, else the sum of its heights."""
    _RADIANCE_CACHE.clear()
    _SUNLESS_CACHE.clear()


def _radiance_grid(terrain: Any, sun: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shaded terrain, cached per terrain and sun direction ``sun`` (unit, site frame):
    ``(base, detail)``, both (ny, nx) float32, radiance = base * (1 + detail) with

    base = smooth(albedo) * (AMBIENT + (1 - AMBIENT) * 0.9 * max(0, n . s) / max(s_z, 0.2)),
    detail = albedo / smooth(albedo) - 1 (the texture; smooth = Gaussian of 1.5 cells).

    The renderer looks ``detail`` up at coordinates that slide with height, so that steep rock
    faces, where a whole column of rays meets one cell, still carry texture; on level ground
    it is the albedo texture itself, shifted.

    Lambert on the height-field normal n plus a sky term.  Dividing by the sun's height s_z is
    the cameras' automatic exposure: level ground reads the same at any time of day (down to a
    sun 11.5 deg high, below which images darken); the 0.9 leaves head-room for slopes facing
    the sun.  At night (sun below the horizon) only a dim sky glow remains."""
    version = getattr(terrain, "version", None)
    if version is None:  # no change counter: notice digging and dumping by the heights' sum (0.4 ms)
        h0 = np.asarray(terrain.heights)
        version = (h0.ctypes.data, float(h0.sum(dtype=np.float64)))

    def shade() -> tuple[np.ndarray, np.ndarray]:
        gx, gy, norm, smooth, detail = _kept(_SUNLESS_CACHE, (id(terrain), version), terrain, 2,
                                             lambda: _sunless_grids(terrain))
        if sun[2] <= 0:  # night: the sky's glow, AMBIENT * 0.2 everywhere
            return (smooth * np.float32(AMBIENT * 0.2)).astype(np.float32), detail
        base = np.empty_like(smooth)  # the formula above, compiled: NumPy's operations one for one
        _render_kernels()[3](gx, gy, norm, smooth, float(sun[0]), float(sun[1]), float(sun[2]), AMBIENT,
                             max(float(sun[2]), 0.2), base)
        return base, detail

    return _kept(_RADIANCE_CACHE, (id(terrain), version, tuple(np.round(sun, 9))), terrain, 4, shade)


def _sunless_grids(terrain: Any) -> tuple[np.ndarray, ...]:
    """The parts of :func:`_radiance_grid` that do not depend on the sun, kept per terrain and version (the sun
    moves every minute, the ground only when dug): the height field's gradient ``gx``, ``gy`` and
    ``norm`` = |(-gx, -gy, 1)|, the smoothed albedo and the texture ``detail``, all (ny, nx) float32, read-only."""
    h = np.asarray(terrain.heights, dtype=np.float32)
    gy, gx = np.gradient(h, float(terrain.resolution))
    norm = np.sqrt(gx * gx + gy * gy + 1.0)
    albedo = np.asarray(terrain.albedo, dtype=np.float32)
    smooth = cv2.GaussianBlur(albedo, (0, 0), 1.5)
    detail = np.clip(albedo / np.maximum(smooth, 1e-3) - 1.0, -0.8, 0.8).astype(np.float32)
    grids = (gx, gy, norm, smooth, detail)
    for g in grids:
        g.setflags(write=False)
    return grids


@lru_cache(maxsize=8)
def _range_steps(resolution: float, ang: float, r_max: float) -> np.ndarray:
    """Geometric range samples [m] from 1 cm: step = max(res / 2, r * ang) near, coarser far."""
    r = [0.01]
    while r[-1] < r_max:
        rr = r[-1]
        step = max(resolution * 0.5, rr * ang * (1.0 if rr < 1.5 else 2.5))
        r.append(rr + step)
    out = np.array(r, dtype=np.float64)
    out.setflags(write=False)
    return out


def _panorama_extent(daz: np.ndarray, el: np.ndarray, ang: float) -> tuple[np.ndarray, float, float, float, int]:
    """The internal panorama around the pixels' rays (azimuth from the axis ``daz``, elevation ``el``
    [rad], cells of ``ang``): (pixels near the nadir, el_min, el_max, az_min, number of columns)."""
    # near the nadir azimuth is meaningless: ignore its spread below -87 deg when sizing the panorama
    steep = el < math.radians(-87.0)
    daz_ok = daz[~steep] if np.any(~steep) else daz
    el_min, el_max = float(el.min()) - ang, float(el.max()) + ang
    az_min, az_max = float(daz_ok.min()) - ang, float(daz_ok.max()) + ang
    n_az = int(math.ceil((az_max - az_min) / ang)) + 1
    return steep, el_min, el_max, az_min, n_az


def _lens_maps(daz: np.ndarray, el: np.ndarray, steep: np.ndarray, az_min: float, el_min: float,
               ang: float) -> tuple[np.ndarray, np.ndarray]:
    """Each pixel's coordinates in the panorama (row = elevation, column = azimuth), float32 (H, W)."""
    map_x = (daz - np.float32(az_min)) * np.float32(1.0 / ang)
    map_y = (el - np.float32(el_min)) * np.float32(1.0 / ang)
    # near the nadir every azimuth is the same point: use the panorama's centre column
    map_x[steep] = np.float32(-az_min / ang)
    return map_x, map_y


def _through_lens(pano: np.ndarray, pdep: np.ndarray, map_x: np.ndarray, map_y: np.ndarray, sky_dn: np.float32,
                  rng: np.random.Generator | None) -> Rendered:
    """The panorama (row = elevation, column = azimuth; values [DN] and depths [m]) resampled into the
    camera's pixels (``_lens_maps``) through the true lens, then sensor noise and 8-bit quantisation."""
    img = cv2.remap(pano, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=float(sky_dn))
    depth = cv2.remap(pdep, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                      borderValue=float("inf"))
    if rng is not None:
        sigma = np.sqrt(np.float32(READ_NOISE_DN**2) + np.clip(img, 0, None) * np.float32(1.0 / ELECTRONS_PER_DN))
        img = img + rng.standard_normal(img.shape, dtype=np.float32) * sigma
    image = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return Rendered(image, depth)


_RENDER_KERNELS = None


def _render_kernels():
    """(lens_kernel, cast_kernel, rows_kernel, shade_kernel) of rocky7/world/render_kernel.py, imported with numba on the first
    render of a process (numba's cache holds their machine code; the first process compiles them)."""
    global _RENDER_KERNELS
    if _RENDER_KERNELS is None:
        from rocky7.world.render_kernel import cast_kernel, lens_kernel, rows_kernel, shade_kernel

        _RENDER_KERNELS = (lens_kernel, cast_kernel, rows_kernel, shade_kernel)
    return _RENDER_KERNELS


@lru_cache(maxsize=16)
def _flat_rays(cam: FisheyeCamera) -> np.ndarray:
    """The pixels' unit rays as one contiguous (H * W, 3) float64 array (cached, read-only)."""
    return np.ascontiguousarray(cam.rays().reshape(-1, 3))


def render(
    terrain: Any,
    camera: FisheyeCamera,
    world_from_camera: np.ndarray,
    *,
    rng: np.random.Generator | None,
    sun_time: float = DEFAULT_SUN_TIME,
    sun: SunModel | None = None,
    exposure: float = EXPOSURE,
    pixel_angle: float | None = None,
) -> Rendered:
    """Render one camera's 8-bit image and true depth from the terrain.

    ``world_from_camera`` : (4, 4), camera frame as in :class:`FisheyeCamera`.
    ``rng`` draws the sensor noise (``None``: noiseless, still quantised).
    ``pixel_angle`` [rad]: the internal panorama's cell, about one pixel at the image centre; default
    the rover cameras' 120 deg / width (a narrower lens, the lander's, gives its own).

    The module docstring's voxel-space caster as two compiled kernels (rocky7/world/render_kernel.py):
    the pixels' rays to panorama coordinates, then the panorama column by column (profile, horizon,
    first hits, shading, depth) in one pass; the lens resampling, noise and quantisation as before.
    Statistically the same images as :func:`render_reference` (tests/test_render_kernel.py).
    """
    return _through_lens(*_scene(terrain, camera, world_from_camera, sun_time, sun, exposure, pixel_angle), rng)


def _scene(terrain: Any, camera: FisheyeCamera, world_from_camera: np.ndarray, sun_time: float,
           sun: SunModel | None, exposure: float, pixel_angle: float | None) -> tuple:
    """:func:`render` up to the lens resampling (deterministic: no noise drawn here): the panorama's
    radiance and depth (rows = elevation) and the pixels' coordinates in it, ``_through_lens``'s
    arguments before the generator.  Its kernels release the GIL, so two of these may run at once."""
    sun_dir = (sun or SunModel()).direction(sun_time)
    p = _panorama_rays(terrain, camera, world_from_camera, pixel_angle)
    base, detail = _radiance_grid(terrain, sun_dir)
    sky_dn = np.float32(SKY_DN if sun_dir[2] > 0 else SKY_DN * 0.02)  # a night sky is dark
    # column by column, as the kernel fills it; the cells the lens resampling does not read stay 0
    pano = np.zeros((p.ca.size, p.row_el.size), np.float32)
    pdep = np.zeros((p.ca.size, p.row_el.size), np.float32)
    horizon = np.empty(p.ca.size)
    _render_kernels()[1](*p.cast_args(terrain), base, detail, TEXTURE_SLIDE[0], TEXTURE_SLIDE[1], float(exposure),
                         float(sky_dn), True, p.lo, p.hi, pano, pdep, horizon)
    # rows above every column's horizon see only sky, also below the horizon's level (a camera looking
    # off the site), as render_reference's panorama, which stops two cells above the highest horizon
    top = max(math.atan(float(horizon.max())), p.el_min) + 2 * p.ang
    keep = int(math.ceil((top - p.el_min) / p.ang)) + 1
    if keep < p.row_el.size:
        pano[:, keep:] = sky_dn
        pdep[:, keep:] = np.inf
    return np.ascontiguousarray(pano.T), np.ascontiguousarray(pdep.T), p.map_x, p.map_y, sky_dn


@dataclass(frozen=True)
class _PanoramaRays:
    """The rays of :func:`render`'s internal panorama and of the pixels that look into it."""

    daz: np.ndarray  # (H, W) float32 [rad] each pixel's azimuth from the optical axis's
    el: np.ndarray  # (H, W) float32 [rad] each pixel's elevation
    map_x: np.ndarray  # (H, W) float32 each pixel's column and row in the panorama (_lens_maps)
    map_y: np.ndarray
    lo: np.ndarray  # (n_az,) int64: the rows lo .. hi of each column the lens resampling reads
    hi: np.ndarray
    el_min: float  # [rad] the first row's elevation
    ang: float  # [rad] the panorama's cell
    ca: np.ndarray  # (n_az,) cos and sin of each column's azimuth
    sa: np.ndarray
    rs: np.ndarray  # (n_steps,) [m] range steps
    row_el: np.ndarray  # (n_el,) [rad] each row's elevation
    cpos: np.ndarray  # (3,) [m] camera centre
    axis: np.ndarray  # (3,) optical axis, site frame

    def cast_args(self, terrain: Any) -> tuple:
        """The ray caster's arguments up to the shading grids (render_kernel.cast_kernel)."""
        # rows below the nadir (the panorama's margin under a camera looking straight down) look down as
        # steeply as any ray can: tan(-pi/2), hit at the first range sample (as render_reference has them)
        return (np.ascontiguousarray(terrain.heights, dtype=np.float32), self.ca, self.sa, self.rs, self.row_el,
                np.tan(np.maximum(self.row_el, -math.pi / 2)), float(self.cpos[0]), float(self.cpos[1]), float(self.cpos[2]),
                float(terrain.resolution), float(self.axis[0]), float(self.axis[1]), float(self.axis[2]))


def _panorama_rays(terrain: Any, camera: FisheyeCamera, world_from_camera: np.ndarray,
                   pixel_angle: float | None) -> _PanoramaRays:
    """The pixels' rays in panorama coordinates (the lens kernel) and the panorama around them."""
    R = np.ascontiguousarray(world_from_camera[:3, :3], dtype=np.float64)
    cpos = np.asarray(world_from_camera[:3, 3], dtype=np.float64)
    axis = R[:, 2]
    az0 = math.atan2(axis[1], axis[0]) if math.hypot(axis[0], axis[1]) > 1e-6 else math.atan2(R[1, 0], R[0, 0])
    daz = np.empty(camera.height * camera.width, np.float32)
    el = np.empty(camera.height * camera.width, np.float32)
    _render_kernels()[0](_flat_rays(camera), R, az0, daz, el)
    daz = daz.reshape(camera.height, camera.width)
    el = el.reshape(camera.height, camera.width)
    ang = pixel_angle or C.CAMERA_FOV / camera.width  # [rad] panorama cell: one pixel at the image centre
    steep, el_min, el_max, az_min, n_az = _panorama_extent(daz, el, ang)
    n_el = int(math.ceil((el_max - el_min) / ang)) + 1
    col_az = az0 + az_min + ang * np.arange(n_az)
    rs = _range_steps(float(terrain.resolution), ang, math.hypot(terrain.width, terrain.length) + 1.0)
    map_x, map_y = _lens_maps(daz, el, steep, az_min, el_min, ang)
    lo = np.full(n_az, n_el, np.int64)
    hi = np.full(n_az, -1, np.int64)
    _render_kernels()[2](map_x.ravel(), map_y.ravel(), lo, hi)
    return _PanoramaRays(daz, el, map_x, map_y, lo, hi, el_min, ang, np.cos(col_az), np.sin(col_az), rs,
                         el_min + ang * np.arange(n_el), cpos, axis)


def cast_ranges(terrain: Any, camera: FisheyeCamera, world_from_camera: np.ndarray, *,
                pixel_angle: float | None = None) -> np.ndarray:
    """The bare ray caster: the horizontal range [m] of the first hit of every ray of :func:`render`'s
    panorama, (n_az, n_el) (negative or inf: none), from the pixels' rays through the same lens kernel and
    column march, without shading, lens resampling or noise.  The limit bench/bench_render.py measures
    ``render`` against; not used by the simulator."""
    p = _panorama_rays(terrain, camera, world_from_camera, pixel_angle)
    out = np.zeros((p.ca.size, p.row_el.size), np.float32)
    heights = np.ascontiguousarray(terrain.heights, dtype=np.float32)
    _render_kernels()[1](*p.cast_args(terrain), heights, heights, 0.0, 0.0, 0.0, 0.0, False, p.lo, p.hi, out, out,
                         np.empty(p.ca.size))
    return out


def render_reference(
    terrain: Any,
    camera: FisheyeCamera,
    world_from_camera: np.ndarray,
    *,
    rng: np.random.Generator | None,
    sun_time: float = DEFAULT_SUN_TIME,
    sun: SunModel | None = None,
    exposure: float = EXPOSURE,
    pixel_angle: float | None = None,
) -> Rendered:
    """:func:`render` in NumPy and OpenCV (cv2.remap samples the heights and the shading), the
    renderer before its compiled kernels: kept as the reference its images are compared with
    (tests/test_render_kernel.py, bench/bench_render.py).  The same arguments and results."""
    sun_dir = (sun or SunModel()).direction(sun_time)
    R = world_from_camera[:3, :3]
    cpos = world_from_camera[:3, 3]
    rays_w = (camera.rays().reshape(-1, 3) @ R.T).astype(np.float32).reshape(camera.height, camera.width, 3)
    az = np.arctan2(rays_w[..., 1], rays_w[..., 0])
    el = np.arcsin(np.clip(rays_w[..., 2], -1.0, 1.0))
    axis = R[:, 2]
    az0 = math.atan2(axis[1], axis[0]) if math.hypot(axis[0], axis[1]) > 1e-6 else math.atan2(R[1, 0], R[0, 0])
    # daz = (az - (az0 - pi)) mod 2 pi - pi, the azimuth from the axis in [-pi, pi): NumPy's float
    # remainder, written as fmod plus 2 pi where negative (the same float32 result, twice as fast)
    daz = np.fmod(az - np.float32(az0 - math.pi), np.float32(2 * math.pi))
    np.add(daz, np.float32(2 * math.pi), out=daz, where=daz < 0)
    daz -= np.float32(math.pi)
    ang = pixel_angle or C.CAMERA_FOV / camera.width  # [rad] panorama cell: one pixel at the image centre
    steep, el_min, el_max, az_min, n_az = _panorama_extent(daz, el, ang)
    col_az = az0 + az_min + ang * np.arange(n_az)

    res = float(terrain.resolution)
    r_max = math.hypot(terrain.width, terrain.length) + 1.0
    rs = _range_steps(res, ang, r_max)
    n_steps = rs.size
    ca, sa = np.cos(col_az), np.sin(col_az)
    def grid_coord(c0: float, u: np.ndarray) -> np.ndarray:  # ((c0 + u r) / res - 0.5) in float64, in place
        g = np.outer(u, rs)
        g += c0
        g *= 1.0 / res
        g -= 0.5
        return g.astype(np.float32)

    gx = grid_coord(float(cpos[0]), ca)
    gy = grid_coord(float(cpos[1]), sa)
    heights = np.asarray(terrain.heights, dtype=np.float32)
    h = cv2.remap(heights, gx, gy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=-1e4)
    h -= np.float32(cpos[2])  # height relative to the camera
    prof = np.arctan2(h, rs.astype(np.float32)[None, :])  # (n_az, n_steps) elevation of the terrain
    horizon = np.maximum.accumulate(prof, axis=1)
    # rows above every column's horizon see only sky: the panorama stops there
    el_max = min(el_max, max(float(horizon[:, -1].max()), el_min) + 2 * ang)
    n_el = int(math.ceil((el_max - el_min) / ang)) + 1
    row_el = el_min + ang * np.arange(n_el)
    # k[c, r]: the first range step whose horizon reaches row r's elevation = #{s: horizon[c, s] < row_el[r]}.
    # With first[c, s] = #{r: row_el[r] <= horizon[c, s]} (from the division, corrected by one row either
    # way to be exact), k[c, r] = #{s: first[c, s] <= r}: a count per (column, row) and a cumulative sum.
    hz = horizon.astype(np.float64)
    t = (hz - el_min) * (1.0 / ang)
    first = np.floor(t).astype(np.int64) + 1
    np.clip(first, 0, n_el, out=first)
    # only where t is (nearly) a whole number can the division's rounding put hz on the wrong side of
    # a row's elevation: correct those few exactly against row_el
    near = np.nonzero(np.abs(t - np.rint(t)) < 1e-6)
    if near[0].size:
        f, hv = first[near], hz[near]
        row_pad = np.append(row_el, np.inf)
        f -= (f > 0) & (row_el[np.maximum(f - 1, 0)] > hv)
        f += row_pad[f] <= hv
        first[near] = f
    first += (n_el + 1) * np.arange(n_az)[:, None]
    counts = np.bincount(first.ravel(), minlength=n_az * (n_el + 1)).reshape(n_az, n_el + 1)
    k = np.cumsum(counts[:, :n_el], axis=1)
    hit = (k >= 1) & (k < n_steps)
    kk = np.clip(k, 1, n_steps - 1)
    lin = kk + (n_steps * np.arange(n_az))[:, None]
    hf = h.ravel()
    tan_el = np.tan(row_el).astype(np.float32)[None, :]
    rs32 = rs.astype(np.float32)
    r0, r1 = rs32[kk - 1], rs32[kk]
    g0 = hf[lin - 1] - r0 * tan_el
    g1 = hf[lin] - r1 * tan_el
    den = g0 - g1
    frac = np.clip(g0 / np.where(np.abs(den) > 1e-12, den, np.float32(1e-12)), 0.0, 1.0)
    rng_h = r0 + frac * (r1 - r0)  # horizontal range of the hit [m]
    # looking down within the first range sample (1 cm): the hit is at the first sample
    first = (k == 0) & (h[:, :1] > -1e3)
    rng_h[first] = rs32[0]
    hit |= first
    ca32, sa32 = ca.astype(np.float32)[:, None], sa.astype(np.float32)[:, None]
    px = np.float32(cpos[0]) + ca32 * rng_h
    py = np.float32(cpos[1]) + sa32 * rng_h
    base, detail = _radiance_grid(terrain, sun_dir)
    inv = np.float32(1.0 / res)
    # the texture's coordinates slide with height (see _radiance_grid): steep rock faces stay textured
    pz = tan_el * rng_h  # height of the hit relative to the camera [m]
    tu = (px + TEXTURE_SLIDE[0] * pz) * inv - 0.5
    tv = (py + TEXTURE_SLIDE[1] * pz) * inv - 0.5
    pano = cv2.remap(base, px * inv - 0.5, py * inv - 0.5, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    pano *= 1.0 + cv2.remap(detail, tu, tv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    pano *= np.float32(exposure)
    sky_dn = np.float32(SKY_DN if sun_dir[2] > 0 else SKY_DN * 0.02)  # a night sky is dark
    pano = np.where(hit, pano, np.where(row_el[None, :] > -0.02, sky_dn, np.float32(0.0)))
    # depth along the optical axis of each hit: (P - C) . axis
    ax = axis.astype(np.float32)
    pdep = rng_h * (ca32 * ax[0] + sa32 * ax[1] + tan_el * ax[2])
    pdep[~hit] = np.inf
    return _through_lens(np.ascontiguousarray(pano.T), np.ascontiguousarray(pdep.T),
                         *_lens_maps(daz, el, steep, az_min, el_min, ang), sky_dn, rng)


def capture_stereo(
    terrain: Any,
    world_from_rover: np.ndarray,
    *,
    end: End = "front",
    rng: np.random.Generator | None,
    sun_time: float = DEFAULT_SUN_TIME,
    sun: SunModel | None = None,
    exposure: float = EXPOSURE,
    pairs: dict[str, StereoPairTruth] | None = None,
) -> StereoCapture:
    """Render both cameras of the ``end`` pair (true lenses and mounts) from ``world_from_rover`` (4, 4).

    With more than one thread allowed (``cv2.getNumThreads()``, OpenCV's own setting; a batch's workers
    set 1) the right camera's scene is cast on a second thread while this one casts the left's; the noise
    is then drawn left first, as in one thread, so the images are the same bits either way."""
    pair = (pairs or TRUE_PAIRS)[end]
    args = (sun_time, sun, exposure, None)
    lpose = camera_pose(world_from_rover, end, "left", pairs)
    rpose = camera_pose(world_from_rover, end, "right", pairs)
    job = None
    if cv2.getNumThreads() > 1:
        _render_kernels()  # loaded, and the shading cached, before the second thread starts
        _radiance_grid(terrain, (sun or SunModel()).direction(sun_time))
        job = pool("render").submit(_scene, terrain, pair.right, rpose, *args)
    left = _through_lens(*_scene(terrain, pair.left, lpose, *args), rng)
    right = _through_lens(*(job.result() if job is not None else _scene(terrain, pair.right, rpose, *args)), rng)
    return StereoCapture(end, left.image, right.image, left.depth, right.depth, world_from_rover)


# ----------------------------------------------------------------------------- ground truth (evaluation only)


def depth_to_points(camera: FisheyeCamera, depth: np.ndarray) -> np.ndarray:
    """(H, W, 3) camera-frame points [m] from a true depth image (range along the optical axis); NaN at inf."""
    rays = camera.rays()
    with np.errstate(invalid="ignore"):
        P = rays / rays[..., 2:3] * depth[..., None]
    P[~np.isfinite(depth)] = np.nan
    return P.astype(np.float32)
