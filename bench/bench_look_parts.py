"""Two small parts of every look, against the NumPy code they replaced, interleaved in one process (issue 17).

* the terrain's shading for a new sun (``camera._radiance_grid``: the sun moves every simulated minute): the
  sunless half kept per terrain version, the sunlit half in ``render_kernel.shade_kernel``, against the whole
  NumPy formula (the code before session 19);
* the images' dark and saturation check of the stereo pipeline (``StereoPipeline._check``, both images of a
  look): one histogram, against ``np.percentile`` and ``np.mean(img == 255)`` per image.

Each pair is timed alternately, ``--rounds`` times, and the results are checked equal (bit for bit) on the way.

    .venv/bin/python bench/bench_look_parts.py --rounds 30
"""

from __future__ import annotations

import argparse
import statistics
import time

import cv2
import numpy as np

from rocky7.rover.vision.pipeline import StereoPipeline
from rocky7.world import camera as cam
from rocky7.world.terrain import load_terrain


def shading_by_numpy(t, sun: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """camera._radiance_grid as it was: the whole formula in NumPy for every sun."""
    h = np.asarray(t.heights, dtype=np.float32)
    gy, gx = np.gradient(h, float(t.resolution))
    norm = np.sqrt(gx * gx + gy * gy + 1.0)
    cos_i = (-gx * sun[0] - gy * sun[1] + sun[2]) / norm
    light = cam.AMBIENT + (1.0 - cam.AMBIENT) * np.clip(cos_i, 0.0, None) / max(sun[2], 0.2) * 0.9
    albedo = np.asarray(t.albedo, dtype=np.float32)
    smooth = cv2.GaussianBlur(albedo, (0, 0), 1.5)
    detail = np.clip(albedo / np.maximum(smooth, 1e-3) - 1.0, -0.8, 0.8).astype(np.float32)
    return (smooth * light).astype(np.float32), detail


def check_by_numpy(img: np.ndarray, dark_dn: float, saturated: float) -> str | None:
    """StereoPipeline._check's two image tests as they were."""
    if float(np.percentile(img, 99)) < dark_dn:
        return "black"
    if float(np.mean(img == 255)) > saturated:
        return "saturated"
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=30)
    args = ap.parse_args()
    t = load_terrain("mars_nominal", seed=3)
    pipe = StereoPipeline()
    capture = cam.capture_stereo(t, cam.rover_pose_on_terrain(t, 7.5, 5.0, 1.0), rng=np.random.default_rng(0))
    cfg = pipe.config
    times: dict[str, list[float]] = {k: [] for k in ("shade_new", "shade_old", "check_new", "check_old")}
    cam._radiance_grid(t, np.array([0.0, 0.0, 1.0]))  # the kernel loaded, the sunless half kept
    for k in range(args.rounds):
        s = np.array([0.3 + 1e-3 * k, 0.2, 0.9])
        s /= np.linalg.norm(s)
        t0 = time.perf_counter()
        new = cam._radiance_grid(t, s)
        t1 = time.perf_counter()
        old = shading_by_numpy(t, s)
        t2 = time.perf_counter()
        assert np.array_equal(new[0], old[0]) and np.array_equal(new[1], old[1])
        times["shade_new"].append(t1 - t0)
        times["shade_old"].append(t2 - t1)
        t0 = time.perf_counter()
        a = (pipe._check(capture.left, "left"), pipe._check(capture.right, "right"))
        t1 = time.perf_counter()
        b = (check_by_numpy(capture.left, cfg.dark_dn, cfg.saturated_fraction),
             check_by_numpy(capture.right, cfg.dark_dn, cfg.saturated_fraction))
        t2 = time.perf_counter()
        assert (a[0] is None) == (b[0] is None) and (a[1] is None) == (b[1] is None)
        times["check_new"].append(t1 - t0)
        times["check_old"].append(t2 - t1)
    med = {k: statistics.median(v) * 1e3 for k, v in times.items()}
    print(f"{args.rounds} rounds, interleaved; medians [ms]")
    print(f"| part | NumPy (before) | now | ratio |\n|---|---|---|---|")
    print(f"| shading for a new sun (mars_nominal, 750 x 1250 cells) | {med['shade_old']:.1f} | {med['shade_new']:.2f} "
          f"| {med['shade_old'] / med['shade_new']:.1f}x |")
    print(f"| dark and saturation check, both images of a look | {med['check_old']:.2f} | {med['check_new']:.2f} "
          f"| {med['check_old'] / med['check_new']:.1f}x |")


if __name__ == "__main__":
    main()
