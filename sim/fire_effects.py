"""Procedural flame and smoke composited over camera frames, with truth masks.

These model how early fires look, not what a detector wants to see (issue 5): every visual
property is drawn from the documented ranges of :class:`FlameParams` and :class:`SmokeParams`
with the caller's generator.

Flame: a tongue-shaped emitter that ignites at a chosen frame and grows (height linear in time,
width with its square root) up to its full size; rows sway more towards the tip (buoyant eddies,
a sum of sinusoids at flicker frequencies of 2-12 Hz with random phases, plus value noise), the
height flickers, and the colour runs from a white-yellow core near the base through orange to
red tips, with soft, partly transparent edges and an additive glow reflected on the surface
below.

Smoke: puffs emitted from a source that rise with a buoyant speed, drift, spread and thicken;
each puff is a soft blob with a turbulent (noise-modulated) boundary whose opacity fades with
age; the colour is white to grey-blue.

Truth: the flame mask is where the flame's opacity exceeds 0.3, the smoke mask where the smoke's
accumulated opacity exceeds 0.15; the first fire frame is the first frame with any truth pixel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import BYTE, NON_NEGATIVE, POSITIVE, UNIT, validated
from sim.errors import SceneError

__all__ = ["FlameEffect", "FlameParams", "SmokeEffect", "SmokeParams", "composite"]

FLAME_TRUTH_ALPHA = 0.3
SMOKE_TRUTH_ALPHA = 0.15


@dataclass(frozen=True, kw_only=True)
@validated(full_height_px=POSITIVE, full_width_px=POSITIVE, ignition_s=NON_NEGATIVE,
           growth_s=POSITIVE, opacity=UNIT, glow=NON_NEGATIVE)
class FlameParams:
    """One flame, in image pixels and seconds.

    Attributes
    ----------
    base_uv : (float, float)
        Image position of the flame's base (where it touches the fuel).
    full_height_px, full_width_px : float
        Size when fully grown (a 1 m flame at 1-20 m spans very different sizes: the caller
        sets these from the distance).
    ignition_s : float
        Time of ignition.
    growth_s : float
        Time to grow from ignition to full size.
    flicker_hz : (float, float)
        Range of the flicker frequencies (2-12 Hz).
    opacity : float
        Opacity of the core (0-1; below 1 the background shows through).
    glow : float
        Strength of the reflection on the surface below (0 = none).
    """

    base_uv: tuple[float, float] = (160.0, 200.0)
    full_height_px: float = 80.0
    full_width_px: float = 30.0
    ignition_s: float = 1.0
    growth_s: float = 6.0
    flicker_hz: tuple[float, float] = (2.0, 12.0)
    opacity: float = 0.95
    glow: float = 0.5

    def __post_init__(self) -> None:
        if self.full_height_px <= 0 or self.full_width_px <= 0 or self.growth_s <= 0:
            raise SceneError("FlameParams: sizes and growth_s must be positive")
        lo, hi = self.flicker_hz
        if not 0 < lo <= hi:
            raise SceneError(f"FlameParams.flicker_hz: expected 0 < low <= high, got "
                             f"{self.flicker_hz}")


@dataclass(frozen=True, kw_only=True)
@validated(start_s=NON_NEGATIVE, rise_px_s=NON_NEGATIVE, spread_px_s=NON_NEGATIVE,
           puffs_per_s=POSITIVE, lifetime_s=POSITIVE, max_opacity=UNIT, color=BYTE)
class SmokeParams:
    """One smoke source.

    Attributes
    ----------
    source_uv : (float, float)
        Image position where the smoke appears.
    start_s : float
    rise_px_s : float
        Buoyant rise speed.
    drift_px_s : float
        Sideways drift (wind).
    spread_px_s : float
        Growth rate of a puff's radius.
    puffs_per_s : float
    lifetime_s : float
    max_opacity : float
        Opacity of a fresh puff (thickening comes from overlapping puffs).
    color : (int, int, int)
        RGB, white to grey-blue.
    """

    source_uv: tuple[float, float] = (160.0, 180.0)
    start_s: float = 1.0
    rise_px_s: float = 18.0
    drift_px_s: float = 4.0
    spread_px_s: float = 5.0
    puffs_per_s: float = 6.0
    lifetime_s: float = 6.0
    max_opacity: float = 0.35
    color: tuple[int, int, int] = (215, 218, 225)


def _value_noise(rng: np.random.Generator, shape: tuple[int, int], cells: int) -> NDArray:
    small = rng.uniform(-1, 1, (max(2, shape[0] // cells + 2), max(2, shape[1] // cells + 2)))
    return cv2.resize(small.astype(np.float32), (shape[1], shape[0]),
                      interpolation=cv2.INTER_CUBIC)


@dataclass
class FlameEffect:
    """A flame's appearance over time; :meth:`render` gives colour, opacity and glow."""

    params: FlameParams
    rng: np.random.Generator
    _phases: NDArray = field(init=False)
    _freqs: NDArray = field(init=False)

    def __post_init__(self) -> None:
        lo, hi = self.params.flicker_hz
        self._freqs = self.rng.uniform(lo, hi, 4)
        self._phases = self.rng.uniform(0, 2 * math.pi, 4)

    def growth(self, t_s: float) -> float:
        """0 before ignition, rising to 1 at full size."""
        p = self.params
        return float(np.clip((t_s - p.ignition_s) / p.growth_s, 0.0, 1.0)) if \
            t_s >= p.ignition_s else 0.0

    def render(self, t_s: float, shape: tuple[int, int]
               ) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32]]:
        """``(rgb, alpha, glow)`` float32 images for an image of ``shape`` (H, W)."""
        h, w = shape
        rgb = np.zeros((h, w, 3), np.float32)
        alpha = np.zeros((h, w), np.float32)
        glow = np.zeros((h, w, 3), np.float32)
        if t_s < self.params.ignition_s:
            return rgb, alpha, glow
        p = self.params
        g = max(self.growth(t_s), 0.05)  # a just-lit flame is small, not absent
        flick = 1.0 + 0.15 * float(np.sum(np.sin(2 * math.pi * self._freqs * t_s
                                                 + self._phases))) / 4
        height = p.full_height_px * g * flick
        half = 0.5 * p.full_width_px * math.sqrt(g)
        u0, v0 = p.base_uv
        top = int(max(0, math.floor(v0 - 1.3 * height)))
        bottom = int(min(h, math.ceil(v0 + 2)))
        left = int(max(0, math.floor(u0 - 3 * half - 0.3 * height)))
        right = int(min(w, math.ceil(u0 + 3 * half + 0.3 * height)))
        if bottom <= top or right <= left:
            return rgb, alpha, glow
        yy, xx = np.mgrid[top:bottom, left:right].astype(np.float32)
        s = np.clip((v0 - yy) / max(height, 1.0), 0.0, 1.3)  # 0 at the base, 1 at the tip
        sway = np.zeros_like(s)
        for f, ph, k in zip(self._freqs, self._phases, range(4)):
            sway += np.sin(2 * math.pi * f * t_s + ph + (1.5 + k) * 3.0 * s)
        sway *= 0.25 * (0.4 * height) * s * s
        noise = _value_noise(self.rng, s.shape, 6)
        width = half * np.power(np.clip(1.0 - s / 1.15, 0.0, 1.0), 0.6) * (1 + 0.3 * noise)
        d = np.abs(xx - (u0 + sway)) / np.maximum(width, 0.5)
        body = np.clip(1.0 - d * d, 0.0, 1.0) * (s <= 1.15) * (yy <= v0 + 1)
        heat = np.clip(body * (1.0 - 0.8 * s), 0.0, 1.0)  # hottest at the base and the centre
        core = np.array([255, 250, 215], np.float32)
        mid = np.array([255, 165, 35], np.float32)
        tip = np.array([215, 55, 15], np.float32)
        t1 = np.clip((heat - 0.35) / 0.65, 0, 1)[..., None]
        t2 = np.clip(heat / 0.35, 0, 1)[..., None]
        col = np.where(heat[..., None] > 0.35, mid + (core - mid) * t1, tip + (mid - tip) * t2)
        a = p.opacity * np.clip(body * 1.6, 0, 1) * np.clip(1.2 - 0.5 * s, 0, 1)
        rgb[top:bottom, left:right] = col
        alpha[top:bottom, left:right] = a
        if p.glow > 0:  # reflection on the surface below the base
            ry = np.arange(h, dtype=np.float32)[:, None]
            rx = np.arange(w, dtype=np.float32)[None, :]
            r = np.exp(-(((rx - u0) / (2.5 * half + 4)) ** 2) - (((ry - v0) / (0.25 * height
                                                                                + 3)) ** 2))
            r = np.where(ry >= v0, r, 0.0)
            glow[:] = (p.glow * g * r)[..., None] * np.array([120, 60, 15], np.float32)
        return rgb, alpha, glow


