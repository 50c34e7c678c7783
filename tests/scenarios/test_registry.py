"""Invariants for every registered scenario (run at small sizes)."""

import json

import pytest
import yaml

from scenarios.cli import main
from scenarios.config import ConfigError
from scenarios.registry import get_runner, library, load_spec, resolve
from scenarios.runner import resolve_config, run_scenario

#: per-runner overrides that make a run small enough for the default test suite
SMALL = {
    "rgbd_orbit": ["camera.width=160", "camera.height=120", "orbit.frames=5"],
    "rgbd_loop": ["camera.width=160", "camera.height=120", "path.duration_s=2.4",
                  "path.laps=0.25", "real=[]"],
    "pursuit": ["flight.duration_s=0.6", "sample_frames=2"],
    "pursuit_fit": ["training_seeds=[1001]", "noise_levels=[0.1]", "flight.duration_s=2",
                    "max_iterations=1"],
    "pursuit_localization": ["flight.duration_s=3"],
    "pursuit_experiment1": ["noise_levels=[0.0]", "seeds=2", "flight.duration_s=3"],
    "fire_benchmark": ["set=calibration", "duration_s=2.0", "fps=8.0", "real=skip"],
    "fire_calibrate": ["duration_s=2.0", "fps=8.0", "color_balance=[false]",
                       "red_threshold=[200]", "intensity_threshold=[120]",
                       "flow_growth_threshold=[0.0]", "smoke_threshold=[40.0]",
                       "smoke_channel_difference=[10]", "omega_threshold=[2.0]"],
    "fire_calibrate_joint": ["labels=''", "synthetic_sets=[calibration]", "duration_s=2.0",
                             "fps=8.0", "red_threshold=[200]", "intensity_threshold=[120]",
                             "flow_growth_threshold=[0.0]", "smoke_threshold=[6.0]",
                             "omega_threshold=[0.25]", "persistence=[[1,1],[3,5]]",
                             "ranking_sets=[]"],
    "fire_composite": ["max_frames=20"],  # + labelled clips written by _labelled_clips
    "field_segmentation": ["camera.width=240", "camera.height=160", "frames_per_row=2",
                           "test_frames_per_row=2", "train_rows=[0,1]",
                           "neighbours=[0]", "table_neighbours=0", "targets=[plant]",
                           "segmentation.words=20",
                           "segmentation.dictionary_descriptors=20000",
                           "segmentation.superpixels.method=slic"],
    "ellipsoid_robustness": ["seeds=2", "clouds.points=300",
                             "clouds.outlier_fractions=[0.0,0.3]",
                             "clouds.visible_fractions=[1.0,0.5]"],
    "mango_counting": ["sets=[\"0\"]", "images_per_set=1", "calibration_images=2",
                       "calibrate=false", "imaging.width=396", "imaging.height=264",
                       "method_c.width=360", "method_c.height=240", "segmentation.words=20",
                       "segmentation.dictionary_descriptors=20000",
                       "segmentation.superpixels.method=slic", "neighbour_candidates=[1]"],
    # + labelled canopies written by _labelled_canopies
    "fruit_count_real": ["regimes=[real]", "methods=[B]", "calibrate=false",
                         "sim_validation_images=0", "workers=1"],
    # + image and mask folders written by _masked_images
    "fruit_segment_real": ["segmentation.neighbours=0", "segmentation.words=20",
                           "segmentation.dictionary_descriptors=20000", "workers=1",
                           "real_segmentation.words=20",
                           "real_segmentation.dictionary_descriptors=20000",
                           "real_segmentation.colour_words=8"],
    "field_mock": ["frames=6", "camera.width=160", "camera.height=120",
                   "reconstruction.masks=truth", "reconstruction.pipeline.min_mask_px=20",
                   "reconstruction.pipeline.model_frame_stride=1",
                   "reconstruction.pipeline.keyframe_min_baseline_m=0.0"],
}

