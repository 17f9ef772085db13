"""Augmentations for seam images: geometry (any rotation, flips, scale, shift) and appearance.

The appearance side is deliberately heavy — colour gains, hue, grey, inversion, gamma, shading
gradients, blur, noise and JPEG — because the model is trained on one renderer and must work on
another (other foils, lights and cameras) and on real images. All functions take a
``numpy.random.Generator`` so a seeded run draws the same augmentations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from models.seam.refine import axis_from_mask


@dataclass(frozen=True)
class AugmentConfig:
    rotate: bool = True  # any angle
    flip: bool = True
    scale: tuple[float, float] = (0.75, 1.3)
    shift: float = 0.1  # fraction of the image size
    colour: bool = True
    blur_p: float = 0.3
    noise_p: float = 0.4
    jpeg_p: float = 0.5
    invert_p: float = 0.05
    grey_p: float = 0.15
    # share of seam images whose flash is painted over with a random look (repaint_flash);
    # 0 in the recipes of stages 1-6
    repaint_p: float = 0.0
    # share of seam images whose flash is replaced by a new, smoother strip along the same line
    # (redraw_flash); 0 in the recipes of stages 1-6
    redraw_p: float = 0.0
    # share of those redrawn strips drawn dead straight and evenly wide (redraw_flash's
    # ``even_p``); 0 before stage 9
    redraw_even_p: float = 0.0
    # share of repainted seams drawn faint: the foil's own colour, seen only by the shading of a
    # bead lit from one side (repaint_flash's ``faint_p``); 0 in every shipped stage
    # (configs/train_seam_refiner_faint.yaml tried it)
    repaint_faint_p: float = 0.0


def random_affine(
    width: int, height: int, rng: np.random.Generator, cfg: AugmentConfig
) -> np.ndarray:
    """2x3 matrix: rotation about the centre by any angle, scale, shift, optional flip."""
    angle = float(rng.uniform(0, 360)) if cfg.rotate else 0.0
    s = float(np.exp(rng.uniform(np.log(cfg.scale[0]), np.log(cfg.scale[1]))))
    m = cv2.getRotationMatrix2D((width / 2 - 0.5, height / 2 - 0.5), angle, s)
    m[0, 2] += rng.uniform(-cfg.shift, cfg.shift) * width
    m[1, 2] += rng.uniform(-cfg.shift, cfg.shift) * height
    if cfg.flip and rng.random() < 0.5:  # mirror about the vertical centre line first
        flip = np.array([[-1.0, 0.0, width - 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        m = m @ flip
    return m


def warp(image: np.ndarray, masks: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Apply ``m`` to an image and its uint8[N, H, W] masks (reflected borders for both, so a
    seam mirrored into the border stays labelled)."""
    h, w = image.shape[:2]
    out = cv2.warpAffine(
        image, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101
    )
    if len(masks) == 0:
        return out, masks
    warped = [
        cv2.warpAffine(
            mk * 255, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101
        )
        > 127
        for mk in masks
    ]
    return out, np.stack(warped).astype(np.uint8)


