"""Command options come from the commands' configuration classes: one place per default."""

import pytest
import yaml

from algorithms.segmentation.dense import SegmentationParams
from scenarios.cli import build_parser, main


def _shown(capsys, argv):
    assert main(argv) == 0
    return yaml.safe_load(capsys.readouterr().out)


def test_flags_and_set_change_only_their_keys(capsys):
    base = _shown(capsys, ["fire", "clip.mp4", "--show-config"])
    cfg = _shown(capsys, ["fire", "clip.mp4", "--no-video", "--detector", "smoke", "--set",
                          "params.flame_color.red_threshold=200", "--show-config"])
    assert cfg["write_video"] is False and cfg["detector"] == "smoke"
    assert cfg["params"]["flame_color"]["red_threshold"] == 200
    base["write_video"], base["detector"] = False, "smoke"
    base["params"]["flame_color"]["red_threshold"] = 200
    assert cfg == base  # nothing else moved
    train = ["segment", "train", "--images", "i", "--masks", "m", "--out", "o.npz"]
    seg = _shown(capsys, [*train, "--neighbours", "0", "--no-crf", "--superpixels", "slic",
                          "--show-config"])["segmentation"]
    assert (seg["neighbours"], seg["use_crf"], seg["superpixels"]["method"]) == (0, False,
                                                                                  "slic")


def test_help_reads_defaults_from_the_configuration(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["segment", "train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    default = SegmentationParams().neighbours
    assert f"(sets segmentation.neighbours; default: {default})" in text
    assert "(sets segmentation.use_crf=false; default: true)" in text


def test_bad_values_name_the_flag_or_key(capsys):
    assert main(["fire", "clip.mp4", "--detector", "bogus", "--show-config"]) == 2
    err = capsys.readouterr().err
    assert "--detector: detector: expected one of ['quickblaze', 'flame', 'smoke']" in err
    assert main(["fire", "clip.mp4", "--set", "params.flame_color.red_threshold=abc",
                 "--show-config"]) == 2
    assert "params.flame_color.red_threshold: expected an integer" in capsys.readouterr().err
    assert main(["fire", "clip.mp4", "--set", "nope=1", "--show-config"]) == 2
    assert "nope: unknown key" in capsys.readouterr().err
