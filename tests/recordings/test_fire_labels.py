"""The fire clip label CSV of recordings/fire_labels.py."""

import pytest

from recordings.errors import RecordingFormatError
from recordings.fire_labels import ClipClass, read_fire_labels

HEADER = "clip,class,first_fire_frame,first_frame,last_frame,note\n"


def write(tmp_path, body, header=HEADER):
    p = tmp_path / "labels.csv"
    p.write_text("# a comment\n" + header + body, encoding="utf-8")
    return p


def test_reads_classes_frames_and_paths(tmp_path):
    p = write(tmp_path, "a.mp4,fire,14,,,onset at 14\nb.avi,NONE,,2,496,\nc.mp4,fire+smoke,0,,,\n")
    a, b, c = read_fire_labels(p, tmp_path / "clips")
    assert (a.kind, a.first_fire_frame, a.first_frame, a.last_frame) == (ClipClass.FIRE, 14, 0,
                                                                         None)
    assert a.path == tmp_path / "clips" / "a.mp4" and a.note == "onset at 14"
    assert (b.kind, b.first_fire_frame, b.first_frame, b.last_frame) == (ClipClass.DISTRACTOR,
                                                                         None, 2, 496)
    assert c.kind.has_fire and not b.kind.has_fire
    assert read_fire_labels(p)[0].path == tmp_path / "a.mp4"  # default: the CSV's folder


@pytest.mark.parametrize("body, match", [
    ("a.mp4,flame,0,,,\n", r"line 3: class: expected one of fire, smoke"),
    ("a.mp4,fire,,,,\n", r"line 3: first_fire_frame: a fire clip needs"),
    ("a.mp4,distractor,3,,,\n", r"line 3: first_fire_frame: a distractor has no fire"),
    ("a.mp4,fire,x,,,\n", r"line 3: first_fire_frame: expected a 0-based frame index"),
    ("a.mp4,fire,-1,,,\n", r"first_fire_frame: expected a 0-based frame index \(>= 0\)"),
    ("a.mp4,distractor,,9,3,\n", r"line 3: last_frame 3 is before first_frame 9"),
    ("a.mp4,fire,2,5,,\n", r"first_fire_frame 2 is outside the usable frames 5-end"),
    ("a.mp4,fire,0,,,\na.mp4,fire,0,,,\n", r"line 4: clip 'a.mp4' is already listed on line 3"),
    ("a.mp4,fire\n", r"line 3: expected at least 5 fields"),
    ("", r"no clip rows"),
])
def test_bad_rows_name_the_line_and_field(tmp_path, body, match):
    with pytest.raises(RecordingFormatError, match=match):
        read_fire_labels(write(tmp_path, body))


def test_bad_header_and_missing_file(tmp_path):
    with pytest.raises(RecordingFormatError, match="missing column.*first_fire_frame"):
        read_fire_labels(write(tmp_path, "a.mp4,fire\n", header="clip,class\n"))
    with pytest.raises(RecordingFormatError, match="file not found"):
        read_fire_labels(tmp_path / "none.csv")


def test_the_shipped_labels_of_the_shared_clips_read():
    """scenarios/labels/fire_shared.csv (the clips of ../shared/data/fire, see its MANIFEST)."""
    from scenarios import REPO_ROOT

    labels = read_fire_labels(REPO_ROOT / "scenarios/labels/fire_shared.csv")
    assert len(labels) == 27
    assert sum(lab.kind.has_fire for lab in labels) == 10
    f25 = next(lab for lab in labels if lab.name.startswith("F25"))
    assert f25.first_fire_frame == 14
