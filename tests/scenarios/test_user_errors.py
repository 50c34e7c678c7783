"""User errors on the command line: one line naming the option or key, exit code 2, no traceback.

Cases from issue 20's list of hostile inputs (values out of range, NaN, malformed files).
"""

import math

import cv2
import pytest

from scenarios.cli import main
from scenarios.config import ConfigError, build, read_yaml_mapping
from scenarios.registry import load_spec
from scenarios.runners.pursuit import FlightConfig
from tests.algorithms.fire.test_quickblaze import flame_frames
from tests.scenarios.test_fire_command import write as write_video


def _error(argv, capsys) -> str:
    """The one-line error of a command that must fail with exit code 2."""
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and err.startswith("testbed: error: "), err
    assert len(err.strip().splitlines()) == 1, err
    return err


@pytest.mark.parametrize("setting, words", [
    ("camera.width=0", "camera.width: expected an integer in [1, 8192], got 0"),
    ("camera.width=-5", "got -5"),
    ("camera.height=100000", "camera.height: expected an integer in [1, 8192]"),
    ("orbit.frames=0", "orbit.frames: expected an integer >= 1"),
    ("orbit.fps=.nan", "orbit.fps: expected a number, got NaN"),
    ("orbit.fps=-30", "orbit.fps: expected a finite number > 0"),
])
def test_out_of_range_scenario_values(setting, words, capsys, tmp_path):
    err = _error(["run", "rgbd-orbit", "--set", setting, "--out", str(tmp_path / "r")], capsys)
    assert words in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("setting, words", [
    ("flight.world.path.speed_mps=-3",
     "flight.world.path.speed_mps: expected a finite number > 0, got -3"),
    ("flight.duration_s=0", "duration_s: expected a positive number of seconds"),
    ("flight.duration_s=.inf", "duration_s: expected a positive number of seconds"),
    ("flight.follower.sloppiness=2",
     "flight.follower.sloppiness: expected a finite number in [0, 1]"),
    ("flight.world.camera.width=0", "flight.world.camera.width: expected an integer"),
])
def test_out_of_range_flight_values(setting, words, capsys, tmp_path):
    err = _error(["run", "pursuit-straight", "--set", setting, "--out", str(tmp_path / "r")],
                 capsys)
    assert words in err


def test_fire_params_file_with_nan_or_negative_thresholds(tmp_path, capsys):
    video = write_video(tmp_path / "a.avi", flame_frames()[:3])
    for text, words in [("motion:\n  alpha: .nan\n", "quickblaze.motion.alpha: expected a "
                         "number, got NaN"),
                        ("flame_color:\n  red_threshold: -5\n", "quickblaze.flame_color."
                         "red_threshold: expected a finite number in [0, 255], got -5"),
                        ("flow: {growth_threshold: -1.0}\n", "growth_threshold"),
                        ("motion: [1, 2\n", "not valid YAML"),
                        ("- 1\n- 2\n", "expected a mapping"),
                        ]:
        p = tmp_path / "p.yaml"
        p.write_text(text)
        err = _error(["fire", str(video), "--params", str(p), "--out", str(tmp_path / "o")],
                     capsys)
        assert words in err and str(p) in err
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(bytes(range(256)))
    assert "not a text file" in _error(["fire", str(video), "--params", str(binary)], capsys)
    assert "is a folder" in _error(["fire", str(video), "--params", str(tmp_path)], capsys)
    assert not (tmp_path / "o").exists()


def test_yaml_files_and_numbers_in_the_configuration_layer(tmp_path):
    for content, words in [(b"", "expected a mapping"), (b"\xff\xfe\x00", "not a text file"),
                           (b"a: [", "not valid YAML"), (b"just text", "got str")]:
        p = tmp_path / "f.yaml"
        p.write_bytes(content)
        with pytest.raises(ConfigError, match=words):
            read_yaml_mapping(p, "scenario")
    (tmp_path / "empty.yaml").write_text("")
    assert read_yaml_mapping(tmp_path / "empty.yaml", "parameter", empty_ok=True) == {}
    # YAML 1.1 leaves an exponent without a dot as text: it is still a number
    assert build(FlightConfig, {"duration_s": "1e1"}).duration_s == 10.0
    with pytest.raises(ConfigError, match="expected a number, got 'ten'"):
        build(FlightConfig, {"duration_s": "ten"})
    with pytest.raises(ConfigError, match="NaN"):
        build(FlightConfig, {"duration_s": math.nan})


def test_scenario_names_cannot_leave_the_runs_folder(tmp_path):
    p = tmp_path / "evil.yaml"
    p.write_text("name: ../../evil\nrunner: rgbd_orbit\n")
    with pytest.raises(ConfigError, match="name: expected letters, digits"):
        load_spec(p)
    p.write_text("name: .hidden\nrunner: rgbd_orbit\n")
    with pytest.raises(ConfigError, match="a folder name"):
        load_spec(p)


