"""``rocky7 stereo`` and ``rocky7 calibrate``: the stereo obstacle detector on the command line.

Heavy libraries (numpy, OpenCV, matplotlib) are imported inside ``run_*``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rocky7.cli_args import seed_type

DAY_S = 86400.0  # [s] a day of local solar time (the stereo command's --time)

STEREO_EPILOG = """\
examples:
  rocky7 stereo vl2 --seed 0 --pose 7.5 3 1.5708          front pair, rover at (7.5, 3) m heading north
  rocky7 stereo mars_nominal --pose 5 10 0 --end rear -o out/stereo
  rocky7 stereo terrains/my_yard.toml --pose 2 2 0.7 --time 54000   sun at 15:00

Writes the paper's Fig. 8 set for that view as PNGs (image pair, disparity, elevation
map, obstacle map) and prints the left / centre / right classification.
exit status: 0 done (whatever the classification), 1 bad input (terrain, pose, model file)
"""

CALIBRATE_EPILOG = """\
examples:
  rocky7 calibrate                      writes rocky7/data/camera_model.json (the model the rover loads)
  rocky7 calibrate -o /tmp/model.json --views 60 --seed 3
  rocky7 calibrate --lander             the lander's stereo camera -> rocky7/data/lander_camera_model.json

Renders a checkerboard target at many poses through each true camera, finds the corners,
and runs cv2.fisheye.calibrate / cv2.fisheye.stereoCalibrate for the front and rear pairs.
exit status: 0 written, 1 calibration failed
"""


def register(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("stereo", help="run stereo obstacle detection on one view and draw Fig. 8",
                       description="Render one stereo view of a terrain and run the rover's stereo pipeline on it.",
                       epilog=STEREO_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("terrain", metavar="TERRAIN", help="terrain name (flat, mars_nominal, vl1, vl2) or a terrain file")
    s.add_argument("--seed", type=seed_type, default=0, help="terrain and sensor-noise seed (default 0)")
    s.add_argument("--pose", type=float, nargs=3, required=True, metavar=("X", "Y", "HEADING"),
                   help="rover position [m] in the site frame and heading [rad] from east, counter-clockwise")
    s.add_argument("--end", choices=("front", "rear"), default="front", help="which stereo pair (default front)")
    s.add_argument("--time", type=float, default=36000.0, metavar="SECONDS",
                   help="local solar time [s after midnight] for the sun (default 36000 = 10:00)")
    s.add_argument("--model", metavar="FILE", help="camera model file (default: the calibrated one in rocky7/data)")
    s.add_argument("-o", "--output", metavar="DIR", default="stereo_out", help="output folder (default stereo_out)")
    s.set_defaults(func=run_stereo)

    c = sub.add_parser("calibrate",
                       help="off-line calibration of the four cameras, or the lander's (writes the camera model)",
                       description="Calibrate both stereo pairs from rendered checkerboard views with OpenCV.",
                       epilog=CALIBRATE_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("-o", "--output", metavar="PATH", help="model file (default rocky7/data/camera_model.json)")
    c.add_argument("--views", type=int, default=40, help="target poses per pair (default 40)")
    c.add_argument("--seed", type=seed_type, default=0, help="seed of the target poses and image noise (default 0)")
    c.add_argument("--lander", action="store_true",
                   help="calibrate the lander's stereo camera instead "
                        "(default -o rocky7/data/lander_camera_model.json)")
    c.set_defaults(func=run_calibrate)


def _check_model_output(out: Path) -> None:
    """An existing ``-o`` must be a camera model (it is replaced): ``-o missions/dig.r7`` wrote the model over
    the mission, after minutes of calibration."""
    from rocky7.errors import UserError
    from rocky7.rover import calibration as cal

    if out.is_dir():
        raise UserError(f"{out}: is a folder, not a camera model file", hint="give a file path with -o, e.g. -o model.json")
    if out.exists() or out.is_symlink():
        try:
            cal.load_model(out)
        except UserError:
            raise UserError(f"{out}: exists and is not a camera model; calibrate would overwrite it",
                            hint="give a new file or an existing camera model with -o") from None


MAX_VIEWS = 1000  # target poses per pair, at most (project choice: about four minutes of rendering a pair)


def run_calibrate(args: argparse.Namespace) -> int:
    from rocky7.errors import UserError
    from rocky7.rover import calibration as cal

    if args.views < 6:
        raise UserError(f"--views {args.views}: need at least 6 target poses per pair")
    if args.views > MAX_VIEWS:  # a million views ran for days (about 0.25 s each) before writing anything
        raise UserError(f"--views {str(args.views)[:40]}: at most {MAX_VIEWS} target poses per pair "
                        f"(each costs about a quarter of a second to render and find)",
                        hint="the default 40 calibrates to well under a pixel; give e.g. --views 100")
    if getattr(args, "lander", False):
        from rocky7.harness.stereo_bench import calibrate_lander
        from rocky7.world.lander_camera import LANDER_MODEL_PATH

        out = Path(args.output) if args.output else LANDER_MODEL_PATH
        _check_model_output(out)
        pairs = {"lander": calibrate_lander(views=args.views, seed=args.seed, log=print)}
    else:
        out = Path(args.output) if args.output else cal.DEFAULT_MODEL_PATH
        _check_model_output(out)
        from rocky7.harness.stereo_bench import calibrate_rover_pairs

        pairs = calibrate_rover_pairs(views=args.views, seed=args.seed, log=print)
    lander = " --lander" if getattr(args, "lander", False) else ""
    _check_model_output(out)  # again: the sessions take minutes, in which the path may have changed
    cal.save_model(pairs, out, note=f"rocky7 calibrate{lander} --views {args.views} --seed {args.seed}")
    print(f"camera model written to {out}")
    return 0


def format_classification(cls) -> str:
    lines = []
    for name in ("left", "centre", "right"):
        r = getattr(cls, name)
        state = "BLOCKED" if r.blocked() else "clear"
        if r.unknown >= 0.5 and r.obstacle < 0.5:
            state = "UNKNOWN"
        lines.append(f"  {name:<7} obstacle {r.obstacle:4.2f}  unknown {r.unknown:4.2f}  -> {state}")
    if cls.reason:
        lines.append(f"  reason: {cls.reason}")
    return "\n".join(lines)


def run_stereo(args: argparse.Namespace) -> int:
    import math

    import numpy as np

    from rocky7.draw.stereo_figs import write_fig8
    from rocky7.errors import UserError
    from rocky7.harness.stereo_bench import perception_step
    from rocky7.rover.vision.pipeline import StereoPipeline
    from rocky7.world import camera as cam
    from rocky7.world.terrain import load_terrain

    x, y, heading = args.pose
    if not all(math.isfinite(v) for v in args.pose):
        raise UserError(f"--pose {x} {y} {heading}: values must be finite numbers")
    if not 0.0 <= args.time <= DAY_S:  # NaN too: the renderer's sun then lit nothing and the run went on
        raise UserError(f"--time {args.time:g}: the local solar time is from 0 to {DAY_S:g} s after midnight",
                        hint="e.g. --time 36000 for 10:00, --time 54000 for 15:00")
    pipe = StereoPipeline(args.end, model=args.model)
    size = (cam.IMAGE_WIDTH, cam.IMAGE_HEIGHT)
    if tuple(pipe.pair.image_size) != size:  # it ran, and every look was UNKNOWN: the images did not fit the model
        w, h = pipe.pair.image_size
        raise UserError(f"{args.model or 'the camera model'}: its {args.end} pair is calibrated for {w} x {h} images;"
                        f" the rover's {args.end} cameras give {size[0]} x {size[1]}",
                        hint="calibrate the cameras with `rocky7 calibrate -o FILE` and give that FILE")
    terrain = load_terrain(args.terrain, seed=args.seed)
    if not cam.in_site(terrain, x, y):
        print(f"rocky7: warning: pose ({x}, {y}) is outside the site ({terrain.width} x {terrain.length} m);"
              " the cameras see no terrain", file=sys.stderr)
    wfr = cam.rover_pose_on_terrain(terrain, x, y, heading)
    rng = np.random.default_rng(args.seed)
    capture, result = perception_step(terrain, wfr, pipe, rng=rng, sun_time=args.time)
    if capture is None:  # outside the site: draw what the cameras would see, for the record
        capture = cam.capture_stereo(terrain, wfr, end=args.end, rng=rng, sun_time=args.time)
    files = write_fig8(Path(args.output), capture, result, title=f"{args.terrain} seed {args.seed}, pose ({x:g}, {y:g},"
                       f" {heading:g}), {args.end} pair")
    print(f"stereo {args.terrain} seed {args.seed} pose ({x:g}, {y:g}, {heading:g}) {args.end} pair:")
    print(format_classification(result.classification))
    for f in files:
        print(f"wrote {f}")
    return 0
