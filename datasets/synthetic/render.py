"""Ray-cast renderer for a FrameScene seen by any CameraModel from any pose.

Why a hand-written ray caster and not OpenGL/Open3D: the scene is a handful of planes plus a
height field, so closed-form intersections in numpy are exact and fast; and the camera's
plumb_bob distortion must be applied exactly as ``CameraModel`` models it (the rays of each
pixel are obtained by inverting ``CameraModel.distort_normalized``), so a truth point projected
with ``camera.project_base`` lands on the pixel where it is rendered. A rasteriser with a
pinhole projection followed by a remap would only approximate that.

Pipeline per image:
1. Rays through every pixel centre (distortion inverted by Newton's method).
2. Closed-form hits with the table plane, each level's top face and its outer/inner walls (walls
   facing away from the camera are culled), and boxes on the table (slab method); the flash
   height field is intersected by three fixed-point steps on its height. The nearest hit wins.
3. Shading: albedo (profile colour, wood grain on foils, grooves, weld line, table texture
   raster), normals (bevels, groove flanks, flash slopes), point lights with distance falloff,
   Blinn specular, soft shadows of the frame and boxes on the table, contact occlusion,
   vignetting.
4. Pixels whose 4-neighbourhood changes surface, groove or flash label are re-rendered with
   3x3 sub-samples, so edges carry their sub-pixel position in their grey level and the seam
   mask is the >50 % coverage of the flash.
5. Optics and sensor: Gaussian blur, exposure, gamma, shot and read noise (random only when an
   ``rng`` is given), quantisation to uint8 BGR.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from calibration.camera import CameraModel
from datasets.synthetic.scene import FLASH_THRESHOLD_M, WHITE_CORE, FrameScene

F32 = NDArray[np.float32]
Array = NDArray[np.float64]

# surface kinds in Rendered.surface
NONE, TABLE, FLASH, TOP, LEDGE, OUTER_WALL, INNER_WALL, OBJECT = 0, 1, 2, 3, 4, 5, 6, 7
SUBSAMPLES = 3  # per axis, for edge pixels
# linear radiance (0..1 in 4096 steps) to display value 0..255: gamma 2.2
_SRGB8_TO_LINEAR = (np.arange(256, dtype=np.float32) / 255.0) ** 2.2


# How far a knife trace leans to the trace colour (foils: the white core showing through the
# scuffed foil; solid colours: a slightly lighter matte band). Subtle on purpose: the trimmed
# surface is flush and flat, unlike flash, and far less white than the core itself, but on a
# dark foil it still shows as a light band as wide as the cutter's path.
KNIFE_TRACE = 0.12


def _tone_lut(gamma: float) -> F32:
    """Display value 0..255 for exposure-scaled radiance 0..2 (4096 steps): linear up to 0.85
    of full scale, then a soft shoulder (highlights such as white flash on a dark foil keep
    some gradation instead of clipping flat), then gamma."""
    x = np.linspace(0.0, 2.0, 4096, dtype=np.float32)
    knee = np.float32(0.85)
    y = np.where(x <= knee, x, knee + (1 - knee) * (1 - np.exp(-(x - knee) / (1 - knee))))
    out: F32 = (np.clip(y, 0, 1) ** (1 / gamma) * 255.0).astype(np.float32)
    return out


_GAMMA_LUT = _tone_lut(2.2)


@dataclass
class Rendered:
    """A rendered view and its per-pixel truth.

    ``image`` uint8 (H, W, 3) BGR; ``seam_mask`` uint8 (H, W): 0 none, i + 1 where the visible
    flash of corner i covers more than half the pixel; ``depth`` float32 (H, W) metres along the
    ray (inf where nothing is hit); ``surface`` uint8 (H, W) the surface kind at the pixel centre
    (NONE, TABLE, FLASH, TOP, LEDGE, OUTER_WALL, INNER_WALL).
    """

    image: NDArray[np.uint8]
    seam_mask: NDArray[np.uint8]
    depth: F32
    surface: NDArray[np.uint8]
    camera: CameraModel
    world_from_camera: Array


# --- rays --------------------------------------------------------------------------------

_RAY_CACHE: OrderedDict[bytes, F32] = OrderedDict()


def _undistort(camera: CameraModel, xy_d: Array, x0: Array, iterations: int) -> Array:
    """Invert CameraModel.distort_normalized by Newton's method from x0 (quadratic
    convergence: 4 steps from the distorted point itself reach 1e-12 for k1 ~ -0.1).
    Works in the precision of its inputs (python-float coefficients keep float32 float32)."""
    k1, k2, p1, p2, k3 = (float(c) for c in camera.distortion)
    x, y = x0[..., 0].copy(), x0[..., 1].copy()
    xd, yd = xy_d[..., 0], xy_d[..., 1]
    for _ in range(iterations):
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dr = k1 + r2 * (2 * k2 + 3 * k3 * r2)
        fx = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) - xd
        fy = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y - yd
        jxx = radial + 2 * x * x * dr + 2 * p1 * y + 6 * p2 * x
        jxy = 2 * x * y * dr + 2 * p1 * x + 2 * p2 * y
        jyy = radial + 2 * y * y * dr + 6 * p1 * y + 2 * p2 * x
        det = jxx * jyy - jxy * jxy
        x = x - (jyy * fx - jxy * fy) / det
        y = y - (jxx * fy - jxy * fx) / det
    return np.stack([x, y], axis=-1)


def pixel_rays_exact(camera: CameraModel, uv: ArrayLike, iterations: int = 5) -> Array:
    """Unit camera-frame rays (N, 3) for distorted pixels (N, 2); same maths as
    CameraModel.pixel_rays with enough iterations to be exact (< 1e-6 px)."""
    xy_d = camera.pixels_to_normalized(uv)
    xy = _undistort(camera, xy_d, xy_d, iterations) if np.any(camera.distortion) else xy_d
    rays = np.concatenate([xy, np.ones((*xy.shape[:-1], 1))], axis=-1)
    out: Array = rays / np.linalg.norm(rays, axis=-1, keepdims=True)
    return out


def image_rays(camera: CameraModel) -> F32:
    """Unit rays (H*W, 3) for every pixel centre, cached per intrinsics.

    Undistortion: Newton's method to convergence on a coarse grid, bicubic interpolation, one
    Newton step per pixel (error ~1e-7 in normalised coordinates, ~2e-4 px).
    """
    key = (
        np.array([camera.width, camera.height], dtype=np.float64).tobytes()
        + camera.camera_matrix.tobytes()
        + camera.distortion.tobytes()
    )
    if key in _RAY_CACHE:
        _RAY_CACHE.move_to_end(key)
        return _RAY_CACHE[key]
    w, h = camera.width, camera.height
    # full-resolution maths in float32 (the result is stored as float32 anyway; one Newton
    # step in float32 leaves ~1e-7 in normalised coordinates, 2e-4 px)
    fx, fy, cx, cy = (float(c) for c in (camera.fx, camera.fy, camera.cx, camera.cy))
    skew = float(camera.camera_matrix[0, 1])
    u = np.arange(w, dtype=np.float32)[None, :]
    v = np.arange(h, dtype=np.float32)[:, None]
    yd = np.broadcast_to((v - cy) / fy, (h, w))
    xd = (u - cx - skew * yd) / fx
    if np.any(camera.distortion):
        # exact on a coarse grid, interpolated (remap's 1/32-cell map quantisation leaves
        # ~1e-5), then one Newton step at full resolution squares that error away
        step = 16
        gu = np.arange(-2 * step, w + 3 * step, step, dtype=np.float64)
        gv = np.arange(-2 * step, h + 3 * step, step, dtype=np.float64)
        GU, GV = np.meshgrid(gu, gv)
        gd = camera.pixels_to_normalized(np.stack([GU.ravel(), GV.ravel()], axis=-1))
        gx = _undistort(camera, gd, gd, 6).reshape(gv.size, gu.size, 2).astype(np.float32)
        mx = np.ascontiguousarray(np.broadcast_to(u / step + 2, (h, w)))
        my = np.ascontiguousarray(np.broadcast_to(v / step + 2, (h, w)))
        x0 = np.stack([cv2.remap(gx[..., k], mx, my, cv2.INTER_CUBIC) for k in range(2)], -1)
        xy = _undistort(camera, np.stack([xd, yd], axis=-1), x0, 1)
        x, y = xy[..., 0].ravel(), xy[..., 1].ravel()
    else:
        x, y = xd.ravel(), np.ascontiguousarray(yd).ravel()
    inv = 1.0 / np.sqrt(x * x + y * y + 1.0)
    out = np.empty((w * h, 3), dtype=np.float32)
    out[:, 0] = x * inv
    out[:, 1] = y * inv
    out[:, 2] = inv
    _RAY_CACHE[key] = out
    while len(_RAY_CACHE) > 4:
        _RAY_CACHE.popitem(last=False)
    return out


# --- geometry ----------------------------------------------------------------------------


@dataclass
class _Hits:
    t: F32  # distance along the (unit) ray; inf where nothing is hit
    kind: NDArray[np.uint8]
    normal: F32  # (N, 3) frame-local
    label: NDArray[np.uint8]  # flash corner + 1
    p: F32  # (N, 3) frame-local hit point
    cleaned: F32  # 0..1 where flash used to be and was removed (top-face hits)
    obj: NDArray[np.uint8]  # box index + 1 for OBJECT hits


def _cross(x: F32, y: F32, W: float, H: float) -> F32:
    out: F32 = np.minimum(np.minimum(x, W - x), np.minimum(y, H - y))
    return out


def _flash_maps(scene: FrameScene) -> list[tuple[F32, F32, F32, F32] | None]:
    """Per corner: visible height, its s and n gradients, and the cleaned indicator; cached
    on the Flash object until remove_flash changes it."""
    out: list[tuple[F32, F32, F32, F32] | None] = []
    for c in scene.corners:
        f = c.flash
        if f is None:
            out.append(None)
            continue
        rev = int(np.count_nonzero(f.removed))
        cache = getattr(f, "_render_cache", None)
        if cache is not None and cache[0] == rev and cache[1] is f.removed:
            out.append(cache[2])
            continue
        hv = np.where(f.removed, np.float32(0.0), f.height).astype(np.float32)
        gs, gn = np.gradient(hv, f.cell)
        # the knife's whole swath, not the flash's outline: where a cutter trims flush it
        # scuffs the surface across its width, with the straight edges of its path
        cleaned = f.removed.astype(np.float32)
        maps = (hv, gs.astype(np.float32), gn.astype(np.float32), cleaned)
        f._render_cache = (rev, f.removed, maps)  # type: ignore[attr-defined]
        out.append(maps)
    return out


def _sample_rgb8(raster: NDArray[np.uint8], rows: F32, cols: F32) -> NDArray[np.uint8]:
    """Bilinear lookup of a uint8 (H, W, 3) raster at fractional (row, col) -> (N, 3)."""
    n = rows.size
    width = 1024
    pad = (-n) % width
    mx = np.concatenate([cols.astype(np.float32), np.zeros(pad, np.float32)]).reshape(-1, width)
    my = np.concatenate([rows.astype(np.float32), np.zeros(pad, np.float32)]).reshape(-1, width)
    out = cv2.remap(raster, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    res: NDArray[np.uint8] = out.reshape(-1, 3)[:n]
    return res


def _sample(grid: F32, rows: F32, cols: F32, interpolation: int = cv2.INTER_LINEAR) -> F32:
    """Bilinear (or ``interpolation``) lookup of grid at fractional (row, col); 0 outside."""
    n = rows.size
    if n == 0:
        return np.zeros(0, dtype=np.float32)
    width = 1024
    pad = (-n) % width
    rows = rows.astype(np.float32, copy=False)
    cols = cols.astype(np.float32, copy=False)
    mx = np.concatenate([cols, np.full(pad, -10, np.float32)]).reshape(-1, width)
    my = np.concatenate([rows, np.full(pad, -10, np.float32)]).reshape(-1, width)
    out = cv2.remap(grid, mx, my, interpolation, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    res: F32 = out.ravel()[:n]
    return res


def _trace_boxes(
    scene: FrameScene, o: Array, d: F32, t_best: F32, kind: NDArray[np.uint8], normal: F32
) -> NDArray[np.uint8]:
    """Slab-method hits with the boxes on the table; updates t_best/kind/normal in place and
    returns the box index + 1 per ray (0 where no box is nearest)."""
    obj = np.zeros(d.shape[0], dtype=np.uint8)
    if not scene.table.boxes:
        return obj
    T = scene.base_from_frame
    for bi, box in enumerate(scene.table.boxes):
        # frame-local -> box coordinates: a rotation about z and a shift
        yaw = box.yaw - float(np.arctan2(T[1, 0], T[0, 0]))
        c_local = scene.base_to_local([*box.centre_xy, 0.0])
        cz, sz = np.float32(np.cos(yaw)), np.float32(np.sin(yaw))
        rel = o - c_local
        ox = float(np.cos(yaw) * rel[0] + np.sin(yaw) * rel[1])
        oy = float(-np.sin(yaw) * rel[0] + np.cos(yaw) * rel[1])
        oz = float(rel[2])
        bx = cz * d[:, 0] + sz * d[:, 1]
        by = -sz * d[:, 0] + cz * d[:, 1]
        bz = d[:, 2]
        half = (box.size[0] / 2, box.size[1] / 2)
        t_near = np.full(d.shape[0], -np.inf, dtype=np.float32)
        t_far = np.full(d.shape[0], np.inf, dtype=np.float32)
        axis = np.zeros(d.shape[0], dtype=np.int8)
        for k, (oc, dc, lo, hi) in enumerate(
            ((ox, bx, -half[0], half[0]), (oy, by, -half[1], half[1]), (oz, bz, 0.0, box.size[2]))
        ):
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = np.float32(1.0) / dc
                t1 = (lo - oc) * inv
                t2 = (hi - oc) * inv
            tmin = np.fmin(t1, t2)
            tmax = np.fmax(t1, t2)
            # a ray parallel to the slab and outside it never enters
            outside = (dc == 0) & ((oc < lo) | (oc > hi))
            tmin[outside] = np.inf
            later = tmin > t_near
            axis[later] = k
            t_near = np.where(later, tmin, t_near)
            t_far = np.fmin(t_far, tmax)
        hit = (t_near <= t_far) & (t_near > 0) & (t_near < t_best)
        if not np.any(hit):
            continue
        idx = np.nonzero(hit)[0]
        t_best[idx] = t_near[idx]
        kind[idx] = OBJECT
        obj[idx] = bi + 1
        # outward normal: against the ray along the entry axis, back in frame coordinates
        ax = axis[idx]
        sgn = -np.sign(np.stack([bx[idx], by[idx], bz[idx]], axis=-1))
        nb = np.zeros((idx.size, 3), dtype=np.float32)
        rows = np.arange(idx.size)
        nb[rows, ax] = sgn[rows, ax]
        nrm = np.empty_like(nb)
        nrm[:, 0] = cz * nb[:, 0] - sz * nb[:, 1]
        nrm[:, 1] = sz * nb[:, 0] + cz * nb[:, 1]
        nrm[:, 2] = nb[:, 2]
        normal[idx] = nrm
    return obj


def _trace(scene: FrameScene, o: Array, d: F32) -> _Hits:
    """Nearest hits of rays o + t d (frame-local, d unit (N, 3))."""
    n = d.shape[0]
    W, H = scene.outer_size
    ox, oy, oz = (float(v) for v in o)
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
    inf = np.float32(np.inf)
    t_best = np.full(n, inf, dtype=np.float32)
    kind = np.zeros(n, dtype=np.uint8)
    normal = np.zeros((n, 3), dtype=np.float32)
    normal[:, 2] = 1.0
    down = dz < -1e-9
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_dz = np.where(down, 1.0 / dz, 0).astype(np.float32)
        inv_dx = (1.0 / dx).astype(np.float32)
        inv_dy = (1.0 / dy).astype(np.float32)

    # table (seen only from above; a camera at or below it sees none of it)
    t = np.where(down & (oz > 0), -oz * inv_dz, inf).astype(np.float32)
    better = t < t_best
    t_best[better] = t[better]
    kind[better] = TABLE

    t_top0: F32 | None = None
    for li, lev in enumerate(scene.all_levels):
        zl = lev.z
        # top face of the ring (from above only)
        t = np.where(down & (oz > zl), (zl - oz) * inv_dz, inf).astype(np.float32)
        px = ox + t * dx
        py = oy + t * dy
        cr = _cross(px, py, W, H)
        if li == 0:
            t_top0 = t
        ok = (cr >= lev.lo) & (cr < lev.hi) & (t < t_best)
        t_best[ok] = t[ok]
        kind[ok] = TOP if li == 0 else LEDGE
        normal[ok] = (0.0, 0.0, 1.0)
        # walls: (axis, plane coordinate, outward normal sign, range of the other axis, kind)
        walls = []
        a, b = lev.lo, lev.hi
        walls += [(0, a, -1.0, a, H - a, OUTER_WALL), (0, W - a, 1.0, a, H - a, OUTER_WALL)]
        walls += [(1, a, -1.0, a, W - a, OUTER_WALL), (1, H - a, 1.0, a, W - a, OUTER_WALL)]
        walls += [(0, b, 1.0, b, H - b, INNER_WALL), (0, W - b, -1.0, b, H - b, INNER_WALL)]
        walls += [(1, b, 1.0, b, W - b, INNER_WALL), (1, H - b, -1.0, b, W - b, INNER_WALL)]
        for axis, plane, sign, r0, r1, wk in walls:
            oc = ox if axis == 0 else oy
            if (oc - plane) * sign <= 0:  # camera behind the wall: it faces away
                continue
            dc = dx if axis == 0 else dy
            inv = inv_dx if axis == 0 else inv_dy
            with np.errstate(invalid="ignore"):
                t = ((plane - oc) * inv).astype(np.float32)
            other = (oy + t * dy) if axis == 0 else (ox + t * dx)
            z = oz + t * dz
            ok = (dc * sign < 0) & (t > 0) & (t < t_best) & (z >= 0) & (z <= zl)
            ok &= (other >= r0) & (other <= r1)
            t_best[ok] = t[ok]
            kind[ok] = wk
            nv = np.zeros(3, dtype=np.float32)
            nv[axis] = sign
            normal[ok] = nv

    obj = _trace_boxes(scene, o, d, t_best, kind, normal)
    label = np.zeros(n, dtype=np.uint8)
    cleaned = np.zeros(n, dtype=np.float32)
    assert t_top0 is not None
    ph = scene.profile_height
    maps = _flash_maps(scene)
    # candidates for flash / cleaned traces / weld lines: top-plane hits near the ring
    px = ox + t_top0 * dx
    py = oy + t_top0 * dy
    cr = _cross(px, py, W, H)
    near = np.nonzero(down & (cr > -0.008) & (cr < scene.profile_width + 0.005))[0]
    for ci, c in enumerate(scene.corners):
        f = c.flash
        m = maps[ci]
        if f is None or m is None:
            continue
        hv, gs, gn, cl = m
        ns, nn = hv.shape
        ex, ey = c.outer_local
        qx = px[near] - ex
        qy = py[near] - ey
        s = qx * c.direction_local[0] + qy * c.direction_local[1]
        nc = qx * c.normal_local[0] + qy * c.normal_local[1]
        s1 = f.s0 + ns * f.cell
        n1 = f.n0 + nn * f.cell
        sel = (s > f.s0) & (s < s1) & (nc > f.n0) & (nc < n1)
        idx = near[sel]
        if idx.size == 0:
            continue
        # intersect the height field: z = ph + h(s, n), three fixed-point steps
        tt = t_top0[idx]
        hh = np.zeros(idx.size, dtype=np.float32)
        for _ in range(3):
            qx = ox + tt * dx[idx] - ex
            qy = oy + tt * dy[idx] - ey
            ss = qx * c.direction_local[0] + qy * c.direction_local[1]
            nn_ = qx * c.normal_local[0] + qy * c.normal_local[1]
            rows = ((ss - f.s0) / f.cell).astype(np.float32)
            cols = ((nn_ - f.n0) / f.cell).astype(np.float32)
            hh = _sample(hv, rows, cols)
            tt = ((ph + hh - oz) * inv_dz[idx]).astype(np.float32)
        is_flash = (hh > FLASH_THRESHOLD_M) & (tt < t_best[idx])
        fi = idx[is_flash]
        if fi.size:
            t_best[fi] = tt[is_flash]
            kind[fi] = FLASH
            label[fi] = ci + 1
            relief = np.float32(scene.flash_relief)
            g_s = _sample(gs, rows[is_flash], cols[is_flash]) * relief
            g_n = _sample(gn, rows[is_flash], cols[is_flash]) * relief
            nx = -g_s * c.direction_local[0] - g_n * c.normal_local[0]
            ny = -g_s * c.direction_local[1] - g_n * c.normal_local[1]
            nv = np.stack([nx, ny, np.ones_like(nx)], axis=-1)
            normal[fi] = nv / np.linalg.norm(nv, axis=-1, keepdims=True)
        top = idx[~is_flash]
        if top.size:
            cleaned[top] = np.maximum(cleaned[top], _sample(cl, rows[~is_flash], cols[~is_flash]))

    p = (o[None, :] + np.where(np.isfinite(t_best), t_best, 0)[:, None] * d).astype(np.float32)
    return _Hits(t=t_best, kind=kind, normal=normal, label=label, p=p, cleaned=cleaned, obj=obj)


# --- textures ----------------------------------------------------------------------------


def _srgb_to_linear(c: ArrayLike) -> F32:
    out: F32 = np.power(np.clip(np.asarray(c, dtype=np.float32), 0, 1), 2.2)
    return out


def _hash_noise(ix: NDArray[np.int64], iy: NDArray[np.int64], seed: int) -> F32:
    h = (ix * 73856093) ^ (iy * 19349663) ^ (seed * 83492791)
    h = (h ^ (h >> 13)) * 1274126177
    h = h ^ (h >> 16)
    out: F32 = ((h & 0xFFFF).astype(np.float32) / 65535.0) * 2 - 1
    return out


def _value_noise_exact(x: F32, y: F32, cell: float, seed: int) -> F32:
    """Smooth lattice noise in [-1, 1] at points (x, y), hashing the four lattice nodes of every
    point (the fallback when the points span too many lattice cells for a node grid)."""
    gx, gy = x / cell, y / cell
    ix, iy = np.floor(gx).astype(np.int64), np.floor(gy).astype(np.int64)
    fx, fy = gx - ix, gy - iy
    fx = fx * fx * (3 - 2 * fx)
    fy = fy * fy * (3 - 2 * fy)
    n00 = _hash_noise(ix, iy, seed)
    n10 = _hash_noise(ix + 1, iy, seed)
    n01 = _hash_noise(ix, iy + 1, seed)
    n11 = _hash_noise(ix + 1, iy + 1, seed)
    out: F32 = (n00 * (1 - fx) + n10 * fx) * (1 - fy) + (n01 * (1 - fx) + n11 * fx) * fy
    return out


def _value_noise(x: F32, y: F32, cell: float, seed: int, max_nodes: int = 3_000_000) -> F32:
    """Smooth noise in [-1, 1] at points (x, y), deterministic in world coordinates (the
    lattice is anchored at the origin, so every render of a scene sees the same texture).

    Hashes the lattice nodes covering the points once and interpolates them bicubically with
    cv2.remap: 5-10x cheaper than hashing four nodes per point.
    """
    if x.size == 0:
        return np.zeros(0, dtype=np.float32)
    gx, gy = x / np.float32(cell), y / np.float32(cell)
    ix0, iy0 = int(np.floor(gx.min())) - 2, int(np.floor(gy.min())) - 2
    nx, ny = int(np.ceil(gx.max())) - ix0 + 3, int(np.ceil(gy.max())) - iy0 + 3
    if nx * ny > max_nodes or nx > 32000 or ny > 32000:
        return _value_noise_exact(x, y, cell, seed)
    jx, jy = np.meshgrid(np.arange(nx, dtype=np.int64) + ix0, np.arange(ny, dtype=np.int64) + iy0)
    nodes = _hash_noise(jx, jy, seed)
    out: F32 = np.clip(_sample(nodes, gy - iy0, gx - ix0, cv2.INTER_CUBIC), -1, 1)
    return out


def _table_albedo(scene: FrameScene, xy_base: F32, gsd: float) -> F32:
    """Linear albedo (N, 3) of the table at base points, from a raster of its items drawn at
    about the image's ground resolution over the points' footprint."""
    tab = scene.table
    n = xy_base.shape[0]
    base = np.asarray(tab.colour, dtype=np.float32)
    if n == 0:
        return np.zeros((0, 3), dtype=np.float32)
    lo = xy_base.min(axis=0) - 0.002
    hi = xy_base.max(axis=0) + 0.002
    res = float(np.clip(gsd * 0.9, 5e-5, 2e-3))
    size = np.ceil((hi - lo) / res).astype(int) + 1
    if size.max() > 3000:
        res *= size.max() / 3000
        size = np.ceil((hi - lo) / res).astype(int) + 1
    raster = np.empty((size[1], size[0], 3), dtype=np.uint8)
    raster[:] = np.clip(base * 255, 0, 255).astype(np.uint8)
    shift = 4
    scale = (1 << shift) / res

    def to_px(p: ArrayLike) -> NDArray[np.int32]:
        q = (np.asarray(p, dtype=np.float64) - lo) * scale
        return np.round(q).astype(np.int32)

    def col(c: ArrayLike, alpha: float = 1.0) -> tuple[int, int, int]:
        v = base + (np.asarray(c, dtype=np.float32) - base) * alpha
        b, g, r = (int(x) for x in np.clip(v * 255, 0, 255))
        return (b, g, r)

    for it in tab.items:
        if it.kind == "polygon":
            cv2.fillPoly(raster, [to_px(it.points)], col(it.colour), cv2.LINE_AA, shift)
        elif it.kind == "line":
            w_px = it.width / res
            thick = max(1, round(w_px))
            alpha = min(1.0, w_px) if thick == 1 else 1.0
            a, b = to_px(it.points[0]), to_px(it.points[1])
            cv2.line(raster, tuple(a), tuple(b), col(it.colour, alpha), thick, cv2.LINE_AA, shift)
        elif it.kind == "ruler":
            cv2.fillPoly(raster, [to_px(it.points)], col(it.colour), cv2.LINE_AA, shift)
            p0, p1, _, p3 = (np.asarray(q) for q in it.points)
            along = p1 - p0
            length = float(np.linalg.norm(along))
            ua = along / length
            across = p3 - p0
            step = it.tick_m
            while step < 2.5 * res:
                step *= 5 if step * 5 < 2.5 * res or step < 0.004 else 2
            k = 0
            while k * step < length - 0.002:
                mm = round(k * step * 1000)
                frac = 0.45 if mm % 10 == 0 else 0.3 if mm % 5 == 0 else 0.18
                a = p0 + ua * (k * step + 0.002)
                cv2.line(
                    raster,
                    tuple(to_px(a)),
                    tuple(to_px(a + across * frac)),
                    col((0.03, 0.03, 0.03)),
                    1,
                    cv2.LINE_AA,
                    shift,
                )
                k += 1
    mx = ((xy_base[:, 0] - lo[0]) / res).astype(np.float32)
    my = ((xy_base[:, 1] - lo[1]) / res).astype(np.float32)
    albedo = _SRGB8_TO_LINEAR[_sample_rgb8(raster, my, mx)]
    mottle = 1.0 + tab.texture_amplitude * (
        0.7 * _value_noise(xy_base[:, 0], xy_base[:, 1], tab.grain_m * 10, tab.seed)
        + 0.3 * _value_noise(xy_base[:, 0], xy_base[:, 1], tab.grain_m, tab.seed + 1)
    )
    out: F32 = albedo * mottle[:, None]
    return out


def _profile_albedo(scene: FrameScene, hits: _Hits, idx: NDArray[np.intp]) -> tuple[F32, F32]:
    """Albedo (K, 3) and a shading normal (K, 3) for top/ledge/wall hits ``idx``."""
    W, H = scene.outer_size
    p = hits.p[idx]
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    dist = np.stack([x, W - x, y, H - y], axis=0)
    m = np.argmin(dist, axis=0)  # which bar: 0 left, 1 right, 2 bottom, 3 top
    cross = np.take_along_axis(dist, m[None], axis=0)[0]
    along = np.where(m < 2, y, x)
    grad = np.zeros((idx.size, 2), dtype=np.float32)  # direction of increasing cross
    grad[m == 0, 0], grad[m == 1, 0], grad[m == 2, 1], grad[m == 3, 1] = 1, -1, 1, -1
    base = _srgb_to_linear(scene.albedo)
    albedo = np.broadcast_to(base, (idx.size, 3)).copy()
    normal = hits.normal[idx].copy()
    kind = hits.kind[idx]
    rng = np.random.default_rng(scene.seed)
    if scene.wood:
        period = rng.uniform(0.0012, 0.004)
        warp = (
            0.0015 * np.sin(along / rng.uniform(0.03, 0.09) + rng.uniform(0, 6) + m)
            + 0.0006 * np.sin(along / rng.uniform(0.006, 0.015) + 2 * m)
            + 0.003 * _value_noise(along, cross * 8 + m * 3.7, 0.05, scene.seed)
        )
        # wall hits: the grain runs along the bar too, over the wall's height
        coord = np.where(kind == TOP, cross, np.where(kind == LEDGE, cross, z)) + warp
        g = 0.5 + 0.5 * np.sin(2 * np.pi * coord / period)
        g = g ** rng.uniform(2.0, 5.0)
        fine = _value_noise(along * 0.3, coord * 40, 0.001, scene.seed + 7)
        albedo *= (1 - rng.uniform(0.15, 0.4) * g - 0.05 * fine)[:, None]
    else:
        albedo *= (1 + 0.01 * _value_noise(x, y, 0.01, scene.seed + 3))[:, None]
    top = kind == TOP
    # grooves: V-shaped, darker at the bottom, flanks tilted towards and away from the light
    for off, width, depth in scene.grooves:
        u = (cross - off) / (width / 2)
        ing = top & (np.abs(u) < 1)
        if not np.any(ing):
            continue
        slope = np.float32(2 * depth / width)
        sgn = np.sign(u[ing])
        nv = np.zeros((int(ing.sum()), 3), dtype=np.float32)
        nv[:, 0] = -sgn * slope * grad[ing, 0]
        nv[:, 1] = -sgn * slope * grad[ing, 1]
        nv[:, 2] = 1.0
        normal[ing] = nv / np.linalg.norm(nv, axis=-1, keepdims=True)
        albedo[ing] *= (0.55 + 0.45 * np.abs(u[ing]))[:, None]
    # rounded top edges (shading only): normals tilt outward within the bevel
    if scene.edge_bevel > 0:
        b = scene.edge_bevel
        for dist_edge, sgn in ((cross, -1.0), (scene.profile_width - cross, 1.0)):
            inb = top & (dist_edge < b)
            if np.any(inb):
                tilt = (1 - dist_edge[inb] / b) * 1.2
                nv = np.zeros((int(inb.sum()), 3), dtype=np.float32)
                nv[:, 0] = sgn * grad[inb, 0] * np.sin(tilt)
                nv[:, 1] = sgn * grad[inb, 1] * np.sin(tilt)
                nv[:, 2] = np.cos(tilt)
                normal[inb] = nv
    # lines moulded into the outer walls
    walls = kind == OUTER_WALL
    for zl in scene.wall_lines:
        inl = walls & (np.abs(z - zl) < 0.0008)
        albedo[inl] *= 0.6
    # weld line along each miter, and knife traces where flash was cleaned
    core = _srgb_to_linear(WHITE_CORE)
    if scene.foil and scene.inner_white:
        albedo[kind == INNER_WALL] = core
    for c in scene.corners:
        q = p[:, :2] - c.outer_local.astype(np.float32)
        s = q @ c.direction_local.astype(np.float32)
        nn = q @ c.normal_local.astype(np.float32)
        on = top & (s >= 0) & (s <= c.length) & (np.abs(nn) < c.weld_line_width / 2)
        if np.any(on):
            if scene.foil:
                albedo[on] = core
            else:
                albedo[on] *= 0.8
    # the weld bead also runs down the outer walls' vertical corner edge (shown, not labelled:
    # the seam mask is the top-face strip the tool cleans)
    walls_outer = np.nonzero(kind == OUTER_WALL)[0]
    if walls_outer.size:
        fc = _srgb_to_linear(scene.flash_colour)
        for c in scene.corners:
            if c.flash is None:
                continue
            ex, ey = c.outer_local
            dist = np.abs(x[walls_outer] - ex) + np.abs(y[walls_outer] - ey)
            on_edge = walls_outer[dist < c.flash.wall_half_width]
            albedo[on_edge] = fc
    cl = hits.cleaned[idx]
    if np.any(cl > 0):
        trace = core if scene.foil else base * 1.03
        a = KNIFE_TRACE * cl[:, None]
        albedo = albedo * (1 - a) + trace * a
    return albedo.astype(np.float32), normal.astype(np.float32)


# --- shading -----------------------------------------------------------------------------


def _shade(scene: FrameScene, hits: _Hits, d: F32, gsd: float) -> F32:
    """Linear radiance (N, 3) at the hits of rays d."""
    n = hits.t.size
    out = np.zeros((n, 3), dtype=np.float32)
    albedo = np.zeros((n, 3), dtype=np.float32)
    normal = hits.normal
    kind = hits.kind
    T = scene.base_from_frame
    tab = np.nonzero(kind == TABLE)[0]
    if tab.size:
        lx, ly = hits.p[tab, 0], hits.p[tab, 1]
        xy_base = np.empty((tab.size, 2), dtype=np.float32)
        xy_base[:, 0] = np.float32(T[0, 0]) * lx + np.float32(T[0, 1]) * ly + np.float32(T[0, 3])
        xy_base[:, 1] = np.float32(T[1, 0]) * lx + np.float32(T[1, 1]) * ly + np.float32(T[1, 3])
        albedo[tab] = _table_albedo(scene, xy_base, gsd)
    prof = np.nonzero((kind >= TOP) & (kind <= INNER_WALL))[0]
    if prof.size:
        a, nv = _profile_albedo(scene, hits, prof)
        albedo[prof] = a
        normal = normal.copy()
        normal[prof] = nv
    ob = np.nonzero(kind == OBJECT)[0]
    if ob.size:
        cols = np.stack([_srgb_to_linear(b.colour) for b in scene.table.boxes])
        tex = 1 + 0.03 * _value_noise(hits.p[ob, 0], hits.p[ob, 1], 0.004, scene.seed + 13)
        albedo[ob] = cols[hits.obj[ob].astype(np.intp) - 1] * tex[:, None]
    fl = np.nonzero(kind == FLASH)[0]
    if fl.size:
        c = _srgb_to_linear(scene.flash_colour)
        tex = 1 + 0.06 * _value_noise(hits.p[fl, 0], hits.p[fl, 1], 0.0004, scene.seed + 11)
        albedo[fl] = c * tex[:, None]

    frame_from_base = scene.frame_from_base
    p = hits.p
    view = -d
    gloss = np.where(kind == TABLE, scene.table.gloss, scene.gloss).astype(np.float32)
    gloss[kind == FLASH] *= 0.4  # the melt is matt
    light_sum = np.zeros(n, dtype=np.float32)
    spec_sum = np.zeros(n, dtype=np.float32)
    W, H = scene.outer_size
    # only table/ledge points near the frame can lie in its shadow (lights are >= 1.2 m up,
    # so a shadow reaches at most ~1.5 profile heights beyond the walls)
    low_all = np.nonzero((kind == TABLE) | (kind == LEDGE))[0]
    cr_low = _cross(p[low_all, 0], p[low_all, 1], W, H)
    reach = 2.0 * scene.profile_height
    inner_edge = max(lev.hi for lev in scene.all_levels)
    shadow_candidates = low_all[(cr_low > -reach) & (cr_low < inner_edge + reach)]
    # boxes on the table: their pose in frame coordinates and the table points they can shade
    box_shadow = []
    frame_yaw = float(np.arctan2(scene.base_from_frame[1, 0], scene.base_from_frame[0, 0]))
    for box in scene.table.boxes:
        c_local = scene.base_to_local([*box.centre_xy, 0.0]).astype(np.float32)
        yaw = box.yaw - frame_yaw
        r_max = 0.5 * float(np.hypot(box.size[0], box.size[1])) + 2.0 * box.size[2]
        dx_, dy_ = p[low_all, 0] - c_local[0], p[low_all, 1] - c_local[1]
        near_box = low_all[dx_ * dx_ + dy_ * dy_ < r_max * r_max]
        if near_box.size:
            box_shadow.append(
                (box, c_local, np.float32(np.cos(yaw)), np.float32(np.sin(yaw)), near_box)
            )
    # component arrays: elementwise maths on contiguous 1-D arrays is ~3x faster than on (N, 3)
    px, py, pz = (np.ascontiguousarray(p[:, k]) for k in range(3))
    nx, ny, nz = (np.ascontiguousarray(normal[:, k]) for k in range(3))
    vx, vy, vz = (np.ascontiguousarray(view[:, k]) for k in range(3))
    for light in scene.lights:
        lp = (frame_from_base[:3, :3] @ light.position_base + frame_from_base[:3, 3]).astype(
            np.float32
        )
        lx, ly, lz = lp[0] - px, lp[1] - py, lp[2] - pz
        inv_r2 = 1.0 / (lx * lx + ly * ly + lz * lz)
        inv_r = np.sqrt(inv_r2)
        lx *= inv_r
        ly *= inv_r
        lz *= inv_r
        ref = float(lp[2]) - scene.profile_height  # 1 on the top face straight below the light
        falloff = np.float32(light.intensity * ref * ref) * inv_r2
        ndl = np.maximum(nx * lx + ny * ly + nz * lz, 0)
        # shadows of the frame on the table and ledges: sample the ray to the light at a few
        # heights and test whether it is inside a profile there (light slightly extended)
        low = shadow_candidates
        if low.size:
            # soft shadows of the frame on the table and ledges, from one ray per point: where
            # the ray to the light crosses a profile's top plane (and a lower plane, for rays
            # that pass through the walls), the signed distance into the ring over the
            # penumbra width there (light size x height above the point / light height) gives
            # a smooth occlusion
            q0 = p[low]
            lvx, lvy, lvz = lp[0] - q0[:, 0], lp[1] - q0[:, 1], lp[2] - q0[:, 2]
            inv_lz = 1.0 / lvz
            occl = np.zeros(low.size, dtype=np.float32)
            for lev in scene.all_levels:
                for frac in (0.4, 0.999):
                    zz = lev.z * frac
                    tt = (zz - q0[:, 2]) * inv_lz
                    cr = _cross(q0[:, 0] + tt * lvx, q0[:, 1] + tt * lvy, W, H)
                    inside = np.minimum(cr - lev.lo, lev.hi - cr)
                    pen = np.maximum(light.size * (zz - q0[:, 2]) / (lp[2] - zz), 2e-4)
                    o_ = np.clip(0.5 + inside / pen, 0, 1) * (tt > 1e-6)
                    occl = np.maximum(occl, o_)
            ndl[low] *= 1 - occl
        for box, c_local, cb, sb, near_box in box_shadow:
            # the same soft test against the box's footprint at two heights
            q0 = p[near_box]
            lvx, lvy, lvz = lp[0] - q0[:, 0], lp[1] - q0[:, 1], lp[2] - q0[:, 2]
            occl = np.zeros(near_box.size, dtype=np.float32)
            for frac in (0.4, 0.999):
                zz = box.size[2] * frac
                tt = (zz - q0[:, 2]) / lvz
                qx = q0[:, 0] + tt * lvx - c_local[0]
                qy = q0[:, 1] + tt * lvy - c_local[1]
                bx = cb * qx + sb * qy
                by = -sb * qx + cb * qy
                inside = np.minimum(box.size[0] / 2 - np.abs(bx), box.size[1] / 2 - np.abs(by))
                pen = np.maximum(light.size * (zz - q0[:, 2]) / (lp[2] - zz), 2e-4)
                occl = np.maximum(occl, np.clip(0.5 + inside / pen, 0, 1) * (tt > 1e-6))
            ndl[near_box] *= 1 - occl
        light_sum += ndl * falloff
        hx, hy, hz = lx + vx, ly + vy, lz + vz
        ndh = np.maximum(nx * hx + ny * hy + nz * hz, 0)
        ndh /= np.sqrt(hx * hx + hy * hy + hz * hz)
        n8 = ndh * ndh
        n8 *= n8
        n8 *= n8
        n32 = n8 * n8
        n32 *= n32
        spec_sum += gloss * falloff * (n32 * n8) * (ndl > 0)  # Blinn-Phong exponent 40
    # contact occlusion: darker table near the frame's walls, darker wall bottoms
    ao = np.ones(n, dtype=np.float32)
    if tab.size:
        cr = _cross(p[tab, 0], p[tab, 1], W, H)
        inner = max(lev.hi for lev in scene.all_levels)
        dist = np.where(cr < 0, -cr, np.maximum(cr - inner, 0))
        ao[tab] = 1 - 0.35 * np.exp(-dist / 0.006)
    ledge = np.nonzero(kind == LEDGE)[0]
    if ledge.size and scene.levels:
        cr = _cross(p[ledge, 0], p[ledge, 1], W, H)
        ao[ledge] = 1 - 0.3 * np.exp(-np.abs(cr - scene.levels[0].lo) / 0.004)
    walls = np.nonzero((kind == OUTER_WALL) | (kind == INNER_WALL))[0]
    if walls.size:
        ao[walls] = 1 - 0.3 * np.exp(-p[walls, 2] / 0.006)
    irradiance = (scene.ambient + light_sum) * ao
    out = albedo * irradiance[:, None] + spec_sum[:, None]
    out[kind == NONE] = 0
    return out


def _keys(hits: _Hits, scene: FrameScene) -> NDArray[np.int32]:
    """An id that changes across every edge the supersampling must resolve: surface kind,
    flash label, and groove bands on the top face (weld lines, wall lines and textures are
    left to the texture's own smoothness)."""
    key = hits.kind.astype(np.int32) * 16 + hits.label.astype(np.int32)
    top = np.nonzero(hits.kind == TOP)[0]
    if top.size:
        W, H = scene.outer_size
        cr = _cross(hits.p[top, 0], hits.p[top, 1], W, H)
        band = np.zeros(top.size, dtype=np.int32)
        for gi, (off, width, _) in enumerate(scene.grooves):
            band[np.abs(cr - off) < width / 2] = gi + 1
        key[top] += band * 256
    return key


def _rotate(v: F32, R: F32) -> F32:
    """v @ R.T for (N, 3) float32 by components (numpy's matmul with an inner size of 3 does
    not reach BLAS and is ~6x slower)."""
    out = np.empty_like(v)
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    for k in range(3):
        out[:, k] = R[k, 0] * x + R[k, 1] * y + R[k, 2] * z
    return out


def render(
    scene: FrameScene,
    camera: CameraModel,
    world_from_camera: ArrayLike,
    *,
    rng: np.random.Generator | None = None,
    blur_sigma: float | None = None,
    frames: int = 1,
) -> Rendered:
    """Render ``scene`` seen by ``camera`` at ``world_from_camera`` (base frame, 4x4).

    Without ``rng`` the image is noise-free and fully determined by the scene and pose; with it,
    exposure, white balance, gamma, blur, vignetting and sensor noise are drawn from ``rng``.
    ``blur_sigma`` (px) overrides the optics' Gaussian blur (0 = none). ``frames`` > 1: the mean
    of that many exposures with the same camera settings, each with its own sensor noise and
    quantised to uint8 as a sensor would, rounded back to uint8.
    """
    T_wc = np.asarray(world_from_camera, dtype=np.float64).reshape(4, 4)
    frame_from_camera = scene.frame_from_base @ T_wc
    R = frame_from_camera[:3, :3].astype(np.float32)
    o = frame_from_camera[:3, 3]
    w, h = camera.width, camera.height
    rays_cam = image_rays(camera)
    d = _rotate(rays_cam, R)
    hits = _trace(scene, o, d)
    t_few = hits.t[::61]
    finite = np.isfinite(t_few)
    med_t = float(np.median(t_few[finite])) if np.any(finite) else 1.0
    gsd = med_t / camera.fx
    rad = _shade(scene, hits, d, gsd)
    label = hits.label.copy()
    # what the exposure meter sees: pixel centres on a sparse grid, flash and knife traces
    # excluded (so cleaning does not change the exposure of the next look)
    meter_idx = (np.arange(0, h, 7)[:, None] * w + np.arange(0, w, 7)[None, :]).ravel()
    meter_idx = meter_idx[(hits.kind[meter_idx] != FLASH) & (hits.cleaned[meter_idx] == 0)]
    meter = rad[meter_idx].copy()

    # supersample edge pixels
    key = _keys(hits, scene).reshape(h, w)
    edge = np.zeros((h, w), dtype=bool)
    edge[:, 1:] |= key[:, 1:] != key[:, :-1]
    edge[:, :-1] |= key[:, 1:] != key[:, :-1]
    edge[1:, :] |= key[1:, :] != key[:-1, :]
    edge[:-1, :] |= key[1:, :] != key[:-1, :]
    ei = np.nonzero(edge.ravel())[0]
    if ei.size:
        k = SUBSAMPLES
        offs = (np.arange(k) + 0.5) / k - 0.5
        ou, ov = np.meshgrid(offs, offs)
        ou, ov = ou.ravel(), ov.ravel()
        uu = (ei % w).astype(np.float64)
        vv = (ei // w).astype(np.float64)
        uv = np.stack([(uu[:, None] + ou[None]).ravel(), (vv[:, None] + ov[None]).ravel()], axis=-1)
        rs = _rotate(pixel_rays_exact(camera, uv).astype(np.float32), R)
        sh = _trace(scene, o, rs)
        srad = _shade(scene, sh, rs, gsd).reshape(ei.size, k * k, 3)
        rad[ei] = srad.mean(axis=1)
        sl = sh.label.reshape(ei.size, k * k)
        best = sl.max(axis=1)
        cover = (sl == best[:, None]).sum(axis=1)
        label[ei] = np.where((best > 0) & (cover * 2 > k * k), best, 0)

    img = rad.reshape(h, w, 3)
    # vignetting (cos^k of the field angle) and exposure
    cos_field = rays_cam[:, 2].reshape(h, w)
    if rng is None:
        vig_k, exposure, wb, blur, noise, lut = 2.0, 1.0, np.ones(3), 0.5, 0.0, _GAMMA_LUT
    else:
        vig_k = rng.uniform(0.0, 4.0)
        exposure = rng.uniform(0.75, 1.12)
        wb = rng.uniform(0.93, 1.07, 3)
        # optics: mostly sharp, sometimes out of focus (a close-up's shallow depth of field)
        blur = rng.uniform(0.3, 1.0) if rng.random() < 0.8 else rng.uniform(1.0, 1.7)
        noise = rng.uniform(0.5, 3.5)
        gamma = rng.uniform(1.8, 2.6)
        lut = _tone_lut(gamma)
    if blur_sigma is not None:
        blur = blur_sigma
    img = img * (cos_field**vig_k)[..., None] * wb.astype(np.float32)
    # auto exposure, as a camera would: the brightest 0.5 % of the image lands at the knee (85 %) of
    # full scale (times the random exposure error), so a white profile under a close light
    # does not clip; bounded so a dark scene is not lifted into noise
    metered = (meter * wb.astype(np.float32)).max(axis=1) * cos_field.ravel()[meter_idx] ** vig_k
    bright = float(np.percentile(metered, 99.5)) if metered.size else 1.0
    gain = float(np.clip(1.25 * 0.85 / max(bright, 1e-6), 0.25, 4.0)) * exposure
    img *= np.float32(gain)
    # tone: the white profile under direct light maps near 0.9 before gamma
    img = lut[(np.clip(img * np.float32(1 / 2.5), 0, 1) * 4095).astype(np.int16)]
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    if rng is not None and noise > 0:
        sigma = np.sqrt(np.float32(noise**2) + np.float32(0.05 * noise) * img)
        shots = [
            np.clip(
                img + rng.standard_normal(img.shape, dtype=np.float32) * sigma + 0.5, 0, 255
            ).astype(np.uint8)
            for _ in range(max(1, frames))
        ]
        image = shots[0] if len(shots) == 1 else np.rint(np.mean(shots, axis=0)).astype(np.uint8)
    else:
        image = np.clip(img + np.float32(0.5), 0, 255).astype(np.uint8)
    depth = hits.t.reshape(h, w).astype(np.float32)
    return Rendered(
        image=image,
        seam_mask=label.reshape(h, w),
        depth=depth,
        surface=hits.kind.reshape(h, w),
        camera=camera,
        world_from_camera=T_wc,
    )
