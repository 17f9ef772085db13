"""A second, independent wrist-camera renderer: a proxy for the hidden set of issue 3.

Written from the physical description of the hidden set, not from ``render.py``/``scene.py``
(nothing is imported from them), so a model that only learnt our renderer's quirks scores
lower here. The scene is drawn directly in the image plane (orthographic, top-down):

* a mitred PVC frame corner: two bars of width W meeting on the 45-degree miter line, rotated
  by any angle and mirrored at random; each pixel gets bar coordinates (a, b) from the outer
  corner, so ``across = min(a, b)`` is the distance from the outer edge and ``along = max(a, b)``
  runs along the bar (wood grain and grooves follow the bars and turn at the miter);
* foils white / cream / light grey / anthracite / wood, grooves and rounded edges, a table
  beyond the profile edges with the profile's soft shadow;
* the weld flash along the miter: a rounded bead 2-5 mm wide, its width and centre varying
  smoothly (waviness up to 0.4 mm, wavelengths 10-60 mm), sometimes a short break, a few blobs,
  a squeeze-out widening at the outer corner; lit with a diffuse + glossy term and a soft shadow
  on the foil beside it (``styles`` adds two other looks for training: a flat strip of one
  colour, and a strip brightest along its middle);
* about 15 % cleaned negatives: no flash, a faint straight weld line and sometimes the straight
  edges of a knife-trace band;
* a brightness gradient, vignetting, slight defocus, sensor noise; JPEG 70-95 for most images.

The flash's coverage is computed analytically per pixel; the annotation is exactly the pixels
of coverage >= 0.5 (written as RLE, as DESIGN.md asks of synthetic masks), and the image is
composited with that same coverage. Layout and fields as ``wrist_set.py`` (COCO, category
``seam``; per annotation ``centerline_px`` and ``mm_per_px``; per image ``seam_line_px``), so
``models.seam.data.load_dataset`` reads it unchanged.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from app.errors import InputError
from app.io_utils import write_json
from datasets.synthetic.coco_out import seam_annotation, set_root, write_encoded

Wave = Callable[[Any], Any]
WIDTH, HEIGHT = 640, 480
NEGATIVE_FRACTION = 0.15
JPEG_FRACTION = 0.85
# RGB, 0..1. Flash is the PVC core (white-ish) showing through the foil.
FOILS: dict[str, tuple[float, float, float]] = {
    "white": (0.93, 0.93, 0.91),
    "cream": (0.90, 0.86, 0.75),
    "grey": (0.74, 0.75, 0.74),
    "anthracite": (0.24, 0.25, 0.27),
    "wood": (0.55, 0.36, 0.20),
}
TABLES = ((0.55, 0.56, 0.58), (0.22, 0.22, 0.24), (0.40, 0.33, 0.26), (0.28, 0.38, 0.33))


def _waves(rng: np.random.Generator, amp: float, lam: tuple[float, float]) -> Wave:
    """A smooth random function of t (mm): two sines of random wavelength, peak <= amp."""
    share = rng.uniform(0.3, 0.7)
    parts = [
        (amp * f, 2 * np.pi / rng.uniform(*lam), rng.uniform(0, 2 * np.pi))
        for f in (share, 1 - share)
    ]
    return lambda t: sum(a * np.sin(k * t + ph) for a, k, ph in parts)


def _smooth_noise(rng: np.random.Generator, sigma_px: float, shape: tuple[int, int]) -> Any:
    """Zero-mean, unit-std blurred Gaussian noise (texture at the scale of ``sigma_px``)."""
    n = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), sigma_px)
    return n / max(float(n.std()), 1e-6)


def _foil(rng: np.random.Generator, name: str, along: Any, across: Any, bar_b: Any) -> Any:
    """Foil colour HxWx3 from bar coordinates (mm); wood grain runs along each bar."""
    base = np.array(FOILS[name]) * rng.uniform(0.92, 1.05)
    shape = along.shape
    if name != "wood":
        grain = 0.015 * _smooth_noise(rng, 0.8, shape)  # embossed foil texture
        return base * (1 + grain)[..., None]
    base = base * rng.uniform(0.6, 1.35)  # light oak ... dark walnut
    period = rng.uniform(0.8, 2.5)
    phase = np.where(bar_b, rng.uniform(0, 10), 0.0)  # the two bars' grain does not line up
    warp = _waves(rng, rng.uniform(0.5, 2.0), (15, 80))(along + 3 * phase)
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * (across + warp + phase) / period)
    figure = 0.5 + 0.5 * np.sin(2 * np.pi * (across + 0.3 * warp) / rng.uniform(6, 20))
    dark = rng.uniform(0.15, 0.35) * rings**3 + 0.1 * figure
    return base * (1 - dark + 0.02 * _smooth_noise(rng, 0.7, shape))[..., None]


FLASH_STYLES = ("bead", "flat", "ridge")


def _style_colour(rng: np.random.Generator, foil: str) -> np.ndarray:
    """Flash colour for the ``flat`` and ``ridge`` styles: the white, cream or grey core, or the
    foil's own colour a little lighter or darker."""
    pick = int(rng.integers(4))
    if pick == 0:
        return np.array([0.95, 0.94, 0.90]) * rng.uniform(0.85, 1.05)
    if pick == 1:
        cream_or_grey = ((0.90, 0.86, 0.72), (0.70, 0.71, 0.70))[int(rng.integers(2))]
        return np.array(cream_or_grey) * rng.uniform(0.9, 1.05)
    gain = rng.uniform(1.1, 1.5) if pick == 2 else rng.uniform(0.6, 0.88)
    return np.clip(np.array(FOILS[foil]) * gain, 0.03, 1.0)


