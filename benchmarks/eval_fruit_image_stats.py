"""Real fruit images against simulated ones: the statistics domain randomisation must cover.

Run: ``python benchmarks/eval_fruit_image_stats.py [--data DIR] [--sim-images N] [--out F.json]``.

For every labelled real set of ``../shared/data/fruit`` (MANIFEST.md: ACFR apples with circle
labels, ACFR mangoes with polygons, the MangoYOLO night tile with YOLO boxes, the MangoNet day
trees with masks, the conveyor pineapples with VIA polygons) and for the simulated night
canopies of chapter 5 (:func:`sim.mango.image_set`, calibration set, seed 1), each image's
statistics (:func:`algorithms.image_stats.image_statistics`: fruit and background
colour in YCbCr and CIELAB, fruit length, sharpness and noise at a common fruit scale,
exposure, JPEG quality) and per set their median and 5th-95th percentile range. The table is
the measured range a randomised world has to span; where the simulated range does not overlap a
real one, the simulation is not yet like that data. Labels drawn from boxes (YOLO) colour the
fruit with the ellipse inscribed in each box.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from _report import SHARED_DATA, emit, machine  # noqa: E402  (benchmarks/ helper)

from algorithms.image_stats import STAT_KEYS, image_statistics, summarise_statistics
from recordings.fruit_labels import FruitLabelSource, read_labelled_images
from recordings.image_masks import jpeg_quality, list_images

#: (name, images folder, labels, format) under the shared fruit folder
REAL_SETS = (
    ("acfr_apples", "apple_acfr_seg/images", "apple_acfr_seg/annotations", "auto"),
    ("acfr_mangoes", "mango_acfr_kipronokoech/images", "mango_acfr_kipronokoech/annotations",
     "auto"),
    ("mangoyolo_night", "mango_night_mangoyolo/images", "mango_night_mangoyolo/labels_yolo",
     "auto"),
    ("mangonet_day", "mango_day_mangonet/images", "mango_day_mangonet/masks", "masks"),
    ("pineapple_conveyor", "pineapple_conveyor_measure-pineapple/train",
     "pineapple_conveyor_measure-pineapple/train/via_export_PineTrain112images_200928.json",
     "via"),
)


def real_rows(data: Path, images: str, labels: str, fmt: str, limit: int | None
              ) -> list[dict[str, float]]:
    """The statistics of each image of one labelled real set."""
    src = FruitLabelSource(data / labels, fmt)
    rows = []
    for f, rgb, lab in read_labelled_images(list_images(data / images)[:limit], src):
        rows.append(image_statistics(rgb, lab.instance_ids(rgb.shape[:2]) > 0,
                                     lab.median_size_px(), jpeg_quality(f)))
    return rows


def sim_rows(n: int) -> list[dict[str, float]]:
    """The statistics of ``n`` simulated calibration canopies (truth masks, truth sizes)."""
    import numpy as np

    from sim.mango import MANGO_CLASSES, image_set

    rows = []
    for im in image_set("calibration", 1, n):
        sizes = [2 * f.ellipse[2] for f in im.fruits if f.counted and f.ellipse is not None]
        rows.append(image_statistics(im.rgb, im.classes == MANGO_CLASSES.index("fruit"),
                                     float(np.median(sizes)) if sizes else math.nan))
    return rows


def _cell(s: dict[str, float]) -> str:
    if not s["n"]:
        return "n/a"
    return f"{s['median']:.3g} [{s['p05']:.3g}, {s['p95']:.3g}]"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=SHARED_DATA / "fruit")
    ap.add_argument("--sim-images", type=int, default=8, help="simulated canopies measured")
    ap.add_argument("--limit", type=int, help="images per real set (default: all)")
    ap.add_argument("--out", help="write the results as JSON here")
    args = ap.parse_args()
    sets: dict[str, dict] = {}
    if args.sim_images:
        sets["sim_mango_night"] = summarise_statistics(sim_rows(args.sim_images))
    for name, images, labels, fmt in REAL_SETS:
        if (args.data / images).is_dir():
            sets[name] = summarise_statistics(real_rows(args.data, images, labels, fmt,
                                                        args.limit))
    names = list(sets)
    lines = ["| statistic | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for k in STAT_KEYS:
        lines.append(f"| {k} | " + " | ".join(_cell(sets[n][k]) for n in names) + " |")
    print("\n".join(lines))
    emit({"machine": machine(), "sets": sets, "table": lines}, args.out)


if __name__ == "__main__":
    main()