@dataclass
class SmokeEffect:
    """A smoke plume made of puffs; :meth:`render` gives colour and accumulated opacity."""

    params: SmokeParams
    rng: np.random.Generator

    def __post_init__(self) -> None:
        p = self.params
        n = int(math.ceil(p.puffs_per_s * 600))  # enough puffs for ten minutes
        self._birth = p.start_s + np.cumsum(self.rng.exponential(1.0 / p.puffs_per_s, n))
        self._jitter = self.rng.normal(0, 1, (n, 4))

    def render(self, t_s: float, shape: tuple[int, int]
               ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """``(rgb, alpha)`` float32 images for an image of ``shape`` (H, W)."""
        h, w = shape
        p = self.params
        alpha = np.zeros((h, w), np.float32)
        live = np.nonzero((self._birth <= t_s) & (self._birth > t_s - p.lifetime_s))[0]
        if live.size == 0:
            return np.zeros((h, w, 3), np.float32), alpha
        transmit = np.ones((h, w), np.float32)
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        for i in live:
            age = t_s - self._birth[i]
            j = self._jitter[i]
            cx = p.source_uv[0] + (p.drift_px_s + 3.0 * j[0]) * age + 2.0 * j[2]
            cy = p.source_uv[1] - (p.rise_px_s * (1 + 0.2 * j[1])) * age
            rad = 3.0 + p.spread_px_s * age * (1 + 0.2 * j[3])
            r2 = ((xx - cx) ** 2 + (yy - cy) ** 2) / (rad * rad)
            blob = np.exp(-2.0 * r2)
            op = p.max_opacity * (1.0 - age / p.lifetime_s) * min(1.0, age / 0.5 + 0.2)
            transmit *= 1.0 - op * blob
        turb = 1.0 + 0.35 * _value_noise(self.rng, (h, w), 8)
        alpha = np.clip((1.0 - transmit) * turb, 0.0, 0.95).astype(np.float32)
        rgb = np.broadcast_to(np.array(p.color, np.float32), (h, w, 3)).copy()
        return rgb, alpha


def composite(background: NDArray[np.uint8], t_s: float, flames: list[FlameEffect],
              smokes: list[SmokeEffect]) -> tuple[NDArray[np.uint8], NDArray[np.bool_],
                                                   NDArray[np.bool_]]:
    """Frame at ``t_s``: smoke over the background, flames over that, glow added.

    Returns the frame and the flame and smoke truth masks.
    """
    if background.ndim != 3 or background.shape[2] != 3 or background.dtype != np.uint8:
        raise SceneError(f"background: expected (H, W, 3) uint8, got {background.shape} "
                         f"{background.dtype}")
    h, w = background.shape[:2]
    out = background.astype(np.float32)
    flame_mask = np.zeros((h, w), bool)
    smoke_mask = np.zeros((h, w), bool)
    glow_total = np.zeros((h, w, 3), np.float32)
    for s in smokes:
        rgb, a = s.render(t_s, (h, w))
        out = out * (1 - a[..., None]) + rgb * a[..., None]
        smoke_mask |= a > SMOKE_TRUTH_ALPHA
    for f in flames:
        rgb, a, glow = f.render(t_s, (h, w))
        out = out * (1 - a[..., None]) + rgb * a[..., None]
        glow_total += glow
        flame_mask |= a > FLAME_TRUTH_ALPHA
    out += glow_total
    return np.clip(out + 0.5, 0, 255).astype(np.uint8), flame_mask, smoke_mask
