"""Every reader, fuzzed: any bytes in, either a typed record or a ``TestbedError`` out.

Property-based tests (hypothesis) for the readers of ``recordings/`` (TUM folders and their text
files, navdata CSV, MAVLink logs, pursuit truth, time stamps, images, masks, VIA JSON and fruit
label files in every format), the
OTB ground truth, counting model folders and sweep results of ``scenarios``, the model files,
and the YAML configuration
layer (scenario, sweep and parameter files). Two strategies feed each: raw bytes, and text
built from the format's own tokens (numbers, NaN, separators, comments), which gets past the
first line and into the per-field checks. An exception that is not a :class:`TestbedError`
(a ``UnicodeDecodeError``, an ``IndexError`` from deep inside numpy) fails the test.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from algorithms.errors import TestbedError

#: examples per property: 80 by default (the same ones every run, about 1 s per reader);
#: ``TESTBED_FUZZ_EXAMPLES=2000`` searches longer, with fresh random examples
_EXAMPLES = int(os.environ.get("TESTBED_FUZZ_EXAMPLES", "80"))
SETTINGS = settings(max_examples=_EXAMPLES, deadline=None, derandomize=_EXAMPLES <= 80,
                    suppress_health_check=[HealthCheck.too_slow])

#: tokens of the text formats (numbers of every kind, separators, words the readers look for)
_TOKENS = st.sampled_from([
    "0", "1", "-1", "0.5", "1e3", "1e400", "-0", "nan", "NaN", "inf", "-inf", "1.5e-7", "12",
    "1305031102.175304", "255", "65535", "x", "", " ", "  ", "\t", ",", ";", "#", "# comment",
    "rgb/0.png", "depth/0.png", "t_s", "vx_mm_s", "\u00e9", "\x00", "[", "]", "{", "}", ":",
    "- ", "name", "seeds", "runner", "0,0,0,0"])


def _text(tokens: st.SearchStrategy[str] = _TOKENS) -> st.SearchStrategy[bytes]:
    line = st.lists(tokens, max_size=10).map(lambda t: " ".join(t))
    return st.lists(line, max_size=8).map(lambda ls: "\n".join(ls).encode("utf-8",
                                                                          "surrogatepass"))


#: raw bytes or format-like text
ANY = st.one_of(st.binary(max_size=300), _text())


@contextlib.contextmanager
def _folder() -> Iterator[Path]:
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)


def _typed_or_testbed_error(call: Callable[[], object]) -> None:
    """Run ``call``; a TestbedError is the one acceptable failure."""
    try:
        call()
    except TestbedError as exc:
        assert str(exc).strip(), "an error without a message"


def _png(path: Path, shape=(8, 8, 3), dtype=np.uint8) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.full(shape, 100, dtype))


# --- recordings ---------------------------------------------------------------------------------


def _text_reader(name: str) -> Callable[[Path], object]:
    from recordings.pursuit_truth import read_pursuit_truth
    from recordings.redwood import read_open3d_intrinsics, read_redwood_log
    from recordings.tum import read_tum_trajectory
    from recordings.video import read_timestamps

    return {"groundtruth.txt": read_tum_trajectory, "truth.csv": read_pursuit_truth,
            "a.timestamps.txt": read_timestamps, "trajectory.log": read_redwood_log,
            "camera.json": read_open3d_intrinsics}[name]


@pytest.mark.parametrize("name", ["groundtruth.txt", "truth.csv", "a.timestamps.txt",
                                  "trajectory.log", "camera.json"],
                         ids=["tum_trajectory", "pursuit_truth", "video_time_stamps",
                              "redwood_log", "open3d_intrinsics"])
@SETTINGS
@given(data=ANY)
def test_one_file_text_readers(name, data):
    """TUM trajectories, pursuit truth CSV, video time stamps, Redwood ``.log`` trajectories
    and Open3D intrinsics JSON: one file each."""
    with _folder() as d:
        (d / name).write_bytes(data)
        _typed_or_testbed_error(lambda: _text_reader(name)(d / name))


@SETTINGS
@given(rgb=ANY, depth=ANY, truth=ANY, intrinsics=ANY,
       which=st.sampled_from(["rgb", "depth", "groundtruth", "intrinsics"]))
def test_tum_folder(rgb, depth, truth, intrinsics, which):
    """One of the folder's text files fuzzed, the others valid; the frames are read too."""
    from recordings.tum import TumRgbdSequence

    good = {"rgb": b"0.0 rgb/0.png\n0.1 rgb/1.png\n", "depth": b"0.0 depth/0.png\n"
            b"0.1 depth/1.png\n", "groundtruth": b"0.0 0 0 0 0 0 0 1\n0.1 0 0 0 0 0 0 1\n",
            "intrinsics": b"100 100 4 4\n"}
    good[which] = {"rgb": rgb, "depth": depth, "groundtruth": truth,
                   "intrinsics": intrinsics}[which]
    with _folder() as d:
        for i in range(2):
            _png(d / "rgb" / f"{i}.png")
            _png(d / "depth" / f"{i}.png", (8, 8), np.uint16)
        for name, content in good.items():
            (d / f"{name}.txt").write_bytes(content)

        def read():
            seq = TumRgbdSequence(d)
            for frame in seq:
                assert frame.depth.shape == frame.rgb.shape[:2]
        _typed_or_testbed_error(read)