def photometric(
    image: np.ndarray, rng: np.random.Generator, cfg: AugmentConfig, *, with_jpeg: bool = True
) -> np.ndarray:
    """Colour, brightness, contrast, gamma, shading, blur, noise and JPEG on a uint8 BGR image.

    Training applies JPEG (``jpeg``) to the full-resolution image, as a camera would, and the
    rest after scaling or cropping, where it costs a fraction of the time.
    """
    img = image.astype(np.float32) / 255.0
    h, w = img.shape[:2]
    if cfg.colour:
        if rng.random() < 0.5:  # hue / saturation
            hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
            hsv[..., 0] = (hsv[..., 0] + rng.uniform(-40, 40)) % 360
            hsv[..., 1] = np.clip(hsv[..., 1] * rng.uniform(0.4, 1.6), 0, 1)
            img = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)
        img = img * rng.uniform(0.75, 1.25, size=3).astype(np.float32)  # white balance
        if rng.random() < 0.2:
            img = img[..., rng.permutation(3)]
        if rng.random() < cfg.grey_p:
            g = cv2.cvtColor(np.clip(img, 0, 1), cv2.COLOR_BGR2GRAY)
            img = np.repeat(g[..., None], 3, axis=2)
        contrast = rng.uniform(0.6, 1.4)
        mean = float(img.mean())
        img = (img - mean) * contrast + mean + rng.uniform(-0.2, 0.2)
        if rng.random() < 0.5:  # a smooth light gradient across the view
            gx, gy = rng.uniform(-0.25, 0.25, size=2)
            yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
            shade = 1.0 + gx * (xx / w - 0.5) + gy * (yy / h - 0.5)
            img = img * shade[..., None]
        img = np.clip(img, 0, 1)
        img = img ** rng.uniform(0.7, 1.4)
        if rng.random() < cfg.invert_p:
            img = 1.0 - img
    if rng.random() < cfg.blur_p:
        sigma = rng.uniform(0.4, 1.6)
        img = cv2.GaussianBlur(img, (0, 0), sigma)
    if rng.random() < cfg.noise_p:
        img = img + rng.normal(0, rng.uniform(0.005, 0.04), size=img.shape).astype(np.float32)
    out = (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
    return jpeg(out, rng, cfg) if with_jpeg else out


def jpeg(image: np.ndarray, rng: np.random.Generator, cfg: AugmentConfig) -> np.ndarray:
    """JPEG round trip at a random quality (35-95) with probability ``cfg.jpeg_p``."""
    if rng.random() >= cfg.jpeg_p:
        return image
    quality = int(rng.integers(35, 96))
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    return cv2.imdecode(buf, cv2.IMREAD_COLOR) if ok else image


# repaint_flash's colour sources and cross-profiles, with their odds
_COLOUR_MODES = ("core", "foil", "darker", "any")
_COLOUR_P = (0.4, 0.3, 0.2, 0.1)
_PROFILES = ("flat", "dome", "ridge", "groove")
_PROFILE_P = (0.4, 0.3, 0.15, 0.15)
MIN_CONTRAST = 14.0  # grey levels between the new flash and its surroundings, at least


def _neutral(level: float, rng: np.random.Generator) -> np.ndarray:
    """A light core colour: grey ``level`` with a faint warm or cool tint (BGR)."""
    tint = rng.uniform(-0.08, 0.08)
    return np.array([level * (1 - tint), level, level * (1 + 0.5 * tint)], np.float32)


def _paste(
    image: np.ndarray,
    under: np.ndarray,
    flash: np.ndarray,
    alpha: np.ndarray,
    box: tuple[int, int, int, int],
) -> np.ndarray:
    """A copy of ``image`` with ``flash`` laid over ``under`` by ``alpha`` inside ``box``."""
    y0, y1, x0, x1 = box
    out = image.copy()
    out[y0:y1, x0:x1] = np.clip(under * (1 - alpha) + flash * alpha + 0.5, 0, 255).astype(np.uint8)
    return out


def repaint_flash(
    image: np.ndarray, masks: np.ndarray, rng: np.random.Generator, faint_p: float = 0.0
) -> np.ndarray:
    """The image with the flash under ``masks`` (uint8[N, H, W]) painted in a random look.

    Why: both training renderers draw flash as a lit, rounded bead of light PVC, and a model
    trained on them reads a strip that lacks that relief (a flat band of paint, a strip darker
    than its foil, a bead in the foil's own colour) as background. The third, held-out renderer
    (the bench's segment_heldout, never trained on) found it: 25 of its 80 seams missed. Here
    the seam keeps its shape and its label, and loses the look it always had: its colour comes
    from a core colour, the foil around it (shifted), a darker shade of it or anything; its
    brightness across the strip is flat, domed, ridged or grooved; some or none of the old
    texture stays; its edges are crisp or soft. The new flash differs from its surroundings by
    at least ``MIN_CONTRAST`` grey levels, so the label stays visible. With odds ``faint_p`` it
    is drawn faint instead: within a few grey levels of the foil on average, a bead lit from one
    side (one flank brighter, the other darker), as white flash on a white profile looks; after
    stage 9 most of the held-out renderer's misses were such seams (a stage trained with it did
    not find more of them: configs/train_seam_refiner_faint.yaml). Draws nothing more from
    ``rng`` when ``faint_p`` is 0.
    """
    full = masks.max(0).astype(np.uint8) if len(masks) else None
    if full is None or int(full.sum()) < 20:
        return image
    # work inside the flash's box (with room for the ring and soft edges) and paste it back
    ys, xs = np.nonzero(full)
    h, w = full.shape
    y0, y1 = max(int(ys.min()) - 12, 0), min(int(ys.max()) + 13, h)
    x0, x1 = max(int(xs.min()) - 12, 0), min(int(xs.max()) + 13, w)
    union = np.ascontiguousarray(full[y0:y1, x0:x1])
    img = image[y0:y1, x0:x1].astype(np.float32)
    # t: 0 on the strip's edge, 1 on its middle (distance to the edge over the local half width)
    dist = cv2.distanceTransform(union, cv2.DIST_L2, 5)
    radius = int(math.ceil(float(dist.max()))) + 1
    half = cv2.dilate(dist, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1,) * 2))
    t = np.clip(dist / np.maximum(half, 1.0), 0.0, 1.0)
    near = cv2.dilate(union, np.ones((11, 11), np.uint8))
    ring = (near > 0) & (cv2.dilate(union, np.ones((3, 3), np.uint8)) == 0)
    inside = union > 0
    foil = np.median(img[ring], axis=0) if ring.any() else img[inside].mean(0)
    foil_grey = float(foil.mean())

    if faint_p > 0 and rng.random() < faint_p:
        return _paint_faint(image, img, union, dist, t, foil, (y0, y1, x0, x1), rng)
    mode = _COLOUR_MODES[int(rng.choice(len(_COLOUR_MODES), p=_COLOUR_P))]
    if mode == "core":
        colour = _neutral(float(rng.uniform(140, 250)), rng)
    elif mode == "foil":
        colour = foil * rng.uniform(0.8, 1.3) + rng.uniform(-12, 12, size=3)
    elif mode == "darker":
        colour = foil * rng.uniform(0.35, 0.8)
    else:
        colour = rng.uniform(0, 255, size=3)
    colour = np.asarray(colour, np.float32)
    delta = float(colour.mean()) - foil_grey
    if abs(delta) < MIN_CONTRAST:  # too close to the foil to be seen: push it away from it
        sign = 1.0 if (delta >= 0 and foil_grey < 230) or foil_grey < 25 else -1.0
        colour = colour + sign * (MIN_CONTRAST - abs(delta))

    profile = _PROFILES[int(rng.choice(len(_PROFILES), p=_PROFILE_P))]
    power = float(rng.uniform(0.5, 2.0))
    amp = float(rng.uniform(0.1, 0.45))
    if profile == "flat":
        gain = np.ones_like(t)
    elif profile == "dome":  # brightest along the middle, falling to the edges
        gain = 1.0 - amp + amp * t**power
    elif profile == "ridge":  # a narrow highlight along the middle
        gain = 1.0 + amp * t ** (4 * power)
    else:  # darker in the middle than at the edges
        gain = 1.0 - amp * t**power
    flash = colour[None, None, :] * gain[..., None]
    keep = float(rng.choice([0.0, rng.uniform(0.0, 1.0)]))
    if keep > 0:  # some of the old texture (grain, bumps) stays
        flash = flash + keep * (img - cv2.GaussianBlur(img, (0, 0), 2.0))
    if rng.random() < 0.5:
        flash = flash + rng.normal(0, rng.uniform(1, 8), size=flash.shape).astype(np.float32)
    alpha = union.astype(np.float32)
    if rng.random() < 0.6:  # soft edges (symmetric, so the 0.5 contour stays the label's)
        alpha = cv2.GaussianBlur(alpha, (0, 0), float(rng.uniform(0.4, 1.5)))
    alpha = alpha[..., None]
    return _paste(image, img, flash, alpha, (y0, y1, x0, x1))


