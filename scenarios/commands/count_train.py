"""``testbed count train``: chapter 5's counting models trained on the user's own labelled images.

``testbed count train --images DIR --labels PATH [--method all|A|B|C|D] --out MODEL`` reads the
images and their fruit labels (:mod:`recordings.fruit_labels`: YOLO boxes or polygons, VIA,
COCO, VOC, ACFR circles or boxes, point lists, polygon JSON, masks; one file, or a folder of
per-image files matched by stem), then does on them what :mod:`scenarios.runners.mango_counting`
does on the synthetic calibration set (5.2.3: the methods' thresholds are set on the
calibration set):

- method B's KNN pixel classifier is fitted on the labelled fruit pixels against every other
  pixel (no trunk labels: B's trunk histogram stays empty and rejects nothing);
- method C's dense segmenter (chapter 4) is fitted on the same masks and its Cb threshold set;
- the thresholds of A, B, C and of A inside D are tuned by the same coordinate ascent
  (:func:`scenarios.runners.mango_counting.calibrate`), scoring the detections against the
  labelled fruit (centre on the fruit's pixels or within the match radius).

Boxes and points are **weak pixel labels**: a box is drawn as its inscribed ellipse and a point
as a disc of the fruit size, so B's and C's pixel models learn from approximate fruit pixels;
the counts and centres that tune the thresholds are exact. ``model.json`` records the label
format, whether the pixel labels were weak, the images used and the scale rule.

**Scale.** Every pixel parameter of chapter 5 is sized for a 4752-px-wide frame where a mango is
about :data:`algorithms.counting.NATIVE_FRUIT_PX` long. The labels give the fruit's size in
these images, so the model stores ``scale = k * width / 4752`` with ``k`` the median over the
labelled fruit of (fruit length / native fruit length) / (image width / 4752); ``testbed count
--model`` then sizes each new image of the same camera by its width. ``--scale`` fixes it
instead.
"""

from __future__ import annotations

import enum
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from recordings.errors import RecordingFormatError
from recordings.fruit_labels import (
    FORMATS,
    FruitLabelSource,
    ImageFruitLabels,
    read_labelled_images,
)
from recordings.image_masks import SkippedImage, image_files
from scenarios.config import ConfigError
from scenarios.outputs import output_folder

__all__ = ["CountTrainConfig", "LabelledSet", "TrainMethods", "labelled_images",
           "scale_per_width", "train_from_labels", "train_labelled"]

Progress = Callable[[int, int, str], None]


class TrainMethods(enum.StrEnum):
    """Which models ``count train`` builds."""

    ALL = "all"
    A = "A"
    B = "B"
    C = "C"
    D = "D"


