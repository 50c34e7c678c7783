import json

import pytest

from algorithms.errors import ValidationError
from recordings.errors import RecordingFormatError
from scenarios.cli import main
from scenarios.pursue import parse_box, pursue
from scenarios.registry import resolve
from scenarios.runner import run_scenario


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    out = tmp_path_factory.mktemp("flight") / "run"
    folder, _ = run_scenario(resolve("pursuit-straight"), seed=1,
                             overrides=["duration_s=3.0", "evaluate=false"], out_dir=out)
    return folder / "recording"


def test_pursue_recording_with_navdata_and_mavlink(flight, tmp_path):
    truth = (flight / "truth.csv").read_text().splitlines()[1].split(",")
    init = ",".join(truth[18:22])
    m = pursue(flight / "video.mp4", init=parse_box(init), navdata=str(flight / "navdata.csv"),
               out_dir=tmp_path / "a")
    assert m["source"]["frames"] == 60 and m["tracker"]["tracked_fraction"] > 0.9
    assert m["localization"]["navdata_after_last_frame"] >= 0
    assert m["timing"]["tracking_ms_median"] is not None
    for f in ("metrics.json", "track.csv", "estimates.csv", "report.md"):
        assert (tmp_path / "a" / f).is_file()
    assert main(["pursue", str(flight / "video.mp4"), "--init", init, "--mavlink",
                 str(flight / "flight.tlog"), "--out", str(tmp_path / "b")]) == 0
    assert json.loads((tmp_path / "b" / "metrics.json").read_text())["localization"]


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
    """shared/data/tracking/uav123_person11 (UAV123, research use; see its MANIFEST)."""
    seq = shared_data / "tracking" / "uav123_person11"
    if not seq.is_dir():
        pytest.skip("sequence not present")
    m = pursue(seq, out_dir=tmp_path / "o")
    assert m["source"]["kind"] == "otb" and m["source"]["frames"] == 241
    assert m["otb"]["success_auc"] > 0.4 and m["otb"]["precision_20px"] > 0.6
    assert "TrackerMIL" in m["opencv"]
