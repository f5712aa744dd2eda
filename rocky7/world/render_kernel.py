"""The renderer's compiled kernels (rocky7/world/camera.py's ``render`` describes the algorithm; this
module imports numba, so camera.py imports it only when the first image is rendered).

* ``lens_kernel``: every pixel's ray in the site frame as the internal panorama's coordinates
  (azimuth from the optical axis, elevation);
* ``cast_kernel``: the panorama, column by column: the terrain profile along the column's azimuth
  (bilinear heights at geometric range steps), its running horizon, each elevation row's first hit
  (exact linear intersection between two range samples), the hit's shading (bilinear base radiance
  times the height-sliding texture) and its depth along the optical axis.  One pass over range and
  rows per column: O(steps + rows), no (columns x rows x steps) work.

Both are ``numba.njit(signature, cache=True)`` (rocky7/cache_files.kernel): compiled once per
machine and kept in numba's cache.  No fast-math: the same bits on every CPU.  The arithmetic is not
OpenCV's (``cv2.remap`` rounds its coordinates to 1/32 pixel): images are statistically, not bit for
bit, those of the NumPy formulation kept as ``camera.render_reference`` (tests/test_render_kernel.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from rocky7.cache_files import kernel

_F1 = types.Array(types.float32, 1, "C")
_F2 = types.Array(types.float32, 2, "C")
_F1R = types.Array(types.float32, 1, "C", readonly=True)
_D1R = types.Array(types.float64, 1, "C", readonly=True)
_F2R = types.Array(types.float32, 2, "C", readonly=True)
_D2R = types.Array(types.float64, 2, "C", readonly=True)
_I1 = types.Array(types.int64, 1, "C")
_I1R = types.Array(types.int64, 1, "C", readonly=True)
_D = types.float64

LENS_SIGNATURE = types.void(_D2R, _D2R, _D, _F1, _F1)


@kernel("the renderer's lens kernel", LENS_SIGNATURE, boundscheck=False, nogil=True, error_model="numpy")
def lens_kernel(rays, R, az0, daz, el):  # pragma: no cover
    """rays: (n, 3) unit rays in the camera frame; R: (3, 3) site_from_camera rotation; az0 [rad] the
    azimuth of the optical axis.  Fills daz (n) with each site-frame ray's azimuth from az0 in
    [-pi, pi) and el (n) with its elevation [rad], float32."""
    # float32 as the NumPy formulation: the rays rotated in float64 and rounded, atan2f / asinf, the
    # azimuth's remainder (a - (az0 - pi)) mod 2 pi - pi in float32
    two_pi = np.float32(2.0 * math.pi)
    four_pi = np.float32(2.0) * two_pi  # exact
    pi = np.float32(math.pi)
    shift = np.float32(az0 - math.pi)
    for i in range(rays.shape[0]):
        x, y, z = rays[i, 0], rays[i, 1], rays[i, 2]
        wx = np.float32(R[0, 0] * x + R[0, 1] * y + R[0, 2] * z)
        wy = np.float32(R[1, 0] * x + R[1, 1] * y + R[1, 2] * z)
        wz = np.float32(R[2, 0] * x + R[2, 1] * y + R[2, 2] * z)
        a = math.atan2(wy, wx) - shift  # in [-pi, 3 pi]: atan2 in [-pi, pi], the shift in [-2 pi, 0]
        # fmod(a, 2 pi) without its library call (a fifth of the kernel's time): a itself below 2 pi, and
        # from 2 pi to 4 pi a - 2 pi, which is exact (Sterbenz: the two within a factor of 2), as fmod is
        if a >= two_pi:
            a = a - two_pi if a < four_pi else np.fmod(a, two_pi)
        elif a <= -two_pi:
            a = np.fmod(a, two_pi)
        if a < np.float32(0.0):
            a += two_pi
        daz[i] = a - pi
        el[i] = math.asin(min(max(wz, np.float32(-1.0)), np.float32(1.0)))


ROWS_SIGNATURE = types.void(_F1R, _F1R, _I1, _I1)


@kernel("the renderer's row ranges", ROWS_SIGNATURE, boundscheck=False, nogil=True, error_model="numpy")
def rows_kernel(map_x, map_y, lo, hi):  # pragma: no cover
    """The panorama's rows the lens resampling reads, per column: lo[c] .. hi[c] (hi < lo: none).
    map_x, map_y (n): each pixel's panorama coordinates; a bilinear sample reads columns and rows
    floor(.) and floor(.) + 1, widened by one on each side for cv2.remap's rounding of coordinates
    to 1/32 cell.  lo, hi (n_az) come in as n_el and -1."""
    n_az = lo.shape[0]
    # a pixel's footprint starts at column c0 = floor(x), -2 .. n_az, and covers columns c0 - 1 .. c0 + 2: first
    # the rows of the pixels per c0 (index c0 + 2), then each column's from the four c0 whose footprint covers it
    # (one update a pixel, not four)
    first = np.full(n_az + 3, 1 << 62, np.int64)
    last = np.full(n_az + 3, -(1 << 62), np.int64)
    for i in range(map_x.shape[0]):
        x = map_x[i]
        y = map_y[i]
        if not (x > -2.0 and x < n_az + 1.0 and y > -2.0 and y < 1.0e9):
            continue
        k = int(x + 2.0)  # floor(x) + 2: x + 2 > 0 is exact in float64, and truncation is its floor
        r0 = int(y + 2.0) - 2
        if r0 < first[k]:
            first[k] = r0
        if r0 > last[k]:
            last[k] = r0
    for c in range(n_az):
        for k in range(c, c + 4):  # c0 = c - 2 .. c + 1
            if first[k] - 1 < lo[c]:
                lo[c] = first[k] - 1
            if last[k] + 2 > hi[c]:
                hi[c] = last[k] + 2


@njit(inline="always", error_model="numpy")
def _clamped_bilinear(img, gx, gy):  # pragma: no cover - inlined
    """Bilinear sample of img (ny, nx >= 2) at grid coordinates (gx, gy), the coordinates clamped to
    the grid (cv2.BORDER_REPLICATE)."""
    ny, nx = img.shape
    gx = min(max(gx, 0.0), nx - 1.0)
    gy = min(max(gy, 0.0), ny - 1.0)
    i0 = min(int(gx), nx - 2)  # gx >= 0: truncation is the floor
    j0 = min(int(gy), ny - 2)
    tx = gx - i0
    ty = gy - j0
    return ((img[j0, i0] * (1.0 - tx) + img[j0, i0 + 1] * tx) * (1.0 - ty)
            + (img[j0 + 1, i0] * (1.0 - tx) + img[j0 + 1, i0 + 1] * tx) * ty)


CAST_SIGNATURE = types.void(_F2R, _D1R, _D1R, _D1R, _D1R, _D1R, _D, _D, _D, _D, _D, _D, _D, _F2R, _F2R, _D, _D, _D,
                            _D, types.boolean, _I1R, _I1R, _F2, _F2, types.Array(types.float64, 1, "C"))

OUTSIDE = -1.0e4  # [m] height of the world outside the height field (below every camera)


# no fast-math, no contraction: the same float operations in the same order on every CPU
@kernel("the renderer's ray caster", CAST_SIGNATURE, boundscheck=False, nogil=True, error_model="numpy")
def cast_kernel(heights, ca, sa, rs, row_el, tan_el, cx, cy, cz, res, ax0, ax1, ax2, base, detail, slide_x,
                slide_y, exposure, sky_dn, shade, lo, hi, pano, pdep, horizon):  # pragma: no cover
    """Fill pano (n_az, n_el) [DN, before noise] and pdep (n_az, n_el) [m] (inf: no hit).

    heights (and the shading grids base, detail): (ny, nx) float32 grids of cell size res [m], cell (j, i)
    centred at ((i + 0.5) res, (j + 0.5) res); ca, sa: cos, sin of each column's azimuth; rs: range steps [m]
    (increasing); row_el, tan_el: each row's elevation [rad] (increasing) and its tangent; (cx, cy, cz)
    the camera centre [m]; (ax0, ax1, ax2) the optical axis (unit, site frame); slide_*: the texture's
    shift per metre of height; sky_dn: the sky's value.  Heights outside the grid are OUTSIDE (blended
    bilinearly with the edge cells); base and detail are clamped to the edge.  ``shade`` False: the
    bare caster (bench/bench_render.py's limit): pdep gets each hit's horizontal range, pano is not
    written, no shading.  lo, hi (n_az): the rows each column needs (rows_kernel); the others are
    neither shaded nor written.  horizon (n_az): each column's horizon as a tangent (the running maximum of
    height / range: at the column's last sample, or once every row has found its hit)."""
    ny, nx = heights.shape
    n_steps = rs.shape[0]
    n_el = row_el.shape[0]
    n_az = ca.shape[0]
    inv = 1.0 / res
    h = np.empty(n_steps, np.float64)
    inside = 0.0 <= cx <= nx * res and 0.0 <= cy <= ny * res  # the camera above the grid
    for c in range(n_az):
        cac = ca[c]
        sac = sa[c]
        # the terrain profile relative to the camera, and each row's first step at or above it
        r = 0  # rows below r have found their first step
        hz = -np.inf  # running maximum of h / range: the horizon's tangent
        for s in range(n_steps):
            gx = (cx + cac * rs[s]) * inv - 0.5
            gy = (cy + sac * rs[s]) * inv - 0.5
            fx0 = math.floor(gx)
            fy0 = math.floor(gy)
            tx = gx - fx0
            ty = gy - fy0
            i0 = int(fx0)
            j0 = int(fy0)
            if 0 <= i0 and i0 + 1 < nx and 0 <= j0 and j0 + 1 < ny:
                v00 = heights[j0, i0]
                v01 = heights[j0, i0 + 1]
                v10 = heights[j0 + 1, i0]
                v11 = heights[j0 + 1, i0 + 1]
            elif inside and not (-1 <= i0 < nx and -1 <= j0 < ny):
                break  # the ray has left the grid (a straight line from a camera above it): no more hits
            else:
                v00 = heights[j0, i0] if 0 <= i0 < nx and 0 <= j0 < ny else OUTSIDE
                v01 = heights[j0, i0 + 1] if 0 <= i0 + 1 < nx and 0 <= j0 < ny else OUTSIDE
                v10 = heights[j0 + 1, i0] if 0 <= i0 < nx and 0 <= j0 + 1 < ny else OUTSIDE
                v11 = heights[j0 + 1, i0 + 1] if 0 <= i0 + 1 < nx and 0 <= j0 + 1 < ny else OUTSIDE
            hv = ((v00 * (1.0 - tx) + v01 * tx) * (1.0 - ty) + (v10 * (1.0 - tx) + v11 * tx) * ty) - cz
            h[s] = hv
            t = hv / rs[s]
            if t > hz:
                hz = t
                while r < n_el and tan_el[r] <= hz:
                    # row r's first hit lies between steps s - 1 and s
                    if s == 0:
                        rh = rs[0] if hv > -1.0e3 else -1.0  # looking down within the first sample
                    else:
                        g0 = h[s - 1] - rs[s - 1] * tan_el[r]
                        g1 = hv - rs[s] * tan_el[r]
                        den = g0 - g1
                        fr = g0 / (den if abs(den) > 1e-12 else 1e-12)
                        fr = min(max(fr, 0.0), 1.0)
                        rh = rs[s - 1] + fr * (rs[s] - rs[s - 1])
                    if r < lo[c] or r > hi[c]:
                        pass  # a row the lens resampling does not read
                    elif not shade:
                        pdep[c, r] = rh
                    elif rh < 0.0:
                        pano[c, r] = sky_dn if row_el[r] > -0.02 else 0.0
                        pdep[c, r] = np.inf
                    else:
                        px = cx + cac * rh
                        py = cy + sac * rh
                        pz = tan_el[r] * rh  # height of the hit relative to the camera [m]
                        b = _clamped_bilinear(base, px * inv - 0.5, py * inv - 0.5)
                        d = _clamped_bilinear(detail, (px + slide_x * pz) * inv - 0.5,
                                              (py + slide_y * pz) * inv - 0.5)
                        pano[c, r] = np.float32(b * (1.0 + d) * exposure)
                        pdep[c, r] = np.float32(rh * (cac * ax0 + sac * ax1 + tan_el[r] * ax2))
                    r += 1
                if r == n_el:
                    break
        horizon[c] = hz
        for q in range(max(r, lo[c]), min(hi[c] + 1, n_el)):  # needed rows above the column's horizon
            if shade:
                pano[c, q] = sky_dn if row_el[q] > -0.02 else 0.0
            pdep[c, q] = np.inf


SHADE_SIGNATURE = types.void(_F2R, _F2R, _F2R, _F2R, _D, _D, _D, _D, _D, _F2)


@kernel("the renderer's sunlit shading", SHADE_SIGNATURE, boundscheck=False, nogil=True, error_model="numpy")
def shade_kernel(gx, gy, norm, smooth, s0, s1, s2, ambient, sun_div, base):  # pragma: no cover
    """base (ny, nx) float32 = smooth * (ambient + (1 - ambient) * max(0, n . s) / sun_div * 0.9), the height field's
    normal n = (-gx, -gy, 1) / norm and the sun s = (s0, s1, s2): camera._radiance_grid's formula with NumPy's float
    operations one for one (float32 grids widened to float64, the same order, no contraction), so the same bits."""
    ny, nx = base.shape
    w = 1.0 - ambient
    for j in range(ny):
        for i in range(nx):
            cos_i = ((-gx[j, i]) * s0 - gy[j, i] * s1 + s2) / norm[j, i]
            light = ambient + w * max(cos_i, 0.0) / sun_div * 0.9
            base[j, i] = np.float32(smooth[j, i] * light)