@SETTINGS
@given(data=st.one_of(st.binary(max_size=300), _text(st.one_of(_TOKENS, st.just(
    "t_s,vx_mm_s,vy_mm_s,vz_mm_s,altitude_m,roll_rad,pitch_rad,yaw_rad")))),
    invalid=st.sampled_from(["error", "drop"]))
def test_navdata_csv(data, invalid):
    from recordings.navdata_csv import read_navdata_csv

    with _folder() as d:
        (d / "n.csv").write_bytes(data)
        _typed_or_testbed_error(lambda: read_navdata_csv(d / "n.csv", invalid=invalid))


@functools.cache
def _mavlink_log() -> bytes:
    """A valid log of the testbed's writer (built once; a fixture would be printed whole)."""
    from algorithms.types import NavdataSample
    from recordings.mavlink import write_mavlink_log

    with _folder() as d:
        p = d / "f.tlog"
        write_mavlink_log(p, [NavdataSample(0.1 * i, 10, 0, 0, 1.0, 0, 0, 0) for i in range(20)])
        return p.read_bytes()


@SETTINGS
@given(cut=st.integers(0, 2000), flips=st.lists(st.tuples(st.integers(0, 2000),
                                                          st.integers(0, 255)), max_size=8),
       noise=st.binary(max_size=200))
