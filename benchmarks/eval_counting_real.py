"""Methods A-D on the real labelled mango images of ``../shared/data/fruit`` against their labels.

Run: ``python benchmarks/eval_counting_real.py [--data DIR] [--model DIR] [--out FILE.json]``.

- ``mango_night_mangoyolo``: one 512x512 night canopy tile of the MangoYOLO set (CQU, CC BY 4.0),
  YOLO boxes in ``labels_yolo/`` (one box per fruit);
- ``mango_acfr_kipronokoech``: one 500x500 ACFR 2016 canopy crop (day), polygons in
  ``annotations/*.json`` (``count`` = fruit).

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
import json
import tempfile
from pathlib import Path

import numpy as np
from _report import SHARED_DATA, emit, machine  # noqa: E402  (benchmarks/ helper)

from algorithms.counting import NATIVE_FRUIT_PX
from scenarios.commands.count import CountCommandConfig, CountMethod, count_files

DATA = SHARED_DATA / "fruit"


def _yolo(folder: Path) -> list[tuple[Path, int, float]]:
    out = []
    for img in sorted((folder / "images").iterdir()):
        lab = folder / "labels_yolo" / f"{img.stem}.txt"
        rows = [r.split() for r in lab.read_text().splitlines() if r.strip()]
        import cv2

        w = cv2.imread(str(img)).shape[1]
        size = np.median([max(float(r[3]), float(r[4])) * w for r in rows])
        out.append((img, len(rows), float(size)))
    return out


def _acfr(folder: Path) -> list[tuple[Path, int, float]]:
    out = []
    for ann in sorted((folder / "annotations").glob("*.json")):
        d = json.loads(ann.read_text())
        sizes = []
        for poly in d["polygons"]:
            if isinstance(poly, dict):
                xs = poly.get("x", poly.get("all_points_x"))
                ys = poly.get("y", poly.get("all_points_y"))
                p = np.stack([xs, ys], 1).astype(float)
            else:
                p = np.asarray(poly, float).reshape(-1, 2)
            sizes.append(float(np.ptp(p, axis=0).max()))
        out.append((folder / "images" / d["image"], int(d["count"]), float(np.median(sizes))))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--model", help="counting model folder (default: the testbed's)")
    ap.add_argument("--out", help="write the results as JSON here")
    args = ap.parse_args()
    sets = {"mango_night_mangoyolo": _yolo(args.data / "mango_night_mangoyolo"),
            "mango_acfr_kipronokoech": _acfr(args.data / "mango_acfr_kipronokoech")}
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