def alt_sample(
    seed: int, index: int, styles: tuple[str, ...] = ("bead",)
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Image ``index`` of set ``seed``: (BGR uint8 HxWx3, bool mask HxW, per-image record).

    ``styles``: the flash's looks to draw from, one per image: ``bead`` a rounded, glossy bead
    lit by the key light (the default, and the only look of the bench sets); ``flat`` a strip of
    one colour with a faint texture, crisp or soft edges and sometimes a shadow; ``ridge`` a strip
    brightest along its middle. Why: the stage-6 model, trained on beads, missed most plain
    strips of paint on the held-out renderer (bench segment_heldout). No training recipe uses
    them yet: 55 minutes on 600 styled images learnt these looks and not plain strips in general
    (the trial of 2026-12-20 in issue 3's notes)."""
    for st in styles:
        if st not in FLASH_STYLES:
            raise InputError(f"styles: expected some of {FLASH_STYLES}, got {st!r}")
    rng = np.random.default_rng([seed, index, 0xA17])
    # the style's draws come from their own stream, so a bead-only set is the same as before
    srng = np.random.default_rng([seed, index, 0x57E])
    style = styles[int(srng.integers(len(styles)))]
    s = rng.uniform(3.2, 4.8)  # px per mm
    W = rng.uniform(55, 100)  # profile width, mm
    L = W * np.sqrt(2)  # miter length, outer to inner corner
    negative = bool(rng.random() < NEGATIVE_FRACTION)
    foil = str(rng.choice(list(FOILS)))
    theta = rng.uniform(0, 2 * np.pi)
    m = np.array([np.cos(theta), np.sin(theta)])  # miter direction, outer -> inner corner
    mp = np.array([-m[1], m[0]]) * rng.choice([-1.0, 1.0])  # across the seam (random hand)
    u_dir, v_dir = (m + mp) / np.sqrt(2), (m - mp) / np.sqrt(2)  # the two bars' directions
    # the camera looks at a point of the seam between the outer corner and its middle
    centre = np.array([WIDTH / 2, HEIGHT / 2]) + rng.uniform(-50, 50, 2)
    corner = centre - m * rng.uniform(0.2, 0.5) * L * s
    uu, vv = np.meshgrid(np.arange(WIDTH, dtype=np.float64), np.arange(HEIGHT, dtype=np.float64))
    p = np.stack([uu - corner[0], vv - corner[1]], -1) / s  # mm from the outer corner
    a, b = p @ u_dir, p @ v_dir
    t, n = p @ m, p @ mp  # along and across the miter
    across, along, bar_b = np.minimum(a, b), np.maximum(a, b), b > a

    # --- profile top face: foil, rounded outer/inner edges, grooves, slight face steps
    img = _foil(rng, foil, along, across, bar_b)
    shade = np.ones_like(a)
    edge = rng.uniform(0.6, 1.6)
    shade *= 1 - rng.uniform(0.15, 0.35) * np.exp(-np.minimum(across, W - across) / edge)
    for c in np.sort(rng.uniform(6, W - 6, int(rng.integers(1, 4)))):
        wg = rng.uniform(0.25, 0.7)
        shade *= 1 - rng.uniform(0.25, 0.5) * np.exp(-(((across - c) / wg) ** 2))
        shade *= 1 + 0.08 * np.exp(-(((across - c - 1.2 * wg) / (0.5 * wg)) ** 2))
        shade *= np.where(across > c, rng.uniform(0.96, 1.04), 1.0)
    shade *= np.where(bar_b, rng.uniform(0.96, 1.04), 1.0)  # bars catch the light differently
    # weld line along the whole miter (visible in breaks and on cleaned corners)
    line_w, line_k = rng.uniform(0.12, 0.35), rng.uniform(0.08, 0.3)
    shade *= 1 - line_k * np.exp(-((n / line_w) ** 2)) * (t > 0) * (t < L)
    knife = negative and bool(rng.random() < 0.5)
    if knife:  # a cleaned corner: a straight band with crisp edges where the knife ran
        hw, off = rng.uniform(1.5, 3.0), rng.uniform(-0.4, 0.4)
        band = np.abs(n - off) < hw
        shade *= np.where(band, rng.uniform(0.95, 1.06), 1.0)
        shade *= 1 - 0.12 * np.exp(-(((np.abs(n - off) - hw) / 0.12) ** 2))
    light = rng.uniform(-1, 1, 2)  # light direction in the image plane (tilt of the key light)

    # --- flash: per-pixel coverage of a wavy, varying-width strip + blobs
    cov = np.zeros_like(a)
    half_mm = 0.0
    wave: Wave = lambda x: 0.0 * x  # noqa: E731  (the flash's centre offset, mm; 0 = miter)
    if not negative:
        w0 = rng.uniform(2.0, 5.0)
        half_mm = w0 / 2
        t0, t1 = -rng.uniform(0, 1.5), L + rng.uniform(-1.0, 1.0)
        wave = _waves(rng, rng.uniform(0.05, 0.4), (10, 60))
        var = _waves(rng, 0.22, (8, 40))(t)
        rough_l, rough_r = (_waves(rng, 0.06, (1.0, 3.0))(t) for _ in range(2))
        squeeze = 1 + rng.uniform(0.3, 1.2) * np.exp(-np.maximum(t, 0) / rng.uniform(2, 6))
        h = np.clip(half_mm * (1 + var), 0.9, 2.6) * squeeze
        ends = np.clip(np.minimum(t - t0, t1 - t) / half_mm, 0, 1)  # rounded caps
        h = h * np.sqrt(1 - (1 - ends) ** 2)
        if rng.random() < 0.3:  # a short break
            tb, g = rng.uniform(0.3, 0.8) * L, rng.uniform(1.5, 5.0)
            h = h * np.clip((np.abs(t - tb) - g / 2) / 0.8, 0, 1)
        d = n - wave(t)
        hl, hr = h * (1 + rough_l), h * (1 + rough_r)
        cov = np.clip(np.minimum(d + hl, hr - d) * s + 0.5, 0, 1)  # signed distance -> coverage
        r = np.clip(d / np.where(d < 0, hl, hr).clip(1e-3), -1, 1)
        for _ in range(int(rng.integers(0, 5))):  # blobs of squeezed-out melt
            bt, br = rng.uniform(0, L), half_mm * rng.uniform(1.0, 1.8)
            bn = rng.uniform(-0.6, 0.6) * half_mm + wave(bt)
            rb = np.hypot((t - bt) / (br * rng.uniform(1, 2)), (n - bn) / br)
            cov = np.maximum(cov, np.clip((1 - rb) * br * s + 0.5, 0, 1))
            r = np.where(rb < 1, np.clip((n - bn) / br, -1, 1), r)
        # shading of a rounded bead: Lambert + Blinn gloss, light tilt across the seam
        lx = float(light @ mp)
        nz = np.sqrt(1 - r**2) + 0.3
        diffuse = (lx * r + nz) / np.sqrt(lx**2 + 1) / np.sqrt(r**2 + nz**2)
        dark_foil = foil in ("anthracite", "wood")
        gloss = rng.uniform(0.15, 0.45) if dark_foil else rng.uniform(0.03, 0.15)
        spec = gloss * np.clip(diffuse, 0, 1) ** rng.uniform(20, 60)
        core = np.array([0.95, 0.94, 0.90]) * rng.uniform(0.9, 1.02)
        if not dark_foil:  # on a light foil: a shade close to the foil's own
            core = np.array(FOILS[foil]) * rng.uniform(0.97, 1.08) + rng.uniform(-0.03, 0.03, 3)
        tex = 1 + 0.05 * _smooth_noise(rng, 1.2, a.shape)
        flash = core * (0.7 + 0.35 * diffuse * tex)[..., None] + spec[..., None]
        shadow_k = rng.uniform(0.08, 0.3)
        if style != "bead":
            colour = _style_colour(srng, foil)
            tex = 1 + srng.uniform(0.0, 0.05) * _smooth_noise(srng, srng.uniform(0.7, 2.0), a.shape)
            if style == "flat":
                across_k = 1 + srng.uniform(-0.12, 0.12) * r  # a faint tilt of the light
            else:
                across_k = 0.75 + srng.uniform(0.2, 0.45) * (1 - r**2) ** srng.uniform(1, 3)
            flash = colour * (across_k * tex)[..., None]
            if srng.random() < 0.5:  # soft edges: the coverage blurred over a pixel or two
                cov_img = cv2.GaussianBlur(cov.astype(np.float32), (0, 0), srng.uniform(0.7, 1.8))
            else:
                cov_img = cov
            shadow_k = srng.uniform(0.0, 0.3) * float(srng.random() < 0.5)
        # soft shadow cast on the foil on the side away from the light
        side = -np.sign(lx) if lx != 0 else 1.0
        out_d = side * d - np.where(side > 0, hr, hl)
        shade *= 1 - shadow_k * np.exp(-np.clip(out_d, 0, None) / 0.5) * (out_d > 0)
    mask = cov >= 0.5

    # --- table beyond the profile, with the profile's soft shadow
    inside = (
        np.clip(a * s + 0.5, 0, 1)
        * np.clip(b * s + 0.5, 0, 1)
        * np.clip((W - across) * s + 0.5, 0, 1)
    )
    table = np.array(TABLES[int(rng.integers(len(TABLES)))]) * rng.uniform(0.8, 1.15)
    table = table * (1 + 0.04 * _smooth_noise(rng, 6.0, a.shape))[..., None]
    sh = rng.uniform(4, 15) * s
    M = np.float32([[1, 0, light[0] * -sh], [0, 1, light[1] * -sh]])
    cast = cv2.GaussianBlur(
        cv2.warpAffine(inside.astype(np.float32), M, (WIDTH, HEIGHT)), (0, 0), sh / 2
    )
    table = table * (1 - rng.uniform(0.2, 0.5) * cast)[..., None]
    img = img * shade[..., None]
    if not negative:
        c = cov if style == "bead" else cov_img
        img = img * (1 - c[..., None]) + flash * c[..., None]
    img = img * inside[..., None] + table * (1 - inside[..., None])

    # --- camera: gradient, vignetting, defocus, noise
    g = (uu - WIDTH / 2) * light[0] + (vv - HEIGHT / 2) * light[1]
    gain = rng.uniform(0.75, 1.15) * (1 + rng.uniform(0.1, 0.35) * g / WIDTH)
    gain *= 1 - rng.uniform(0.1, 0.3) * (((uu - WIDTH / 2) ** 2 + (vv - HEIGHT / 2) ** 2) / 400**2)
    img = img * gain[..., None]
    img = img / max(1.0, float(np.percentile(img, 99.5)) / 0.94)  # auto-exposure: no clipping
    img = (img * 255.0).astype(np.float32)
    img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.3, 0.9))
    img = img + rng.normal(0, rng.uniform(1.0, 4.0), img.shape)
    bgr = np.clip(img[..., ::-1], 0, 255).astype(np.uint8)

    # --- truth: the flash's centerline (or the bare miter line) in pixels, inside the image
    tt = np.arange(0.0, L, 0.5)
    uv = corner + (tt[:, None] * m + np.asarray(wave(tt))[:, None] * mp) * s
    ok = (uv[:, 0] >= 0) & (uv[:, 0] <= WIDTH - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= HEIGHT - 1)
    record = {
        "negative": negative or int(mask.sum()) < 30,
        "colour": foil,
        "mm_per_px": 1.0 / s,
        "flash_width_mm": 2 * half_mm,
        "knife_trace": knife,
        "flash_style": style,
        "jpeg_quality": int(rng.integers(70, 96)) if rng.random() < JPEG_FRACTION else None,
        "centerline_px": uv[ok].tolist(),
    }
    return bgr, mask, record