def test_mavlink_log(cut, flips, noise):
    """A real log truncated, with bytes changed and garbage appended (robust parsing)."""
    pytest.importorskip("pymavlink")
    from recordings.mavlink import read_mavlink_navdata

    log = _mavlink_log()
    data = bytearray(log[:cut * len(log) // 2000])
    for pos, value in flips:
        if data:
            data[pos % len(data)] = value
    with _folder() as d:
        (d / "f.tlog").write_bytes(bytes(data) + noise)
        _typed_or_testbed_error(lambda: read_mavlink_navdata(d / "f.tlog"))


@pytest.fixture(scope="module")
def image_bytes() -> dict[str, bytes]:
    img = np.random.default_rng(0).integers(0, 255, (12, 10, 3), dtype=np.uint8)
    return {ext: cv2.imencode(ext, img)[1].tobytes() for ext in (".png", ".jpg")}


def _damaged(good: bytes, cut: int, flips) -> bytes:
    data = bytearray(good[:max(1, cut * len(good) // 1000)])
    for pos, value in flips:
        data[pos % len(data)] = value
    return bytes(data)


_DAMAGE = dict(cut=st.integers(0, 1000), flips=st.lists(st.tuples(st.integers(0, 5000),
                                                                  st.integers(0, 255)),
                                                        max_size=6))


@SETTINGS
@given(ext=st.sampled_from([".png", ".jpg"]), colour=st.booleans(), **_DAMAGE)
def test_images(image_bytes, ext, colour, cut, flips):
    from recordings.image_masks import read_image

    with _folder() as d:
        (d / f"a{ext}").write_bytes(_damaged(image_bytes[ext], cut, flips))
        _typed_or_testbed_error(lambda: read_image(d / f"a{ext}", colour=colour))


@SETTINGS
@given(ext=st.sampled_from([".png", ".jpg"]), **_DAMAGE)
def test_mask_files(image_bytes, ext, cut, flips):
    from recordings.image_masks import read_image_masks

    with _folder() as d:
        _png(d / "img" / "a.png", (12, 10, 3))
        (d / "masks").mkdir()
        (d / "masks" / f"a_mask{ext}").write_bytes(_damaged(image_bytes[ext], cut, flips))
        _typed_or_testbed_error(lambda: list(read_image_masks(d / "img", d / "masks")))


def _json_values() -> st.SearchStrategy[object]:
    scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**20),
                        st.floats(allow_nan=False), st.sampled_from(
                            ["a.png", "polygon", "circle", "rect", "ellipse", "point",
                             "polyline", "regions", "shape_attributes", "all_points_x"]))
    return st.recursive(scalars, lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.dictionaries(st.sampled_from(["filename", "regions", "shape_attributes", "name", "cx",
                                       "cy", "r", "rx", "ry", "x", "y", "width", "height",
                                       "all_points_x", "all_points_y", "_via_img_metadata",
                                       "a.png12"]), inner, max_size=6)), max_leaves=25)


@SETTINGS
@given(data=st.one_of(st.binary(max_size=200), _json_values().map(
    lambda v: json.dumps(v).encode())))
def test_via_json(data):
    from recordings.image_masks import read_image_masks

    with _folder() as d:
        _png(d / "img" / "a.png", (12, 10, 3))
        (d / "via.json").write_bytes(data)
        _typed_or_testbed_error(lambda: list(read_image_masks(d / "img", d / "via.json")))


#: tokens of the fruit label formats (YOLO, ACFR, points, VOC, VIA CSV, COCO and polygon JSON)
_LABEL_TOKENS = st.one_of(_TOKENS, st.sampled_from([
    "#item,c-x,c-y,radius,label", "#item,x,y,dx,dy,label", "x,y", "image,x,y", "a.png",
    "0 0.5 0.5 0.1 0.1", "0,10,10,5,1", "<annotation>", "<object><name>f</name><bndbox>",
    "<xmin>1</xmin><ymin>1</ymin><xmax>5</xmax><ymax>5</ymax>", "</bndbox></object>",
    "filename,file_size,file_attributes,region_count,region_id,region_shape_attributes,"
    "region_attributes", '"{""name"":""circle"",""cx"":3,""cy"":3,""r"":2}"']))


@SETTINGS
@given(data=st.one_of(st.binary(max_size=300), _text(_LABEL_TOKENS), _json_values().map(
    lambda v: json.dumps(v).encode()), _json_values().map(lambda v: json.dumps({
        "images": [{"id": 1, "file_name": "a.png"}], "annotations": [
            {"image_id": v, "category_id": v, "bbox": v, "segmentation": v}, v]}).encode())),
    kind=st.sampled_from(["a.txt", "a.csv", "a.xml", "a.json", "labels.json", "labels.csv",
                          "a_mask.png"]))
def test_fruit_label_files(data, kind):
    from recordings.fruit_labels import FruitLabelSource

    with _folder() as d:
        _png(d / "img" / "a.png", (12, 10, 3))
        per_image = not kind.startswith("labels")
        target = d / "lab" / kind if per_image else d / kind
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)

        def read() -> object:
            src = FruitLabelSource(d / "lab" if per_image else target)
            lab = src.for_image(d / "img" / "a.png", (12, 10))
            return lab.instance_ids((12, 10))
        _typed_or_testbed_error(read)


# --- scenarios: OTB ground truth, YOLO labels, model files, YAML --------------------------------


@SETTINGS
@given(data=ANY)
def test_otb_ground_truth(data):
    from scenarios.commands.pursue import read_sequence

    with _folder() as d:
        for i in range(2):
            _png(d / "img" / f"{i:04d}.jpg")
        (d / "groundtruth_rect.txt").write_bytes(data)
        _typed_or_testbed_error(lambda: read_sequence(d, 10.0))


@SETTINGS
@given(data=st.one_of(st.binary(max_size=200), _json_values().map(
    lambda v: json.dumps(v).encode()), st.just(b'{"version": 1, "method_c": {}}')))
def test_counting_model_folders(data):
    from scenarios.commands.count import load_models

    with _folder() as d:
        for name in ("method_b.npz", "segmenter.npz"):
            (d / name).write_bytes(b"PK")
        (d / "method_c.json").write_bytes(data)
        _typed_or_testbed_error(lambda: load_models(d))


@SETTINGS
@given(data=st.one_of(st.binary(max_size=300), _text(st.one_of(_TOKENS, st.sampled_from([
    "run,scenario,seed,status,error,overrides,x", "r,pursuit-localization,1,ok,,,0.5", "ok",
    "failed", "pending", '"', '""'])))))
def test_sweep_results_tables(data):
    from scenarios.sweeps.report import read_results

    with _folder() as d:
        (d / "sweep.yaml").write_text("name: s\nscenarios: [pursuit-localization]\n"
                                      "seeds: [1]\n")
        (d / "results.csv").write_bytes(data)
        _typed_or_testbed_error(lambda: read_results(d))


@functools.cache
def _segmenter_model() -> bytes:
    from algorithms.segmentation.dense import DenseSegmenter
    from tests.algorithms.segmentation.test_dense import textured

    data = [textured(k) for k in range(2)]
    seg = DenseSegmenter().fit([d[0] for d in data], [d[1] for d in data], seed=0)
    with _folder() as d:
        return seg.save(d / "m.npz").read_bytes()


@SETTINGS
@given(**_DAMAGE)
def test_model_files(cut, flips):
    pytest.importorskip("maxflow")
    from algorithms.segmentation.dense import DenseSegmenter

    with _folder() as d:
        (d / "m.npz").write_bytes(_damaged(_segmenter_model(), cut, flips))
        _typed_or_testbed_error(lambda: DenseSegmenter.load(d / "m.npz"))


_YAML_TOKENS = st.one_of(_TOKENS, st.sampled_from([
    "name: s", "runner: rgbd_orbit", "scenarios: [pursuit-localization]", "seeds: [1]",
    "seeds: {start: 1, count: 2}", "config:", "  orbit:", "    frames: 3", "set:", "grid:",
    "  orbit.frames: [2, 3]", "motion:", "  alpha: 0.5", "&a", "*a", "!!python/object", "'",
    '"', "|", ">", "---", "...", "? ", "!!binary", ".nan", ".inf", "~", "null", "yes"]))


@SETTINGS
@given(data=st.one_of(st.binary(max_size=200), _text(_YAML_TOKENS)),
       kind=st.sampled_from(["scenario", "sweep", "quickblaze", "ekf"]))
def test_yaml_configuration_files(data, kind):
    from scenarios.evaluation.pursuit import load_ekf_params
    from scenarios.registry import load_spec
    from scenarios.runners.fire_benchmark import load_quickblaze_params
    from scenarios.sweeps import expand, load_sweep

    readers = {"scenario": load_spec, "sweep": lambda p: expand(load_sweep(p)),
               "quickblaze": load_quickblaze_params, "ekf": load_ekf_params}
    with _folder() as d:
        (d / "f.yaml").write_bytes(data)
        _typed_or_testbed_error(lambda: readers[kind](d / "f.yaml"))
