"""Augmentations for seam images: geometry (any rotation, flips, scale, shift) and appearance.

The appearance side is deliberately heavy — colour gains, hue, grey, inversion, gamma, shading
gradients, blur, noise and JPEG — because the model is trained on one renderer and must work on
another (other foils, lights and cameras) and on real images. All functions take a
``numpy.random.Generator`` so a seeded run draws the same augmentations.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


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