#: what a runner's ``passed`` is at the small sizes above: True where it checks something
#: that must hold at any size (a recording read back, a robustness ordering), None where it
#: checks nothing there, "bar" where it is a dissertation bar's verdict, which needs the full
#: run (the slow tests assert those, out of sample)
PASSED_AT_SMALL_SIZE = {
    "rgbd_orbit": True,            # the recording reproduces poses, depth and colour
    "rgbd_loop": True,             # written, tracked without failure, loops do no harm
    "pursuit": True,               # the flight's recording reads back; no crash
    "pursuit_fit": None,
    "pursuit_localization": None,
    "fire_benchmark": None,        # judged on the benchmark set only (small runs use calibration)
    "fire_calibrate": None,        # a search: its rules are reported, not checked
    "fire_calibrate_joint": None,  # a search, as fire_calibrate
    "fire_composite": None,        # an evaluation on the user's clips, no bar
    "ellipsoid_robustness": True,  # the direct fit is worse than MSAC once outliers are there
    "field_segmentation": None,    # Table 4.1's bars are on fruit targets (small runs: plant)
    "pursuit_experiment1": "bar",
    "field_mock": "bar",
    "mango_counting": "bar",
    "fruit_count_real": "bar",     # the goals on real images (small runs: generated)
    "fruit_segment_real": "bar",   # the goals on real pineapples (small: generated)
}

SCENARIOS = sorted(library())


def _labelled_clips(folder):
    """Two short distractor clips written by the testbed and their label CSV (the real clips
    a run on the user's footage would name)."""
    from algorithms.types import ImageFrame
    from recordings.video import VideoWriter

    rng = __import__("numpy").random.default_rng(0)
    clips = folder / "clips"
    clips.mkdir(exist_ok=True)
    for name in ("a.mp4", "b.mp4"):
        with VideoWriter(clips / name, 10.0) as w:
            w.write_all(ImageFrame(k / 10, rng.integers(0, 255, (120, 160, 3), dtype="uint8"), k)
                        for k in range(20))
    labels = folder / "labels.csv"
    labels.write_text("clip,class,first_fire_frame,first_frame,last_frame\n"
                      "a.mp4,distractor,,,\nb.mp4,distractor,,,\n", encoding="utf-8")
    return [f"labels={labels}", f"clips={clips}"]


def _labelled_canopies(folder):
    """Four generated canopies (360 px wide) with their fruit as ACFR circle CSVs."""
    import cv2

    from tests.algorithms.counting import scene

    img, lab = folder / "canopies", folder / "circles"
    img.mkdir(exist_ok=True)
    lab.mkdir(exist_ok=True)
    for s in range(4):
        sc = scene(s, width=360)
        cv2.imwrite(str(img / f"c{s}.png"), cv2.cvtColor(sc.rgb, cv2.COLOR_RGB2BGR))
        (lab / f"c{s}.csv").write_text("#item,c-x,c-y,radius,label\n" + "".join(
            f"{i},{x:.1f},{y:.1f},{(a + b) / 2:.1f},1\n"
            for i, ((x, y), (a, b)) in enumerate(zip(sc.centres_xy, sc.axes))))
    return [f"sets=[{{name: gen, images: {img}, labels: {lab}, folds: 2, fruit: apple}}]"]


