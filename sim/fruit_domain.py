"""Domain randomisation of rendered fruit images over ranges measured on real ones.

A rendered canopy (:mod:`sim.mango`) is taken through what a real camera and scene do to an
image, each step drawn uniformly from a measured range (:class:`ImageDomainRanges`, usually
:meth:`ImageDomainRanges.from_statistics` of a real set's
:func:`algorithms.image_stats.summarise_statistics`, its 5th-95th percentiles), in the
order the camera applies them:

1. **exposure**: a gain that brings the image's median luma to the drawn value (applied again
   after the colour steps, whose clipping at black moves the median);
2. **white balance / lamp colour**: a shift of Cb and Cr over the whole image that brings the
   background's mean chroma to the drawn values;
3. **fruit colour**: a shift of Cb and Cr on the truth's fruit pixels (feathered over one pixel)
   that brings the fruit's mean chroma to the drawn values (cultivar, ripeness);
4. **optics**: a Gaussian blur whose sigma is found by bisection so that the sharpness at the
   common fruit scale (:data:`algorithms.image_stats.FRUIT_SCALE_PX`) equals the drawn
   value (never sharpened);
5. **sensor noise**: Gaussian noise raising the luma's noise sigma to the drawn value;
6. **compression**: JPEG at the drawn quality.

The truth (fruit ids, classes) is untouched: only the pixels change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from sim.errors import SceneError

__all__ = ["ImageDomainRanges", "randomise_image", "randomise_images"]

Span = tuple[float, float] | None


def _check(name: str, span: Span) -> None:
    if span is None:
        return
    if len(span) != 2 or not all(math.isfinite(v) for v in span) or span[0] > span[1]:
        raise SceneError(f"ImageDomainRanges.{name}: expected (lo, hi) with lo <= hi, got "
                         f"{span!r}")


@dataclass(frozen=True, kw_only=True)
class ImageDomainRanges:
    """Uniform ranges of the randomisation (module docstring); None leaves a step out.

    Attributes
    ----------
    luma_p50 : (lo, hi)
        Median luma (0-255).
    background_cb, background_cr, fruit_cb, fruit_cr : (lo, hi)
        Mean chroma of the background and of the fruit (8-bit YCbCr, 128 = grey).
    sharpness : (lo, hi)
        Variance of the luma's Laplacian at the common fruit scale.
    noise_sigma : (lo, hi)
        Luma noise sigma (Immerkaer).
    jpeg_quality : (lo, hi)
        1-100.
    """

    luma_p50: Span = None
    background_cb: Span = None
    background_cr: Span = None
    fruit_cb: Span = None
    fruit_cr: Span = None
    sharpness: Span = None
    noise_sigma: Span = None
    jpeg_quality: Span = None

    def __post_init__(self) -> None:
        for name in ("luma_p50", "background_cb", "background_cr", "fruit_cb", "fruit_cr",
                     "sharpness", "noise_sigma", "jpeg_quality"):
            _check(name, getattr(self, name))
        q = self.jpeg_quality
        if q is not None and not (1 <= q[0] and q[1] <= 100):
            raise SceneError(f"ImageDomainRanges.jpeg_quality: expected within 1-100, got {q}")

    @classmethod
    def from_statistics(cls, summary: dict[str, dict[str, float]]) -> ImageDomainRanges:
        """The 5th-95th percentile ranges of a set's statistics (a step without data: None)."""
        def span(key: str) -> Span:
            s = summary.get(key)
            if not s or not s.get("n"):
                return None
            return (float(s["p05"]), float(s["p95"]))

        return cls(**{k: span(k) for k in ("luma_p50", "background_cb", "background_cr",
                                           "fruit_cb", "fruit_cr", "sharpness",
                                           "noise_sigma", "jpeg_quality")})


def _ycc(rgb: NDArray) -> NDArray[np.float32]:
    return cv2.cvtColor(np.clip(rgb, 0, 255).astype(np.float32) / 255.0,
                        cv2.COLOR_RGB2YCrCb) * 255.0


def _rgb(ycc: NDArray[np.float32]) -> NDArray[np.float32]:
    return cv2.cvtColor(ycc / 255.0, cv2.COLOR_YCrCb2RGB) * 255.0


