"""From a mask image to the seam's blobs and their sub-pixel outlines.

A binary mask's true boundary lies *between* the last seam pixel and the first background
pixel (a pixel is seam when more than half of it is covered). ``cv2.findContours`` returns the
centres of the boundary pixels instead, half a pixel inside. Here the outline is the 0.5 level
of the lightly smoothed mask by marching squares (``skimage.measure.find_contours``): it runs
between pixels and the smoothing rounds the staircase, so the outline sits on the true edge to
a fraction of a pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from app.errors import InputError
from app.vision.mask_scan import levels_and_box

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Blob:
    """One connected component of the mask."""

    label: int
    area_px: int
    bbox: tuple[int, int, int, int]  # x, y, w, h
    centroid_px: tuple[float, float]
    length_px: float  # long side of the minimum-area rectangle
    width_px: float  # area / length: the mean width of an elongated blob
    touches_border: bool

    @property
    def elongation(self) -> float:
        return self.length_px / max(self.width_px, 1e-9)

    def summary(self, reason: str) -> dict[str, object]:
        return {
            "area_px": self.area_px,
            "centroid_px": [round(self.centroid_px[0], 2), round(self.centroid_px[1], 2)],
            "length_px": round(self.length_px, 2),
            "width_px": round(self.width_px, 2),
            "reason": reason,
        }


# integer types OpenCV reduces exactly (sums of up to 2**53 stay exact in its float64 sum)
_CV_INT_TYPES = (np.dtype(np.uint8), np.dtype(np.uint16), np.dtype(np.int16))


def binarize(mask: NDArray[np.generic], source: str = "mask") -> NDArray[np.uint8]:
    """Check a mask holds exactly two levels and return it as 0/1 uint8 (non-zero = seam).

    A mask of one level (all background, or all seam) or of more than two levels (a grey or
    colour image, a probability map) is not a binary seam mask: InputError.
    """
    image, _ = seam_image(mask, source)
    out: NDArray[np.uint8] = (image != 0).view(np.uint8)
    return out


Box = tuple[int, int, int, int]  # x, y, w, h


def seam_image(mask: NDArray[np.generic], source: str = "mask") -> tuple[NDArray[np.uint8], Box]:
    """``binarize``'s check, without its copy: the mask as uint8 whose non-zero pixels are
    the seam (a uint8 mask itself, 0/255 as a PNG holds it, or 0/1), and the bounding box
    of those pixels, which ``components`` traces."""
    m = np.asarray(mask)
    if m.ndim == 3:
        if m.shape[2] == 1 or bool(np.all(m == m[..., :1])):
            m = m[..., 0]
        else:
            raise InputError(f"{source}: expected a binary (one-channel) mask, got colour pixels")
    if m.ndim != 2 or m.size == 0:
        raise InputError(f"{source}: expected a 2-D mask image, got shape {m.shape}")
    if m.dtype == np.bool_:
        m = m.view(np.uint8)
    if m.dtype == np.uint8 and m.shape[1] % 8 == 0:
        # fast path, one compiled pass (mask_scan): background 0 and all seam pixels at the
        # top level <=> low 0 and sum = top * count
        m = np.ascontiguousarray(m)
        low, high, n_seam, total, *box = levels_and_box(m)
        if low == 0 and 0 < n_seam < m.size and total == high * n_seam:
            return m, (box[0], box[1], box[2], box[3])
    elif m.dtype in _CV_INT_TYPES:
        # one OpenCV pass each, ~10x cheaper than the numpy checks on 640x480
        m = np.ascontiguousarray(m)
        low, high, _, _ = cv2.minMaxLoc(m)
        n_seam = cv2.countNonZero(m)
        if low == 0 and 0 < n_seam < m.size and cv2.sumElems(m)[0] == high * n_seam:
            out_fast: NDArray[np.uint8] = (m != 0).view(np.uint8)
            return out_fast, cv2.boundingRect(out_fast)
    top = m.max()
    seam = m != 0
    n_seam = int(np.count_nonzero(seam))
    if n_seam and int(np.count_nonzero(m == top)) != n_seam:
        levels = np.unique(m)  # only on the error path: np.unique is slow on a full image
        shown = ", ".join(str(v) for v in levels[:5]) + (", ..." if levels.size > 5 else "")
        raise InputError(
            f"{source}: expected a binary mask (2 levels), got {levels.size} levels ({shown})"
        )
    if n_seam == 0 or n_seam == m.size or m.min() != 0:
        level = "0" if n_seam == 0 else str(top)
        raise InputError(
            f"{source}: expected a binary mask with background 0 and seam pixels, got only "
            f"the level {level}"
        )
    out: NDArray[np.uint8] = seam.astype(np.uint8)
    return out, cv2.boundingRect(out)


@dataclass(frozen=True)
class Component:
    """A blob's pixels, holes filled, in a crop with a background margin."""

    blob: Blob
    crop: NDArray[np.uint8]  # 0/1
    origin: tuple[int, int]  # image pixel of crop[0, 0]
    holes: int
    # the blob's outer border as cv2.findContours traced it ((k, 1, 2) int32, image pixel
    # centres, straight runs reduced to their ends): its convex hull is the hull of all the
    # blob's pixels, which is what the farthest pair needs (a few dozen points, not
    # thousands)
    border: NDArray[np.int32] | None = None