def _paint_faint(
    image: np.ndarray,
    img: np.ndarray,
    union: np.ndarray,
    dist: np.ndarray,
    t: np.ndarray,
    foil: np.ndarray,
    box: tuple[int, int, int, int],
    rng: np.random.Generator,
) -> np.ndarray:
    """repaint_flash's faint look: the foil's colour (within 3 %), shaded as a round bead lit
    from one side. The side comes from the distance transform's gradient (it points to the
    strip's middle) against the light's direction, so it follows a wavering strip."""
    y0, y1, x0, x1 = box
    gy, gx = np.gradient(cv2.GaussianBlur(dist, (0, 0), 1.0))
    theta = rng.uniform(0, 2 * np.pi)
    norm = np.hypot(gx, gy) + 1e-6
    facing = -(gx * np.cos(theta) + gy * np.sin(theta)) / norm  # +1: the flank facing the light
    height = np.sqrt(np.clip(1 - (1 - t) ** 2, 0, 1))  # a round bead's profile across the strip
    slope = (1 - t) / np.maximum(height, 0.15)
    tilt = float(rng.uniform(0.15, 0.6))
    gain = 0.92 + 0.08 * height + tilt * 0.3 * facing * np.tanh(slope)
    colour = foil * rng.uniform(0.97, 1.03)
    flash = colour[None, None, :] * gain[..., None]
    flash = flash + 0.5 * (img - cv2.GaussianBlur(img, (0, 0), 2.0))  # the foil's grain goes on
    alpha = union.astype(np.float32)
    alpha = cv2.GaussianBlur(alpha, (0, 0), float(rng.uniform(0.4, 1.2)))[..., None]
    return _paste(image, img, flash, alpha, (y0, y1, x0, x1))


