"""The paper's Fig. 8 set for one stereo view: (a) image pair, (b) disparity,
(c) elevation map, (d) obstacle map with the left / centre / right regions."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from rocky7.draw.pictures import save_tight  # noqa: E402


def _save(fig, path: Path) -> Path:
    save_tight(fig, path, dpi=110)
    plt.close(fig)
    return path


def write_fig8(out_dir: Path, capture, result, title: str = "") -> list[Path]:
    """Write fig8a_images.png, fig8b_disparity.png, fig8c_elevation.png, fig8d_obstacles.png into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    for a, img, name in zip(ax, (capture.left, capture.right), ("left", "right")):
        a.imshow(img, cmap="gray", vmin=0, vmax=255)
        a.set_title(f"{name} camera (raw, distorted)")
        a.axis("off")
    fig.suptitle(f"(a) image pair — {title}", fontsize=10)
    files.append(_save(fig, out_dir / "fig8a_images.png"))

    cls = result.classification
    if not result.ok:
        fig, a = plt.subplots(figsize=(6, 3))
        a.text(0.5, 0.5, f"all regions UNKNOWN\n{cls.reason}", ha="center", va="center", wrap=True)
        a.axis("off")
        files.append(_save(fig, out_dir / "fig8b_disparity.png"))
        return files

    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    ax[0].imshow(result.rect_left, cmap="gray", vmin=0, vmax=255)
    ax[0].set_title("rectified left, pyramid level")
    ax[0].axis("off")
    d = np.ma.masked_invalid(result.disparity)
    cm = plt.get_cmap("viridis").with_extremes(bad="black")
    im = ax[1].imshow(d, cmap=cm, vmin=0, vmax=max(1.0, float(np.nanpercentile(result.disparity, 99))))
    ax[1].set_facecolor("black")
    ax[1].set_title("subpixel disparity (black: low confidence)")
    ax[1].axis("off")
    fig.colorbar(im, ax=ax[1], label="disparity [px]", shrink=0.8)
    fig.suptitle("(b) disparity", fontsize=10)
    files.append(_save(fig, out_dir / "fig8b_disparity.png"))

    g = result.elevation.grid
    ext = (-g.y_half, g.y_half, g.x_min, g.x_max)  # plot looking ahead: x up, y to the left
    h = result.elevation.height

    travel = "driving backwards (rear pair)" if getattr(capture, "end", "front") == "rear" else "driving forwards"

    def map_axes(a):
        a.set_xlabel("y, left in the direction of travel [m]")
        a.set_ylabel("x, ahead in the direction of travel [m]")
        a.invert_xaxis()  # left on the left

    fig, a = plt.subplots(figsize=(6, 4.6))
    a.set_facecolor("black")
    im = a.imshow(np.ma.masked_invalid(h.T), origin="lower", extent=ext, cmap="gray", vmin=-0.1, vmax=0.3,
                  aspect="equal")
    fig.colorbar(im, ax=a, label="height above the wheels' ground plane [m]")
    map_axes(a)
    a.set_ylim(g.x_min, g.x_max)
    a.set_title(f"(c) elevation map, {travel}\nbright high, dark low; black unknown", fontsize=10)
    files.append(_save(fig, out_dir / "fig8c_elevation.png"))

    hz = result.hazards
    code = np.zeros(h.shape, np.int8)  # 0 unknown, 1 clear, 2 the rock's rim, 3 high-centering, 4 step
    code[hz.known] = 1
    if hz.rim is not None:
        code[hz.rim] = 2
    code[hz.high_centre] = 3
    code[hz.step] = 4
    cmap = ListedColormap(["#3a3a3a", "#d9d9c8", "#f8c9c9", "#f5a623", "#d0021b"])
    fig, a = plt.subplots(figsize=(6, 4.6))
    a.imshow(code.T, origin="lower", extent=ext, cmap=cmap, vmin=-0.5, vmax=4.5, aspect="equal",
             interpolation="nearest")
    reg = result.regions
    x, y = g.centres()
    for mask, name, colour in ((reg.left, "left", "#4a90e2"), (reg.centre, "centre", "#7ed321"),
                               (reg.right, "right", "#bd10e0")):
        if mask.any():
            a.contour(y, x, mask.astype(float), levels=[0.5],
                      colors=[colour], linewidths=1.8)
            r = getattr(cls, name)
            yc = {"left": 0.8, "centre": 0.0, "right": -0.8}[name]
            xc = float(x[mask].max()) + 0.08
            a.text(yc, xc, f"{name}\nobst {r.obstacle:.2f}\nunk {r.unknown:.2f}", color=colour, ha="center",
                   va="bottom", fontsize=8, fontweight="bold",
                   bbox=dict(facecolor="white", alpha=0.85, edgecolor=colour, boxstyle="round,pad=0.2"))
    map_axes(a)
    a.set_ylim(g.x_min, g.x_max)
    a.legend(handles=[Patch(color=c, label=l) for c, l in zip(cmap.colors, ("unknown", "clear", "rock's rim",
                                                                             "high-centering", "step"))],
             loc="upper right", fontsize=7)
    a.set_title(f"(d) obstacle map and fuzzy left / centre / right, {travel}", fontsize=10)
    files.append(_save(fig, out_dir / "fig8d_obstacles.png"))
    return files