@dataclass(frozen=True, kw_only=True)
class CountTrainConfig:
    """Configuration of ``testbed count train``.

    Attributes
    ----------
    method : TrainMethods
        ``all`` (default) or one method; D needs C's segmenter, so D trains C too.
    label_format : str
        One of :data:`recordings.fruit_labels.FORMATS` ("auto": told apart by the files).
    label_classes : list of str or None
        Keep only labels of these classes (YOLO ids, COCO/VOC names, ACFR label column).
    allow_unlabelled : bool
        An image without a label file holds no fruit (YOLO's convention) instead of an error.
    scale : float or None
        Image width / 4752 for every image; None: from the labelled fruit sizes (module
        docstring).
    fruit_size_px : float or None
        Median fruit length in these images, in pixels, when the labels are points (they carry
        no size); ignored when ``scale`` is given.
    calibrate : bool
        Tune the thresholds on the labelled images (5.2.3); off keeps the chapter's values.
    seed : int
        Seed of B's pixel sampling and C's dictionary and SVM.
    neighbour_candidates : list of int
        Method C's neighbourhood sizes N tried (5.2.4 chose N = 1); with more than one, each is
        scored by a two-fold cross-validation inside the labelled images, which fits the
        segmenter five times instead of once.
    counting : dict
        Overrides of :class:`scenarios.runners.mango_counting.MangoCountingConfig` (e.g.
        ``{"calibration_passes": 1}``).
    """

    method: TrainMethods = TrainMethods.ALL
    label_format: str = "auto"
    label_classes: list[str] | None = None
    allow_unlabelled: bool = False
    scale: float | None = None
    fruit_size_px: float | None = None
    calibrate: bool = True
    seed: int = 1
    neighbour_candidates: list[int] = field(default_factory=lambda: [1])
    counting: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.label_format not in FORMATS:
            raise ConfigError(f"label_format: expected one of {', '.join(FORMATS)}, got "
                              f"{self.label_format!r}")
        for name in ("scale", "fruit_size_px"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ConfigError(f"{name}: expected a positive number or null, got {v}")

    def methods(self) -> list[str]:
        """The methods whose models are trained (D brings C)."""
        if self.method == TrainMethods.ALL:
            return ["A", "B", "C", "D"]
        return ["C", "D"] if self.method == TrainMethods.D else [self.method.value]


@dataclass(frozen=True)
class LabelledSet:
    """Labelled images as counting images with truth, and how they were sized.

    Attributes
    ----------
    images : list of sim.mango.MangoImage
        One per image: the fruit labels as counted fruit (``fruit_ids`` their drawn pixels,
        ``classes`` fruit / none), ``scale`` from the scale rule.
    labels : list of ImageFruitLabels
    scale_per_width : float
        ``k`` of the scale rule (module docstring).
    weak : bool
        Whether some pixel labels were drawn from boxes or points.
    skipped : list of SkippedImage
    """

    images: list
    labels: list[ImageFruitLabels]
    scale_per_width: float
    weak: bool
    skipped: list[SkippedImage]


def scale_per_width(widths: Sequence[int], labels: Sequence[ImageFruitLabels]) -> float:
    """``k`` of the scale rule (module docstring) from images of these widths and labels.

    The median over the labelled fruit with a size of (fruit length / native fruit length) /
    (image width / 4752); NaN when no fruit has a size (points only, or no fruit).
    """
    from algorithms.counting import NATIVE_FRUIT_PX, NATIVE_WIDTH_PX

    r = [f.size_px / NATIVE_FRUIT_PX / (w / NATIVE_WIDTH_PX)
         for w, lab in zip(widths, labels) for f in lab.instances if math.isfinite(f.size_px)]
    return float(np.median(r)) if r else float("nan")


def labelled_images(files: Sequence[Path], source: FruitLabelSource, *,
                    scale: float | None = None, fruit_size_px: float | None = None,
                    skip_bad: bool = False, progress: Progress | None = None) -> LabelledSet:
    """Read images and labels into counting images with truth (:class:`LabelledSet`)."""
    from algorithms.counting import NATIVE_FRUIT_PX, NATIVE_WIDTH_PX
    from sim.mango import MANGO_CLASSES, MangoFruitTruth, MangoImage

    rgbs, labs, kept = [], [], []
    skipped: list[SkippedImage] = []
    for f, rgb, lab in read_labelled_images(files, source,
                                            skipped=skipped if skip_bad else None):
        rgbs.append(rgb)
        labs.append(lab)
        kept.append(f)
        if progress:
            progress(len(kept) + len(skipped), len(files), "reading labelled images")
    if not kept:
        raise RecordingFormatError("no labelled image could be read" + (
            f" ({len(skipped)} skipped: {skipped[0].reason})" if skipped else ""))
    if scale is not None:
        k = float("nan")
    else:
        k = scale_per_width([rgb.shape[1] for rgb in rgbs], labs)
        if not math.isfinite(k) and fruit_size_px is not None:
            k = float(np.median([fruit_size_px / NATIVE_FRUIT_PX /
                                 (rgb.shape[1] / NATIVE_WIDTH_PX) for rgb in rgbs]))
        elif not math.isfinite(k):
            raise RecordingFormatError(f"{source.path}: the labels give no fruit size (points "
                                       "only, or no fruit); give --scale or fruit_size_px")
    fruit = MANGO_CLASSES.index("fruit")
    images = []
    for f, rgb, lab in zip(kept, rgbs, labs):
        s = scale if scale is not None else k * rgb.shape[1] / NATIVE_WIDTH_PX
        size = lab.median_size_px()
        radius = 0.5 * (size if math.isfinite(size) else
                        (fruit_size_px or s * NATIVE_FRUIT_PX))
        ids = lab.instance_ids(rgb.shape[:2], point_radius_px=radius)
        visible = np.bincount(ids.ravel(), minlength=lab.count + 1)
        truths = tuple(MangoFruitTruth(
            id=j + 1, visible_px=int(visible[j + 1]), full_px=int(visible[j + 1]),
            visible_fraction=1.0, centre_xy=inst.centre_xy, ellipse=None, in_bunch=False,
            bunch_id=None, counted=True) for j, inst in enumerate(lab.instances))
        images.append(MangoImage(
            name=f.name, rgb=rgb, fruit_ids=ids, classes=np.where(ids > 0, fruit, 0).astype(
                np.uint8), fruits=truths, true_count=lab.count, scale=float(s),
            set_name="labelled", camera_distance_m=float("nan"), lamps=0))
    return LabelledSet(images, labs, k, any(lab.weak for lab in labs), skipped)


def train_labelled(images: list, methods: Sequence[str], *, seed: int, calibrate: bool = True,
                   counting: dict[str, Any] | None = None,
                   progress: Progress | None = None) -> tuple[dict, Any]:
    """Train (and tune) the counting models on labelled counting images.

    Returns the models (as :func:`scenarios.commands.count.write_models` takes them) and the
    :class:`MangoCountingConfig` with the tuned thresholds.
    """
    from scenarios.runners.mango_counting import MangoCountingConfig, train_models
    from scenarios.runners.mango_counting import calibrate as tune

    config = replace(MangoCountingConfig(**(counting or {})), methods=list(methods))
    models = train_models(images, config, seed, progress)
    for k in ("train_b_s", "train_c_s", "neighbours", "neighbour_f1"):
        models.pop(k, None)
    if calibrate:
        for m in methods:
            config = tune(m, images, models, config, progress)
    models["B"].params = config.method_b
    models.pop("calibration_segmentation", None)
    models["method_a"], models["method_a_d"] = config.method_a, config.method_a_d
    return models, config


@dataclass(frozen=True)
class TrainFromLabelsResult:
    """What ``count train`` wrote (the content of ``model.json`` plus the folder)."""

    out_dir: Path
    meta: dict[str, Any]
    skipped: list[SkippedImage]


def train_from_labels(images: str | Path, labels: str | Path, out: str | Path,
                      config: CountTrainConfig, *, force: bool = False, skip_bad: bool = False,
                      progress: Progress | None = None) -> TrainFromLabelsResult:
    """``testbed count train``: read, train, tune and write a model folder (module docstring).

    The folder is written atomically; ``out`` may be absent or an earlier ``count train``
    folder (replaced with ``force``), never another folder or an input.
    """
    from scenarios.commands.count import write_models

    files = image_files([images])
    source = FruitLabelSource(labels, config.label_format, config.label_classes,
                              config.allow_unlabelled)
    with output_folder(out, "count-train", force=force, inputs=[images, labels]) as tmp:
        t0 = time.perf_counter()
        data = labelled_images(files, source, scale=config.scale,
                               fruit_size_px=config.fruit_size_px, skip_bad=skip_bad,
                               progress=progress)
        methods = config.methods()
        models, counting = train_labelled(
            data.images, methods, seed=config.seed, calibrate=config.calibrate,
            counting={"neighbour_candidates": config.neighbour_candidates, **config.counting},
            progress=progress)
        meta = {
            "methods": methods,
            "label_format": source.format, "labels": str(Path(labels)),
            "weak_pixel_labels": data.weak,
            "approximate_counts": any(lab.approximate_count for lab in data.labels),
            "images": [{"image": im.name, "fruit": im.true_count, "scale": round(im.scale, 5)}
                       for im in data.images],
            "scale_per_width": None if config.scale is not None else data.scale_per_width,
            "scale": config.scale, "calibrated": config.calibrate, "seed": config.seed,
            "train_s": round(time.perf_counter() - t0, 1),
            "thresholds": {"A": asdict(counting.method_a), "B": asdict(counting.method_b),
                           "D_method_a": asdict(counting.method_a_d or counting.method_a)},
        }
        write_models(models, tmp, meta)
    return TrainFromLabelsResult(Path(out), meta, data.skipped)


def model_scale(meta: dict[str, Any] | None, width: int) -> float | None:
    """The scale of a ``width``-px image under a trained model's scale rule (None: no rule)."""
    from algorithms.counting import NATIVE_WIDTH_PX

    if not meta:
        return None
    if meta.get("scale") is not None:
        return float(meta["scale"])
    k = meta.get("scale_per_width")
    return None if k is None else float(k) * width / NATIVE_WIDTH_PX


def read_model_meta(folder: str | Path) -> dict[str, Any] | None:
    """``model.json`` of a trained model folder, or None for a folder without one."""
    from recordings.text import read_text_file

    p = Path(folder) / "model.json"
    if not p.is_file():
        return None
    try:
        meta = json.loads(read_text_file(p, "a counting model description (JSON)"))
    except json.JSONDecodeError as exc:
        raise RecordingFormatError(f"{p}: not JSON ({exc.msg})") from None
    if not isinstance(meta, dict):
        raise RecordingFormatError(f"{p}: expected a JSON object")
    return meta
