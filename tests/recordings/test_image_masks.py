"""Image + mask folders and VIA annotation files."""

import json

import cv2
import numpy as np
import pytest

from recordings.errors import RecordingFormatError
from recordings.image_masks import read_image, read_image_masks, write_mask_png


def _img(path, value=100, shape=(20, 30)):
    cv2.imwrite(str(path), np.full((*shape, 3), value, np.uint8))


def test_mask_folder_matched_by_stem_and_colour_masks(tmp_path):
    (tmp_path / "img").mkdir()
    (tmp_path / "m").mkdir()
    _img(tmp_path / "img" / "a.jpg")
    _img(tmp_path / "img" / "b.png")
    m = np.zeros((20, 30), bool)
    m[2:5, 3:9] = True
    write_mask_png(tmp_path / "m" / "a.png", m)
    lab = np.zeros((20, 30, 3), np.uint8)
    lab[10:12, 0:4] = (0, 0, 128)  # BGR for RGB (128, 0, 0), as ACFR label images
    cv2.imwrite(str(tmp_path / "m" / "b_L.png"), lab)
    items = list(read_image_masks(tmp_path / "img", tmp_path / "m"))
    assert [i.name for i in items] == ["a", "b"]
    assert np.array_equal(items[0].mask, m) and items[1].mask.sum() == 8
    (tmp_path / "img2").mkdir()
    _img(tmp_path / "img2" / "b.png")
    (only_red,) = read_image_masks(tmp_path / "img2", tmp_path / "m", color=(128, 0, 0))
    assert only_red.mask.sum() == 8
    with pytest.raises(RecordingFormatError, match="a.png: --mask-color needs a colour mask"):
        list(read_image_masks(tmp_path / "img", tmp_path / "m", color=(128, 0, 0)))


def test_via_json_polygons_rects_and_circles(tmp_path):
    _img(tmp_path / "p.jpg", shape=(40, 50))
    via = {"p.jpg123": {"filename": "p.jpg", "regions": [
        {"shape_attributes": {"name": "polygon", "all_points_x": [5, 15, 15, 5],
                              "all_points_y": [5, 5, 15, 15]}},
        {"shape_attributes": {"name": "rect", "x": 30, "y": 30, "width": 4, "height": 3}},
        {"shape_attributes": {"name": "circle", "cx": 40, "cy": 10, "r": 3}}]}}
    (tmp_path / "via.json").write_text(json.dumps(via))
    (item,) = read_image_masks(tmp_path, tmp_path / "via.json")
    assert item.mask[10, 10] and item.mask[31, 31] and item.mask[10, 40]
    assert not item.mask[25, 25]


def test_clear_errors(tmp_path):
    (tmp_path / "img").mkdir()
    with pytest.raises(RecordingFormatError, match="no image files"):
        list(read_image_masks(tmp_path / "img", tmp_path))
    _img(tmp_path / "img" / "a.png")
    (tmp_path / "m").mkdir()
    with pytest.raises(RecordingFormatError, match=r"a.png: no mask in"):
        list(read_image_masks(tmp_path / "img", tmp_path / "m"))
    write_mask_png(tmp_path / "m" / "a.png", np.zeros((5, 5), bool))
    with pytest.raises(RecordingFormatError, match="mask is 5x5, its image is 30x20"):
        list(read_image_masks(tmp_path / "img", tmp_path / "m"))
    (tmp_path / "via.json").write_text("{not json")
    with pytest.raises(RecordingFormatError, match="not a VIA annotation file"):
        list(read_image_masks(tmp_path / "img", tmp_path / "via.json"))
    (tmp_path / "via.json").write_text(json.dumps({"x": {"filename": "other.png"}}))
    with pytest.raises(RecordingFormatError, match="no annotation for image a.png"):
        list(read_image_masks(tmp_path / "img", tmp_path / "via.json"))


def test_read_image_refuses_truncated_files_and_on_request_greyscale(tmp_path):
    rgb = np.zeros((20, 30, 3), np.uint8)
    rgb[..., 0] = 200
    for ext in (".jpg", ".png"):
        ok, data = cv2.imencode(ext, rgb)
        whole = tmp_path / f"whole{ext}"
        whole.write_bytes(data.tobytes())
        assert read_image(whole).shape == (20, 30, 3)
        cut = tmp_path / f"cut{ext}"
        cut.write_bytes(data.tobytes()[:-20])
        with pytest.raises(RecordingFormatError, match=f"cut{ext}: a truncated"):
            read_image(cut)
    grey = tmp_path / "grey.png"
    cv2.imwrite(str(grey), np.full((8, 8), 90, np.uint8))
    assert read_image(grey).shape == (8, 8, 3)  # replicated by default
    with pytest.raises(RecordingFormatError, match="grey.png: a greyscale image"):
        read_image(grey, colour=True)
    with pytest.raises(RecordingFormatError, match="cannot be read"):
        read_image(tmp_path)
