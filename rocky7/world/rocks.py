"""Rock population model, placement and rock shapes for the MarsYard terrain.

The population model is the exponential cumulative fractional-area model of
Golombek & Rapp (1997), "Size-frequency distributions of rocks on Mars and
Earth analog sites", JGR 102(E2):

    F_k(D) = k * exp(-q(k) * D),      q(k) = 1.79 + 0.152 / k,      D [m]

F_k(D) is the fraction of the ground covered by rocks of diameter >= D and k
the total fraction covered by rocks.  Treating each rock as covering
pi D^2 / 4, the cumulative number of rocks per m^2 larger than D is

    N(>=D) = (4 k q / pi) * [exp(-q D) / D - q * E1(q D)]

(E1 the exponential integral): the number density n(D) = -F'(D) / (pi D^2/4)
integrated from D to infinity.

Everything here is vectorised: diameters by inverse transform of N(>=D)
(bisection on all samples at once), placement by rejection in chunks,
largest rock first, and the rock shapes as convex hulls whose facet planes give
the rasterisation (``rasterise_hulls``): for a convex hull the top surface over
(x, y) is the minimum over the upward facets' planes; the rocks' sides drop
vertically to the soil (``shape_rock``), so their vertical facets bound the
footprint.  ``hull_columns`` gives top, bottom and footprint of any convex hull
(the bottom is the maximum over the downward facets).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# scipy is imported where it is used: a terrain read back from the cache (rocky7/world/terrain_cache.py)
# needs none of it, and importing scipy.spatial costs about 0.3 s

GR_Q0 = 1.79  # [1/m] Golombek & Rapp (1997): q(k) = 1.79 + 0.152 / k
GR_Q1 = 0.152  # [1/m] Golombek & Rapp (1997)


@dataclass(frozen=True)
class RockModel:
    """Golombek & Rapp (1997) rock population truncated to [d_min, d_max].

    k : total fractional area covered by rocks of all sizes (the model's parameter)
    d_min, d_max : [m] the diameters simulated; smaller rocks are soil roughness.
    """

    k: float
    d_min: float
    d_max: float

    @property
    def q(self) -> float:
        """[1/m] q(k) = 1.79 + 0.152 / k (Golombek & Rapp 1997)."""
        return GR_Q0 + GR_Q1 / self.k

    def cumulative_area(self, d: np.ndarray | float) -> np.ndarray:
        """F_k(D) = k exp(-q D): fraction of area covered by rocks of diameter >= D (untruncated)."""
        return self.k * np.exp(-self.q * np.asarray(d, dtype=float))

    def cumulative_number(self, d: np.ndarray | float) -> np.ndarray:
        """N(>=D) [1/m^2] = (4kq/pi) [exp(-qD)/D - q E1(qD)] (untruncated)."""
        d = np.asarray(d, dtype=float)
        q = self.q
        from scipy.special import exp1

        return (4.0 * self.k * q / math.pi) * (np.exp(-q * d) / d - q * exp1(q * d))

    def number_between(self, d1: np.ndarray | float, d2: np.ndarray | float) -> np.ndarray:
        """Rocks per m^2 with d1 <= D < d2."""
        return self.cumulative_number(d1) - self.cumulative_number(d2)

    def area_between(self, d1: np.ndarray | float, d2: np.ndarray | float) -> np.ndarray:
        """Fraction of area covered by rocks with d1 <= D < d2."""
        return self.cumulative_area(d1) - self.cumulative_area(d2)

    @property
    def density(self) -> float:
        """[1/m^2] rocks per square metre within [d_min, d_max]."""
        return float(self.number_between(self.d_min, self.d_max))

    def sample_diameters(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n,) [m] diameters drawn from the truncated model by inverse transform of N(>=D).

        u ~ U[0, 1); D solves N(D) = N(d_max) + u (N(d_min) - N(d_max)).  N is
        strictly decreasing, so a vectorised bisection in log D (64 halvings,
        to machine precision) inverts it exactly.
        """
        u = rng.random(n)
        n_lo, n_hi = float(self.cumulative_number(self.d_max)), float(self.cumulative_number(self.d_min))
        target = n_lo + u * (n_hi - n_lo)
        lo = np.full(n, math.log(self.d_min))
        hi = np.full(n, math.log(self.d_max))
        for _ in range(64):
            mid = 0.5 * (lo + hi)
            above = self.cumulative_number(np.exp(mid)) > target  # N too large: D too small
            lo = np.where(above, mid, lo)
            hi = np.where(above, hi, mid)
        return np.exp(0.5 * (lo + hi))


def place_discs(
    rng: np.random.Generator,
    radii: np.ndarray,
    width: float,
    length: float,
    fixed_xy: np.ndarray,
    fixed_r: np.ndarray,
    zones: list[tuple[float, float, float]],
    gap: float = 0.0,
    max_rounds: int = 100,
    chunk: int = 256,
) -> np.ndarray:
    """Place discs without overlap by rejection, in the given order (largest first).

    radii : (n,) [m], sorted in decreasing order by the caller.
    fixed_xy, fixed_r : discs already there (explicit rocks), (m, 2) and (m,) [m].
    zones : keep-clear discs (x, y, r) [m]: no rock may overlap them.
    gap : [m] minimum clearance between two rocks.

    Returns (n, 2) [m] centres; NaN where a rock found no place in ``max_rounds``
    tries.  Rocks go in chunks (``chunk``, or 1/16 of the rocks placed so far when
    that is more).  Each round draws a candidate for every pending rock of the chunk,
    rejects those that leave the site, touch a keep-clear zone, overlap a placed
    rock or overlap an earlier (larger) candidate of the same round (the compiled
    test of rocky7/world/overlap.py; it was KD-tree queries, with the same
    decisions); the rest are accepted.  Deterministic for a given generator state.
    """
    from rocky7.world.overlap import overlapping

    n = radii.size
    out = np.full((n, 2), np.nan)
    pxy = np.asarray(fixed_xy, dtype=float).reshape(-1, 2)
    pr = np.asarray(fixed_r, dtype=float).reshape(-1)
    zx = np.array([z[0] for z in zones], dtype=float)
    zy = np.array([z[1] for z in zones], dtype=float)
    zr = np.array([z[2] for z in zones], dtype=float)
    start = 0
    while start < n:
        # chunks grow with the rocks already placed (1/16 of them), as when each chunk built a KD-tree
        size = max(chunk, pxy.shape[0] // 16)
        pending = np.arange(start, min(n, start + size))
        start += size
        new_xy = np.empty((0, 2))
        new_r = np.empty(0)
        for _ in range(max_rounds):
            if pending.size == 0:
                break
            r = radii[pending]
            u = rng.random((pending.size, 2))
            cand = np.empty((pending.size, 2))
            cand[:, 0] = r + u[:, 0] * np.maximum(width - 2 * r, 0.0)
            cand[:, 1] = r + u[:, 1] * np.maximum(length - 2 * r, 0.0)
            bad = (2 * r > width) | (2 * r > length)
            if zr.size:
                dz = np.hypot(cand[:, 0, None] - zx[None], cand[:, 1, None] - zy[None])
                bad |= np.any(dz < zr[None] + r[:, None], axis=1)
            # a placed rock (before this chunk, or earlier in it), or an earlier (larger) candidate of
            # this round: the later, smaller one of a conflicting pair waits
            bad |= overlapping(cand, r, pxy, pr, new_xy, new_r, gap)
            ok = ~bad
            if ok.any():
                out[pending[ok]] = cand[ok]
                new_xy = np.concatenate([new_xy, cand[ok]])
                new_r = np.concatenate([new_r, r[ok]])
            pending = pending[bad]
        pxy = np.concatenate([pxy, new_xy])
        pr = np.concatenate([pr, new_r])
    return out


def unit_rock_points(rng: np.random.Generator, n: int, points: int, jitter: float) -> np.ndarray:
    """(n, points, 3) jittered points on the upper unit hemisphere (z >= 0), one cloud per rock.

    Directions are uniform on the hemisphere; each radius is 1 - jitter * U[0, 1),
    so the hull is an irregular faceted boulder, not a dome.
    """
    p = rng.standard_normal((n, points, 3))
    p /= np.linalg.norm(p, axis=2, keepdims=True)
    p[:, :, 2] = np.abs(p[:, :, 2])
    p *= 1.0 - jitter * rng.random((n, points, 1))
    return p


BURIED_SHRINK = 0.6  # project choice: the buried base is the exposed outline shrunk to 60 %, so it tapers downward


def shape_rock(unit: np.ndarray, diameter: float, height: float, burial: float) -> np.ndarray:
    """Scale one unit point cloud (points, 3) to a rock, in a frame centred on the soil at its centre.

    The exposed part: the cloud scaled so that its largest horizontal radius is
    exactly diameter / 2 (the footprint fits in the rock's disc, so rocks whose
    discs do not overlap never touch) and its top is at ``height``; below each
    point, a point just under the soil (0.5-1.5 mm, and 1-3 % of the buried
    depth: distinct depths keep the hull off degenerate coplanar input).  The
    buried part: the cloud's outline shrunk to ``BURIED_SHRINK`` toward its
    centroid at 90-100 % of the depth burial * H, with H = height / (1 - burial)
    the rock's full height (a fraction ``burial`` of it under the soil); none
    when ``burial`` is 0.

    The hull of these points has no overhang above the soil (every column from
    the soil up to the top is rock, so a 2.5D height field represents it
    exactly), and its buried part lies under its exposed footprint.  The
    depths' variation is a fixed function of the unit cloud (no random draw).
    """
    (out,) = shape_rocks(unit[None], np.array([diameter], float), np.array([height], float),
                         np.array([burial], float))
    return out


def shape_rocks(unit: np.ndarray, diameter: np.ndarray, height: np.ndarray, burial: np.ndarray) -> list[np.ndarray]:
    """``shape_rock`` of every rock at once: unit (r, points, 3), diameter, height, burial (r,);
    returns r clouds, (3 points, 3) each, or (2 points, 3) for a rock without a buried part."""
    p = np.array(unit, dtype=float)
    r, n = p.shape[0], p.shape[1]
    rmax = np.hypot(p[:, :, 0], p[:, :, 1]).max(axis=1)
    p[:, :, :2] *= ((0.5 * diameter) / rmax)[:, None, None]
    p[:, :, 2] *= (height / p[:, :, 2].max(axis=1))[:, None]
    depth = burial * height / (1.0 - burial)
    frac = (np.arange(n) % 7) / 6.0  # 0 .. 1, deterministic spread
    cloud = np.empty((r, 3 * n, 3))
    cloud[:, :n] = p
    ground = cloud[:, n : 2 * n]
    ground[:, :, :2] = p[:, :, :2]
    ground[:, :, 2] = -(0.0005 + 0.001 * frac)[None, :] - depth[:, None] * (0.01 + 0.02 * frac)[None, :]
    base = cloud[:, 2 * n :]
    c = p[:, :, :2].mean(axis=1)
    base[:, :, :2] = c[:, None, :] + BURIED_SHRINK * (p[:, :, :2] - c[:, None, :])
    base[:, :, 2] = -depth[:, None] * (0.9 + 0.1 * frac[::-1])[None, :]
    return [cloud[k] if depth[k] > 0 else cloud[k, : 2 * n] for k in range(r)]


@dataclass(frozen=True)
class Hull:
    """A convex rock: vertices (v, 3) [m], outward-wound faces (f, 3), planes (f, 4): n.p + d <= 0 inside."""

    vertices: np.ndarray
    faces: np.ndarray
    planes: np.ndarray


def truncated_normal(rng: np.random.Generator, mean: float, sd: float, lo: float, hi: float,
                     size: int) -> np.ndarray:
    """Draws of a normal(mean, sd) truncated to [lo, hi].

    Exactly ``scipy.stats.truncnorm.rvs(a, b, loc=mean, scale=sd, size=size, random_state=rng)`` with
    a = (lo - mean) / sd, b = (hi - mean) / sd — the same inverse-CDF algorithm (scipy 1.17's
    ``truncnorm._ppf``, one ``rng.uniform`` per draw) written with ``scipy.special`` alone, because
    importing ``scipy.stats`` costs 0.2-0.7 s of every ``rocky7 run``.  A test checks it bit for bit
    against scipy.stats.
    """
    from scipy.special import log1p, log_ndtr, logsumexp, ndtr, ndtri_exp

    a = np.full(size, (lo - mean) / sd)
    b = np.full(size, (hi - mean) / sd)
    q = rng.uniform(size=size)

    def log_mass(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # log of the normal's mass in [a, b]
        out = np.full_like(a, fill_value=np.nan, dtype=np.complex128)
        left, right = b <= 0, a > 0
        central = ~(left | right)

        def mass_left(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            return logsumexp([log_ndtr(b), log_ndtr(a) + np.pi * 1j], axis=0)

        if left.any():
            out[left] = mass_left(a[left], b[left])
        if right.any():
            out[right] = mass_left(-b[right], -a[right])
        if central.any():
            out[central] = log1p(-ndtr(a[central]) - ndtr(-b[central]))
        return np.real(out)

    x = np.empty_like(q)
    left = a < 0
    right = ~left
    if left.any():
        ql, al, bl = q[left], a[left], b[left]
        x[left] = ndtri_exp(logsumexp([log_ndtr(al), np.log(ql) + log_mass(al, bl)], axis=0))
    if right.any():
        qr, ar, br = q[right], a[right], b[right]
        x[right] = -ndtri_exp(logsumexp([log_ndtr(-br), np.log1p(-qr) + log_mass(ar, br)], axis=0))
    return x * sd + mean


def convex_hull(points: np.ndarray) -> Hull:
    """The convex hull of (n, 3) points [m], by Qhull (``scipy.spatial.ConvexHull``): its vertices in
    the points' order, its triangulated facets wound outward (so trimesh sees a watertight,
    positive-volume mesh) and their unit outward planes (Qhull's equations: the triangles of a merged
    coplanar facet share its plane)."""
    return convex_hulls([points])[0]


def convex_hulls(clouds: list[np.ndarray]) -> list[Hull]:
    """``convex_hull`` of every cloud: one Qhull call a cloud, the facets' winding and the vertices'
    renumbering for all of them at once (the same arithmetic, element by element: the same hulls, bit for
    bit; a terrain's ~1,700 rocks no longer pay a dozen small NumPy calls each)."""
    from scipy.spatial import ConvexHull

    if not clouds:
        return []
    qh = [ConvexHull(p) for p in clouds]
    sizes = np.array([p.shape[0] for p in clouds], dtype=np.int64)
    offs = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    n_faces = np.array([h.simplices.shape[0] for h in qh], dtype=np.int64)
    v = np.concatenate(clouds)
    s = np.concatenate([h.simplices for h in qh]).astype(np.int64)
    s += np.repeat(offs, n_faces)[:, None]  # indices into v, all clouds end to end
    a, b, c = v[s[:, 0]], v[s[:, 1]], v[s[:, 2]]
    e1, e2 = b - a, c - a
    nrm_x = e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1]
    nrm_y = e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2]
    nrm_z = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    eq = np.concatenate([h.equations for h in qh])
    flip = nrm_x * eq[:, 0] + nrm_y * eq[:, 1] + nrm_z * eq[:, 2] < 0
    s[flip] = s[flip][:, ::-1]
    used = [h.vertices.astype(np.int64) + o for h, o in zip(qh, offs)]  # each hull's vertices, sorted
    n_used = np.array([u.size for u in used], dtype=np.int64)
    used_all = np.concatenate(used)
    remap = np.empty(v.shape[0], dtype=np.int64)
    remap[used_all] = np.arange(used_all.size) - np.repeat(np.cumsum(n_used) - n_used, n_used)
    verts = v[used_all]
    faces = remap[s]
    v_cut, f_cut = np.cumsum(n_used)[:-1], np.cumsum(n_faces)[:-1]
    return [Hull(vertices=hv, faces=hf, planes=hp) for hv, hf, hp in
            zip(np.split(verts, v_cut), np.split(faces, f_cut), np.split(eq, f_cut))]


_EPS_NZ = 1e-6  # facets with |n_z| below this (within 0.0001 deg of vertical) count as vertical walls


def rasterise_hulls(
    hulls: list[Hull],
    resolution: float,
    nx: int,
    ny: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Top surfaces of convex rocks over the grid cells they cover.

    hulls : rocks in the site frame (disjoint footprints).
    Returns (flat cell index, rock index, z_top [m]) for every cell centre that
    lies under a rock, cell (j, i) centre at ((i+0.5) res, (j+0.5) res).

    For each rock the cells of its bounding box are evaluated at once: z_top is
    the minimum over the upward facets (n_z > 0) of z = -(n_x x + n_y y + d) / n_z,
    and the cell is under the rock when it is inside every vertical facet
    (n_x x + n_y y + d <= 0).  That suffices for the rocks of ``shape_rock``,
    whose silhouette is made of vertical walls (a point under each exposed
    point), so the vertical facets bound the footprint exactly; near-vertical
    upward facets outside it give a very low z_top, below the soil.  (For a
    general convex hull one would also need z_top >= z_bottom, the maximum
    over the downward facets: ``hull_columns`` does that.)  Evaluated in
    float32 relative to each rock's window, so coordinates stay small, by one compiled kernel for all
    rocks (rocky7/world/raster.py; tests/test_terrain_kernels.py keeps the NumPy formulation it
    replaced as the reference, equal bit for bit).
    """
    if not hulls:
        e = np.empty(0)
        return e.astype(np.int64), e.astype(np.int64), e
    from rocky7.world.raster import rasterise

    lo = np.array([h.vertices[:, :2].min(axis=0) for h in hulls])
    hi = np.array([h.vertices[:, :2].max(axis=0) for h in hulls])
    return rasterise([h.planes for h in hulls], lo, hi, resolution, nx, ny)


def hull_columns(planes: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Top and bottom [m] of one convex hull over the points (x, y), and whether each point is under it.

    planes : (f, 4) outward facet planes n.p + d <= 0 (``Hull.planes``); x, y : (n,) [m].
    """
    nz = planes[:, 2]
    up, dn, vt = planes[nz > _EPS_NZ], planes[nz < -_EPS_NZ], planes[np.abs(nz) <= _EPS_NZ]
    ztop = (-(up[:, 0, None] * x + up[:, 1, None] * y + up[:, 3, None]) / up[:, 2, None]).min(axis=0)
    zbot = (-(dn[:, 0, None] * x + dn[:, 1, None] * y + dn[:, 3, None]) / dn[:, 2, None]).max(axis=0)
    inside = ztop >= zbot
    if len(vt):
        inside &= (vt[:, 0, None] * x + vt[:, 1, None] * y + vt[:, 3, None]).max(axis=0) <= 1e-12
    return ztop, zbot, inside