def write_alt_wrist_set(
    out: str | os.PathLike[str], n: int, seed: int, styles: tuple[str, ...] = ("bead",)
) -> Path:
    """Write ``n`` alt-renderer close-ups as a COCO set under ``out``; returns the annotations
    file's path. Image k depends only on (seed, k, styles); see ``alt_sample`` for ``styles``."""
    root = set_root(out, n)
    images: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    for k in range(n):
        bgr, mask, rec = alt_sample(seed, k, styles)
        q = rec["jpeg_quality"]
        name = f"{k:06d}.jpg" if q else f"{k:06d}.png"
        params = [cv2.IMWRITE_JPEG_QUALITY, q] if q else [cv2.IMWRITE_PNG_COMPRESSION, 3]
        write_encoded(root / "images" / name, bgr, params)
        images.append(
            {
                "id": k + 1,
                "file_name": name,
                "width": WIDTH,
                "height": HEIGHT,
                **{
                    key: rec[key]
                    for key in ("mm_per_px", "negative", "colour", "knife_trace", "flash_style")
                },
                "flash_width_mm": rec["flash_width_mm"],
                "jpeg_quality": q,
                "seam_line_px": rec["centerline_px"],
            }
        )
        if rec["negative"]:
            continue
        annotations.append(
            seam_annotation(
                len(annotations) + 1, k + 1, mask, rec["centerline_px"], rec["mm_per_px"]
            )
        )
    coco = {
        "info": {
            "description": "independent alt wrist renderer",
            "seed": seed,
            "generator": "datasets.synthetic.alt_wrist",
            "flash_styles": list(styles),
        },
        "images": images,
        "annotations": annotations,
        "categories": [{"id": 1, "name": "seam", "supercategory": "weld"}],
    }
    return write_json(root / "annotations.json", coco)