def _otb(folder, boxes, frames=3):
    (folder / "img").mkdir(parents=True)
    for i, f in enumerate(flame_frames()[:frames]):
        cv2.imwrite(str(folder / "img" / f"{i:04d}.jpg"), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    (folder / "groundtruth_rect.txt").write_text("".join(f"{b}\n" for b in boxes))
    return folder


def test_pursue_ground_truth_that_does_not_fit_the_frames(tmp_path, capsys):
    short = _otb(tmp_path / "short", ["10,10,20,20"] * 2)
    assert "2 boxes for the 3 images" in _error(["pursue", str(short), "--no-opencv", "--out",
                                                 str(tmp_path / "o")], capsys)
    empty = _otb(tmp_path / "empty", [])
    assert "holds no box" in _error(["pursue", str(empty), "--out", str(tmp_path / "o")],
                                    capsys)
    absent = _otb(tmp_path / "absent", ["0,0,0,0", "10,10,20,20", "10,10,20,20"])
    err = _error(["pursue", str(absent), "--out", str(tmp_path / "o")], capsys)
    assert "first box of groundtruth_rect.txt is empty" in err and "--init" in err
    for fps in ("0", "-5", ".inf"):
        assert "folder_fps" in _error(["pursue", str(absent), "--fps", fps, "--init",
                                       "10,10,20,20", "--out", str(tmp_path / "o")], capsys)
    assert not (tmp_path / "o").exists()


def test_pursue_navdata_on_another_clock(tmp_path, capsys):
    from algorithms.types import NavdataSample
    from recordings.navdata_csv import write_navdata_csv

    seq = _otb(tmp_path / "seq", ["100,170,40,40"] * 3)  # on the lit floor
    (seq / "camera.txt").write_text("300 300 160 120 320 240\n")
    nav = tmp_path / "nav.csv"
    write_navdata_csv(nav, [NavdataSample(t, 0, 0, 0, 1.0, 0, 0, 0) for t in (0.0, 0.05, 0.1)])
    err = _error(["pursue", str(seq), "--navdata", str(nav), "--navdata-offset", "1000",
                  "--no-opencv", "--out", str(tmp_path / "o")], capsys)
    assert "does not overlap the frames" in err and "--navdata-offset" in err
    assert not (tmp_path / "o").exists()


def test_model_files_that_are_not_models(tmp_path, capsys):
    from algorithms.errors import ValidationError
    from algorithms.segmentation.dense import DenseSegmenter

    for name, content in [("zero.npz", b""), ("text.npz", b"not a zip at all"),
                          ("cut.npz", b"PK\x03\x04" + bytes(40))]:
        p = tmp_path / name
        p.write_bytes(content)
        with pytest.raises(ValidationError, match=f"{name}: not a "):
            DenseSegmenter.load(p)
    image = tmp_path / "a.png"
    cv2.imwrite(str(image), flame_frames()[0])
    err = _error(["segment", "predict", str(tmp_path / "cut.npz"), str(image),
                  "--out", str(tmp_path / "o")], capsys)
    assert "cut.npz: not a " in err
    for side in ("0", "8"):
        err = _error(["segment", "predict", str(tmp_path / "cut.npz"), str(image),
                      "--max-side", side, "--out", str(tmp_path / "o")], capsys)
        assert f"--max-side: expected at least 16 pixels, got {side}" in err
    assert not (tmp_path / "o").exists()


def test_results_tables_that_a_sweep_did_not_write(tmp_path, capsys):
    from scenarios.sweeps.report import read_results

    folder = tmp_path / "sweep"
    folder.mkdir()
    (folder / "sweep.yaml").write_text("name: s\nscenarios: [pursuit-localization]\n"
                                       "seeds: [1]\n")
    header = "run,scenario,seed,status,error,overrides,x\n"
    for body, words in [("a,b\n1,2\n", "the header lacks the column(s) ['run'"),
                        (header + "r,pursuit-localization,1,ok,,,0.5,9\n",
                         "results.csv:2: expected 7 comma-separated columns"),
                        (header + "r,pursuit-localization,1,ok,\n", "expected 7 comma-separated"),
                        (header + "r,pursuit-localization,1,done,,,0.5\n",
                         "results.csv:2: status: expected one of ['pending', 'ok', 'failed']"),
                        (header + "r,pursuit-localization,one,ok,,,0.5\n",
                         "seed: expected a whole number, got 'one'")]:
        (folder / "results.csv").write_text(body)
        with pytest.raises(ConfigError, match=words.replace("(", r"\(").replace(")", r"\)")
                           .replace("[", r"\[").replace("]", r"\]")):
            read_results(folder)
    (folder / "results.csv").write_bytes(b"\xff\xfe" + bytes(range(200)))
    assert "not a results table" in _error(["report", str(folder)], capsys)
    (folder / "results.csv").write_text(header + "r,pursuit-localization,1,ok,,,0.5\n")
    assert len(read_results(folder)[1]) == 1


@pytest.mark.parametrize("address, words", [
    ("nohost", "expected HOST:PORT"),
    ("127.0.0.1:notaport", "expected HOST:PORT"),
    ("127.0.0.1:1", "no Ray cluster answers there"),
])
def test_ray_addresses_nothing_answers_at(address, words, tmp_path, capsys):
    from tests.scenarios.test_sweep import _sweep_file

    err = _error(["sweep", str(_sweep_file(tmp_path)), "--backend", "ray", "--address", address,
                  "--out", str(tmp_path / "o")], capsys)
    assert f"--address {address}: {words}" in err
    assert not (tmp_path / "o").exists()
