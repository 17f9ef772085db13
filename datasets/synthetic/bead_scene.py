"""Synthetic weld-bead point clouds as a depth camera sees them, with per-point truth.

A scene is a freeform part patch (tilted plane, convex or concave cylinder, saddle, dome, or a
fillet corner between two faces) described by a chart ``(u, v) -> surface point, normal`` in
millimetres, one weld bead laid along a smooth curve on it, and a camera's sampling and noise:

- bead: width 5-14 mm and height 0.5-3 mm, both varying slowly along the path; cross-section
  ``h * (1 - (2d/w)^2)^p`` with ``p`` in 0.35-1.3 (from a near-rectangular cap to a parabola),
  weld ripples of up to 4 % of the height; the ends are round caps (lateral distance to the
  path's end point), as a real bead stops.
- sampling ~0.4-0.6 mm (jittered grid or uniform random), noise along the view direction σ
  0.05-0.15 mm, 2 % dropout, one hole of 2-7 mm radius, 0.4 % outliers (flying pixels along the
  view ray and stray points in the box).
- the part placed anywhere in front of the robot at any orientation; the cloud is in metres.

Truth: per-point label (1 = bead footprint, 0 = part or outlier), the bead centerline on the
*part surface* (under the bead's crest) every 0.5 mm, the bead height (crest above the part
surface, along the normal) and width at each centerline point.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

Array = NDArray[np.float64]

SURFACES = ("plane", "cylinder", "cylinder_concave", "saddle", "dome", "fillet")
SURFACE_WEIGHTS = (0.22, 0.22, 0.08, 0.2, 0.13, 0.15)


@dataclass
class BeadScene:
    """One synthetic cloud in metres and its truth."""

    points: Array  # (N, 3) m, cloud frame
    labels: NDArray[np.uint8]  # (N,) 1 = bead
    centerline: Array  # (M, 3) m, on the part surface, ordered
    height: Array  # (M,) m
    width: Array  # (M,) m
    params: dict[str, Any] = field(default_factory=dict)


# ----------------------------------------------------------------------------------------------
# Part surfaces: chart (u, v) in mm -> points and unit normals (local part frame, mm).


class _Surface:
    def point(self, u: Array, v: Array) -> Array:
        raise NotImplementedError

    def normal(self, u: Array, v: Array) -> Array:
        raise NotImplementedError


class _Plane(_Surface):
    def point(self, u: Array, v: Array) -> Array:
        return np.stack([u, v, np.zeros_like(u)], axis=-1)

    def normal(self, u: Array, v: Array) -> Array:
        return np.broadcast_to(np.array([0.0, 0.0, 1.0]), (*np.shape(u), 3)).copy()


class _Cylinder(_Surface):
    """Axis along v, radius r; u is arc length. Convex: bead on the outside."""

    def __init__(self, r: float, convex: bool) -> None:
        self.r, self.s = r, 1.0 if convex else -1.0

    def point(self, u: Array, v: Array) -> Array:
        a = u / self.r
        return np.stack([self.r * np.sin(a), v, self.s * self.r * (np.cos(a) - 1.0)], axis=-1)

    def normal(self, u: Array, v: Array) -> Array:
        a = u / self.r
        return np.stack([self.s * np.sin(a), np.zeros_like(u), np.cos(a)], axis=-1)


class _HeightField(_Surface):
    """z = f(u, v) with f given by its value and gradient."""

    def f(self, u: Array, v: Array) -> tuple[Array, Array, Array]:
        raise NotImplementedError

    def point(self, u: Array, v: Array) -> Array:
        z, _, _ = self.f(u, v)
        return np.stack([u, v, z], axis=-1)

    def normal(self, u: Array, v: Array) -> Array:
        _, fu, fv = self.f(u, v)
        n = np.stack([-fu, -fv, np.ones_like(u)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)


class _Saddle(_HeightField):
    def __init__(self, r1: float, r2: float) -> None:
        self.k1, self.k2 = 1.0 / r1, 1.0 / r2

    def f(self, u: Array, v: Array) -> tuple[Array, Array, Array]:
        return 0.5 * (self.k1 * u**2 - self.k2 * v**2), self.k1 * u, -self.k2 * v


class _Dome(_HeightField):
    """Ellipsoid-like cap: z = -(k1 u^2 + k2 v^2)/2 plus a gentle cubic wave (freeform)."""

    def __init__(self, r1: float, r2: float, wave: float) -> None:
        self.k1, self.k2, self.c = 1.0 / r1, 1.0 / r2, wave

    def f(self, u: Array, v: Array) -> tuple[Array, Array, Array]:
        z = -0.5 * (self.k1 * u**2 + self.k2 * v**2) + self.c * u * v**2 * 1e-3
        fu = -self.k1 * u + self.c * v**2 * 1e-3
        fv = -self.k2 * v + 2 * self.c * u * v * 1e-3
        return z, fu, fv


class _Fillet(_Surface):
    """Two faces meeting at a concave corner, joined by a fillet of radius rf; axis along v.

    u is arc length across the profile (0 at the fillet's middle). The faces slope up by
    ``half`` radians each side, so the corner opens towards +z (the camera).
    """

    def __init__(self, half: float, rf: float) -> None:
        self.h, self.rf = half, rf
        self.a = rf * half  # half arc length of the fillet

    def _profile(self, u: Array) -> tuple[Array, Array, Array, Array]:
        h, rf, a = self.h, self.rf, self.a
        x = np.empty_like(u)
        z = np.empty_like(u)
        nx = np.empty_like(u)
        nz = np.empty_like(u)
        mid = np.abs(u) <= a
        t = u[mid] / rf  # angle on the arc; centre at (0, rf)
        x[mid], z[mid] = rf * np.sin(t), rf * (1 - np.cos(t))
        nx[mid], nz[mid] = -np.sin(t), np.cos(t)
        side = ~mid
        sg = np.sign(u[side])
        x0, z0 = sg * rf * np.sin(h), rf * (1 - np.cos(h))
        d = np.abs(u[side]) - a
        x[side] = x0 + sg * d * np.cos(h)
        z[side] = z0 + d * np.sin(h)
        nx[side], nz[side] = -sg * np.sin(h), np.cos(h)
        return x, z, nx, nz

    def point(self, u: Array, v: Array) -> Array:
        x, z, _, _ = self._profile(np.asarray(u, dtype=float))
        return np.stack([x, v, z], axis=-1)

    def normal(self, u: Array, v: Array) -> Array:
        _, _, nx, nz = self._profile(np.asarray(u, dtype=float))
        return np.stack([nx, np.zeros_like(nx), nz], axis=-1)


def _make_surface(kind: str, rng: np.random.Generator) -> tuple[_Surface, dict[str, Any]]:
    if kind == "plane":
        return _Plane(), {}
    if kind in ("cylinder", "cylinder_concave"):
        r = float(rng.uniform(50, 150))
        return _Cylinder(r, convex=kind == "cylinder"), {"radius_mm": r}
    if kind == "saddle":
        r1, r2 = (float(x) for x in rng.uniform(80, 400, size=2))
        return _Saddle(r1, r2), {"r1_mm": r1, "r2_mm": r2}
    if kind == "dome":
        r1, r2 = (float(x) for x in rng.uniform(100, 500, size=2))
        wave = float(rng.uniform(-1.0, 1.0))
        return _Dome(r1, r2, wave), {"r1_mm": r1, "r2_mm": r2, "wave": wave}
    if kind == "fillet":
        half = float(np.deg2rad(rng.uniform(15, 40)))
        rf = float(rng.uniform(15, 40))
        return _Fillet(half, rf), {"half_angle_deg": float(np.rad2deg(half)), "fillet_mm": rf}
    raise ValueError(f"unknown surface {kind!r}")


# ----------------------------------------------------------------------------------------------
# Bead path in the chart.


def _path_uv(
    rng: np.random.Generator, half_u: float, half_v: float, along_v: bool
) -> NDArray[np.float64]:
    """A smooth curve in the chart, every 0.2 mm, kept 4 mm inside the patch."""
    ds = 0.2
    margin = 4.0
    length = float(rng.uniform(35, 110))
    n = int(length / ds) + 1
    s = np.arange(n) * ds - length / 2
    if along_v:  # fillet: along the corner, with a small sideways wander
        amp = rng.uniform(0, 1.5)
        u = amp * np.sin(2 * np.pi * s / rng.uniform(40, 120) + rng.uniform(0, 2 * np.pi))
        uv = np.stack([u + rng.uniform(-1, 1), s + rng.uniform(-5, 5)], axis=1)
    else:
        kappa0 = rng.uniform(-1 / 40, 1 / 40) * rng.choice([0.0, 1.0], p=[0.3, 0.7])
        amp = rng.uniform(0, 1 / 35)
        lam = rng.uniform(30, 120)
        phase = rng.uniform(0, 2 * np.pi)
        kappa = kappa0 + amp * np.sin(2 * np.pi * s / lam + phase)
        theta = rng.uniform(0, 2 * np.pi) + np.concatenate([[0], np.cumsum(kappa[:-1] * ds)])
        theta -= theta[n // 2]  # keep the start direction random but centred
        theta += rng.uniform(0, 2 * np.pi)
        xy = np.concatenate(
            [[[0.0, 0.0]], np.cumsum(ds * np.stack([np.cos(theta), np.sin(theta)], 1)[:-1], 0)]
        )
        xy -= xy[n // 2]
        centre = rng.uniform([-0.3 * half_u, -0.3 * half_v], [0.3 * half_u, 0.3 * half_v])
        uv = xy + centre
    inside = (np.abs(uv[:, 0]) < half_u - margin) & (np.abs(uv[:, 1]) < half_v - margin)
    # Keep the longest run inside the patch.
    best, start, cur = (0, 0), None, 0
    for i, ok in enumerate(np.append(inside, False)):
        if ok and start is None:
            start = i
        elif not ok and start is not None:
            if i - start > best[1] - best[0]:
                best = (start, i)
            start = None
        cur = i
    del cur
    return uv[best[0] : best[1]]


def _smooth_series(rng: np.random.Generator, n: int, base: float, rel: float) -> Array:
    t = np.linspace(0, 1, n)
    out = np.ones(n)
    for _ in range(2):
        out += (
            rel
            * rng.uniform(-1, 1)
            * np.sin(2 * np.pi * rng.uniform(0.3, 2.0) * t + rng.uniform(0, 6.3))
        )
    return base * out


def _random_rotation(rng: np.random.Generator) -> Array:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def make_bead_scene(
    seed: int,
    surface: str | None = None,
    spacing_mm: float | None = None,
    patch_mm: float | None = None,
) -> BeadScene:
    """Build one scene; every random choice comes from ``seed``. Options pin a choice."""
    rng = np.random.default_rng(seed)
    kind = surface or str(rng.choice(SURFACES, p=SURFACE_WEIGHTS))
    surf, sparams = _make_surface(kind, rng)
    size = patch_mm or float(rng.uniform(70, 90))
    half_u = size / 2 * rng.uniform(0.9, 1.1)
    half_v = size / 2 * rng.uniform(0.9, 1.1)

    for _ in range(20):
        path = _path_uv(rng, half_u, half_v, along_v=kind == "fillet")
        if len(path) * 0.2 >= 30:
            break
    m = len(path)
    width = np.clip(_smooth_series(rng, m, rng.uniform(5, 14), 0.12), 4.5, 14.5)
    height = np.clip(_smooth_series(rng, m, rng.uniform(0.5, 3.0), 0.15), 0.4, 3.2)
    power = float(rng.uniform(0.35, 1.3))
    ripple = float(rng.uniform(0, 0.04))
    ripple_len = float(rng.uniform(1.0, 3.0))

    # Sampling in the chart: a depth camera's grid (jittered) or scattered samples.
    sp = spacing_mm or float(rng.uniform(0.4, 0.6))
    if rng.random() < 0.6:
        gu = np.arange(-half_u, half_u, sp)
        gv = np.arange(-half_v, half_v, sp)
        U, V = np.meshgrid(gu, gv, indexing="ij")
        U = U.ravel() + rng.uniform(-0.25, 0.25, U.size) * sp
        V = V.ravel() + rng.uniform(-0.25, 0.25, V.size) * sp
    else:
        n = int(4 * half_u * half_v / sp**2)
        U = rng.uniform(-half_u, half_u, n)
        V = rng.uniform(-half_v, half_v, n)

    base = surf.point(U, V)
    normal = surf.normal(U, V)
    path3 = surf.point(path[:, 0], path[:, 1])
    dist, idx = cKDTree(path3).query(base, k=1)
    w_i, h_i = width[idx], height[idx]
    x = np.clip(2 * dist / w_i, 0, 1)
    prof = np.where(x < 1, (1 - x**2) ** power, 0.0)
    s_i = idx * 0.2
    prof *= 1 + ripple * np.sin(2 * np.pi * s_i / ripple_len)
    bump = h_i * prof
    labels = (x < 1).astype(np.uint8)
    pts = base + normal * bump[:, None]

    # Camera: looks at the part from within 35° of its mean normal.
    view = np.array([0.0, 0.0, 1.0])
    tilt = rng.uniform(0, np.deg2rad(35))
    az = rng.uniform(0, 2 * np.pi)
    view = np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)])
    sigma = float(rng.uniform(0.05, 0.15))
    pts = pts + view * rng.normal(0, sigma, size=(len(pts), 1))

    # Dropout and one hole.
    keep = rng.random(len(pts)) >= 0.02
    hole_r = float(rng.uniform(2, 7))
    if rng.random() < 0.5:
        hc = path[rng.integers(len(path))] + rng.normal(0, 2, 2)
    else:
        hc = rng.uniform([-half_u, -half_v], [half_u, half_v])
    keep &= np.hypot(U - hc[0], V - hc[1]) > hole_r
    pts, labels = pts[keep], labels[keep]

    # Outliers: flying pixels along the view ray and stray points in the box.
    n_out = round(0.004 * len(pts))
    n_fly = n_out // 2
    fly_src = pts[rng.integers(len(pts), size=n_fly)]
    fly = fly_src + view * rng.choice([-1, 1], n_fly)[:, None] * rng.uniform(1, 8, (n_fly, 1))
    lo, hi = pts.min(0) - 5, pts.max(0) + 5
    stray = rng.uniform(lo, hi, size=(n_out - n_fly, 3))
    pts = np.concatenate([pts, fly, stray])
    labels = np.concatenate([labels, np.zeros(n_out, dtype=np.uint8)])

    # Truth centerline every 0.5 mm (on the surface, below the crest).
    step = max(1, round(0.5 / 0.2))
    sel = np.arange(0, m, step)
    centre = path3[sel]

    # Place the part: any orientation, anywhere in front of the robot (metres).
    R = _random_rotation(rng)
    t = rng.uniform([0.25, -0.5, 0.0], [0.8, 0.5, 0.5])
    order = rng.permutation(len(pts))
    pts_m = (pts[order] * 1e-3) @ R.T + t
    labels = labels[order]
    centre_m = (centre * 1e-3) @ R.T + t
    params = {
        "surface": kind,
        **sparams,
        "patch_mm": [2 * half_u, 2 * half_v],
        "spacing_mm": sp,
        "noise_sigma_mm": sigma,
        "profile_power": power,
        "ripple": ripple,
        "hole_radius_mm": hole_r,
        "outliers": n_out,
        "width_mm_mean": float(width.mean()),
        "height_mm_mean": float(height.mean()),
        "rotation": R.tolist(),
        "translation_m": t.tolist(),
    }
    return BeadScene(
        points=pts_m,
        labels=labels.astype(np.uint8),
        centerline=centre_m,
        height=height[sel] * 1e-3,
        width=width[sel] * 1e-3,
        params=params,
    )
