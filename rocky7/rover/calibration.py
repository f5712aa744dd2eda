"""Off-line camera calibration, as in the paper (section 4.4: "a camera model developed by
off-line calibration").

This is the lab procedure, not onboard software: a checkerboard target is held at
many poses in front of a stereo pair, each camera's image of it is rendered through
the TRUE lens (``rocky7.world.camera``) with sensor noise, and the corners are found
in the images with ``cv2.findChessboardCorners`` + ``cv2.cornerSubPix``.  From those
image measurements alone OpenCV recovers the model:

* ``cv2.fisheye.calibrate`` per camera (K, four Kannala-Brandt coefficients), then
* ``cv2.fisheye.stereoCalibrate`` with the intrinsics fixed (R, T of right from left).

Why the fisheye model and not the standard (Brown/rational) one: 120 deg is beyond
what a polynomial in the pinhole radius fits (tan 60 deg = 1.73 at the image edge,
3.7 in the corners), while the equidistant model's radius f * theta_d stays
well-behaved to 180 deg; ``cv2.fisheye`` also provides the matching stereoRectify and
initUndistortRectifyMap.  Rectification itself (``cv2.fisheye.stereoRectify``) is
done by the onboard code from the saved model (``rocky7.rover.vision.rectify``).

The file written (``rocky7/data/camera_model.json``) holds, per end, both cameras'
K and D with their RMS reprojection errors, R and T, and the nominal mount of the
left camera on the vehicle (``rover_from_left``, from the design drawing: the
calibration target gives no information about where the pair sits on the rover).

The lander's stereo camera (``rocky7.world.lander_camera``, a 14 deg lens) is calibrated by the same
procedure with its own :class:`TargetSetup` (larger targets, far away, ``narrow``), into its own file
(``rocky7/data/lander_camera_model.json``, pair ``lander``; its ``rover_from_left`` is the left eye's
mount on the camera head).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from rocky7.errors import UserError

SCHEMA = "rocky7.camera_model/1"
BOARD_INNER = (9, 6)  # inner corners (columns, rows) of the target: project choice
BOARD_SQUARE = 0.025  # [m] square size of the target: project choice (~10 px at 0.4 m)
DEFAULT_MODEL_PATH = Path(__file__).resolve().parent.parent / "data" / "camera_model.json"
MAX_MODEL_FILE_BYTES = 1 << 20  # [bytes] a camera model is a few KiB; a larger file is refused (project choice)


@dataclass(frozen=True)
class CameraCalibration:
    K: np.ndarray  # (3, 3)
    D: np.ndarray  # (4,) Kannala-Brandt k1..k4
    rms: float  # [px] reprojection RMS
    views: int


@dataclass(frozen=True)
class PairCalibration:
    left: CameraCalibration
    right: CameraCalibration
    R: np.ndarray  # (3, 3) right_from_left rotation
    T: np.ndarray  # (3,) [m] right_from_left translation
    rms: float  # [px] stereo reprojection RMS
    rover_from_left: np.ndarray  # (4, 4) nominal mount of the left camera
    image_size: tuple[int, int]  # (width, height)

    @property
    def baseline(self) -> float:
        return float(np.linalg.norm(self.T))


# ----------------------------------------------------------------------------- target rendering


def board_object_points(square: float = BOARD_SQUARE) -> np.ndarray:
    """(N, 3) [m] inner corners in the board frame, row by row (OpenCV's order); ``square`` [m]."""
    nx, ny = BOARD_INNER
    g = np.mgrid[0:nx, 0:ny].T.reshape(-1, 2).astype(np.float64)
    return np.hstack([(g + 1.0) * square, np.zeros((g.shape[0], 1))])


def render_target(camera: Any, camera_from_board: np.ndarray, rng: np.random.Generator | None,
                  supersample: int = 3, square: float = BOARD_SQUARE) -> np.ndarray:
    """8-bit image of the checkerboard seen by ``camera`` (a true ``FisheyeCamera``).

    ``camera_from_board`` (4, 4): board frame x along the rows of squares, z its normal.
    The board holds (nx + 1) x (ny + 1) squares and a one-square white margin; behind it
    a mid-grey wall.  Each pixel averages ``supersample``^2 rays (anti-aliasing).
    """
    s = supersample
    off = (np.arange(s) + 0.5) / s - 0.5
    u, v = np.meshgrid(np.arange(camera.width, dtype=float), np.arange(camera.height, dtype=float))
    uu = (u[..., None, None] + off[None, None, None, :]).reshape(camera.height, camera.width, -1)
    vv = (v[..., None, None] + off[None, None, :, None]).reshape(camera.height, camera.width, -1)
    uu, vv = np.broadcast_arrays(uu, vv)
    d = camera.unproject(np.stack([uu, vv], axis=-1))  # (H, W, s*s, 3)
    R, t = camera_from_board[:3, :3], camera_from_board[:3, 3]
    n = R[:, 2]
    dn = d @ n
    lam = np.where(np.abs(dn) > 1e-9, (n @ t) / np.where(np.abs(dn) > 1e-9, dn, 1.0), -1.0)
    p = d * lam[..., None] - t
    bx, by = p @ R[:, 0], p @ R[:, 1]
    nx, ny = BOARD_INNER
    sq = square
    on_board = (lam > 0) & (bx >= -sq) & (bx <= (nx + 2) * sq) & (by >= -sq) & (by <= (ny + 2) * sq)
    in_checks = (bx >= 0) & (bx <= (nx + 1) * sq) & (by >= 0) & (by <= (ny + 1) * sq)
    parity = (np.floor(bx / sq).astype(np.int64) + np.floor(by / sq).astype(np.int64)) % 2
    val = np.where(on_board, np.where(in_checks & (parity == 0), 25.0, 215.0), 110.0)
    img = val.mean(axis=-1)
    if rng is not None:
        img = img + rng.normal(0.0, 1.5, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class TargetSetup:
    """How the target is shown to a pair: square size [m], distances [m] of the board's centre, and the
    largest angle [rad] of its direction from the optical axis (every fourth pose within ``near_axis``)."""

    square: float = BOARD_SQUARE
    distance: tuple[float, float] = (0.22, 0.45)
    cone: float = math.radians(50.0)
    near_axis: float = math.radians(15.0)
    tilt: float = 0.6  # [rad] largest tilt of the board about either of its axes
    focal_guess: float | None = None  # [px] initial focal length; None: width / 2.1 (a 120 deg lens)
    # a narrow lens: no distortion coefficient and the principal point at the image centre (its 14 deg
    # show neither: k1's effect at the edge is below 0.01 px, and a shifted centre is indistinguishable
    # from a turn of the camera, which the pair's R and the mount absorb); the focal lengths refined in the
    # stereo step with R and T (alone, each camera's focal length trades against the board's distance,
    # and the pair's ratio of focal lengths against T's depth component)
    narrow: bool = False
    # [m/m] the square size grows with the board's distance (several targets, as a lab has for a narrow
    # lens: each fills the view at its distance); None: one board of ``square``
    square_per_metre: float | None = None


ROVER_TARGET = TargetSetup()


def target_views(n: int, rng: np.random.Generator, setup: TargetSetup = ROVER_TARGET) -> list[tuple[np.ndarray, float]]:
    """``n`` board poses in the left camera's frame, spread over the field of view, 0.25-0.6 m away
    (the rover's ``setup``), tilted up to ~35 deg: what a person waving the target in front of the pair does;
    each with the square size [m] of the board shown."""
    from rocky7.hardware.frames import rot_x, rot_y, rot_z, transform

    nx, ny = BOARD_INNER
    poses = []
    for i in range(n):
        dist = rng.uniform(*setup.distance)
        square = setup.square if setup.square_per_metre is None else setup.square_per_metre * dist
        centre = np.array([(nx + 1) * square / 2, (ny + 1) * square / 2, 0.0])
        # direction of the board centre: cover the field of view out to ~50 deg from the axis (rover)
        ang = setup.cone * math.sqrt(rng.uniform(0.0, 1.0)) if i % 4 else \
            setup.near_axis / math.radians(15.0) * math.radians(rng.uniform(0, 15))
        phi = rng.uniform(-math.pi, math.pi)
        dirv = np.array([math.sin(ang) * math.cos(phi), math.sin(ang) * math.sin(phi) * 0.8, math.cos(ang)])
        dirv /= np.linalg.norm(dirv)
        # board faces the camera, plus random tilt, modest in-plane roll (never upside down)
        Rb = rot_y(math.atan2(dirv[0], dirv[2])) @ rot_x(-math.asin(dirv[1]))
        tilt = setup.tilt
        Rb = Rb @ rot_x(rng.uniform(-tilt, tilt)) @ rot_y(rng.uniform(-tilt, tilt)) @ rot_z(rng.uniform(-0.35, 0.35))
        t = dirv * dist - Rb @ centre
        poses.append((transform(Rb, t), square))
    return poses


def target_poses(n: int, rng: np.random.Generator, setup: TargetSetup = ROVER_TARGET) -> list[np.ndarray]:
    """The poses of :func:`target_views`."""
    return [pose for pose, _ in target_views(n, rng, setup)]


def detect_corners(img: np.ndarray) -> np.ndarray | None:
    """(N, 1, 2) float32 sub-pixel corners in OpenCV's order, first corner left-most; None if not found."""
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, corners = cv2.findChessboardCorners(img, BOARD_INNER, flags=flags)
    if not ok:
        return None
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 0.005)
    corners = cv2.cornerSubPix(img, corners, (3, 3), (-1, -1), crit).reshape(-1, 1, 2)
    # the 180 deg ambiguity of the pattern: the target is never held upside down, so the
    # first corner is the one further left in the image
    if corners[0, 0, 0] > corners[-1, 0, 0]:
        corners = corners[::-1].copy()
    return corners


# ----------------------------------------------------------------------------- calibration


def calibrate_pair(truth: Any, *, views: int, rng: np.random.Generator, log=None,
                   setup: TargetSetup = ROVER_TARGET) -> PairCalibration:
    """Calibrate one pair (``truth`` a ``StereoPairTruth``, used ONLY to render the target images);
    ``setup``: the target and how it is shown (the rover's by default; the lander's camera in
    ``rocky7.world.lander_camera``)."""
    right_from_left = truth.right_from_left
    size = (truth.left.width, truth.left.height)
    obj_l, img_l, obj_r, img_r, obj_s, img_sl, img_sr = [], [], [], [], [], [], []
    for pose, square in target_views(views, rng, setup):
        il = render_target(truth.left, pose, rng, square=square)
        ir = render_target(truth.right, right_from_left @ pose, rng, square=square)
        cl, cr = detect_corners(il), detect_corners(ir)
        o = board_object_points(square).reshape(-1, 1, 3).astype(np.float64)
        if cl is not None:
            obj_l.append(o)
            img_l.append(cl.astype(np.float64))
        if cr is not None:
            obj_r.append(o)
            img_r.append(cr.astype(np.float64))
        if cl is not None and cr is not None:
            obj_s.append(o)
            img_sl.append(cl.astype(np.float64))
            img_sr.append(cr.astype(np.float64))
    if len(obj_s) < 6:
        raise UserError(f"calibration found the target in only {len(obj_s)} stereo views (need 6)",
                        hint="use more --views")
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
    if setup.narrow:
        flags |= (cv2.fisheye.CALIB_FIX_K1 | cv2.fisheye.CALIB_FIX_K2 | cv2.fisheye.CALIB_FIX_K3
                  | cv2.fisheye.CALIB_FIX_K4 | cv2.fisheye.CALIB_FIX_PRINCIPAL_POINT)
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-10)

    def mono(objs, imgs) -> CameraCalibration:
        f0 = setup.focal_guess or size[0] / 2.1
        K0 = np.array([[f0, 0, size[0] / 2 - 0.5], [0, f0, size[1] / 2 - 0.5], [0, 0, 1]])
        rms, K, D, _, _ = cv2.fisheye.calibrate(objs, imgs, size, K0, np.zeros((4, 1)),
                                                flags=flags | cv2.fisheye.CALIB_USE_INTRINSIC_GUESS, criteria=crit)
        return CameraCalibration(K, D.reshape(4), float(rms), len(objs))

    cal_l = mono(obj_l, img_l)
    cal_r = mono(obj_r, img_r)
    stereo_flags = cv2.fisheye.CALIB_FIX_INTRINSIC
    if setup.narrow:
        stereo_flags = (flags | cv2.fisheye.CALIB_USE_INTRINSIC_GUESS) & ~cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC
    rms, K1, D1, K2, D2, R, T, *_ = cv2.fisheye.stereoCalibrate(
        obj_s, img_sl, img_sr, cal_l.K.copy(), cal_l.D.reshape(4, 1).copy(), cal_r.K.copy(),
        cal_r.D.reshape(4, 1).copy(), size, flags=stereo_flags, criteria=crit)
    if setup.narrow:  # the focal lengths as the stereo step refined them, the centres back in the middle
        (K1, R_l), (K2, R_r) = _centred(np.asarray(K1), size), _centred(np.asarray(K2), size)
        R = R_r @ np.asarray(R) @ R_l.T
        T = R_r @ np.asarray(T).reshape(3)
        cal_l = CameraCalibration(K1, np.asarray(D1).reshape(4), cal_l.rms, cal_l.views)
        cal_r = CameraCalibration(K2, np.asarray(D2).reshape(4), cal_r.rms, cal_r.views)
    if log:
        log(f"  left  {cal_l.views} views, RMS {cal_l.rms:.3f} px; right {cal_r.views} views, RMS {cal_r.rms:.3f} px;"
            f" stereo {len(obj_s)} views, RMS {rms:.3f} px, baseline {np.linalg.norm(T) * 100:.2f} cm")
    return PairCalibration(cal_l, cal_r, np.asarray(R), np.asarray(T).reshape(3), float(rms),
                           np.asarray(truth.rover_from_left), size)


