"""Fruit label readers: every format gives the same fruit for the same drawing."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from recordings.errors import RecordingFormatError
from recordings.fruit_labels import FruitLabelSource

SHAPE = (100, 200)  # H, W
# three fruit: centre (x, y) and radius
FRUIT = [(40.0, 30.0, 10.0), (120.0, 50.0, 15.0), (170.0, 80.0, 8.0)]


def _image(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "img_001.png"
    cv2.imwrite(str(p), np.zeros((*SHAPE, 3), np.uint8))
    return p


def _circle_poly(cx: float, cy: float, r: float, n: int = 24) -> tuple[list, list]:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return (cx + r * np.cos(t)).round(2).tolist(), (cy + r * np.sin(t)).round(2).tolist()


def _write(tmp: Path, fmt: str) -> Path:
    lab = tmp / "labels"
    lab.mkdir()
    h, w = SHAPE
    if fmt == "yolo":
        (lab / "img_001.txt").write_text("".join(
            f"0 {x / w} {y / h} {2 * r / w} {2 * r / h}\n" for x, y, r in FRUIT))
        return lab
    if fmt == "yolo-seg":
        lines = []
        for x, y, r in FRUIT:
            xs, ys = _circle_poly(x, y, r)
            lines.append("0 " + " ".join(f"{a / w:.5f} {b / h:.5f}" for a, b in zip(xs, ys)))
        (lab / "img_001.txt").write_text("\n".join(lines) + "\n")
        return lab
    if fmt == "acfr-circles":
        (lab / "img_001.csv").write_text("#item,c-x,c-y,radius,label\n" + "".join(
            f"{i},{x},{y},{r},1\n" for i, (x, y, r) in enumerate(FRUIT)))
        return lab
    if fmt == "acfr-boxes":
        (lab / "img_001.csv").write_text("#item,x,y,dx,dy,label\n" + "".join(
            f"{i},{x - r},{y - r},{2 * r},{2 * r},1\n" for i, (x, y, r) in enumerate(FRUIT)))
        return lab
    if fmt == "points":
        (lab / "img_001.csv").write_text("x,y\n" + "".join(f"{x},{y}\n" for x, y, _ in FRUIT))
        return lab
    if fmt == "points-one-file":
        p = tmp / "points.csv"
        p.write_text("image,x,y\n" + "".join(f"img_001.png,{x},{y}\n" for x, y, _ in FRUIT)
                     + "other.png,5,5\n")
        return p
    if fmt == "polygons-json":
        polys = [dict(zip("xy", _circle_poly(x, y, r))) for x, y, r in FRUIT]
        (lab / "img_001.json").write_text(json.dumps({"image": "img_001.png",
                                                      "polygons": polys}))
        return lab
    if fmt == "voc":
        objs = "".join(f"<object><name>mango</name><bndbox><xmin>{x - r}</xmin><ymin>{y - r}"
                       f"</ymin><xmax>{x + r}</xmax><ymax>{y + r}</ymax></bndbox></object>"
                       for x, y, r in FRUIT)
        (lab / "img_001.xml").write_text(f"<annotation>{objs}</annotation>")
        return lab
    if fmt == "coco":
        p = tmp / "coco.json"
        anns = [{"id": i, "image_id": 7, "category_id": 1, "bbox": [x - r, y - r, 2 * r, 2 * r]}
                for i, (x, y, r) in enumerate(FRUIT)]
        p.write_text(json.dumps({"images": [{"id": 7, "file_name": "sub/img_001.png"}],
                                 "annotations": anns,
                                 "categories": [{"id": 1, "name": "mango"}]}))
        return p
    if fmt == "via-json":
        p = tmp / "via.json"
        regions = [{"shape_attributes": {"name": "circle", "cx": x, "cy": y, "r": r}}
                   for x, y, r in FRUIT]
        p.write_text(json.dumps({"k": {"filename": "img_001.png", "regions": regions}}))
        return p
    if fmt == "via-csv":
        p = tmp / "via.csv"
        rows = ["filename,file_size,file_attributes,region_count,region_id,"
                "region_shape_attributes,region_attributes"]
        for i, (x, y, r) in enumerate(FRUIT):
            shape = json.dumps({"name": "circle", "cx": x, "cy": y, "r": r}).replace('"', '""')
            rows.append(f'img_001.png,1,"{{}}",3,{i},"{shape}","{{}}"')
        p.write_text("\n".join(rows) + "\n")
        return p
    if fmt in ("masks", "instance-masks"):
        m = np.zeros(SHAPE, np.uint16 if fmt == "instance-masks" else np.uint8)
        for k, (x, y, r) in enumerate(FRUIT, 1):
            cv2.circle(m, (int(x), int(y)), int(r), k if fmt == "instance-masks" else 255, -1)
        cv2.imwrite(str(lab / "img_001_mask.png"), m)
        return lab
    raise AssertionError(fmt)


@pytest.mark.parametrize("fmt,expect_format,weak", [
    ("yolo", "yolo", True), ("yolo-seg", "yolo", False), ("acfr-circles", "acfr-circles", False),
    ("acfr-boxes", "acfr-boxes", True), ("points", "points", True),
    ("points-one-file", "points", True), ("polygons-json", "polygons-json", False),
    ("voc", "voc", True), ("coco", "coco", True), ("via-json", "via", False),
    ("via-csv", "via", False), ("masks", "masks", False), ("instance-masks", "masks", False)])
def test_every_format_reads_the_same_fruit(tmp_path: Path, fmt: str, expect_format: str,
                                           weak: bool) -> None:
    img = _image(tmp_path / "images")
    src = FruitLabelSource(_write(tmp_path, fmt))
    assert src.format == expect_format
    lab = src.for_image(img, SHAPE)
    assert lab.count == 3 and lab.weak == weak
    order = np.argsort(lab.centres()[:, 0])
    np.testing.assert_allclose(lab.centres()[order], [(x, y) for x, y, _ in FRUIT], atol=1.0)
    ids = lab.instance_ids(SHAPE, point_radius_px=5)
    assert set(np.unique(ids)) == {0, 1, 2, 3}
    if fmt != "points" and fmt != "points-one-file":
        # the drawn area of each fruit is that of its circle (boxes: the inscribed ellipse)
        areas = sorted(np.bincount(ids.ravel())[1:])
        np.testing.assert_allclose(areas, sorted(np.pi * r * r for *_, r in FRUIT), rtol=0.2)
        np.testing.assert_allclose(sorted(f.size_px for f in lab.instances),
                                   sorted(2 * r for *_, r in FRUIT), atol=2.0)


def test_shared_acfr_apples_circle_counts() -> None:
    """``../shared/data/fruit/apple_acfr_seg``: 75 images, circle CSVs (MANIFEST.md)."""
    from tests.conftest import SHARED_DATA

    root = SHARED_DATA / "fruit" / "apple_acfr_seg"
    if not root.is_dir():
        pytest.skip("shared fruit data not present")
    src = FruitLabelSource(root / "annotations")
    assert src.format == "acfr-circles"
    first = sorted((root / "images").iterdir())[0]
    lab = src.for_image(first, (202, 308))
    rows = (root / "annotations" / f"{first.stem}.csv").read_text().strip().splitlines()
    assert lab.count == len(rows) - 1


def test_binary_mask_components_are_an_approximate_count(tmp_path: Path) -> None:
    img = _image(tmp_path / "images")
    lab = FruitLabelSource(_write(tmp_path, "masks")).for_image(img, SHAPE)
    assert lab.approximate_count
    inst = FruitLabelSource(tmp_path / "labels", format="masks")
    assert inst.for_image(img, SHAPE).count == 3


def test_class_filter_keeps_the_named_classes(tmp_path: Path) -> None:
    img = _image(tmp_path / "images")
    lab = tmp_path / "labels"
    lab.mkdir()
    (lab / "img_001.txt").write_text("0 0.2 0.3 0.1 0.2\n1 0.6 0.5 0.1 0.2\n")
    assert FruitLabelSource(lab, labels=["1"]).for_image(img, SHAPE).count == 1
    assert FruitLabelSource(lab).for_image(img, SHAPE).count == 2


@pytest.mark.parametrize("content,needle", [
    ("0 20 30 10 10\n", "normalised"),
    ("0 0.2 0.3\n", "class xc yc w h"),
    ("0 0.2 nan 0.1 0.1\n", "finite number"),
    ("0 0.2 0.3 0.0 0.1\n", "positive width"),
])
def test_bad_yolo_lines_name_the_file_and_line(tmp_path: Path, content: str, needle: str
                                               ) -> None:
    img = _image(tmp_path / "images")
    lab = tmp_path / "labels"
    lab.mkdir()
    (lab / "img_001.txt").write_text(content)
    with pytest.raises(RecordingFormatError, match=needle) as e:
        FruitLabelSource(lab).for_image(img, SHAPE)
    assert "img_001.txt: line 1" in str(e.value)


def test_missing_label_file_is_an_error_unless_allowed(tmp_path: Path) -> None:
    img = _image(tmp_path / "images")
    lab = tmp_path / "labels"
    lab.mkdir()
    (lab / "other.txt").write_text("0 0.5 0.5 0.1 0.1\n")
    with pytest.raises(RecordingFormatError, match="img_001.*no label file"):
        FruitLabelSource(lab).for_image(img, SHAPE)
    assert FruitLabelSource(lab, allow_unlabelled=True).for_image(img, SHAPE).count == 0


def test_labels_of_another_image_size_are_refused(tmp_path: Path) -> None:
    img = _image(tmp_path / "images")
    lab = tmp_path / "labels"
    lab.mkdir()
    (lab / "img_001.csv").write_text("#item,c-x,c-y,radius,label\n0,900,40,10,1\n")
    with pytest.raises(RecordingFormatError, match="far outside the 200x100 image"):
        FruitLabelSource(lab).for_image(img, SHAPE)


def test_unknown_csv_and_missing_path(tmp_path: Path) -> None:
    lab = tmp_path / "labels"
    lab.mkdir()
    (lab / "a.csv").write_text("u,v\n1,2\n")
    with pytest.raises(RecordingFormatError, match="unknown label CSV"):
        FruitLabelSource(lab)
    with pytest.raises(RecordingFormatError, match="no such label file or folder"):
        FruitLabelSource(tmp_path / "absent")
    with pytest.raises(RecordingFormatError, match="expected one of"):
        FruitLabelSource(lab, format="darknet")
