import csv
import json

import cv2
import numpy as np
import pytest

from algorithms.errors import ValidationError
from recordings.errors import RecordingFormatError
from scenarios.cli import main
from scenarios.commands.pursue import PursueConfig, parse_box, pursue
from scenarios.registry import resolve
from scenarios.runner import run_scenario


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    out = tmp_path_factory.mktemp("flight") / "run"
    folder, _ = run_scenario(resolve("pursuit-straight"), seed=1,
                             overrides=["flight.duration_s=3.0", "evaluate=false"], out_dir=out)
    return folder / "recording"


def _iou(a, b):
    ix = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    inter = ix * iy
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def test_pursue_recording_with_navdata_and_mavlink(flight, tmp_path):
    """A 3 s simulated flight (truth known): the tracker's box overlaps the true box on every
    frame (measured IoU 0.83-0.99), the joint EKF's target position is within 0.5 m RMS of the
    truth in the robot frame (measured 0.24 m, target about 4 m ahead), and the MAVLink log
    gives the same estimates as the navdata CSV."""
    truth = list(csv.DictReader((flight / "truth.csv").open()))
    init = ",".join(truth[0][k] for k in ("box_x", "box_y", "box_w", "box_h"))
    pursue(flight / "video.mp4", init=parse_box(init), navdata=str(flight / "navdata.csv"),
           out_dir=tmp_path / "a")
    m = json.loads((tmp_path / "a" / "metrics.json").read_text())
    assert m["source"]["frames"] == len(truth) == 60
    assert m["tracker"]["tracked_fraction"] == 1.0
    track = list(csv.DictReader((tmp_path / "a" / "track.csv").open()))
    assert [r["t_s"] for r in track] == [t["t_s"] for t in truth]
    ious = [_iou([float(r[k]) for k in "xywh"],
                 [float(t[k]) for k in ("box_x", "box_y", "box_w", "box_h")])
            for r, t in zip(track, truth)]
    assert min(ious) >= 0.5, ious
    # localization: every navdata sample read, none after the last frame, a box on every frame
    nav_t = np.loadtxt(flight / "navdata.csv", delimiter=",", skiprows=1, usecols=0)
    loc = m["localization"]
    assert loc["navdata_samples"] == len(nav_t) == 600
    assert loc["navdata_after_last_frame"] == int(np.sum(nav_t > float(truth[-1]["t_s"]) + 1e-9))
    assert loc["frames_with_box"] == 60
    est = np.loadtxt(tmp_path / "a" / "estimates.csv", delimiter=",", skiprows=1)
    true_r = np.array([[float(t[f"target_r{a}_m"]) for a in "xyz"] for t in truth])
    assert est.shape == (60, 10) and np.allclose(est[:, 0], [float(t["t_s"]) for t in truth])
    rmse = np.sqrt(np.mean(np.sum((est[:, 1:4] - true_r) ** 2, axis=1)))
    assert rmse < 0.5, rmse
    assert m["timing"]["tracking_ms_median"] > 0  # measured (its value is not asserted)
    for f in ("metrics.json", "track.csv", "estimates.csv", "report.md"):
        assert (tmp_path / "a" / f).is_file()
    assert main(["pursue", str(flight / "video.mp4"), "--init", init, "--mavlink",
                 str(flight / "flight.tlog"), "--out", str(tmp_path / "b")]) == 0
    mb = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert mb["localization"] == loc
    est_b = np.loadtxt(tmp_path / "b" / "estimates.csv", delimiter=",", skiprows=1)
    assert np.allclose(est_b, est, atol=2e-4)