def randomise_image(rgb: NDArray[np.uint8], fruit: NDArray[np.bool_], fruit_px: float,
                    ranges: ImageDomainRanges, rng: np.random.Generator
                    ) -> tuple[NDArray[np.uint8], dict[str, Any]]:
    """One image through the randomisation (module docstring).

    Returns the new image and the values drawn (``None`` for a step left out).
    """
    from algorithms.image_stats import noise_sigma, sharpness

    def draw(span: Span) -> float | None:
        return None if span is None else float(rng.uniform(span[0], span[1]))

    drawn: dict[str, Any] = {}
    img = rgb.astype(np.float32)
    target = drawn["luma_p50"] = draw(ranges.luma_p50)
    if target is not None:
        med = float(np.median(_ycc(img)[..., 0]))
        img = img * float(np.clip(target / max(med, 1.0), 0.1, 10.0))
    ycc = _ycc(img)
    bg = ~fruit if (~fruit).any() else np.ones_like(fruit)
    for key, ch in (("background_cr", 1), ("background_cb", 2)):
        t = drawn[key] = draw(getattr(ranges, key))
        if t is not None:
            ycc[..., ch] += t - float(ycc[..., ch][bg].mean())
    if fruit.any():
        soft = cv2.GaussianBlur(fruit.astype(np.float32), (3, 3), 0)
        for key, ch in (("fruit_cr", 1), ("fruit_cb", 2)):
            t = drawn[key] = draw(getattr(ranges, key))
            if t is not None:
                ycc[..., ch] += soft * (t - float(ycc[..., ch][fruit].mean()))
    img = np.clip(_rgb(ycc), 0, 255)
    if target is not None:
        # the chroma shifts clip dark pixels at 0, which lifts the median: correct the gain once
        med = float(np.median(_ycc(img)[..., 0]))
        img = np.clip(img * float(np.clip(target / max(med, 1.0), 0.5, 2.0)), 0, 255)
    from algorithms.image_stats import FRUIT_SCALE_PX

    s = FRUIT_SCALE_PX / fruit_px if math.isfinite(fruit_px) and fruit_px > 0 else 1.0
    t = drawn["sharpness"] = draw(ranges.sharpness)
    drawn["blur_sigma_px"] = 0.0
    if t is not None and sharpness(_ycc(img)[..., 0], fruit_px) > t:
        lo, hi = 0.0, 3.0 / s  # up to three fruit-scale pixels
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            b = cv2.GaussianBlur(img, (0, 0), mid)
            if sharpness(_ycc(b)[..., 0], fruit_px) > t:
                lo = mid
            else:
                hi = mid
        drawn["blur_sigma_px"] = hi
        img = cv2.GaussianBlur(img, (0, 0), hi)
    t = drawn["noise_sigma"] = draw(ranges.noise_sigma)
    if t is not None:
        have = noise_sigma(_ycc(img)[..., 0])
        if t > have:
            # independent noise per channel: the luma's sigma is 0.67 of the channels'
            add = math.sqrt(t * t - have * have) / math.sqrt(0.299 ** 2 + 0.587 ** 2 +
                                                             0.114 ** 2)
            img = img + rng.normal(0.0, add, img.shape).astype(np.float32)
    out = np.clip(np.round(img), 0, 255).astype(np.uint8)
    q = drawn["jpeg_quality"] = draw(ranges.jpeg_quality)
    if q is not None:
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(out, cv2.COLOR_RGB2BGR),
                               [cv2.IMWRITE_JPEG_QUALITY, round(q)])
        if not ok:
            raise SceneError("randomise_image: JPEG encoding failed")
        out = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    return out, drawn


def randomise_images(images: list, ranges: ImageDomainRanges, seed: int) -> list:
    """Rendered canopies (:class:`sim.mango.MangoImage`) through :func:`randomise_image`.

    Image ``i`` draws from ``default_rng(SeedSequence(seed, spawn_key=(i,)))``; the truth is
    kept.
    """
    from sim.mango import MANGO_CLASSES

    fruit = MANGO_CLASSES.index("fruit")
    out = []
    for i, im in enumerate(images):
        sizes = [2 * f.ellipse[2] for f in im.fruits if f.counted and f.ellipse is not None]
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,)))
        rgb, _ = randomise_image(im.rgb, im.classes == fruit,
                                 float(np.median(sizes)) if sizes else math.nan, ranges, rng)
        out.append(replace(im, rgb=rgb))
    return out