def _centred(K: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """A narrow lens's principal point moved back to the image centre, and the small rotation of the
    camera frame (new from old) that shows the same rays there.  The stereo step moves both eyes'
    centres together with the pair's rotation, which the board cannot see (its pose is free); the
    pointing of the pair is the mount's, not the calibration's.  Within 7 deg of the axis the two
    differ by under 0.1 px."""
    from rocky7.hardware.frames import rot_x, rot_y

    c0 = ((size[0] - 1) / 2.0, (size[1] - 1) / 2.0)
    Kc = K.copy()
    Kc[0, 2], Kc[1, 2] = c0
    # a ray at the old centre (x = 0) must show at the old centre's pixel in the new frame: a turn about
    # y by atan((cx - c0) / fx) moves it to +x, about x by -atan((cy - c0) / fy) to +y
    R = rot_x(-math.atan((K[1, 2] - c0[1]) / K[1, 1])) @ rot_y(math.atan((K[0, 2] - c0[0]) / K[0, 0]))
    return Kc, R


# ----------------------------------------------------------------------------- model file


def _cam_json(c: CameraCalibration) -> dict:
    return {"K": c.K.tolist(), "D": c.D.tolist(), "rms_px": c.rms, "views": c.views}


def save_model(pairs: dict[str, PairCalibration], path: Path, note: str = "") -> None:
    doc = {
        "schema": SCHEMA,
        "model": "opencv-fisheye (equidistant, Kannala-Brandt k1..k4); camera frame x right, y down, z optical axis",
        "note": note,
        "pairs": {
            end: {
                "image_size": list(p.image_size),
                "left": _cam_json(p.left),
                "right": _cam_json(p.right),
                "R": p.R.tolist(),
                "T_m": p.T.tolist(),
                "stereo_rms_px": p.rms,
                "rover_from_left": p.rover_from_left.tolist(),
            }
            for end, p in pairs.items()
        },
    }
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc, indent=1) + "\n")
    except OSError as err:
        raise UserError(f"{path}: cannot write the camera model: {err.strerror or err}",
                        hint="give a writable path with -o") from None


