"""Per-frame fire truth: VIA polygon CSV and OpenCV FileStorage boxes."""

import numpy as np
import pytest

from recordings.errors import RecordingFormatError
from recordings.fire_annotations import read_fire_annotations
from recordings.fire_labels import ClipClass
from scenarios.evaluation.fire import LoadedClip, score_flags

VIA = ('filename,file_size,file_attributes,region_count,region_id,region_shape_attributes,'
       'region_attributes\n'
       'V_Frame_001.jpg,1,"{}",0,0,"{}","{}"\n'
       'V_Frame_002.jpg,1,"{}",1,0,"{""name"":""polygon"",""all_points_x"":[10,30,30,10],'
       '""all_points_y"":[20,20,40,40]}","{}"\n')
XML = ('<?xml version="1.0"?>\n<opencv_storage><frames>\n'
       '<_><frameNumber>0</frameNumber><annotations><_>\n 4 6 8 10</_></annotations></_>\n'
       '<_><frameNumber>3</frameNumber><annotations></annotations></_>\n'
       '</frames></opencv_storage>\n')


def test_via_polygons_and_opencv_boxes(tmp_path):
    (tmp_path / "a.csv").write_text(VIA, encoding="utf-8")
    via = read_fire_annotations(tmp_path / "a.csv", (80, 60), (40, 30))  # drawn at half size
    assert sorted(via) == [0, 1] and not via[0].any()
    ys, xs = np.nonzero(via[1])
    assert (xs.min(), xs.max(), ys.min(), ys.max()) == (5, 15, 10, 20)
    (tmp_path / "b.xml").write_text(XML, encoding="utf-8")
    boxes = read_fire_annotations(tmp_path / "b.xml", (40, 30), (40, 30))
    assert sorted(boxes) == [0, 3] and boxes[0][6:17, 4:13].all() and not boxes[3].any()


@pytest.mark.parametrize("name, text, match", [
    ("c.csv", "a,b\n1,2\n", "expected a VIA CSV export"),
    ("c.csv", VIA.replace("V_Frame_002", "frame2"), r"line 3: filename: expected \.\.\._Frame"),
    ("c.csv", VIA.replace('""polygon""', '""circle""'), "expected a polygon or rect"),
    ("c.xml", "<a><b></a>", "not an XML file"),
    ("c.xml", XML.replace("4 6 8 10", "4 6"), "frames entry 0: annotation: expected 'x y w h'"),
    ("c.txt", "x", "expected a VIA CSV export"),
])
def test_bad_annotation_files_name_the_place(tmp_path, name, text, match):
    (tmp_path / name).write_text(text, encoding="utf-8")
    with pytest.raises(RecordingFormatError, match=match):
        read_fire_annotations(tmp_path / name, (40, 30), (40, 30))


def test_frame_recall_counts_alarms_on_the_truth():
    truth = {0: np.zeros((32, 32), bool), 1: np.zeros((32, 32), bool),
             2: np.zeros((32, 32), bool)}
    truth[1][2:5, 2:5] = truth[2][2:5, 2:5] = True
    clip = LoadedClip("c", ClipClass.FIRE, [np.zeros((32, 32, 3), np.uint8)] * 3, 0,
                      truth=truth)
    cells = np.zeros((3, 2, 2), bool)
    cells[1, 0, 0] = True   # on the fire
    cells[2, 1, 1] = True   # elsewhere
    s = score_flags(clip, [0, 1, 1], cells, cell_px=16)
    assert s.frame_recall == 0.5 and s.annotated_frames == 2


def test_shared_visifire_polygons(shared_data):
    """../shared/data/fire/annotations (Wahyono et al.; MANIFEST: 89 of 140 frames positive)."""
    path = shared_data / "fire/annotations/F01_visifire_40m_PanFire.gt_polygons.via.csv"
    masks = read_fire_annotations(path, (320, 240), (320, 240))
    assert len(masks) == 140 and sum(m.any() for m in masks.values()) == 89
