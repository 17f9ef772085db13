"""The scene model: a hot-plate-welded PVC window frame lying flat on a table.

One model serves every camera (the fixed overview camera, the wrist camera, the simulated
station). Geometry is analytic so the renderer can ray-cast it in closed form:

* Base frame: the table is the plane z = 0. The window frame lies flat on it; ``base_from_frame``
  is a rotation about z plus a translation in the table plane.
* Frame-local coordinates: the outer rectangle is [0, W] x [0, H]; the profile's top face is the
  ring of points whose "cross" coordinate ``min(x, W - x, y, H - y)`` lies in [0, profile_width)
  at z = profile_height. That single expression gives mitered bars for free: a point belongs to
  the bar whose outer edge is nearest, and the bars meet on the 45-degree miter lines.
* Optional extra levels (a lower rebate/ledge inside the top face) are rings at lower heights.
* Corner i has its outer vertex at (0, 0), (W, 0), (W, H), (0, H) and its inner vertex offset by
  the profile width along the miter. The weld flash of each corner is a height field raster in
  corner coordinates (s along the miter from the outer vertex, n across it), so cleaning can
  erase cells where the tool passed and the next render sees what is left.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

# Station layout: the fixed camera looks down on this point; the "target" corner of a fixed-camera
# scene is placed in a square of TARGET_SQUARE_M around it.
STATION_TARGET_XY = (0.45, 0.0)
TARGET_SQUARE_M = 0.24

FLASH_CELL_M = 5e-5  # flash height-field resolution (0.05 mm): finer than a wrist pixel (0.2 mm)
FLASH_THRESHOLD_M = 2e-5  # cells lower than this are not flash (mask and area use it)
TOOL_Z_BELOW_M = 0.005  # remove_flash: the tool cuts when it is at most this far below the top face
TOOL_Z_ABOVE_M = 0.001  # ... and at most this far above it (higher, it passes over the flash)

# Profile colours as linear BGR albedo in [0, 1] (sRGB-ish values, linearised in the renderer).
COLOURS: dict[str, tuple[float, float, float]] = {
    "white": (0.93, 0.94, 0.94),
    "cream": (0.80, 0.90, 0.95),
    "grey": (0.62, 0.62, 0.60),
    "anthracite": (0.27, 0.25, 0.24),
    "golden_oak": (0.25, 0.45, 0.68),
    "mahogany": (0.16, 0.22, 0.45),
    "walnut": (0.17, 0.26, 0.36),
    "light_oak": (0.48, 0.66, 0.80),
}
FOILS = ("golden_oak", "mahogany", "walnut", "light_oak")
WHITE_CORE = (0.92, 0.93, 0.92)


@dataclass
class Level:
    """A ring of the profile: cross in [lo, hi) at height z (the top face is level 0)."""

    lo: float
    hi: float
    z: float


@dataclass
class Flash:
    """Height field of one corner's flash on a grid in corner coordinates (s, n).

    Cell (a, b) is at s = s0 + a * cell, n = n0 + b * cell. ``centre_n`` is the true centerline's
    offset across the miter at each row. ``removed`` marks cells the tool has cleaned.
    """

    s0: float
    n0: float
    cell: float
    height: NDArray[np.float32]
    centre_n: NDArray[np.float64]
    removed: NDArray[np.bool_]
    wall_half_width: float = 0.0015  # the bead down the outer walls' vertical corner edge

    @property
    def present(self) -> NDArray[np.bool_]:
        out: NDArray[np.bool_] = (self.height > FLASH_THRESHOLD_M) & ~self.removed
        return out

    def visible_height(self) -> NDArray[np.float32]:
        h = self.height.copy()
        h[self.removed] = 0.0
        return h


@dataclass
class Corner:
    """One mitered corner in frame-local coordinates."""

    index: int
    outer_local: Array  # (2,)
    inner_local: Array  # (2,)
    direction_local: Array  # (2,) unit, outer -> inner along the miter
    normal_local: Array  # (2,) unit, direction rotated +90 degrees
    length: float  # miter length on the top face (profile_width * sqrt 2)
    flash: Flash | None = None
    weld_line_width: float = 0.0003  # the thin joint line that stays after cleaning

    def to_corner(self, xy_local: ArrayLike) -> Array:
        """Frame-local xy (*, 2) to corner coordinates (s, n)."""
        d = np.asarray(xy_local, dtype=np.float64) - self.outer_local
        return np.stack([d @ self.direction_local, d @ self.normal_local], axis=-1)

    def from_corner(self, sn: ArrayLike) -> Array:
        p = np.asarray(sn, dtype=np.float64)
        out: Array = (
            self.outer_local + p[..., :1] * self.direction_local + p[..., 1:2] * self.normal_local
        )
        return out


@dataclass
class CornerTruth:
    """What a perfect locator and segmenter would report for one corner (base frame, metres)."""

    index: int
    outer_vertex_base: Array  # (3,) outer vertex of the top face, z = profile_height
    inner_vertex_base: Array  # (3,)
    seam_direction_base: Array  # (2,) unit, from the outer corner into the frame
    seam_centerline_base: Array  # (N, 3) true centerline of the flash strip on the top face
    flash_present: bool
    flash_area_m2: float


@dataclass
class TableItem:
    """A flat thing drawn on the table (base xy): a line, a filled polygon, or a ruler."""

    kind: str  # "line" | "polygon" | "ruler"
    points: Array  # line: (2, 2) end points; polygon: (K, 2); ruler: (4, 2) its outline
    width: float = 0.0  # line width (m)
    colour: tuple[float, float, float] = (0.0, 0.0, 0.0)  # linear BGR
    tick_m: float = 0.001  # ruler tick spacing


@dataclass
class Box:
    """A box lying on the table (a profile offcut, a tool case): its base-frame footprint
    centre, yaw about z, size (length along its x, width, height) and colour (linear BGR)."""

    centre_xy: Array
    yaw: float
    size: tuple[float, float, float]
    colour: tuple[float, float, float]


@dataclass
class Table:
    style: str  # "plain" | "cluttered"
    colour: tuple[float, float, float]
    texture_amplitude: float  # low-frequency albedo variation
    grain_m: float  # scale of the fine mottling
    seed: int  # drives the procedural mottling deterministically
    items: list[TableItem] = field(default_factory=list)
    gloss: float = 0.05
    boxes: list[Box] = field(default_factory=list)  # solid things with height (cluttered)


@dataclass
class Light:
    position_base: Array  # (3,)
    intensity: float  # irradiance on the top face straight below the light, relative
    size: float = 0.08  # diameter (m): sets the width of the shadows' penumbra


@dataclass
class FrameScene:
    """A window frame on a table. All lengths in metres, base frame has the table at z = 0."""

    profile_width: float
    profile_height: float
    outer_size: tuple[float, float]  # (W, H) along frame-local x and y
    base_from_frame: Array  # 4x4, rotation about z only, translation z = 0
    colour: str  # key of COLOURS
    table: Table
    corners: list[Corner]
    grooves: list[tuple[float, float, float]] = field(default_factory=list)
    # (offset from the outer edge, width, depth) of each groove on the top face
    levels: list[Level] = field(default_factory=list)  # extra lower rings inside the top face
    edge_bevel: float = 0.0  # rounded outer/inner top edges (shading only), metres
    lights: list[Light] = field(default_factory=list)
    ambient: float = 0.25
    gloss: float = 0.15  # specular strength of the profile
    target_corner: int = 0
    seed: int = 0
    wall_lines: list[float] = field(default_factory=list)  # heights of lines on the outer walls
    flash_mix: float = 0.1  # how much the flash colour leans to the profile colour (0..1)
    colour_gain: tuple[float, float, float] = (1.0, 1.0, 1.0)  # per-channel shade of the colour
    foiled: bool = False  # a grey/anthracite colour foil on a white core (see ``foil``)
    inner_white: bool = False  # foiled profiles: the inner walls (rebate side) left unfoiled
    flash_relief: float = 1.0  # scales the flash's shading slopes (0.3 flat-looking .. 1.5 bold)

    # --- derived ---------------------------------------------------------------------------

    @property
    def foil(self) -> bool:
        """Foiled on a white core (wood decors always; grey/anthracite when ``foiled``): the
        flash, the weld line and knife traces show the white core."""
        return self.colour in FOILS or self.foiled

    @property
    def wood(self) -> bool:
        """A wood-grain decor foil."""
        return self.colour in FOILS

    @property
    def albedo(self) -> tuple[float, float, float]:
        c = np.clip(np.asarray(COLOURS[self.colour]) * np.asarray(self.colour_gain), 0, 1)
        return (float(c[0]), float(c[1]), float(c[2]))

    @property
    def flash_colour(self) -> tuple[float, float, float]:
        """Foiled profiles show the white core where the flash is; solid ones their own colour,
        a little lighter (the melt is matt and rough)."""
        a = np.asarray(self.albedo)
        if self.foil:
            # the white core, a little of the foil's colour smeared into it
            c = np.asarray(WHITE_CORE) * (1 - self.flash_mix) + a * self.flash_mix
        else:
            c = a * 1.04 + 0.03 - 0.1 * self.flash_mix
        return tuple(float(x) for x in np.clip(c, 0, 1))  # type: ignore[return-value]

    @property
    def all_levels(self) -> list[Level]:
        return [Level(0.0, self.profile_width, self.profile_height), *self.levels]

    @property
    def frame_from_base(self) -> Array:
        T = self.base_from_frame
        R = T[:3, :3]
        out = np.eye(4)
        out[:3, :3] = R.T
        out[:3, 3] = -R.T @ T[:3, 3]
        return out

    def local_to_base(self, xyz_local: ArrayLike) -> Array:
        p = np.asarray(xyz_local, dtype=np.float64)
        T = self.base_from_frame
        out: Array = p @ T[:3, :3].T + T[:3, 3]
        return out

    def base_to_local(self, xyz_base: ArrayLike) -> Array:
        p = np.asarray(xyz_base, dtype=np.float64)
        T = self.frame_from_base
        out: Array = p @ T[:3, :3].T + T[:3, 3]
        return out

    def _dir_to_base(self, v_local: ArrayLike) -> Array:
        v = np.asarray(v_local, dtype=np.float64)
        R2 = self.base_from_frame[:2, :2]
        out: Array = v @ R2.T
        return out

    # --- truth -----------------------------------------------------------------------------

    def corner_truth(self, i: int, samples: int = 200) -> CornerTruth:
        c = self.corners[i]
        h = self.profile_height
        outer = self.local_to_base([*c.outer_local, h])
        inner = self.local_to_base([*c.inner_local, h])
        s = np.linspace(0.0, c.length, samples)
        if c.flash is not None:
            rows = (s - c.flash.s0) / c.flash.cell
            n = np.interp(rows, np.arange(c.flash.centre_n.size), c.flash.centre_n)
        else:
            n = np.zeros_like(s)
        xy = c.from_corner(np.stack([s, n], axis=-1))
        line = self.local_to_base(np.column_stack([xy, np.full(samples, h)]))
        area = self.flash_area_m2(i)
        return CornerTruth(
            index=i,
            outer_vertex_base=outer,
            inner_vertex_base=inner,
            seam_direction_base=self._dir_to_base(c.direction_local),
            seam_centerline_base=line,
            flash_present=area > 0.0,
            flash_area_m2=area,
        )

    def flash_area_m2(self, i: int) -> float:
        """Remaining flash area of corner i (m^2, seen from above)."""
        f = self.corners[i].flash
        if f is None:
            return 0.0
        return float(np.count_nonzero(f.present)) * f.cell * f.cell

    # --- cleaning --------------------------------------------------------------------------

    def remove_flash(self, points_base: ArrayLike, radius_m: float) -> float:
        """Erase flash within ``radius_m`` of the tool path (a polyline of tool-tip points).

        Only path segments near the top-face height cut: from ``TOOL_Z_BELOW_M`` below it to
        ``TOOL_Z_ABOVE_M`` above (a tool held higher passes over the flash). Returns the area
        removed by this call (m^2).
        """
        pts = np.asarray(points_base, dtype=np.float64).reshape(-1, 3)
        if pts.shape[0] == 0 or radius_m <= 0:
            return 0.0
        if pts.shape[0] == 1:
            pts = np.vstack([pts, pts])
        local = self.base_to_local(pts)
        dz = local[:, 2] - self.profile_height
        cutting = (dz >= -TOOL_Z_BELOW_M) & (dz <= TOOL_Z_ABOVE_M)
        removed_cells = 0.0
        for c in self.corners:
            f = c.flash
            if f is None:
                continue
            sn = c.to_corner(local[:, :2])
            before = int(np.count_nonzero(f.present))
            _erase_path(f, sn, cutting, radius_m)
            removed_cells += (before - int(np.count_nonzero(f.present))) * f.cell * f.cell
        return float(removed_cells)


def _erase_path(f: Flash, sn: Array, cutting: NDArray[np.bool_], radius: float) -> None:
    """Mark the flash cells within ``radius`` of the cutting segments of a polyline (corner
    coordinates (s, n)) removed.

    Drawn as thick round-capped lines on the flash grid with OpenCV (sub-cell precision via
    fixed-point coordinates): the swept disc of the tool to within half a cell (0.025 mm),
    ~50x faster than a distance test per segment in numpy.
    """
    import cv2

    ns, nn = f.height.shape
    margin = radius + f.cell
    lo_s, hi_s = f.s0 - margin, f.s0 + ns * f.cell + margin
    lo_n, hi_n = f.n0 - margin, f.n0 + nn * f.cell + margin
    seg = cutting[:-1] & cutting[1:]
    a, b = sn[:-1], sn[1:]
    # skip segments whose box misses the grid
    seg &= (np.maximum(a[:, 0], b[:, 0]) > lo_s) & (np.minimum(a[:, 0], b[:, 0]) < hi_s)
    seg &= (np.maximum(a[:, 1], b[:, 1]) > lo_n) & (np.minimum(a[:, 1], b[:, 1]) < hi_n)
    if not np.any(seg):
        return
    shift = 4
    scale = (1 << shift) / f.cell
    # grid cell (row a, col b) has its centre at pixel (x = b, y = a)
    pa = np.round(np.column_stack([a[:, 1] - f.n0, a[:, 0] - f.s0]) * scale).astype(np.int64)
    pb = np.round(np.column_stack([b[:, 1] - f.n0, b[:, 0] - f.s0]) * scale).astype(np.int64)
    thickness = max(1, int(round(2 * radius / f.cell)))
    mask = np.zeros((ns, nn), dtype=np.uint8)
    for k in np.nonzero(seg)[0]:
        cv2.line(mask, tuple(pa[k]), tuple(pb[k]), 1, thickness, cv2.LINE_8, shift)
    f.removed |= mask.astype(bool)


# --- sampling ------------------------------------------------------------------------------


def _smooth_noise(rng: np.random.Generator, x: Array, scales: ArrayLike, amp: float) -> Array:
    """Sum of random sinusoids over x (a cheap 1-D band-limited noise), amplitude ~ amp."""
    out = np.zeros_like(x)
    for scale in np.atleast_1d(np.asarray(scales, dtype=np.float64)):
        phase = rng.uniform(0, 2 * np.pi)
        wl = scale * rng.uniform(0.7, 1.4)
        out += rng.normal(0, 1) * np.sin(2 * np.pi * x / wl + phase)
    norm = np.sqrt(max(len(np.atleast_1d(scales)), 1) / 2)
    result: Array = amp * out / norm
    return result


def make_flash(
    rng: np.random.Generator,
    length: float,
    *,
    width_range: tuple[float, float] = (0.002, 0.005),
    height_range: tuple[float, float] = (0.0003, 0.0012),
    cell: float = FLASH_CELL_M,
) -> Flash:
    """A flash strip along the miter from s = 0 (outer vertex) to s = length (inner vertex).

    Width varies along the seam, the centerline wanders (waviness), blobs bulge out, breaks cut
    gaps, and melt squeezes out beyond the outer vertex (a fin at the corner) and a little past
    the inner vertex.
    """
    width = rng.uniform(*width_range)
    squeeze_out = rng.uniform(0.0005, 0.004)  # how far the fin sticks out past the outer vertex
    squeeze_in = rng.uniform(0.0, 0.0015)
    half_max = width * 0.8 + 0.003
    s0 = -squeeze_out - 0.002
    s1 = length + squeeze_in + 0.002
    n0 = -half_max - 0.002
    rows = int(np.ceil((s1 - s0) / cell)) + 1
    cols = int(np.ceil(2 * (-n0) / cell)) + 1
    s = s0 + np.arange(rows) * cell
    n = n0 + np.arange(cols) * cell

    wav_amp = rng.uniform(0.0, 0.0005)
    centre = _smooth_noise(rng, s, [0.012, 0.03, 0.07], wav_amp)
    centre += _smooth_noise(rng, s, [0.0025, 0.004, 0.006], rng.uniform(0.0, 0.0001))  # ripples
    centre -= np.interp(0.0, s, centre)  # the flash starts at the outer vertex
    half = (
        0.5
        * width
        * (
            1.0
            + _smooth_noise(rng, s, [0.012, 0.03, 0.07], rng.uniform(0.05, 0.3))
            + _smooth_noise(rng, s, [0.002, 0.0035, 0.005], rng.uniform(0.0, 0.06))
        )
    )
    half = np.clip(half, 0.35 * width, None)
    h0 = rng.uniform(*height_range) * (1.0 + _smooth_noise(rng, s, [0.005, 0.02], 0.2))
    h0 = np.clip(h0, 0.15e-3, None)

    # squeeze-out: the strip widens near the outer vertex and continues past it as a fin
    bulge = rng.uniform(0.0, 0.8) * np.exp(-0.5 * (s / rng.uniform(0.0015, 0.005)) ** 2)
    half = half * (1.0 + bulge)
    inside = (s >= -squeeze_out) & (s <= length + squeeze_in)
    taper_out = np.clip((s + squeeze_out) / 0.0008, 0, 1)
    taper_in = np.clip((length + squeeze_in - s) / 0.0008, 0, 1)
    amp = h0 * inside * taper_out * taper_in

    # breaks: short gaps where the melt did not come out
    for _ in range(rng.integers(0, 3) if rng.random() < 0.35 else 0):
        at = rng.uniform(0.15, 0.9) * length
        gap = rng.uniform(0.0008, 0.006)
        # a gap with short tapered ends (the melt thins out before it stops)
        amp = amp * np.clip((np.abs(s - at) - gap / 2) / 0.0006, 0.0, 1.0) ** 0.5

    n32 = n.astype(np.float32)
    d = (n32[None, :] - centre[:, None].astype(np.float32)) / half[:, None].astype(np.float32)
    rough = rng.uniform(0.1, 0.35)
    profile = np.maximum(1.0 - d * d, 0.0) ** np.float32(rng.uniform(0.3, 0.7))
    height = amp[:, None].astype(np.float32) * profile

    # blobs: lumps of melt that stick out sideways (each computed in its own window)
    for _ in range(rng.integers(0, 6)):
        bs = rng.uniform(0.0, length)
        row = min(int((bs - s0) / cell), rows - 1)
        side = rng.choice([-1.0, 1.0])
        bn = centre[row] + side * half[row] * rng.uniform(0.3, 1.1)
        r = rng.uniform(0.0005, 0.0018)
        bh = rng.uniform(0.5, 1.3) * h0.mean()
        a0, a1 = max(int((bs - r - s0) / cell), 0), min(int((bs + r - s0) / cell) + 2, rows)
        b0, b1 = max(int((bn - r - n0) / cell), 0), min(int((bn + r - n0) / cell) + 2, cols)
        if a0 >= a1 or b0 >= b1:
            continue
        q = ((s[a0:a1, None] - bs) ** 2 + (n[None, b0:b1] - bn) ** 2) / (r * r)
        blob = (bh * np.sqrt(np.maximum(1.0 - q, 0.0))).astype(np.float32)
        np.maximum(height[a0:a1, b0:b1], blob, out=height[a0:a1, b0:b1])

    # fine roughness of the melt surface (kept positive only where there is flash)
    grain = rng.normal(0.0, 1.0, size=(rows // 16 + 2, cols // 16 + 2))
    import cv2

    grain = cv2.resize(grain.astype(np.float32), (cols, rows), interpolation=cv2.INTER_CUBIC)
    height *= 1.0 + np.float32(rough * 0.2) * grain
    height[height < FLASH_THRESHOLD_M * 0.5] = 0.0
    return Flash(
        s0=float(s0),
        n0=float(n0),
        cell=cell,
        height=height.astype(np.float32),
        centre_n=centre,
        removed=np.zeros(height.shape, dtype=bool),
        wall_half_width=float(np.interp(0.0, s, half)) * 0.8,
    )


def make_corners(outer_size: tuple[float, float], profile_width: float) -> list[Corner]:
    W, H = outer_size
    pw = profile_width
    outers = [(0.0, 0.0), (W, 0.0), (W, H), (0.0, H)]
    inners = [(pw, pw), (W - pw, pw), (W - pw, H - pw), (pw, H - pw)]
    corners = []
    for i, (o, q) in enumerate(zip(outers, inners, strict=True)):
        o_, q_ = np.asarray(o), np.asarray(q)
        d = (q_ - o_) / np.linalg.norm(q_ - o_)
        corners.append(
            Corner(
                index=i,
                outer_local=o_,
                inner_local=q_,
                direction_local=d,
                normal_local=np.array([-d[1], d[0]]),
                length=float(np.linalg.norm(q_ - o_)),
            )
        )
    return corners


def _triple(v: ArrayLike) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=np.float64).ravel()
    return (float(a[0]), float(a[1]), float(a[2]))


def _rz(theta: float, t: ArrayLike) -> Array:
    c, s = np.cos(theta), np.sin(theta)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = np.asarray(t, dtype=np.float64)[:2]
    return T


def _sample_table(rng: np.random.Generator, cluttered: bool, centre: Array) -> Table:
    kind = rng.choice(["light", "mid", "dark", "wood", "steel"])
    tint = rng.uniform(0.9, 1.1, 3)  # mostly grey surfaces with a slight tint
    base = {
        "light": rng.uniform(0.55, 0.85) * tint,
        "mid": rng.uniform(0.25, 0.5) * tint,
        "dark": rng.uniform(0.05, 0.18) * tint,
        "wood": np.array([0.25, 0.42, 0.6]) * rng.uniform(0.6, 1.2),
        "steel": np.full(3, rng.uniform(0.3, 0.55)) * rng.uniform(0.95, 1.05, 3),
    }[str(kind)]
    table = Table(
        style="cluttered" if cluttered else "plain",
        colour=tuple(float(x) for x in np.clip(base, 0, 1)),  # type: ignore[arg-type]
        texture_amplitude=float(rng.uniform(0.02, 0.12)),
        grain_m=float(rng.uniform(0.002, 0.02)),
        seed=int(rng.integers(0, 2**31 - 1)),
        gloss=float(rng.uniform(0.0, 0.15)),
    )
    if not cluttered:
        return table

    def colour(dark: bool | None = None) -> tuple[float, float, float]:
        if dark is None:
            dark = bool(rng.random() < 0.5)
        level = rng.uniform(0.02, 0.2) if dark else rng.uniform(0.4, 0.95)
        spread = (0.75, 1.25) if rng.random() < 0.3 else (0.93, 1.07)  # some coloured things
        v = np.clip(level * rng.uniform(*spread, 3), 0.0, 1.0)
        return (float(v[0]), float(v[1]), float(v[2]))

    span = 1.2
    # slots / panel seams: long parallel lines across the whole table
    ang = rng.uniform(0, np.pi)
    d = np.array([np.cos(ang), np.sin(ang)])
    nrm = np.array([-d[1], d[0]])
    pitch = rng.uniform(0.05, 0.2)
    for k in range(-int(span / pitch), int(span / pitch) + 1):
        if rng.random() < 0.3:
            continue
        p = centre + nrm * (k * pitch + rng.uniform(-0.003, 0.003))
        table.items.append(
            TableItem(
                "line",
                np.array([p - d * span, p + d * span]),
                width=float(rng.uniform(0.0008, 0.012)),
                colour=colour(True),
            )
        )
    # scratches: short thin lines in any direction
    for _ in range(rng.integers(10, 40)):
        p = centre + rng.uniform(-0.5, 0.5, 2)
        a = rng.uniform(0, np.pi)
        ln = rng.uniform(0.02, 0.3)
        dd = np.array([np.cos(a), np.sin(a)]) * ln / 2
        table.items.append(
            TableItem(
                "line",
                np.array([p - dd, p + dd]),
                width=float(rng.uniform(0.0002, 0.0012)),
                colour=colour(),
            )
        )
    # other objects' straight edges: sheets, boards, offcuts lying flat
    for _ in range(rng.integers(1, 6)):
        p = centre + rng.uniform(-0.45, 0.45, 2)
        a = rng.uniform(0, np.pi)
        w, h = rng.uniform(0.03, 0.4, 2)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        box = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2 @ R.T + p
        table.items.append(TableItem("polygon", box, colour=colour()))
    # rulers: a strip with tick marks
    for _ in range(rng.integers(0, 3)):
        p = centre + rng.uniform(-0.4, 0.4, 2)
        a = rng.uniform(0, np.pi)
        ln, wd = rng.uniform(0.3, 1.0), rng.uniform(0.02, 0.04)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        box = np.array([[-ln, -wd], [ln, -wd], [ln, wd], [-ln, wd]]) / 2 @ R.T + p
        table.items.append(
            TableItem(
                "ruler",
                box,
                colour=colour(False) if rng.random() < 0.7 else (0.1, 0.55, 0.75),
                tick_m=0.001,
            )
        )
    return table


def sample_scene(
    rng: np.random.Generator,
    *,
    cluttered: bool | None = None,
    clean: bool = False,
    **ranges: Any,
) -> FrameScene:
    """Draw a frame scene.

    Keyword ranges (each a (lo, hi) tuple unless noted) override the defaults:
    ``profile_width`` (0.06, 0.12), ``profile_height`` (0.079, 0.0866), ``outer_side``
    (0.5, 1.6), ``flash_width`` (0.002, 0.005), ``flash_height`` (0.0003, 0.0012),
    ``target_xy`` (x, y) the centre of the square the target corner is placed in
    (STATION_TARGET_XY), ``target_square`` its side (TARGET_SQUARE_M), ``orientation_jitter``
    (rad, 25 degrees), ``colour`` (a COLOURS key or None), ``target_corner`` (0-3 or None),
    ``step_probability`` (0.3) for a lower ledge inside the top face.

    The target corner's diagonal (its seam direction) points at 45 + k * 90 degrees in the base
    frame, k random, plus the jitter.
    """
    r = dict(
        profile_width=(0.06, 0.12),
        profile_height=(0.079, 0.0866),
        outer_side=(0.5, 1.6),
        flash_width=(0.002, 0.005),
        flash_height=(0.0003, 0.0012),
        target_xy=STATION_TARGET_XY,
        target_square=TARGET_SQUARE_M,
        orientation_jitter=np.deg2rad(25.0),
        colour=None,
        target_corner=None,
        step_probability=0.3,
    )
    unknown = set(ranges) - set(r)
    if unknown:
        raise TypeError(f"sample_scene: unknown range(s) {sorted(unknown)}; known: {sorted(r)}")
    r.update(ranges)
    seed = int(rng.integers(0, 2**31 - 1))
    if cluttered is None:
        cluttered = bool(rng.random() < 0.5)
    pw = float(rng.uniform(*r["profile_width"]))
    ph = float(rng.uniform(*r["profile_height"]))
    W = float(rng.uniform(*r["outer_side"]))
    H = float(rng.uniform(*r["outer_side"]))
    W, H = max(W, 2.5 * pw + 0.2), max(H, 2.5 * pw + 0.2)
    colour = r["colour"]
    if colour is None:
        names = list(COLOURS)
        weights = np.array([3, 2, 2, 2, 1, 1, 1, 1], dtype=float)
        colour = str(rng.choice(names, p=weights / weights.sum()))
    corners = make_corners((W, H), pw)
    target = r["target_corner"]
    target = int(rng.integers(0, 4)) if target is None else int(target)
    k = int(rng.integers(0, 4))
    want = np.pi / 4 + k * np.pi / 2 + rng.uniform(-1, 1) * float(r["orientation_jitter"])
    d = corners[target].direction_local
    theta = want - float(np.arctan2(d[1], d[0]))
    half = float(r["target_square"]) / 2
    target_xy = np.asarray(r["target_xy"], dtype=np.float64) + rng.uniform(-half, half, 2)
    Rm = _rz(theta, (0, 0))[:2, :2]
    t = target_xy - Rm @ corners[target].outer_local
    base_from_frame = _rz(theta, t)

    # grooves on the top face: parallel to the edges, mitered at the corners
    grooves: list[tuple[float, float, float]] = []
    for _ in range(rng.integers(0, 4)):
        off = rng.uniform(0.08, 0.92) * pw
        if all(abs(off - g[0]) > 0.006 for g in grooves):
            grooves.append((off, float(rng.uniform(0.0005, 0.002)), float(rng.uniform(3e-4, 2e-3))))
    levels: list[Level] = []
    if rng.random() < float(r["step_probability"]):
        levels.append(
            Level(pw, pw + float(rng.uniform(0.008, 0.03)), ph - float(rng.uniform(0.01, 0.04)))
        )

    if not clean:
        for c in corners:
            c.flash = make_flash(
                rng, c.length, width_range=r["flash_width"], height_range=r["flash_height"]
            )
    for c in corners:
        c.weld_line_width = float(rng.uniform(0.0001, 0.0008))

    centre = np.asarray(r["target_xy"], dtype=np.float64)
    table = _sample_table(rng, cluttered, centre)
    lights = []
    for _ in range(rng.integers(1, 3)):
        pos = np.array(
            [*(centre + rng.uniform(-1.2, 1.2, 2)), rng.uniform(1.2, 2.6)], dtype=np.float64
        )
        lights.append(Light(pos, float(rng.uniform(0.5, 1.0)), float(rng.uniform(0.02, 0.4))))
    scene = FrameScene(
        profile_width=pw,
        profile_height=ph,
        outer_size=(W, H),
        base_from_frame=base_from_frame,
        colour=colour,
        table=table,
        corners=corners,
        grooves=sorted(grooves),
        levels=levels,
        edge_bevel=float(rng.uniform(0.0, 0.0008)) if rng.random() < 0.5 else 0.0,
        lights=lights,
        ambient=float(rng.uniform(0.15, 0.45)),
        gloss=float(rng.uniform(0.02, 0.3)),
        target_corner=target,
        seed=seed,
        wall_lines=[float(ph * f) for f in rng.uniform(0.2, 0.9, rng.integers(0, 3))],
        flash_mix=float(rng.uniform(0.0, 0.35)),
        colour_gain=_triple(rng.uniform(0.96, 1.04, 3) * rng.uniform(0.9, 1.08)),
        # grey and anthracite windows are mostly foiled; mass-coloured ones flash in colour
        foiled=bool(rng.random() < {"grey": 0.5, "anthracite": 0.85}.get(colour, 0.0)),
        inner_white=bool(rng.random() < 0.4),
        flash_relief=float(rng.uniform(0.3, 1.5)),
    )
    if cluttered and rng.random() < 0.6:
        _add_boxes(rng, scene, centre)
    return scene


def _add_boxes(rng: np.random.Generator, scene: FrameScene, centre: Array) -> None:
    """1-2 boxes near the work area that do not touch the frame: offcuts of the same profile
    (the nastiest distractor: same colour, same height, straight edges) or other objects."""
    W, H = scene.outer_size
    inner = max(lev.hi for lev in scene.all_levels)
    for _ in range(int(rng.integers(1, 3))):
        for _try in range(12):
            offcut = rng.random() < 0.5
            if offcut:
                size = (
                    float(rng.uniform(0.1, 0.5)),
                    scene.profile_width * float(rng.uniform(0.9, 1.1)),
                    scene.profile_height * float(rng.uniform(0.95, 1.05)),
                )
                colour = scene.albedo
            else:
                size = (
                    float(rng.uniform(0.05, 0.3)),
                    float(rng.uniform(0.03, 0.2)),
                    float(rng.uniform(0.005, 0.12)),
                )
                v = rng.uniform(0.05, 0.9) * rng.uniform(0.8, 1.2, 3)
                colour = _triple(np.clip(v, 0, 1))
            c_xy = centre + rng.uniform(-0.45, 0.45, 2)
            yaw = float(rng.uniform(0, np.pi))
            # outline points of the footprint, tested against the frame's ring
            u = np.linspace(-0.5, 0.5, 7)
            U, V = np.meshgrid(u * size[0], u * size[1])
            cy, sy = np.cos(yaw), np.sin(yaw)
            pts = np.column_stack(
                [U.ravel() * cy - V.ravel() * sy, U.ravel() * sy + V.ravel() * cy]
            )
            local = scene.base_to_local(np.column_stack([pts + c_xy, np.zeros(len(pts))]))
            cr = np.minimum(
                np.minimum(local[:, 0], W - local[:, 0]), np.minimum(local[:, 1], H - local[:, 1])
            )
            if np.all(cr < -0.01) or np.all(cr > inner + 0.01):
                scene.table.boxes.append(Box(c_xy, yaw, size, colour))
                break