def components(binary: NDArray[np.uint8], pad: int = 4, box: Box | None = None) -> list[Component]:
    """The mask's blobs (8-connected), each filled (holes closed) in its own crop.

    ``binary``: non-zero = seam; ``box``: its seam pixels' bounding box where the caller has
    it (``seam_image``). Outer borders and holes come from one ``cv2.findContours``
    (RETR_CCOMP); drawing an outer border filled gives the blob with its holes closed, which
    is what the outline needs.
    """
    h_img, w_img = binary.shape
    # Trace only the bounding box of the seam pixels (a seam mask is mostly background):
    # the contours come back in image coordinates via ``offset``.
    bx, by, bw, bh = cv2.boundingRect(binary) if box is None else box
    if bw == 0 or bh == 0:
        return []
    contours, hierarchy = cv2.findContours(
        binary[by : by + bh, bx : bx + bw],
        cv2.RETR_CCOMP,
        cv2.CHAIN_APPROX_SIMPLE,
        offset=(bx, by),
    )
    if hierarchy is None:
        return []
    parents = hierarchy[0][:, 3]
    holes = np.bincount(parents[parents >= 0], minlength=len(contours))
    out: list[Component] = []
    for idx in np.flatnonzero(parents < 0):
        c = contours[int(idx)]
        x, y, w, h = cv2.boundingRect(c)
        crop = np.zeros((h + 2 * pad, w + 2 * pad), np.uint8)
        cv2.drawContours(crop, [c], -1, 1, thickness=cv2.FILLED, offset=(pad - x, pad - y))
        # pixel count and first moments from the row and column sums (exact integers; half
        # the cost of cv2.moments, which also computes the second and third moments)
        cols = cv2.reduce(crop, 0, cv2.REDUCE_SUM, dtype=cv2.CV_32S).ravel()
        rows = cv2.reduce(crop, 1, cv2.REDUCE_SUM, dtype=cv2.CV_32S).ravel()
        area = int(cols.sum())
        m10 = float(cols @ np.arange(len(cols)))
        m01 = float(rows @ np.arange(len(rows)))
        centroid = (m10 / area + x - pad, m01 / area + y - pad)
        if len(c) >= 2:
            (_, _), (rw, rh), _ = cv2.minAreaRect(c)
            length = float(max(rw, rh)) + 1.0  # pixel centres -> pixel extents
        else:
            length = 1.0
        blob = Blob(
            label=int(idx),
            area_px=area,
            bbox=(x, y, w, h),
            centroid_px=(float(centroid[0]), float(centroid[1])),
            length_px=length,
            width_px=area / max(length, 1.0),
            touches_border=x == 0 or y == 0 or x + w == w_img or y + h == h_img,
        )
        border = np.asarray(c, np.int32)
        out.append(Component(blob, crop, (x - pad, y - pad), int(holes[idx]), border))
    return out


@dataclass(frozen=True)
class Outline:
    """A closed sub-pixel outline (n, 2) [u, v], counter-clockwise, first point not repeated.

    ``on_border[i]`` marks points on the image's edge: there the image cut the strip, the
    outline is not the strip's edge.
    """

    points: Array
    on_border: NDArray[np.bool_]


_STEPS = np.arange(-1.0, 2.0001, 0.25, dtype=np.float32)  # search along the normal (px)