def _masked_images(folder):
    """Four generated textured images with their masks."""
    import cv2

    from recordings.image_masks import write_mask_png
    from tests.algorithms.segmentation.test_dense import textured

    img, msk = folder / "textured", folder / "masks"
    img.mkdir(exist_ok=True)
    msk.mkdir(exist_ok=True)
    for k in range(4):
        rgb, m = textured(k)
        cv2.imwrite(str(img / f"f{k}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        write_mask_png(msk / f"f{k}.png", m)
    return [f"sets=[{{name: gen, images: {img}, masks: {msk}, folds: 2}}]"]


_DATA_FOR = {"fire_composite": _labelled_clips, "fruit_count_real": _labelled_canopies,
             "fruit_segment_real": _masked_images}


def test_library_is_not_empty_and_every_runner_has_small_settings():
    assert "rgbd-orbit" in SCENARIOS
    for name in SCENARIOS:
        spec = resolve(name)
        assert spec.runner in SMALL, f"add small overrides for runner {spec.runner}"
        assert spec.runner in PASSED_AT_SMALL_SIZE, f"say what {spec.runner} checks when small"
        get_runner(spec.runner)
        config, seed = resolve_config(spec)
        assert isinstance(seed, int)


@pytest.mark.parametrize("name", SCENARIOS)
def test_same_seed_same_metrics_different_seed_differs(name, tmp_path):
    spec = resolve(name)
    data = _DATA_FOR.get(spec.runner)
    small = SMALL[spec.runner] + (data(tmp_path) if data else [])
    a, out_a = run_scenario(spec, seed=3, overrides=small, out_dir=tmp_path / "a")
    b, _ = run_scenario(spec, seed=3, overrides=small, out_dir=tmp_path / "b")
    c, _ = run_scenario(spec, seed=4, overrides=small, out_dir=tmp_path / "c")
    ma, mb, mc = ((p / "metrics.json").read_bytes() for p in (a, b, c))
    assert ma == mb
    assert ma != mc
    for f in ("config.yaml", "metrics.json", "report.md", "timing.json", *out_a.plots):
        assert (a / f).is_file(), f
    cfg = yaml.safe_load((a / "config.yaml").read_text())
    assert cfg["seed"] == 3 and cfg["scenario"] == name and "config" in cfg
    assert not list(tmp_path.glob(".*part"))  # no temporary folders left behind
    expected = PASSED_AT_SMALL_SIZE[spec.runner]
    if expected == "bar":  # a verdict is given; its value needs the full run (slow tests)
        assert isinstance(out_a.passed, bool), out_a.passed
    else:
        assert out_a.passed is expected, (out_a.passed, json.loads(ma))


def test_rgbd_orbit_metrics_reproduce_the_recording(tmp_path):
    folder, outcome = run_scenario(resolve("rgbd-orbit"), seed=1, overrides=SMALL["rgbd_orbit"],
                                   out_dir=tmp_path / "r")
    m = json.loads((folder / "metrics.json").read_text())
    assert m["passed"] is True
    assert m["frames"]["read"] == m["frames"]["written"] == 5
    assert m["poses"]["translation_error_max_m"] < 1e-6
    assert m["depth"]["abs_error_max_m"] <= 0.5 / 5000 + 1e-6
    assert m["depth"]["validity_mismatch_pixels"] == 0 and m["rgb"]["max_abs_difference"] == 0
    assert m["consistency"]["reprojection_error_median_m"] < 5e-4
    assert abs(sum(m["labels"]["pixel_fraction"].values()) - 1) < 1e-9
    assert (folder / "recording" / "groundtruth.txt").is_file()
    assert m["scene"]["warnings"] == {}


def test_bad_scenario_files_give_key_paths(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("name: x\nrunner: rgbd_orbit\nconfig: {camera: {widht: 3}}\n")
    with pytest.raises(ConfigError, match=r"config.camera.widht: unknown key"):
        resolve_config(load_spec(p))
    p.write_text("name: x\nrunner: nope\n")
    with pytest.raises(ConfigError, match="unknown runner 'nope'"):
        load_spec(p)
    p.write_text("name: x\nrunnr: rgbd_orbit\n")
    with pytest.raises(ConfigError, match="runnr: unknown key"):
        load_spec(p)
    with pytest.raises(ConfigError, match="no scenario named 'nope'"):
        resolve("nope")


def test_cli_list_show_run(tmp_path, capsys):
    assert main(["list"]) == 0
    assert "rgbd-orbit" in capsys.readouterr().out
    assert main(["show", "rgbd-orbit", "--set", "camera.width=100"]) == 0
    assert "width: 100" in capsys.readouterr().out
    out = tmp_path / "run"
    assert main(["run", "rgbd-orbit", "--seed", "2", "--out", str(out),
                 *[x for o in SMALL["rgbd_orbit"] for x in ("--set", o)]]) == 0
    assert (out / "metrics.json").is_file()
    assert main(["run", "rgbd-orbit", "--set", "camera.width=abc"]) == 2
    assert "config.camera.width: expected an integer" in capsys.readouterr().err


def test_pursuit_recording_reads_back(tmp_path):
    folder, outcome = run_scenario(resolve("pursuit-straight"), seed=1,
                                   overrides=["flight.duration_s=2.0"], out_dir=tmp_path / "p")
    m = json.loads((folder / "metrics.json").read_text())
    rec = m["recording"]
    assert rec["consistent"] and rec["video_frames"] == m["frames"] == 40
    assert rec["mavlink_samples"] == m["navdata"]["samples"] == 400
    assert m["target"]["in_view_fraction"] == 1.0 and not m["crashed"]
    for f in ("video.mp4", "navdata.csv", "flight.tlog", "truth.csv", "camera.txt"):
        assert (folder / "recording" / f).is_file()
    box_run, _ = run_scenario(resolve("pursuit-occlusion"), seed=1,
                              overrides=["mode=box", "flight.duration_s=20", "record=false"],
                              out_dir=tmp_path / "b")
    mb = json.loads((box_run / "metrics.json").read_text())
    assert mb["target"]["occluded_fraction"] > 0.1 and 0 < mb["box_sensor"]["detections"]
