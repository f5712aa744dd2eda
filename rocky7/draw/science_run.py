"""Per-run science pictures: images the rover took, the laser spot, the dug hole, the panorama.

(The spectrum against its best match and the arm pose are drawn by :mod:`rocky7.draw.science`.)
Images are written as 8-bit PNG with OpenCV; figures with matplotlib's Agg canvas.  Every function
returns the path it wrote.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rocky7.draw.pictures import save_tight

if TYPE_CHECKING:  # pragma: no cover
    from rocky7.world.science import BurialRecord, DigRecord, HolePatch


def _mk(path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    return p


def save_image(image: np.ndarray, path: str | Path) -> Path:
    """A camera image (H, W) uint8 at full resolution, as a PNG."""
    import cv2

    p = _mk(path)
    if not cv2.imwrite(str(p), np.ascontiguousarray(image)):
        raise OSError(f"could not write {p}")
    return p


def save_laser_image(image: np.ndarray, pixel: tuple[float, float] | None, path: str | Path, *,
                     visible: bool | None = None, label: str = "") -> Path:
    """The laser-spot image with the spot ringed in red (the image itself is B/W, as the camera sees it)."""
    import cv2

    p = _mk(path)
    bgr = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_GRAY2BGR)
    if pixel is not None:
        c = (int(round(pixel[0])), int(round(pixel[1])))
        colour = (0, 0, 255) if visible else (0, 160, 255)
        cv2.circle(bgr, c, 9, colour, 1, lineType=cv2.LINE_AA)
    text = label + ("" if pixel is not None else " (spot outside the image)")
    if visible is False and pixel is not None:
        text += " (spot hidden)"
    if text:
        cv2.putText(bgr, text[:60], (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 255, 255), 1, cv2.LINE_AA)
    if not cv2.imwrite(str(p), bgr):
        raise OSError(f"could not write {p}")
    return p


def save_panorama(images: list[np.ndarray], labels: list[str], path: str | Path) -> Path:
    """Images side by side (same height) with a thin separator, as one PNG."""
    import cv2

    p = _mk(path)
    h = max(im.shape[0] for im in images)
    parts: list[np.ndarray] = []
    for im, lab in zip(images, labels):
        bgr = cv2.cvtColor(np.ascontiguousarray(im), cv2.COLOR_GRAY2BGR)
        cv2.putText(bgr, lab, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 255, 255), 1, cv2.LINE_AA)
        if bgr.shape[0] < h:
            bgr = np.pad(bgr, ((0, h - bgr.shape[0]), (0, 0), (0, 0)))
        parts += [bgr, np.zeros((h, 2, 3), np.uint8)]
    if not cv2.imwrite(str(p), np.hstack(parts[:-1])):
        raise OSError(f"could not write {p}")
    return p


def draw_hole(patch: HolePatch, path: str | Path, *, dig: DigRecord | None = None,
              burial: BurialRecord | None = None, title: str | None = None) -> Path:
    """The dug hole: the height change map around it (after - before) and a cross-section through its centre
    along x (before, after; the seismometer drawn when one was buried)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    fig = Figure(figsize=(10.0, 4.0), dpi=110)
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    res = patch.resolution
    h, w = patch.after.shape
    ext = (patch.x0, patch.x0 + w * res, patch.y0, patch.y0 + h * res)
    dz = (patch.after - patch.before) * 100.0
    lim = max(float(np.abs(dz).max()), 0.5)
    im = ax1.imshow(dz, origin="lower", extent=ext, cmap="RdBu_r", vmin=-lim, vmax=lim)
    fig.colorbar(im, ax=ax1, label="height change [cm]")
    ax1.plot([patch.x], [patch.y], "k+", ms=10)
    ax1.set_xlabel("x [m] (east)")
    ax1.set_ylabel("y [m] (north)")
    ax1.set_title("height change (blue: dug, red: spoil / back-fill)", fontsize=9)
    ax1.set_aspect("equal")
    j = int(np.clip((patch.y - patch.y0) / res, 0, h - 1))
    xs = patch.x0 + (np.arange(w) + 0.5) * res
    ax2.step(xs, patch.before[j] * 100.0, where="mid", color="0.5", label="before")
    ax2.step(xs, patch.after[j] * 100.0, where="mid", color="#8e5b2d", lw=2, label="after")
    if burial is not None:
        from rocky7.constants import SEISMOMETER_DIAMETER

        ax2.add_patch(Rectangle((burial.x - SEISMOMETER_DIAMETER / 2, burial.bottom_z * 100.0), SEISMOMETER_DIAMETER,
                                (burial.top_z - burial.bottom_z) * 100.0, color="#2471a3", alpha=0.8,
                                label=f"seismometer (cover {burial.cover * 100:.1f} cm)"))
    ax2.set_xlabel("x [m] through the hole's centre")
    ax2.set_ylabel("height [cm]")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    sub = ""
    if dig is not None:
        sub = (f"dig {dig.depth * 100:.1f} of {dig.commanded_depth * 100:.1f} cm, {dig.removed * 1e6:.0f} cm^3 removed, "
               f"sample {dig.sample * 1e6:.0f} cm^3" + ("" if dig.ok else f", STOPPED by rock ({dig.rock_material})"))
    fig.suptitle((title or "dug hole") + ("\n" + sub if sub else ""), fontsize=9)
    p = _mk(path)
    save_tight(fig, p)
    return p


def spectrum_title(name: str, approach: str, local_solar_time: float) -> str:
    """Title of a run's spectrum picture (the drawing adds the match and the true material)."""
    h, m = divmod(int(round(local_solar_time / 60.0)), 60)
    return f"spectrometer reading of {name} (approach {approach}, {h % 24:02d}:{m:02d} local solar time)"


__all__ = ["save_image", "save_laser_image", "save_panorama", "draw_hole", "spectrum_title"]
