"""``testbed segment train`` and ``testbed segment predict``: the dense segmenter on image files.

``train --images DIR --masks DIR_OR_VIA_JSON --out MODEL.npz`` fits the dictionary, SVM and CRF
on an image + mask folder (see :mod:`recordings.image_masks`) and writes a versioned model
file. ``predict MODEL IMAGES... --out DIR`` writes, per image, ``<stem>_mask.png`` (255 =
fruit), ``<stem>_confidence.png`` (the SVM's fruit probability x 255) and
``<stem>_overlay.png`` (fruit outlined on the image), and ``summary.json``; with ``--masks``
it also scores the predictions (pixel accuracy, hits, misses, false alarms).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from algorithms.model_files import npz_model_format
from algorithms.segmentation.dense import (
    MODEL_FORMAT,
    DenseSegmenter,
    SegmentationParams,
    real_image_params,
)
from algorithms.segmentation.metrics import score_frames
from recordings.atomic import write_text_atomic
from recordings.errors import RecordingFormatError
from recordings.image_masks import (
    LabeledImage,
    MaskSource,
    SkippedImage,
    image_files,
    list_images,
    read_image,
    read_image_masks,
    write_mask_png,
)
from scenarios.config import ConfigError
from scenarios.outputs import check_output_file, output_folder

__all__ = ["PredictResult", "SegmentTrainConfig", "TrainResult", "overlay", "predict_files",
           "train_files"]

Progress = Callable[[int, int, str], None]


@dataclass(frozen=True, kw_only=True)
class SegmentTrainConfig:
    """Configuration of ``testbed segment train``.

    Attributes
    ----------
    segmentation : SegmentationParams
        The method of 4.2 (quick-shift, N = 2, CRF) with our additions for real images
        (:func:`algorithms.segmentation.dense.real_image_params`: own histogram, colour words,
        non-fruit samples near fruit); ``--set segmentation.own_histogram=false --set
        segmentation.colour_words=0 --set segmentation.svm.near_fraction=0`` is 4.2 exactly.
    seed : int
        Seed of the dictionary's k-means and the SVM's sampling.
    max_side : int or None
        Downscale images whose longer side exceeds this; the model remembers it and
        ``segment predict`` downscales the same way. 720 (the chapter's 720x480 frames): the
        superpixel sizes (4.2.3's kernel 2, distance 6) and the 12-pixel SIFT descriptor were
        set for frames of that size; native 970x605 pineapple frames gained 0.1 point of
        accuracy for 1.8 times the time (``real_image_params``' choice). None: native size.
    label_format : str
        With fruit labels instead of masks (``--labels``): their format
        (:data:`recordings.fruit_labels.FORMATS`; "auto" tells them apart).
    fruit_size_px : float or None
        Fruit length in pixels, to draw point labels as discs (None: the median size of the
        image's other labels).
    """

    segmentation: SegmentationParams = field(default_factory=real_image_params)
    seed: int = 0
    max_side: int | None = 720
    label_format: str = "auto"
    fruit_size_px: float | None = None

    def __post_init__(self) -> None:
        if self.max_side is not None and self.max_side < 16:
            raise ConfigError(f"max_side: expected at least 16 pixels or null, got "
                              f"{self.max_side}")
        from recordings.fruit_labels import FORMATS

        if self.label_format not in FORMATS:
            raise ConfigError(f"label_format: expected one of {', '.join(FORMATS)}, got "
                              f"{self.label_format!r}")
        if self.fruit_size_px is not None and not self.fruit_size_px > 0:
            raise ConfigError(f"fruit_size_px: expected a positive number or null, got "
                              f"{self.fruit_size_px}")


@dataclass(frozen=True)
class TrainResult:
    """What ``testbed segment train`` fitted: the model file and its training summary."""

    model: Path
    images: int
    train_s: float
    training: dict[str, Any]
    skipped: list[SkippedImage] = field(default_factory=list)
    #: True when fruit pixels were drawn from boxes or points (weak labels)
    weak_labels: bool = False

    @property
    def histograms(self) -> int:
        """Training histograms (superpixel neighbourhoods) the SVM saw."""
        return int(self.training["histograms"])


@dataclass(frozen=True)
class PredictResult:
    """What ``testbed segment predict`` wrote (the content of ``summary.json``).

    Attributes
    ----------
    model : str
    images : list of dict
        Per image: ``image``, ``fruit_fraction``, ``seconds``.
    median_seconds_per_image : float
    scores : dict or None
        Pixel accuracy, hit, miss and false-alarm rates, IoU, fruits and frames, when truth
        masks were given.
    out_dir : Path
    skipped : list of SkippedImage
        Images left out by ``skip_bad`` (listed in ``summary.json`` when there are any).
    """

    model: str
    images: list[dict[str, Any]]
    median_seconds_per_image: float
    scores: dict[str, Any] | None
    out_dir: Path
    skipped: list[SkippedImage] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` mapping."""
        out: dict[str, Any] = {"model": self.model, "images": self.images,
                               "median_seconds_per_image": self.median_seconds_per_image}
        if self.scores is not None:
            out["scores"] = self.scores
        if self.skipped:
            out["skipped"] = [s.as_dict() for s in self.skipped]
        return out


def _label_masks(images: str | Path, labels: str | Path, config: SegmentTrainConfig,
                 skipped: list[SkippedImage] | None) -> tuple[list[LabeledImage], bool]:
    """Masks drawn from fruit labels (:mod:`recordings.fruit_labels`); whether some are weak."""
    from recordings.fruit_labels import FruitLabelSource, read_labelled_images

    source = FruitLabelSource(labels, config.label_format)
    out, weak = [], False
    for f, rgb, lab in read_labelled_images(list_images(images), source, skipped=skipped):
        size = config.fruit_size_px or lab.median_size_px()
        if lab.count and not np.isfinite(size) and any(i.kind == "point" for i in lab.instances):
            raise RecordingFormatError(f"{lab.source}: point labels carry no fruit size; give "
                                       "fruit_size_px (--fruit-size)")
        weak = weak or lab.weak
        out.append(LabeledImage(f.stem, rgb, lab.instance_ids(rgb.shape[:2], 0.5 * size) > 0,
                                f))
    return out, weak


def train_files(images: str | Path, masks: str | Path | None, out: str | Path,
                config: SegmentTrainConfig | None = None, *, force: bool = False,
                skip_bad: bool = False, progress: Progress | None = None,
                labels: str | Path | None = None) -> TrainResult:
    """Train on an image + mask folder (or fruit labels); write the model; return its summary.

    ``masks`` is a mask folder or VIA JSON; or, with ``masks`` None, ``labels`` names fruit
    labels in any format of :mod:`recordings.fruit_labels`: polygons, circles and mask
    instances are drawn as they are; a box is drawn as its inscribed ellipse and a point as a
    disc of the fruit size, so a superpixel counts as fruit when most of its pixels fall inside
    (4.2's majority rule): **weak labels**, said in the result. ``out`` follows
    :func:`scenarios.outputs.check_output_file`: absent, or an earlier model (replaced only
    with ``force``); checked before the images are read. A corrupt image or mask stops the
    training with an error naming it; with ``skip_bad`` it is left out and listed in the
    result's ``skipped``.
    """
    config = config or SegmentTrainConfig()
    if (masks is None) == (labels is None):
        raise ConfigError("segment train: give masks or fruit labels (one of them)")
    check_output_file(out, "segment train", force=force, inputs=(images, masks, labels),
                      is_own=lambda p: npz_model_format(p) == MODEL_FORMAT)
    skipped: list[SkippedImage] = []
    weak = False
    if labels is not None:
        data, weak = _label_masks(images, labels, config, skipped if skip_bad else None)
    else:
        data = list(read_image_masks(images, masks, colour_images=True,
                                     skipped=skipped if skip_bad else None))
    if not data:
        raise RecordingFormatError(f"{images}: no image could be read with its mask "
                                   f"({len(skipped)} skipped)")
    rgbs, ms = [], []
    for d in data:
        rgb, m = _fit_size(d.rgb, config.max_side), d.mask
        if rgb.shape[:2] != m.shape:
            m = cv2.resize(m.astype(np.uint8), (rgb.shape[1], rgb.shape[0]),
                           interpolation=cv2.INTER_NEAREST).astype(bool)
        rgbs.append(rgb)
        ms.append(m)
    t0 = time.perf_counter()
    seg = DenseSegmenter(config.segmentation).fit(rgbs, ms, seed=config.seed, progress=progress)
    seg.training["max_side"] = config.max_side  # segment predict's default
    path = seg.save(out)
    return TrainResult(Path(path), len(rgbs), time.perf_counter() - t0, dict(seg.training),
                       skipped, weak)


def _fit_size(rgb: np.ndarray, max_side: int | None) -> np.ndarray:
    if not max_side or max(rgb.shape[:2]) <= max_side:
        return rgb
    s = max_side / max(rgb.shape[:2])
    return cv2.resize(rgb, (round(rgb.shape[1] * s), round(rgb.shape[0] * s)),
                      interpolation=cv2.INTER_AREA)


def overlay(rgb: np.ndarray, mask: np.ndarray, truth: np.ndarray | None = None) -> np.ndarray:
    """The image with the predicted fruit outlined in red (and the truth in yellow)."""
    out = rgb.copy()
    tint = out[mask].astype(np.float32) * 0.6 + np.array([255, 0, 0], np.float32) * 0.4
    out[mask] = tint.astype(np.uint8)
    for m, color in ((truth, (255, 255, 0)), (mask, (255, 0, 0))):
        if m is None:
            continue
        contours, _ = cv2.findContours(np.asarray(m, np.uint8), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(out, contours, -1, color, 1)
    return out


def predict_files(model: str | Path, images: Sequence[str | Path], out: str | Path, *,
                  masks: str | Path | None = None, max_side: int | None = None,
                  skip_bad: bool = False, progress: Progress | None = None) -> PredictResult:
    """Segment image files (or folders of them) with a saved model.

    Images are downscaled as the model's training images were (``max_side`` None: the
    model's own, from ``segment train --max-side``; a model that says nothing keeps the
    native size). A corrupt image (or its missing truth mask) stops the command with an
    error naming it; with ``skip_bad`` it is left out and listed in ``summary.json``.
    """
    if max_side is not None and (isinstance(max_side, bool) or max_side < 16):
        raise ConfigError(f"--max-side: expected at least 16 pixels, got {max_side}")
    seg = DenseSegmenter.load(model)
    if max_side is None:
        max_side = seg.training.get("max_side")
    files = image_files(images)
    truth = MaskSource(masks) if masks is not None else None
    with output_folder(out, "segment predict", inputs=[model, *images, masks]) as tmp:
        rows, preds, gts, times = [], [], [], []
        skipped: list[SkippedImage] = []
        for i, f in enumerate(files):
            try:
                rgb = read_image(f, colour=True)
                gt = truth.mask(f, rgb.shape[:2]) if truth is not None else None
            except RecordingFormatError as exc:
                if not skip_bad:
                    raise
                skipped.append(SkippedImage(f, str(exc)))
                continue
            rgb = _fit_size(rgb, max_side)
            t0 = time.perf_counter()
            r = seg.predict(rgb)
            times.append(time.perf_counter() - t0)
            write_mask_png(tmp / f"{f.stem}_mask.png", r.mask)
            cv2.imwrite(str(tmp / f"{f.stem}_confidence.png"),
                        np.clip(r.confidence * 255 + 0.5, 0, 255).astype(np.uint8))
            if gt is not None:
                if gt.shape != r.mask.shape:
                    gt = cv2.resize(gt.astype(np.uint8), (r.mask.shape[1], r.mask.shape[0]),
                                    interpolation=cv2.INTER_NEAREST).astype(bool)
                preds.append(r.mask)
                gts.append(gt)
            cv2.imwrite(str(tmp / f"{f.stem}_overlay.png"),
                        cv2.cvtColor(overlay(rgb, r.mask, gt), cv2.COLOR_RGB2BGR))
            rows.append({"image": str(f), "fruit_fraction": float(r.mask.mean()),
                         "seconds": times[-1]})
            if progress:
                progress(i + 1, len(files), "images")
        if not rows:
            raise RecordingFormatError(f"no image could be read ({len(skipped)} skipped: "
                                       f"{skipped[0].reason})")
        scores = None
        if preds:
            s = score_frames(preds, gts)
            scores = {"pixel_accuracy": s.pixel_accuracy, "hit_rate": s.hit_rate,
                      "miss_rate": s.miss_rate, "false_alarm_rate": s.false_alarm_rate,
                      "iou": s.iou, "fruits": s.fruits, "frames": s.frames}
        result = PredictResult(str(model), rows, float(np.median(times)), scores,
                               Path(out), skipped)
        write_text_atomic(tmp / "summary.json", json.dumps(result.summary(), indent=2) + "\n")
    return result