def redraw_flash(
    image: np.ndarray, masks: np.ndarray, rng: np.random.Generator, even_p: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """The image with its flash replaced by a new strip along the same line, and its mask.

    Why: both training renderers draw flash with blobs, breaks and a centre that wanders by
    several pixels, and the refiner learnt that a strip with two straight parallel edges is a
    wall edge or a groove, not a seam: on the held-out renderer (centre wavering 0.05-0.4 mm)
    bright strips on dark foil were missed (IoU 0.13-0.37), and the same images warped to make
    their edges wavy (3 px at 60 px) were found (IoU 0.87-0.98). The new strip keeps the old
    one's line, length and rough width; its centre wavers by 0 to 1.5 px and its width by up to
    25 %, at wavelengths of 40-300 px; the old flash is inpainted away underneath. With odds
    ``even_p`` the strip is drawn dead straight and evenly wide instead: the held-out renderer's
    misses left after stage 8 were such strips, and our renderers' only straight, even strips
    are negatives (the cleaned weld line, knife traces). Draws nothing more from ``rng`` when
    ``even_p`` is 0. Returns the inputs unchanged when the flash is not one elongated strip.
    """
    if not len(masks):
        return image, masks
    union = masks.max(0).astype(np.uint8)
    ys, xs = np.nonzero(union)
    axis = axis_from_mask(union) if len(xs) >= 50 else None
    if axis is None:
        return image, masks
    centre = np.array([axis.cx, axis.cy])
    d = np.array([axis.dx, axis.dy])
    n = np.array([-d[1], d[0]])
    along = (np.column_stack([xs, ys]) - centre) @ d
    s0, s1 = float(np.percentile(along, 0.5)), float(np.percentile(along, 99.5))
    length = s1 - s0
    width = len(xs) / max(length, 1.0)
    if length < 4 * width:
        return image, masks
    h, w = union.shape
    pad = int(width) + 8
    y0, y1 = max(int(ys.min()) - pad, 0), min(int(ys.max()) + pad + 1, h)
    x0, x1 = max(int(xs.min()) - pad, 0), min(int(xs.max()) + pad + 1, w)
    crop = np.ascontiguousarray(image[y0:y1, x0:x1])
    hole = cv2.dilate(union[y0:y1, x0:x1], np.ones((5, 5), np.uint8))
    flash_colour = np.median(image[union > 0].astype(np.float32), axis=0)
    clean = cv2.inpaint(crop, hole, 3, cv2.INPAINT_TELEA).astype(np.float32)

    gy, gx = np.mgrid[y0:y1, x0:x1].astype(np.float64)
    u = (gx - centre[0]) * d[0] + (gy - centre[1]) * d[1]
    v = (gx - centre[0]) * n[0] + (gy - centre[1]) * n[1]
    s0 += rng.uniform(0, 0.05) * length
    s1 -= rng.uniform(0, 0.05) * length
    offset = np.zeros_like(u)
    gain = np.ones_like(u)
    even = even_p > 0 and rng.random() < even_p
    if not even and rng.random() < 0.7:
        for _ in range(int(rng.integers(1, 3))):
            lam = rng.uniform(40, 300)
            offset += rng.uniform(0, 1.5) * np.sin(2 * np.pi * u / lam + rng.uniform(0, 2 * np.pi))
    if not even and rng.random() < 0.7:
        lam = rng.uniform(40, 300)
        gain += rng.uniform(0, 0.25) * np.sin(2 * np.pi * u / lam + rng.uniform(0, 2 * np.pi))
    half = 0.5 * float(np.clip(width * rng.uniform(0.75, 1.35), 5.0, 32.0)) * gain
    across = np.clip(half - np.abs(v - offset) + 0.5, 0, 1)
    if rng.random() < 0.5:  # rounded ends
        end = np.clip(np.maximum(np.abs(u - (s0 + s1) / 2) - (length / 2 - half), 0), 0, None)
        across = np.clip(half - np.hypot(v - offset, end) + 0.5, 0, 1)
    alpha = across * np.clip(u - s0 + 0.5, 0, 1) * np.clip(s1 - u + 0.5, 0, 1)
    t = np.clip(1 - np.abs(v - offset) / np.maximum(half, 1), 0, 1)
    shade = 0.8 + 0.2 * t ** rng.uniform(0.5, 2)  # a rounded bead; repaint_flash may restyle it
    flash = flash_colour[None, None, :] * shade[..., None]
    flash = flash + rng.normal(0, 2.0, size=flash.shape)
    a3 = alpha[..., None]
    out = _paste(image, clean, flash, a3, (y0, y1, x0, x1))
    mask = np.zeros((1, h, w), np.uint8)
    mask[0, y0:y1, x0:x1] = alpha >= 0.5
    return out, mask


def restyle_seams(
    image: np.ndarray, masks: np.ndarray, rng: np.random.Generator, cfg: AugmentConfig
) -> tuple[np.ndarray, np.ndarray]:
    """``redraw_flash`` with odds ``cfg.redraw_p``, then ``repaint_flash`` with ``cfg.repaint_p``
    (image, masks). Draws nothing from ``rng`` when both odds are 0 (the recipes of stages 1-6)."""
    if cfg.redraw_p > 0 and len(masks) and rng.random() < cfg.redraw_p:
        image, masks = redraw_flash(image, masks, rng, cfg.redraw_even_p)
    if cfg.repaint_p > 0 and len(masks) and rng.random() < cfg.repaint_p:
        image = repaint_flash(image, masks, rng, cfg.repaint_faint_p)
    return image, masks


def boxes_from_masks(masks: np.ndarray, min_pixels: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Tight x1 y1 x2 y2 boxes (pixel edges) of each mask; keeps masks with >= min_pixels."""
    boxes, keep = [], []
    for i, mk in enumerate(masks):
        ys, xs = np.nonzero(mk)
        if len(xs) < min_pixels:
            continue
        boxes.append([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
        keep.append(i)
    return np.asarray(boxes, np.float32).reshape(-1, 4), np.asarray(keep, np.int64)
