"""Procedural textures (uint8 RGB images) for the scenes, drawn from a seeded generator."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["grass", "noise_texture", "planks", "tiles"]


def noise_texture(rng: np.random.Generator, size: int, base: tuple[float, float, float],
                  contrast: float = 0.25, scales: tuple[int, ...] = (4, 16, 64)) -> NDArray:
    """Multi-scale value noise around a base colour (RGB in [0, 1])."""
    acc = np.zeros((size, size), np.float32)
    for k, s in enumerate(scales):
        small = rng.uniform(-1, 1, (s, s)).astype(np.float32)
        acc += cv2.resize(small, (size, size), interpolation=cv2.INTER_CUBIC) / (k + 1)
    acc /= np.max(np.abs(acc)) + 1e-6
    img = np.asarray(base, np.float32)[None, None, :] * (1 + contrast * acc[..., None])
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def grass(rng: np.random.Generator, size: int = 256) -> NDArray:
    """Lawn: green noise with darker blades."""
    img = noise_texture(rng, size, (0.28, 0.50, 0.18), 0.35, (8, 32, 128)).astype(np.int16)
    blades = rng.uniform(0, 1, (size, size)) < 0.08
    img[blades] = (img[blades] * 0.7).astype(np.int16)
    return np.clip(img, 0, 255).astype(np.uint8)


def planks(rng: np.random.Generator, size: int = 256, n: int = 8) -> NDArray:
    """Wooden floor: planks of slightly varying brown with grain."""
    img = np.zeros((size, size, 3), np.float32)
    w = size // n
    for i in range(n):
        base = np.array([0.55, 0.38, 0.22]) * rng.uniform(0.8, 1.15)
        grain = noise_texture(rng, size, tuple(base), 0.15, (2, 64)).astype(np.float32)
        img[:, i * w:(i + 1) * w] = grain[:, i * w:(i + 1) * w]
        img[:, i * w] *= 0.6
    return np.clip(img, 0, 255).astype(np.uint8)


def tiles(rng: np.random.Generator, size: int = 256, n: int = 4,
          base: tuple[float, float, float] = (0.75, 0.74, 0.70)) -> NDArray:
    """Floor tiles with grout lines."""
    img = noise_texture(rng, size, base, 0.08, (8, 32)).astype(np.float32)
    w = size // n
    for i in range(n):
        img[i * w: i * w + 2] *= 0.6
        img[:, i * w: i * w + 2] *= 0.6
    return np.clip(img, 0, 255).astype(np.uint8)
