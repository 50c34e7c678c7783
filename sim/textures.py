"""Procedural textures of the scenes: uint8 RGB images drawn from the caller's generator.

Every image texture a scene builds lives here, grouped by the scene that uses it:

- pursuit worlds (:mod:`sim.pursuit_world`): :func:`noise_texture`, :func:`grass`,
  :func:`planks`, :func:`tiles`;
- pineapple plants and fields (:mod:`sim.pineapple`, :mod:`sim.field`): :func:`leaf_texture`,
  :func:`fruit_texture`, :func:`soil_texture`, :func:`mulch_texture`;
- mango trees and orchards (:mod:`sim.mango_tree`, :mod:`sim.mango`): :func:`leaf_atlas`,
  :func:`fruit_skin_texture`, :func:`bark_texture`, :func:`sign_texture`,
  :func:`orchard_ground_texture`;

and the tiling noise most of them are made of, :func:`periodic_noise`.

A generator takes a :class:`numpy.random.Generator` and draws from it in a fixed order, so the
same generator state gives the same image. Colours are sRGB in [0, 1] (as MuJoCo colours);
images are ``(height, width, 3)`` uint8, and MuJoCo wraps a 2-D texture on an ellipsoid as a
longitude-latitude map (columns once around the vertical axis, row 0 at the top pole).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "LEAF_ATLAS_CELLS",
    "LEAF_ATLAS_CELL_PX",
    "LEAF_TEXTURE_MEAN",
    "bark_texture",
    "fruit_skin_texture",
    "fruit_texture",
    "grass",
    "leaf_atlas",
    "leaf_texture",
    "mulch_texture",
    "noise_texture",
    "orchard_ground_texture",
    "periodic_noise",
    "planks",
    "sign_texture",
    "soil_texture",
    "tiles",
]

LEAF_TEXTURE_MEAN: float = 0.87
"""Mean value of :func:`leaf_texture`; leaf geoms get ``rgba = colour / LEAF_TEXTURE_MEAN`` so the
rendered albedo averages to the leaf colour."""

LEAF_ATLAS_CELLS: int = 16
"""Cells along each side of the :func:`leaf_atlas` (16 x 16 leaf colours)."""

LEAF_ATLAS_CELL_PX: int = 8
"""Side of one :func:`leaf_atlas` cell in pixels."""


def _to_u8(img: NDArray[np.float64]) -> NDArray[np.uint8]:
    return np.clip(img * 255, 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------------------------
# noise
# --------------------------------------------------------------------------------------------


def periodic_noise(rng: np.random.Generator, shape: tuple[int, int], beta: float,
                   anisotropy: float = 1.0) -> NDArray[np.float64]:
    """Seamlessly tiling 1/f^beta noise, zero mean, unit standard deviation.

    Parameters
    ----------
    rng : numpy.random.Generator
        Draws one white-noise image of ``shape``.
    shape : (int, int)
        ``(height, width)`` of the result.
    beta : float
        Exponent of the power-law spectrum; larger is smoother.
    anisotropy : float
        Values above 1 stretch the features along the columns (x).

    Returns
    -------
    (height, width) float64 ndarray
    """
    h, w = shape
    white = rng.normal(size=shape)
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    f = np.hypot(fx * anisotropy, fy)
    f[0, 0] = 1.0
    spec = np.fft.rfft2(white) / f**beta
    spec[0, 0] = 0.0
    out = np.fft.irfft2(spec, s=shape)
    return out / (out.std() + 1e-12)


def noise_texture(rng: np.random.Generator, size: int, base: tuple[float, float, float],
                  contrast: float = 0.25, scales: tuple[int, ...] = (4, 16, 64)) -> NDArray:
    """Multi-scale value noise around a base colour.

    Parameters
    ----------
    rng : numpy.random.Generator
    size : int
        Side of the square image in pixels.
    base : (float, float, float)
        Mean colour, sRGB in [0, 1].
    contrast : float
        Largest relative deviation from ``base``.
    scales : tuple of int
        Grid sizes of the noise layers, coarse to fine (layer ``k`` weighs ``1 / (k + 1)``).

    Returns
    -------
    (size, size, 3) uint8 ndarray
    """
    acc = np.zeros((size, size), np.float32)
    for k, s in enumerate(scales):
        small = rng.uniform(-1, 1, (s, s)).astype(np.float32)
        acc += cv2.resize(small, (size, size), interpolation=cv2.INTER_CUBIC) / (k + 1)
    acc /= np.max(np.abs(acc)) + 1e-6
    img = np.asarray(base, np.float32)[None, None, :] * (1 + contrast * acc[..., None])
    return np.clip(img * 255, 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------------------------
# pursuit worlds
# --------------------------------------------------------------------------------------------


def grass(rng: np.random.Generator, size: int = 256) -> NDArray:
    """Lawn: green noise with darker blades.

    Returns
    -------
    (size, size, 3) uint8 ndarray
    """
    img = noise_texture(rng, size, (0.28, 0.50, 0.18), 0.35, (8, 32, 128)).astype(np.int16)
    blades = rng.uniform(0, 1, (size, size)) < 0.08
    img[blades] = (img[blades] * 0.7).astype(np.int16)
    return np.clip(img, 0, 255).astype(np.uint8)


def planks(rng: np.random.Generator, size: int = 256, n: int = 8) -> NDArray:
    """Wooden floor: ``n`` planks of slightly varying brown with grain.

    Returns
    -------
    (size, size, 3) uint8 ndarray
    """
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
    """Floor tiles, ``n`` by ``n``, with grout lines.

    Returns
    -------
    (size, size, 3) uint8 ndarray
    """
    img = noise_texture(rng, size, base, 0.08, (8, 32)).astype(np.float32)
    _darken_joints(img, n, 0.6)
    return np.clip(img, 0, 255).astype(np.uint8)


def _darken_joints(img: NDArray[np.float32], n: int, factor: float) -> None:
    """Darken, in place, the 2-pixel joints of an ``n`` by ``n`` grid of tiles or slabs."""
    w = img.shape[0] // n
    for i in range(n):
        img[i * w: i * w + 2] *= factor
        img[:, i * w: i * w + 2] *= factor


def paving(rng: np.random.Generator, size: int = 256, n: int = 6) -> NDArray:
    """Grey concrete slabs with dark joints and stains (UAV123's low-contrast paving).

    ``n`` by ``n`` slabs, each a little lighter or darker than the next.

    Returns
    -------
    (size, size, 3) uint8 ndarray
    """
    img = noise_texture(rng, size, (0.55, 0.55, 0.53), 0.12, (8, 32, 128)).astype(np.float32)
    w = size // n
    for i in range(n):
        for j in range(n):
            img[i * w:(i + 1) * w, j * w:(j + 1) * w] *= rng.uniform(0.88, 1.1)
    stains = noise_texture(rng, size, (1.0, 1.0, 1.0), 0.5, (4, 12)).astype(np.float32) / 255
    img *= np.clip(stains, 0.75, 1.0)
    _darken_joints(img, n, 0.65)
    return np.clip(img, 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------------------------
# pineapple plants and fields
# --------------------------------------------------------------------------------------------


def leaf_texture(rng: np.random.Generator, size: tuple[int, int] = (32, 256)) -> NDArray[np.uint8]:
    """Pineapple leaf surface: fine lengthwise streaks, a pale base, a midrib, darker edges.

    ``u`` (columns) runs across the leaf, ``v`` (rows) from the root (row 0) to the tip. Values
    are a grey modulation with mean :data:`LEAF_TEXTURE_MEAN`; the geom colour tints them.

    Parameters
    ----------
    rng : numpy.random.Generator
    size : (int, int)
        ``(width, height)``.

    Returns
    -------
    (height, width, 3) uint8 ndarray
        Grey: the three channels are equal.
    """
    w, h = size
    u = (np.arange(w) + 0.5) / w
    v = ((np.arange(h) + 0.5) / h)[:, None]
    streak = 0.035 * periodic_noise(rng, (4, w), 1.0).mean(0)[None, :]
    fine = 0.015 * periodic_noise(rng, (h, w), 0.6)
    midrib = 0.05 * np.exp(-((u - 0.5) / 0.06) ** 2)[None, :]
    edge = -0.08 * np.exp(-(np.minimum(u, 1 - u) / 0.08) ** 2)[None, :]
    base = 0.18 * np.exp(-v / 0.06)
    tip = -0.1 * np.clip((v - 0.9) / 0.1, 0, 1)
    mod = 1.0 + streak + fine + midrib + edge + base + tip
    mod *= LEAF_TEXTURE_MEAN / mod.mean()
    grey = np.clip(mod * 255, 0, 255).astype(np.uint8)
    return np.repeat(grey[..., None], 3, axis=2)


def _meridian_arc(theta: NDArray[np.float64], a: float, b: float) -> NDArray[np.float64]:
    """Arc length from the top pole of a spheroid (polar semi-axis a, equatorial b) to theta."""
    fine = np.linspace(0, math.pi, 1025)
    ds = np.sqrt((a * np.sin(fine)) ** 2 + (b * np.cos(fine)) ** 2)
    arc = np.concatenate([[0.0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(fine))])
    return np.interp(theta, fine, arc)


def fruit_texture(rng: np.random.Generator, base_rgb: ArrayLike, *, vertical_m: float = 0.09,
                  horizontal_m: float = 0.05, eyes_around: int = 14,
                  size: tuple[int, int] = (256, 192)) -> NDArray[np.uint8]:
    """Skin of a pineapple fruit: a spiral hexagonal lattice of domed fruitlets ("eyes").

    Each eye is a shaded dome with a dark seam and a small brown centre. The image is a
    longitude-latitude map, as MuJoCo wraps a 2-D texture on an ellipsoid: columns run once
    around the vertical axis, row 0 is the top pole and the last row the bottom one. The lattice
    is laid out in metres on the unrolled surface (equator circumference by meridian arc
    length), wraps seamlessly around, and is sheared into spirals.

    Parameters
    ----------
    rng : numpy.random.Generator
    base_rgb : (3,) array_like
        Mean colour of the texture, sRGB in [0, 1].
    vertical_m, horizontal_m : float
        Polar and equatorial semi-axes of the fruit.
    eyes_around : int
        Fruitlets around the equator.
    size : (int, int)
        ``(width, height)``.

    Returns
    -------
    (height, width, 3) uint8 ndarray
    """
    w, h = size
    base = np.asarray(base_rgb, np.float64)
    circ = 2 * math.pi * horizontal_m
    x = ((np.arange(w) + 0.5) / w * circ)[None, :]
    theta = (np.arange(h) + 0.5) / h * math.pi
    y = _meridian_arc(theta, vertical_m, horizontal_m)[:, None]
    d = circ / eyes_around
    aspect = float(rng.uniform(0.85, 1.0))
    row_h = d * math.sqrt(3) / 2 * aspect
    shear = d / 2 + float(rng.uniform(-0.12, 0.12)) * d
    n_rows = int(math.ceil(float(y.max()) / row_h)) + 3
    jit = rng.normal(0.0, 1.0, (n_rows + 2, eyes_around, 3))
    j0 = np.floor(y / row_h).astype(int)
    best = np.full((h, w), np.inf)
    second = np.full((h, w), np.inf)
    bdx = np.zeros((h, w))
    bdy = np.zeros((h, w))
    cell_j = np.zeros((h, w), int)
    cell_i = np.zeros((h, w), int)
    for k in (-1, 0, 1):
        j = j0 + k
        off = j * shear
        i = np.round((x - off) / d)
        dx = (x - (i * d + off) + circ / 2) % circ - circ / 2
        dy = y - (j + 0.5) * row_h
        dist = np.hypot(dx, dy)
        closer = dist < best
        second = np.where(closer, best, np.minimum(second, dist))
        best = np.where(closer, dist, best)
        bdx = np.where(closer, dx, bdx)
        bdy = np.where(closer, dy, bdy)
        cell_j = np.where(closer, j + 1, cell_j)
        cell_i = np.where(closer, i.astype(int) % eyes_around, cell_i)
    cell = jit[np.clip(cell_j, 0, n_rows + 1), cell_i]          # (h, w, 3) per-eye randoms
    r = best / (0.5 * d)
    dome = np.clip(1 - r**2, 0, 1)
    seam = np.exp(-((second - best) / (0.07 * d)) ** 2)
    lx, ly = -0.35, -0.94                                        # light from the upper left
    shade = 1 + 0.45 * (bdx * lx + bdy * ly) / (0.5 * d) * np.sqrt(dome + 0.05)
    spot = np.exp(-(bdx**2 + (bdy - 0.15 * d) ** 2) / (0.11 * d) ** 2)
    rim = np.exp(-((r - 0.72) / 0.12) ** 2)
    mod = (0.72 + 0.38 * dome) * shade * (1 - 0.55 * seam) * (1 + 0.06 * cell[..., 0])
    img = base[None, None, :] * mod[..., None]
    yellow = np.clip(0.15 + 0.1 * cell[..., 1], 0, 0.4)[..., None]
    img = img * (1 - yellow * rim[..., None]) + yellow * rim[..., None] * (
        img * np.array([1.2, 1.1, 0.75]))
    brown = np.array([0.30, 0.22, 0.12])
    img = img * (1 - 0.7 * spot[..., None]) + 0.7 * spot[..., None] * brown
    img *= 1 + 0.03 * rng.normal(size=(h, w, 1))
    img *= base.mean() / img.mean()
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def soil_texture(rng: np.random.Generator, size: int = 512) -> NDArray[np.uint8]:
    """Bare field soil: a brown of drawn brightness, coarse and fine mottling, scattered grains.

    Parameters
    ----------
    rng : numpy.random.Generator
    size : int
        Side of the square, seamlessly tiling image in pixels.

    Returns
    -------
    (size, size, 3) uint8 ndarray
    """
    base = np.array([0.50, 0.39, 0.29]) * rng.uniform(0.9, 1.1)
    coarse = periodic_noise(rng, (size, size), 1.4)
    fine = periodic_noise(rng, (size, size), 0.3)
    mod = 1 + 0.12 * coarse + 0.10 * fine
    img = base[None, None, :] * mod[..., None]
    grains = rng.random((size, size)) < 0.04
    img[grains] *= rng.uniform(0.55, 1.35, (int(grains.sum()), 1))
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def mulch_texture(rng: np.random.Generator, size: int = 256) -> NDArray[np.uint8]:
    """Mulch under the rows: a near-black with wrinkles stretched along the columns (x).

    Parameters
    ----------
    rng : numpy.random.Generator
    size : int
        Side of the square, seamlessly tiling image in pixels.

    Returns
    -------
    (size, size, 3) uint8 ndarray
    """
    base = np.array([0.14, 0.13, 0.12]) * rng.uniform(0.85, 1.15)
    wrinkles = periodic_noise(rng, (size, size), 1.2, anisotropy=4.0)
    fine = periodic_noise(rng, (size, size), 0.4)
    mod = 1 + 0.25 * wrinkles + 0.08 * fine
    img = base[None, None, :] * np.clip(mod, 0.3, 2.0)[..., None]
    return np.clip(img * 255, 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------------------------
# mango trees and orchards
# --------------------------------------------------------------------------------------------


def leaf_atlas(rng: np.random.Generator,
               colours: tuple[ArrayLike, ArrayLike, ArrayLike], young_fraction: float,
               old_fraction: float) -> tuple[NDArray[np.uint8], NDArray[np.int64]]:
    """A texture atlas of mango leaf colours and the colour class of each cell.

    Parameters
    ----------
    rng : numpy.random.Generator
    colours : three (3,) array_like
        Mean albedo of green, young (reddish) and old (purplish) leaves, sRGB in [0, 1]
        (:data:`sim.mango_tree.LEAF_GREEN_RGB`, ``YOUNG_LEAF_RGB``, ``OLD_LEAF_RGB``).
    young_fraction, old_fraction : float
        Share of young and old cells (``MangoTreeParams.young_leaf_fraction`` and
        ``old_leaf_fraction``); the rest are green.

    Returns
    -------
    atlas : (128, 128, 3) uint8 ndarray
        :data:`LEAF_ATLAS_CELLS` x :data:`LEAF_ATLAS_CELLS` cells of
        :data:`LEAF_ATLAS_CELL_PX` x :data:`LEAF_ATLAS_CELL_PX` pixels; each cell is one leaf's
        colour with a paler midrib along its columns and darker edges.
    kind : (256,) int64 ndarray
        0 green, 1 young (reddish), 2 old (purplish), per cell in row-major order.
    """
    n = LEAF_ATLAS_CELLS * LEAF_ATLAS_CELLS
    u = rng.uniform(size=n)
    kind = np.where(u < young_fraction, 1, np.where(u < young_fraction + old_fraction, 2, 0))
    bases = np.array(colours)
    px = LEAF_ATLAS_CELL_PX
    x = (np.arange(px) + 0.5) / px - 0.5
    across = 1.0 - 0.35 * (2 * np.abs(x)) ** 2            # darker towards the edges
    across[px // 2 - 1: px // 2 + 1] += 0.25               # paler midrib
    atlas = np.zeros((LEAF_ATLAS_CELLS * px, LEAF_ATLAS_CELLS * px, 3))
    for k in range(n):
        colour = bases[kind[k]] * (1 + rng.uniform(-0.18, 0.18)) * (
            1 + rng.uniform(-0.08, 0.08, 3))
        along = 1.0 + 0.08 * rng.normal(size=px)[:, None]
        cell = colour[None, None, :] * (across[None, :] * along)[..., None]
        r, c = divmod(k, LEAF_ATLAS_CELLS)
        atlas[r * px:(r + 1) * px, c * px:(c + 1) * px] = cell
    return _to_u8(atlas), kind


def fruit_skin_texture(rng: np.random.Generator, base_rgb: ArrayLike, *, blush_rgb: ArrayLike,
                       blush: float = 0.0, size: tuple[int, int] = (64, 32)
                       ) -> NDArray[np.uint8]:
    """A mango skin: smooth green with pale lenticels and an optional red blush.

    Parameters
    ----------
    rng : numpy.random.Generator
    base_rgb : (3,) array_like
        Mean skin albedo, sRGB in [0, 1].
    blush_rgb : (3,) array_like
        Albedo at the centre of the blush (:data:`sim.mango_tree.BLUSH_RGB`).
    blush : float
        Share of the skin covered by the blush (0: none). The blush is a soft patch on one side,
        biased towards the stalk end (rows near 0), where real fruit colour first.
    size : (int, int)
        ``(width, height)``: longitude x latitude, as MuJoCo maps a 2-D texture onto an
        ellipsoid.

    Returns
    -------
    (height, width, 3) uint8 ndarray
    """
    w, h = size
    base = np.asarray(base_rgb, np.float64)
    mottle = 1 + 0.04 * periodic_noise(rng, (h, w), 1.5)
    img = base[None, None, :] * mottle[..., None]
    if blush > 0:
        lon = np.linspace(0, 2 * math.pi, w, endpoint=False)[None, :]
        lat = np.linspace(0, 1, h)[:, None]
        centre = float(rng.uniform(0, 2 * math.pi))
        dlon = np.angle(np.exp(1j * (lon - centre)))
        field = np.cos(dlon / 2) ** 2 * (1.2 - lat) + 0.25 * periodic_noise(rng, (h, w), 1.2)
        thresh = np.quantile(field, 1 - blush)
        weight = np.clip((field - thresh) / 0.25 + 0.5, 0, 1)[..., None]
        img = img * (1 - weight) + np.asarray(blush_rgb)[None, None, :] * weight * mottle[..., None]
    dots = rng.uniform(size=(h, w)) < 0.03
    img[dots] = np.minimum(img[dots] * 1.25, 1.0)
    return _to_u8(img)


def bark_texture(rng: np.random.Generator, base_rgb: ArrayLike, size: int = 64
                 ) -> NDArray[np.uint8]:
    """Mango bark: ``base_rgb`` with ridges stretched along the columns (x) and mottling.

    Parameters
    ----------
    rng : numpy.random.Generator
    base_rgb : (3,) array_like
        Mean albedo, sRGB in [0, 1] (:data:`sim.mango_tree.WOOD_RGB`).
    size : int
        Side of the square, seamlessly tiling image in pixels.

    Returns
    -------
    (size, size, 3) uint8 ndarray
    """
    ridges = periodic_noise(rng, (size, size), 1.2, anisotropy=4.0)
    fine = periodic_noise(rng, (size, size), 0.4)
    mod = 1 + 0.08 * ridges + 0.05 * fine
    return _to_u8(np.asarray(base_rgb)[None, None, :] * mod[..., None])


def sign_texture(number: int, size: tuple[int, int] = (96, 64)) -> NDArray[np.uint8]:
    """A white tree-number sign with the number in dark paint (draws nothing at random).

    Parameters
    ----------
    number : int
        The number painted on the sign.
    size : (int, int)
        ``(width, height)``.

    Returns
    -------
    (height, width, 3) uint8 ndarray
    """
    w, h = size
    img = np.full((h, w, 3), 235, np.uint8)
    text = str(int(number))
    scale = 1.6 if len(text) <= 2 else 1.1
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 4)
    cv2.putText(img, text, ((w - tw) // 2, (h + th) // 2), cv2.FONT_HERSHEY_SIMPLEX, scale,
                (25, 25, 30), 4, cv2.LINE_AA)
    return img


def orchard_ground_texture(rng: np.random.Generator, size: int = 256) -> NDArray[np.uint8]:
    """The orchard floor under the mango trees: an olive-brown with coarse and fine mottling.

    Parameters
    ----------
    rng : numpy.random.Generator
    size : int
        Side of the square, seamlessly tiling image in pixels.

    Returns
    -------
    (size, size, 3) uint8 ndarray
    """
    base = np.array([0.30, 0.30, 0.20])
    mod = 1 + 0.15 * periodic_noise(rng, (size, size), 1.3) + 0.1 * periodic_noise(
        rng, (size, size), 0.3)
    return np.clip(base[None, None, :] * mod[..., None] * 255, 0, 255).astype(np.uint8)