def test_pursue_bad_inputs(flight, tmp_path, capsys):
    with pytest.raises(ValidationError, match="at least 4x4"):
        pursue(flight / "video.mp4", init=parse_box("10,10,0,20"), out_dir=tmp_path / "x")
    with pytest.raises(ValidationError, match="less than half"):
        pursue(flight / "video.mp4", init=parse_box("900,10,30,30"), out_dir=tmp_path / "x")
    with pytest.raises(ValidationError, match="no initial box"):
        pursue(flight / "video.mp4", out_dir=tmp_path / "x")
    with pytest.raises(RecordingFormatError, match="no such video"):
        pursue(tmp_path / "none.mp4", init=parse_box("1,1,10,10"), out_dir=tmp_path / "x")
    with pytest.raises(ValidationError, match="expected x,y,w,h"):
        parse_box("1,2,3")
    assert main(["pursue", str(flight / "video.mp4"), "--init", "1,1,1,1"]) == 2
    assert "at least 4x4" in capsys.readouterr().err
    bad = tmp_path / "nav.csv"
    text = (flight / "navdata.csv").read_text().splitlines()
    text[2], text[3] = text[3], text[2]
    bad.write_text("\n".join(text) + "\n")
    with pytest.raises(RecordingFormatError, match="does not increase"):
        pursue(flight / "video.mp4", init=parse_box("280,130,80,250"), navdata=str(bad),
               out_dir=tmp_path / "x")


def test_pursue_otb_sequence(shared_data, tmp_path):
    """shared/data/tracking/uav123_person11 (UAV123, research use; see its MANIFEST): success
    AUC and precision at 20 px near the measured 0.602 and 0.846, well above OpenCV's MIL
    tracker on the same frames (measured 0.222 and 0.261)."""
    seq = shared_data / "tracking" / "uav123_person11"
    if not seq.is_dir():
        pytest.skip("sequence not present")
    pursue(seq, PursueConfig(peers=["mil"]), out_dir=tmp_path / "o")
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["source"]["kind"] == "otb" and m["source"]["frames"] == 241
    assert set(m["peers"]) == {"mil"}
    otb, mil = m["otb"], m["peers"]["mil"]
    assert 0.55 <= otb["success_auc"] <= 0.65 and 0.80 <= otb["precision_20px"] <= 0.90, otb
    assert otb["success_auc"] > mil["success_auc"] + 0.2, (otb, mil)
    assert otb["precision_20px"] > mil["precision_20px"] + 0.2, (otb, mil)


def test_pursue_with_another_tracker_scores_it_and_keeps_the_chapters_as_a_peer(tmp_path,
                                                                                capsys):
    from tests.algorithms.tracking.test_camshift import background, person

    seq = tmp_path / "seq"
    (seq / "img").mkdir(parents=True)
    rng = np.random.default_rng(3)
    lines = []
    for k in range(8):
        img = background(rng)
        b = person(img, 40 + 4 * k, 70)
        cv2.imwrite(str(seq / "img" / f"{k:04d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        lines.append(f"{b.x:g},{b.y:g},{b.w:g},{b.h:g}")
    (seq / "groundtruth_rect.txt").write_text("\n".join(lines) + "\n")
    out = tmp_path / "o"
    assert main(["pursue", str(seq), "--tracker", "mil", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["tracker"]["name"] == "mil" and m["otb"]["precision_20px"] == 1.0
    assert "camshift" in m["peers"] and "mil" not in m["peers"]
    assert "| OpenCV MIL |" in (out / "report.md").read_text()
    phases = [ln.split(",")[2] for ln in (out / "track.csv").read_text().splitlines()[1:]]
    assert phases[0] == "init" and set(phases[1:]) <= {"tracking", "lost"}
    assert main(["pursue", str(seq), "--tracker", "siamese", "--out", str(tmp_path / "x")]) == 2
    assert "tracker_name: expected one of" in capsys.readouterr().err


def test_the_pursuit_evaluation_runs_any_tracker_of_the_interface():
    """TrackedFlight (the rendered-pursuit runner's tracker) with another tracker: its answers
    become TrackResults (tracking with a box, redetecting without, no distance)."""
    from algorithms.tracking.peers import TrackerName
    from scenarios.evaluation.pursuit import TrackedFlight
    from tests.algorithms.tracking.test_peers import _walk

    frames, truth = _walk(6)
    for name in (TrackerName.STAPLE, TrackerName.MIL):
        flight = TrackedFlight(name=name)
        assert flight.add(0.0, frames[0], None) is None            # no box yet: not started
        results = [flight.add(0.1 * k, f, truth[0]) for k, f in enumerate(frames, start=1)]
        assert results[0] is None and flight.boxes[1] == truth[0]  # initialised
        for r in results[1:]:
            assert r.phase.value == "tracking" and r.box is not None and r.distance is None
            assert r.elapsed_ms >= 0
        assert flight.timing()["tracking_ms_median"] is not None
