"""``testbed count``: mango counting (chapter 5, methods A-D) on image files.

``testbed count IMAGES... --method A|B|C|D [--model DIR] [--scale S] [--out DIR]`` writes
``counts.csv`` (``image,count``, one row per image) and ``<stem>_overlay.png`` (detections
outlined). Methods B-D need trained models: ``--model DIR`` names a folder written by
:func:`save_models` (``method_b.npz``, ``segmenter.npz``, ``method_c.json``) or by ``testbed
count train`` on the user's labelled images (:mod:`scenarios.commands.count_train`, which adds
``model.json`` with the methods it holds and its scale rule); without it the
testbed trains them on its own synthetic calibration set (:func:`sim.mango.image_set`, seed 1)
the first time and keeps them in ``$XDG_CACHE_HOME/vismon/mango-models-v1-r3`` (default
``~/.cache``). ``--scale`` is the image width over the native 4752-px width of the chapter's
camera, which sizes every pixel parameter; by default it is the model's scale rule (a ``count
train`` model measured its fruit size on the labels), else the image's own width / 4752, i.e.
the image is taken to be a whole frame of that camera.
"""

from __future__ import annotations

import csv
import enum
import io
import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2

from recordings.atomic import atomic_dir, write_text_atomic
from recordings.errors import RecordingFormatError
from recordings.image_masks import SkippedImage, image_files, read_image
from recordings.text import read_text_file
from scenarios.config import ConfigError
from scenarios.outputs import output_folder

if TYPE_CHECKING:
    from scenarios.runners.mango_counting import MangoCountingConfig

__all__ = ["CountCommandConfig", "CountMethod", "CountResult", "count_files", "default_model_dir",
           "load_models", "models_config", "save_models"]

Progress = Callable[[int, int, str], None]
MODEL_VERSION = 1
#: Version of the recipe that builds the default models (training and calibration of
#: :mod:`scenarios.runners.mango_counting`); bumped when it changes, so a cache built by an older
#: recipe is rebuilt instead of reused.
DEFAULT_RECIPE = 3


def default_model_dir() -> Path:
    """Where the default models live (built on first use)."""
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "vismon" / f"mango-models-v{MODEL_VERSION}-r{DEFAULT_RECIPE}"


def write_models(models: dict, folder: Path, meta: dict[str, Any] | None = None) -> None:
    """Write the models that ``models`` holds into an existing (temporary) folder.

    ``method_b.npz`` (B's classifier), ``segmenter.npz`` (C's segmenter) when C was trained,
    ``method_c.json`` (the parameters of A, C and A inside D, versioned) and, with ``meta``,
    ``model.json`` (how a ``count train`` model was made: methods, labels, scale rule).
    """
    if "B" in models:
        models["B"].save(folder / "method_b.npz")
    if "C" in models:
        models["C"].save(folder / "segmenter.npz")
    params: dict[str, Any] = {"version": MODEL_VERSION}
    if models.get("method_c_params") is not None:
        params["method_c"] = asdict(models["method_c_params"])
    for k in ("method_a", "method_a_d"):
        if models.get(k) is not None:
            params[k] = asdict(models[k])
    (folder / "method_c.json").write_text(json.dumps(params, indent=2))
    if meta is not None:
        (folder / "model.json").write_text(json.dumps(meta, indent=2) + "\n")


def save_models(models: dict, folder: str | Path) -> Path:
    """Write method B's classifier, method C's segmenter and the parameters to a folder.

    The folder is assembled beside its target and renamed into place when complete
    (:func:`recordings.atomic.atomic_dir`), so an error leaves no partial folder behind.
    """
    folder = Path(folder)
    with atomic_dir(folder) as tmp:
        write_models(models, tmp)
    return folder


_MODEL_FILES = {"B": "method_b.npz", "C": "segmenter.npz", "D": "segmenter.npz"}


