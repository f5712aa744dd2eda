"""Pictures of the science products: a spectrum against its best library match, the arm pose, and the
spectrometer's confusion matrix.

Drawing only (matplotlib ``Figure`` with the Agg canvas, no pyplot state); the science models never
import this module.  Each function writes a PNG and returns the path.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rocky7 import constants as C
from rocky7.draw.pictures import save_tight

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from rocky7.hardware.arm import ArmGeometry, ArmJoints, PlanarPose
    from rocky7.science.library import SpectralLibrary
    from rocky7.science.matching import Match


def _figure(w: float, h: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_tight(fig, path)
    return path


def draw_spectrum_match(wavelengths: np.ndarray, reflectance: np.ndarray, match: Match, library: SpectralLibrary,
                        path: str | Path, *, true_material: str | None = None, title: str | None = None) -> Path:
    """Measured (apparent) reflectance against its best and second-best library spectra.

    The library curves are drawn as fitted to the measurement (scale, and the soil share for a
    dust-aware match), so shapes can be compared; the legend gives each score.
    """
    fig = _figure(7.0, 4.2)
    ax = fig.add_subplot(1, 1, 1)
    m = np.asarray(reflectance, float)
    ax.plot(wavelengths, m, ".", color="0.25", ms=4, label="measured (apparent reflectance)")
    soil = library.spectrum("soil")
    styles = [("-", "#c0392b"), ("--", "#2471a3")]
    for (name, score), (ls, col) in zip(match.ranked[:2], styles):
        ref = library.spectrum(name)
        f = match.dust_fraction if (name == match.name and match.dust_fraction) else 0.0
        model = (1.0 - f) * ref + f * soil
        k = float(m @ model / (model @ model))
        lab = f"{name}: {math.degrees(score):.2f} deg" + (f", dust {f:.0%}" if f else "")
        ax.plot(wavelengths, k * model, ls, color=col, lw=1.6, label=lab)
    ax.set_xlabel("wavelength [nm]")
    ax.set_ylabel("reflectance")
    ax.set_xlim(wavelengths[0], wavelengths[-1])
    ax.grid(alpha=0.3)
    head = title or "spectrometer reading"
    sub = f"best: {match.name} (confidence {match.confidence:.2f}, margin {math.degrees(match.margin):.2f} deg)"
    if true_material is not None:
        sub += f" | true: {true_material} " + ("[match]" if true_material == match.name else "[MISMATCH]")
    ax.set_title(f"{head}\n{sub}", fontsize=9)
    ax.legend(fontsize=8, loc="best")
    return _save(fig, path)


def draw_arm_pose(pose: PlanarPose, joints: ArmJoints, path: str | Path, *, goal: np.ndarray | None = None,
                  approach: np.ndarray | None = None, arm: ArmGeometry | None = None,
                  surface_z: float | None = None, title: str | None = None) -> Path:
    """Side view (the vehicle's x-z plane) of chassis, wheels, arm, scoop axis and goal, plus a front view
    (y-z) showing the arm plane's tilt phi.  ``goal`` / ``approach`` are in the site frame."""
    from matplotlib.patches import Circle, Rectangle

    from rocky7.hardware.arm import ArmGeometry, forward_kinematics

    arm = arm or ArmGeometry()
    st = forward_kinematics(pose, joints, arm)
    origin = np.array([pose.x, pose.y, pose.z])
    f, lft = pose.forward, pose.left

    def rover(p: np.ndarray) -> np.ndarray:  # site -> rover frame (x forward, y left, z up)
        d = np.asarray(p, float) - origin
        return np.array([d @ f, d @ lft, d[2]])

    q, tool = rover(st.shoulder), rover(st.tool)
    a_r = np.array([st.approach @ f, st.approach @ lft, st.approach[2]])
    fig = _figure(10.0, 4.2)
    axes = [fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)]
    ground = (surface_z - pose.z) if surface_z is not None else 0.0
    try:
        from rocky7.hardware.vehicle import Vehicle

        wheels = Vehicle().wheel_positions
    except Exception:  # pragma: no cover - the drawing must not depend on the vehicle model
        wheels = np.array([[0.24, 0.205], [-0.09, 0.205], [-0.24, 0.205], [0.24, -0.205], [-0.09, -0.205],
                           [-0.24, -0.205]])
    r_w = C.WHEEL_DIAMETER / 2
    for k, (ax, h) in enumerate(zip(axes, (0, 1))):  # h: horizontal rover axis shown (0 = x side, 1 = y front)
        ax.axhline(0.0, color="#8c6d46", lw=2)
        ax.axhspan(-0.2, 0.0, color="#d9c7a7", alpha=0.5)
        ax.axhline(ground - arm.max_dig_depth, color="#8c6d46", ls=":", lw=1)
        ax.text(-0.42 if h == 0 else 0.43, ground - arm.max_dig_depth - 0.018, "10 cm digging depth",
                fontsize=7, color="#5a3d1e")
        if h == 0:
            ax.add_patch(Rectangle((-C.CHASSIS_LENGTH / 2, C.GROUND_CLEARANCE), C.CHASSIS_LENGTH, C.CHASSIS_HEIGHT,
                                   fc="#bfc9ca", ec="k"))
            for wx in np.unique(wheels[:, 0]):
                ax.add_patch(Circle((wx, r_w), r_w, fc="0.3", ec="k"))
            ax.set_xlabel("rover x (forward) [m]")
        else:
            ax.add_patch(Rectangle((-C.CHASSIS_WIDTH / 2, C.GROUND_CLEARANCE), C.CHASSIS_WIDTH, C.CHASSIS_HEIGHT,
                                   fc="#bfc9ca", ec="k"))
            for wy in np.unique(wheels[:, 1]):
                ax.add_patch(Rectangle((wy - 0.04, 0.0), 0.08, 2 * r_w, fc="0.3", ec="k"))
            ax.set_xlabel("rover y (left) [m]   (front view, looking back at the rover)")
            ax.invert_xaxis()
        ax.plot([q[h], tool[h]], [q[2], tool[2]], "-", color="#d35400", lw=4, solid_capstyle="round")
        ax.plot(q[h], q[2], "o", color="k", ms=7)
        ax.plot(tool[h], tool[2], "o", color="#d35400", ms=8, mec="k")
        ax.annotate("", xy=(tool[h] + 0.08 * a_r[h], tool[2] + 0.08 * a_r[2]), xytext=(tool[h], tool[2]),
                    arrowprops={"arrowstyle": "->", "color": "#1f618d", "lw": 1.8})
        if goal is not None:
            g = rover(goal)
            ax.plot(g[h], g[2], "x", color="#c0392b", ms=10, mew=2.5, label="goal g")
            if approach is not None:
                ag = np.asarray(approach, float)
                ag = ag / np.linalg.norm(ag)
                ag_r = np.array([ag @ f, ag @ lft, ag[2]])
                ax.plot([g[h] - 0.12 * ag_r[h], g[h]], [g[2] - 0.12 * ag_r[2], g[2]], ":", color="#c0392b")
            ax.legend(fontsize=8, loc="upper left")
        ax.set_aspect("equal")
        ax.set_ylim(-0.2, 0.45)
        ax.set_xlim(-0.45, 0.75) if h == 0 else ax.set_xlim(0.45, -0.45)
        ax.set_ylabel("z [m]")
        ax.grid(alpha=0.25)
    axes[0].set_title(f"side view   phi {math.degrees(joints.phi):.1f} deg, theta {math.degrees(joints.theta):.1f}"
                      f" deg, sigma {math.degrees(joints.sigma):.1f} deg", fontsize=9)
    axes[1].set_title("front view (arm plane tilt phi)", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def draw_confusion(table: pd.DataFrame, path: str | Path, *, title: str | None = None) -> Path:
    """Confusion matrix (rows: true material, columns: identified), colour = row fraction, text = count."""
    counts = table.to_numpy()
    rows = counts.sum(axis=1, keepdims=True)
    frac = counts / np.where(rows > 0, rows, 1)
    fig = _figure(7.0, 6.0)
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(frac, cmap="Blues", vmin=0.0, vmax=1.0)
    labels_r, labels_c = [str(i) for i in table.index], [str(c) for c in table.columns]
    ax.set_xticks(range(len(labels_c)), labels_c, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(len(labels_r)), labels_r, fontsize=8)
    for i in range(counts.shape[0]):
        for j in range(counts.shape[1]):
            if counts[i, j]:
                ax.text(j, i, str(counts[i, j]), ha="center", va="center", fontsize=7,
                        color="white" if frac[i, j] > 0.6 else "black")
    ax.set_xlabel("identified as")
    ax.set_ylabel("true material")
    acc = np.trace(counts) / max(1, counts.sum())
    ax.set_title(title or f"spectral identification, accuracy {acc:.1%}", fontsize=10)
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="fraction of the row")
    return _save(fig, path)