def _level_outline(crop: NDArray[np.uint8], field: NDArray[np.float32]) -> Array:
    """Points on the 0.5 level of ``field`` (crop coordinates), one per boundary pixel.

    The same curve marching squares would trace, found faster: the blob's boundary pixels
    come from cv2.findContours (pixel centres, in order); from each, the field is sampled
    along the outline's outward normal (bilinear) and the 0.5 crossing interpolated.
    """
    contours, _ = cv2.findContours(crop, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise InputError("mask: no outline found in the seam component")
    raw = max(contours, key=len)
    if len(raw) < 3:
        raise InputError("mask: the seam component is too small to have an outline")
    c = raw.reshape(-1, 2).astype(np.float64)
    # signed shoelace area (exact on integer pixels): orient the outline counter-clockwise
    if cv2.contourArea(raw, oriented=True) < 0:
        c = c[::-1]
    # tangent over +-2 pixels smooths the staircase; outward normal for this orientation
    n = len(c)
    if n >= 5:
        t = np.empty_like(c)  # t[i] = c[i + 2] - c[i - 2], cyclic (np.roll is slow here)
        t[2:-2] = c[4:] - c[:-4]
        t[:2] = c[2:4] - c[-2:]
        t[-2:] = c[:2] - c[-4:-2]
    else:
        t = np.roll(c, -2, axis=0) - np.roll(c, 2, axis=0)
    t /= np.maximum(np.sqrt(t[:, 0] * t[:, 0] + t[:, 1] * t[:, 1]), 1e-9)[:, None]
    normal = np.empty_like(t)
    normal[:, 0] = t[:, 1]
    normal[:, 1] = -t[:, 0]
    # sample positions in float32, what remap takes (float64 then a cast costs twice as much)
    c32, n32 = c.astype(np.float32), normal.astype(np.float32)
    map_x = c32[:, 0:1] + n32[:, 0:1] * _STEPS
    map_y = c32[:, 1:2] + n32[:, 1:2] * _STEPS
    f = cv2.remap(field, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    above = f >= 0.5
    # first step, going outwards, where the field falls below 0.5
    cross = above[:, :-1] & ~above[:, 1:]
    has = cross.any(axis=1)
    j = np.argmax(cross, axis=1)
    rows = np.arange(len(c))
    f0, f1 = f[rows, j], f[rows, j + 1]
    frac = np.where(has, (f0 - 0.5) / np.maximum(f0 - f1, 1e-6), 0.0)
    step = float(_STEPS[1] - _STEPS[0])
    offset = np.where(has, _STEPS[j] + frac * step, 0.5)
    out: Array = c + normal * offset[:, None]
    return out


def outline(
    crop: NDArray[np.uint8],
    origin: tuple[int, int],
    image_size: tuple[int, int],
    sigma: float = 0.7,
) -> Outline:
    """Sub-pixel outer outline of a hole-free 0/1 component.

    ``crop`` holds the component with a background margin; its pixel (0, 0) is the image's
    pixel ``origin`` = (x0, y0), which may lie outside the image (a margin beyond the border).
    The image's ``image_size`` = (W, H). A blob the image border cuts still gets a closed
    outline: it runs along the image edge (u = -0.5 or W - 0.5, v likewise), where the cut is.
    """
    w_img, h_img = image_size
    x0, y0 = origin
    x1, y1 = x0 + crop.shape[1], y0 + crop.shape[0]
    sx0, sy0 = max(x0, 0), max(y0, 0)
    sx1, sy1 = min(x1, w_img), min(y1, h_img)
    sub = crop[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0].astype(np.float32)
    if sigma > 0:
        # Replicating the edge lets a strip the image cuts run on straight past the border,
        # so the smoothing does not round the cut; inside the image the margin is background.
        sub = np.asarray(
            cv2.GaussianBlur(sub, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE), np.float32
        )
    if sub.shape == crop.shape:  # the crop lies inside the image
        field = sub
    else:
        field = np.zeros(crop.shape, np.float32)
        field[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = sub
    # Outside the image the field is 0; the 0.5 level then crosses halfway between the last
    # image pixel and the first outside one: exactly the image edge.
    pts = _level_outline(crop, field) + np.array([x0, y0], dtype=np.float64)
    # Where the cut meets the strip's edges the smoothing rounds the corner, so the outline
    # leaves the edge line gradually: count a point as "on the border" within a pixel of it.
    near = 1.0
    on_border = (
        (pts[:, 0] < -0.5 + near)
        | (pts[:, 0] > w_img - 0.5 - near)
        | (pts[:, 1] < -0.5 + near)
        | (pts[:, 1] > h_img - 0.5 - near)
    )
    return Outline(points=np.ascontiguousarray(pts), on_border=on_border)
