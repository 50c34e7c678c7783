import cv2
import numpy as np
import pytest

from algorithms.types import ImageFrame
from recordings.errors import RecordingFormatError
from recordings.video import VideoReader, VideoWriter, timestamps_path


def frames(n=12, w=64, h=48):
    out = []
    for i in range(n):
        img = np.zeros((h, w, 3), np.uint8)
        img[:, :, 0] = (40 + 15 * i) % 256  # red ramps over time
        img[h // 4: h // 2, (i * 4) % w: (i * 4) % w + 8] = (0, 200, 0)
        out.append(ImageFrame(0.05 * i + 0.001 * (i % 3), img, i))
    return out


@pytest.mark.parametrize("suffix", [".avi", ".mp4"])
def test_round_trip_with_exact_timestamps(tmp_path, suffix):
    src = frames()
    path = tmp_path / f"clip{suffix}"
    with VideoWriter(path, fps=20) as w:
        w.write_all(src)
    assert path.is_file() and timestamps_path(path).is_file()
    with VideoReader(path) as r:
        got = list(r)
        assert not r.truncated
    assert len(got) == len(src)
    for a, b in zip(got, src):
        assert a.t_s == pytest.approx(b.t_s, abs=1e-6) and a.index == b.index
        assert np.abs(a.rgb.astype(int) - b.rgb.astype(int)).mean() < 6  # lossy codecs
    assert got[5].rgb[..., 0].mean() > got[0].rgb[..., 0].mean()  # channel order kept (RGB)


def test_container_timestamps_without_sidecar(tmp_path):
    path = tmp_path / "c.avi"
    with VideoWriter(path, fps=25) as w:
        w.write_all(frames(5))
    timestamps_path(path).unlink()
    got = list(VideoReader(path))
    np.testing.assert_allclose([f.t_s for f in got], np.arange(5) / 25, atol=1e-6)


def test_truncated_video_stops_early_and_says_so(tmp_path):
    path = tmp_path / "t.avi"
    with VideoWriter(path, fps=20) as w:
        w.write_all(frames(30))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    r = VideoReader(path)
    got = list(r)
    assert 0 < len(got) < 30
    assert r.truncated and r.frames_read == len(got)


def test_grayscale_video_reads_as_rgb(tmp_path):
    path = tmp_path / "g.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (32, 24), isColor=False)
    for i in range(4):
        w.write(np.full((24, 32), 60 * i, np.uint8))
    w.release()
    got = list(VideoReader(path))
    assert len(got) == 4 and got[0].rgb.shape == (24, 32, 3)
    assert np.array_equal(got[2].rgb[..., 0], got[2].rgb[..., 1])


def test_bad_inputs(tmp_path):
    with pytest.raises(RecordingFormatError, match="no such video file"):
        VideoReader(tmp_path / "missing.mp4")
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"this is not a video")
    with pytest.raises(RecordingFormatError, match="junk.mp4"):
        list(VideoReader(junk))
    empty = tmp_path / "empty.avi"
    empty.write_bytes(b"")
    with pytest.raises(RecordingFormatError, match="empty.avi"):
        list(VideoReader(empty))


def test_writer_rejects_size_change_and_empty(tmp_path):
    w = VideoWriter(tmp_path / "s.avi", fps=10)
    w.write(frames(1)[0])
    with pytest.raises(RecordingFormatError, match="frame 1 is 32x24, the video is 64x48"):
        w.write(ImageFrame(1.0, np.zeros((24, 32, 3), np.uint8)))
    with pytest.raises(RecordingFormatError, match="no frame was written"):
        VideoWriter(tmp_path / "e.avi", fps=10).close()
    assert not (tmp_path / "e.avi").exists()
    with pytest.raises(RecordingFormatError, match="unsupported video suffix"):
        VideoWriter(tmp_path / "x.gif", fps=10)


def test_real_clip(shared_data):
    """shared/data/fire/F03_visifire_controlled1.avi (VisiFire, see its MANIFEST)."""
    path = shared_data / "fire" / "F03_visifire_controlled1.avi"
    if not path.exists():
        pytest.skip("clip not present")
    r = VideoReader(path)
    first = [f for f, _ in zip(r, range(10))]
    assert len(first) == 10 and first[0].rgb.dtype == np.uint8
    assert all(b.t_s > a.t_s for a, b in zip(first, first[1:]))