def load_models(folder: str | Path) -> dict:
    """Read a folder written by :func:`save_models` or ``count train``.

    A folder of the default models holds every file; a ``count train`` folder holds those of
    the methods its ``model.json`` lists. A wrong folder names the missing file; the methods a
    folder can count with are in the result's ``"methods"``.
    """
    from algorithms.counting.method_b import MethodB
    from algorithms.counting.method_c import MethodCParams
    from algorithms.segmentation.dense import DenseSegmenter
    from scenarios.commands.count_train import read_model_meta

    folder = Path(folder)
    if not folder.is_dir():
        raise RecordingFormatError(f"{folder}: no such counting model folder")
    meta = read_model_meta(folder)
    methods = list(meta.get("methods", [])) if meta else ["A", "B", "C", "D"]
    need = [*sorted({_MODEL_FILES[m] for m in methods if m in _MODEL_FILES}), "method_c.json"]
    for name in need:
        if not (folder / name).is_file():
            raise RecordingFormatError(f"{folder}: not a counting model folder ({name} missing; "
                                       f"expected {', '.join(need)})")
    try:
        params = json.loads(read_text_file(folder / "method_c.json", "method C's parameters "
                                           "(JSON)"))
        if not isinstance(params, dict):
            raise ValueError(f"expected a JSON object, got {type(params).__name__}")
        if params.get("version") != MODEL_VERSION:
            raise ValueError(f"version {params.get('version')!r}, expected {MODEL_VERSION}")
        from algorithms.counting.method_a import MethodAParams

        extra: dict[str, Any] = {k: MethodAParams(**{n: tuple(v) if isinstance(v, list) else v
                                                     for n, v in params[k].items()})
                                 for k in ("method_a", "method_a_d") if k in params}
        if "method_c" in params:
            extra["method_c_params"] = MethodCParams(**params["method_c"])
        elif "C" in methods:
            raise KeyError("method_c")
    except (ValueError, KeyError, TypeError, AttributeError, RecursionError) as exc:
        raise RecordingFormatError(f"{folder / 'method_c.json'}: not a method C parameter file "
                                   f"({exc})") from None
    out: dict[str, Any] = {"methods": methods, "meta": meta, **extra}
    if "B" in methods:
        out["B"] = MethodB.load(folder / "method_b.npz")
    if "C" in methods or "D" in methods:
        out["C"] = DenseSegmenter.load(folder / "segmenter.npz")
    return out


def _default_models(progress: Progress | None) -> dict:
    folder = default_model_dir()
    if (folder / "method_c.json").is_file():
        return load_models(folder)
    from scenarios.runners.mango_counting import MangoCountingConfig, calibrate, train_models
    from sim.mango import image_set

    calibration = image_set("calibration", 1)
    config = MangoCountingConfig()
    models = train_models(calibration, config, 1, progress)
    for k in ("train_b_s", "train_c_s", "neighbours", "neighbour_f1"):
        models.pop(k, None)  # calibration_segmentation stays for calibrate("C")
    for m in ("A", "B", "C", "D"):
        config = calibrate(m, calibration, models, config, progress)
    models["B"].params = config.method_b
    models["method_a"], models["method_a_d"] = config.method_a, config.method_a_d
    save_models(models, folder)
    return models


def models_config(models: dict) -> MangoCountingConfig:
    """The counting configuration with the parameters a model folder carries (C's, A's, D's)."""
    from scenarios.runners.mango_counting import MangoCountingConfig

    config = MangoCountingConfig()
    if "method_c_params" in models:
        config = replace(config, method_c=models["method_c_params"])
    for k in ("method_a", "method_a_d"):
        if models.get(k) is not None:
            config = replace(config, **{k: models[k]})
    return config


class CountMethod(enum.StrEnum):
    """Chapter 5's counting methods (5.2)."""

    A = "A"  # Payne et al.'s filters and blobs
    B = "B"  # Linker et al.'s KNN, blob extension and ellipse grouping
    C = "C"  # chapter 4's segmenter with colour filters
    D = "D"  # C's mask, then A


@dataclass(frozen=True, kw_only=True)
class CountCommandConfig:
    """Configuration of ``testbed count``.

    Attributes
    ----------
    method : CountMethod
    scale : float or None
        Image width over the native 4752-px width of the chapter's camera, which sizes every
        pixel parameter; None takes each image as a whole frame of that camera (its width /
        4752).
    """

    method: CountMethod
    scale: float | None = None

    def __post_init__(self) -> None:
        if self.scale is not None and not (math.isfinite(self.scale) and self.scale > 0):
            raise ConfigError(f"scale: expected a positive number or null, got {self.scale}")


