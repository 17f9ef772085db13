"""Training data for the bead PointNet: synthetic clouds turned into cached feature arrays.

Features cost about a second per cloud (the surface fit), far more than a training step, so
each cloud is analysed once and stored as ``NNNN.npz`` (float16 features, uint8 labels); the
training loop then samples fixed-size point subsets from the cache with light augmentation.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from app.io_utils import atomic_write
from datasets.synthetic.bead_scene import make_bead_scene
from datasets.synthetic.bead_set import scene_seed
from models.bead.features import compute_features


def build_cache(out: str | os.PathLike[str], n: int, seed: int, start: int = 0) -> list[Path]:
    """Analyse clouds ``start .. start+n-1`` of the set ``seed`` into ``out`` (skips done ones)."""
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(start, start + n):
        path = root / f"{i:04d}.npz"
        if not path.exists():
            scene = make_bead_scene(scene_seed(seed, i))
            pf = compute_features(scene.points)
            atomic_write(
                path,
                lambda tmp, pf=pf, scene=scene: np.savez_compressed(
                    tmp,
                    features=pf.features.astype(np.float16),
                    labels=scene.labels,
                    classical=pf.classical,
                ),
            )
        paths.append(path)
    return paths


class FeatureSet:
    """All cached clouds in memory; ``sample`` draws a batch of point subsets."""

    def __init__(self, paths: list[Path]) -> None:
        self.features: list[NDArray[np.float32]] = []
        self.labels: list[NDArray[np.int64]] = []
        self.classical: list[NDArray[np.uint8]] = []
        for p in paths:
            with np.load(p) as z:
                self.features.append(z["features"].astype(np.float32))
                self.labels.append(z["labels"].astype(np.int64))
                self.classical.append(z["classical"])

    def __len__(self) -> int:
        return len(self.features)

    def sample(
        self, rng: np.random.Generator, batch: int, points: int, augment: bool = True
    ) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
        """(B, F, P) features and (B, P) labels; augmentation rotates and flips the chart."""
        from models.bead.features import N_FEATURES

        x = np.empty((batch, N_FEATURES, points), dtype=np.float32)
        y = np.empty((batch, points), dtype=np.int64)
        for b in range(batch):
            k = int(rng.integers(len(self)))
            f, lab = self.features[k], self.labels[k]
            idx = rng.choice(len(lab), size=points, replace=len(lab) < points)
            fb = f[idx].copy()
            if augment:
                a = rng.uniform(0, 2 * np.pi)
                c, s = np.cos(a), np.sin(a)
                u, v = fb[:, 9].copy(), fb[:, 10].copy()
                fb[:, 9], fb[:, 10] = c * u - s * v, s * u + c * v
            x[b] = fb.T
            y[b] = lab[idx]
        return x, y