def load_model(path: Path | str | None = None) -> dict[str, PairCalibration]:
    """Read a camera model file (default: the calibrated ``rocky7/data/camera_model.json``)."""
    from rocky7.safe_io import UnsafeFile, read_bytes_capped

    path = Path(path) if path is not None else DEFAULT_MODEL_PATH
    if not path.exists() and not path.is_symlink():
        raise UserError(f"{path}: camera model file not found", hint="run `rocky7 calibrate` to create it")
    try:  # a regular file under its cap: never a FIFO nobody writes (a hang) or /dev/zero (all memory)
        raw = read_bytes_capped(path, MAX_MODEL_FILE_BYTES, "camera model")
    except UnsafeFile as err:
        raise UserError(f"{path}: {err.message}", hint=err.hint) from None
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (ValueError, RecursionError) as err:  # RecursionError: absurdly deep nesting
        raise UserError(f"{path}: cannot read camera model: {str(err)[:200] or 'nested too deeply'}",
                        hint="give a model file written by `rocky7 calibrate`") from None
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise UserError(f"{path}: not a rocky7 camera model (schema must be {SCHEMA!r})")
    out = {}
    pairs = doc.get("pairs")
    if not isinstance(pairs, dict) or not pairs:
        raise UserError(f"{path}: malformed camera model: 'pairs' must be an object of stereo pairs",
                        hint="give a model file written by `rocky7 calibrate`")
    try:
        for end, p in pairs.items():
            cams = [CameraCalibration(np.array(p[s]["K"], float), np.array(p[s]["D"], float).reshape(4),
                                      float(p[s]["rms_px"]), int(p[s]["views"])) for s in ("left", "right")]
            out[end] = PairCalibration(cams[0], cams[1], np.array(p["R"], float).reshape(3, 3),
                                       np.array(p["T_m"], float).reshape(3), float(p["stereo_rms_px"]),
                                       np.array(p["rover_from_left"], float).reshape(4, 4),
                                       (int(p["image_size"][0]), int(p["image_size"][1])))
    except (KeyError, TypeError, ValueError, IndexError, OverflowError) as err:
        raise UserError(f"{path}: malformed camera model: missing or bad {err}",
                        hint="give a model file written by `rocky7 calibrate`") from None
    for end, pair in out.items():
        why = _pair_problem(pair)
        if why:
            raise UserError(f"{path}: pair {str(end)[:40]!r}: {why}",
                            hint="give a model file written by `rocky7 calibrate`")
    return out


MAX_IMAGE_SIDE = 4096  # [px] a camera model's image side, at most (the cameras are 320 x 240 and 256 x 248)


def _pair_problem(pair: PairCalibration) -> str | None:
    """What makes a parsed pair unusable (non-finite numbers, a focal length that is not positive, an image
    size the rectifier cannot allocate), or None."""
    arrays = {"left K": pair.left.K, "left D": pair.left.D, "right K": pair.right.K, "right D": pair.right.D,
              "R": pair.R, "T_m": pair.T, "rover_from_left": pair.rover_from_left}
    for name, a in arrays.items():
        if not np.isfinite(a).all():
            return f"{name} holds a number that is not finite"
    for side, cam in (("left", pair.left), ("right", pair.right)):
        if not (cam.K[0, 0] > 0 and cam.K[1, 1] > 0):
            return f"{side} K: the focal lengths (K[0][0], K[1][1]) must be positive"
    w, h = pair.image_size
    if not (1 <= w <= MAX_IMAGE_SIDE and 1 <= h <= MAX_IMAGE_SIDE):
        return f"image_size {str(w)[:12]} x {str(h)[:12]}: each side must be from 1 to {MAX_IMAGE_SIDE} px"
    return None