@dataclass(frozen=True)
class CountResult:
    """What ``testbed count`` counted (the content of ``counts.json``).

    Attributes
    ----------
    method : CountMethod
    images : list of dict
        Per image: ``image``, ``count`` and the detections' ``centres_xy``.
    out_dir : Path
    skipped : list of SkippedImage
        Images left out by ``skip_bad`` (listed in ``counts.json`` when there are any).
    """

    method: CountMethod
    images: list[dict[str, Any]]
    out_dir: Path
    skipped: list[SkippedImage] = field(default_factory=list)

    @property
    def total(self) -> int:
        """Fruit counted over all images."""
        return int(sum(r["count"] for r in self.images))

    def summary(self) -> dict[str, Any]:
        """The ``counts.json`` mapping."""
        out: dict[str, Any] = {"method": self.method.value, "images": self.images,
                               "total": self.total}
        if self.skipped:
            out["skipped"] = [s.as_dict() for s in self.skipped]
        return out


def count_files(images: Sequence[str | Path], out: str | Path, config: CountCommandConfig, *,
                model: str | Path | None = None, skip_bad: bool = False,
                progress: Progress | None = None) -> CountResult:
    """Count fruit in image files (or folders of them) with one method (module docstring).

    A corrupt, truncated or greyscale image stops the count with an error naming it; with
    ``skip_bad`` it is left out and listed in the result's ``skipped`` (and ``counts.json``).
    """
    from scenarios.runners.mango_counting import count_image

    method = config.method
    files = image_files(images)
    if not files:
        raise RecordingFormatError("no images given")
    # the output folder is claimed before the models are trained or loaded (minutes)
    with output_folder(out, "count", inputs=[*images, model]) as tmp:
        models: dict = {}
        if model is not None:
            models = load_models(model)
            if method.value not in models["methods"]:
                raise RecordingFormatError(f"{model}: holds no model of method {method.value} "
                                           f"(trained: {', '.join(models['methods'])}); "
                                           "train it with testbed count train --method")
        elif method != "A":
            models = _default_models(progress)
        if method in ("A", "D") and "method_a" not in models and model is None:
            models = _default_models(progress)  # A's thresholds are calibrated too
        from scenarios.commands.count_train import model_scale

        meta = models.get("meta")
        counting = models_config(models)
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["image", "count"])
        rows = []
        skipped: list[SkippedImage] = []
        from algorithms.counting import NATIVE_WIDTH_PX

        for i, f in enumerate(files):
            try:
                rgb = read_image(f, colour=True)
            except RecordingFormatError as exc:
                if not skip_bad:
                    raise
                skipped.append(SkippedImage(f, str(exc)))
                continue
            s = config.scale if config.scale is not None else \
                model_scale(meta, rgb.shape[1]) or rgb.shape[1] / NATIVE_WIDTH_PX
            res = count_image(method.value, rgb, s, models, counting)
            w.writerow([f.name, res.count])
            rows.append({"image": str(f), "count": res.count,
                         "centres_xy": res.centres_xy().round(1).tolist()})
            img = rgb.copy()
            for d in res.detections:
                x0, y0, x1, y1 = d.bbox
                cv2.rectangle(img, (x0, y0), (x1, y1), (255, 40, 40),
                              max(1, rgb.shape[1] // 500))
            cv2.imwrite(str(tmp / f"{f.stem}_overlay.png"),
                        cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
            if progress:
                progress(i + 1, len(files), "images")
        write_text_atomic(tmp / "counts.csv", buf.getvalue())
        if not rows:
            raise RecordingFormatError(f"no image could be read ({len(skipped)} skipped: "
                                       f"{skipped[0].reason})")
        result = CountResult(method, rows, Path(out), skipped)
        write_text_atomic(tmp / "counts.json", json.dumps(result.summary(), indent=2) + "\n")
    return result
