"""Methods A-D on the real labelled mango images of ``../shared/data/fruit`` against their labels.

Run: ``python benchmarks/eval_counting_real.py [--data DIR] [--model DIR] [--out FILE.json]``.

- ``mango_night_mangoyolo``: one 512x512 night canopy tile of the MangoYOLO set (CQU, CC BY 4.0),
  YOLO boxes in ``labels_yolo/`` (one box per fruit);
- ``mango_acfr_kipronokoech``: the 500x500 ACFR 2016 canopy crops (day), one polygon per fruit
  in ``annotations/*.json``.

Both are read by :mod:`recordings.fruit_labels` (as ``testbed count train`` reads them).

The models are the testbed's defaults (trained and calibrated on the synthetic calibration set,
:mod:`scenarios.commands.count`) unless ``--model`` names a folder. These tiles are crops of larger
frames,
so the image width does not give the scale of the chapter's camera; the scale is set from the
labels' median fruit length against 170 px, a 10 cm mango at 2 m on the native 4752-px frame
(5.2.1's geometry) — the only use of the labels before counting. Counts are compared with the
label counts (no matching: the labels are boxes or polygons of other annotators' rules).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from _report import SHARED_DATA, emit, machine  # noqa: E402  (benchmarks/ helper)

from algorithms.counting import NATIVE_FRUIT_PX
from recordings.fruit_labels import FruitLabelSource, read_labelled_images
from recordings.image_masks import list_images
from scenarios.commands.count import CountCommandConfig, CountMethod, count_files

DATA = SHARED_DATA / "fruit"


def _labelled(folder: Path, labels: str) -> list[tuple[Path, int, float]]:
    """(image, labelled fruit, median fruit length in px) of a set's images."""
    src = FruitLabelSource(folder / labels)
    return [(f, lab.count, lab.median_size_px())
            for f, _, lab in read_labelled_images(list_images(folder / "images"), src)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--model", help="counting model folder (default: the testbed's)")
    ap.add_argument("--out", help="write the results as JSON here")
    args = ap.parse_args()
    sets = {"mango_night_mangoyolo": _labelled(args.data / "mango_night_mangoyolo",
                                               "labels_yolo"),
            "mango_acfr_kipronokoech": _labelled(args.data / "mango_acfr_kipronokoech",
                                                 "annotations")}
    results: dict = {"machine": machine(), "images": []}
    with tempfile.TemporaryDirectory() as tmp:
        for name, items in sets.items():
            for img, true, fruit_px in items:
                scale = fruit_px / NATIVE_FRUIT_PX
                row = {"set": name, "image": img.name, "labelled": true,
                       "fruit_px": round(fruit_px, 1), "scale": round(scale, 4)}
                for m in ("A", "B", "C", "D"):
                    s = count_files([img], Path(tmp) / f"{name}_{m}",
                                    CountCommandConfig(method=CountMethod(m), scale=scale),
                                    model=args.model)
                    row[m] = s.images[0]["count"]
                results["images"].append(row)
    emit(results, args.out)


if __name__ == "__main__":
    main()
