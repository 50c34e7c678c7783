"""testbed count: methods A-D on image files, model folders, bad input."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from scenarios.cli import main
from scenarios.commands.count import load_models, models_config, save_models
from scenarios.runners.mango_counting import MangoCountingConfig, count_image, train_models
from sim.mango import MangoImagingParams, image_set
from tests.algorithms.counting import scene

SMALL = MangoImagingParams(width=594, height=396)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """A small model folder (2 calibration images, method C at the images' own 594x396 so that
    its tiny segmenter finds fruit) and two simulated images of set 1 with their truth."""
    base = tmp_path_factory.mktemp("count")
    cal = image_set("calibration", 3, 2, imaging=SMALL)
    config = MangoCountingConfig()
    config = replace(config, method_c=replace(config.method_c, width=SMALL.width,
                                              height=SMALL.height),
                     segmentation=replace(config.segmentation, words=20,
                                          dictionary_descriptors=20000),
                     neighbour_candidates=[1])
    models = train_models(cal, config, 3)
    for k in ("train_b_s", "train_c_s", "neighbours", "neighbour_f1"):
        models.pop(k)
    save_models(models, base / "model")
    images = base / "images"
    images.mkdir()
    truth = {}
    for k, im in enumerate(image_set("1", 3, 2, imaging=SMALL)):
        cv2.imwrite(str(images / f"tree{k}.png"), cv2.cvtColor(im.rgb, cv2.COLOR_RGB2BGR))
        truth[f"tree{k}.png"] = im
    return base, truth


def _run(folder, method, out, scale, model, capsys):
    assert main(["count", str(folder), "--method", method, "--out", str(out), "--scale",
                 str(scale), "--model", str(model)]) == 0
    assert f"method {method}, " in capsys.readouterr().out
    rows = list(csv.DictReader((out / "counts.csv").open()))
    assert rows and set(rows[0]) == {"image", "count"}
    return {r["image"]: int(r["count"]) for r in rows}


@pytest.mark.parametrize("method", ["A", "B", "C", "D"])
def test_count_writes_the_methods_own_counts(setup, method, capsys):
    """Each row is exactly what the method counts on that image with the folder's models
    (loss-less PNG, same scale), the overlays and counts.json agree; method B, the one whose
    bar holds, is within 2 fruit of the truth on each image (measured 13/14 and 12/12)."""
    base, truth = setup
    out = base / f"out_{method}"
    counts = _run(base / "images", method, out, SMALL.scale, base / "model", capsys)
    models = load_models(base / "model")
    config = models_config(models)
    expected = {name: count_image(method, im.rgb, SMALL.scale, models, config)
                for name, im in truth.items()}
    assert counts == {name: r.count for name, r in expected.items()}
    assert sum(counts.values()) > 0, "the small models count nothing: the check has no teeth"
    summary = json.loads((out / "counts.json").read_text())
    assert summary["total"] == sum(counts.values())
    for row in summary["images"]:
        r = expected[Path(row["image"]).name]
        got = np.array(row["centres_xy"], float).reshape(-1, 2)
        assert np.array_equal(got, r.centres_xy().round(1))
    assert sorted(p.name for p in out.glob("*_overlay.png")) == [
        "tree0_overlay.png", "tree1_overlay.png"]
    if method == "B":
        for name, im in truth.items():
            assert abs(counts[name] - im.true_count) <= 2, (name, counts[name], im.true_count)


def test_method_a_counts_generated_canopies_with_known_fruit(setup, tmp_path, capsys):
    """Generated canopies (``tests.algorithms.counting.scene``: 14 fruit, a trunk and a white
    sign): with the folder's defaults method A counts at least 80 % of the fruit and at most one
    more than there are, as its unit test finds on the same scenes."""
    base, _ = setup
    folder = tmp_path / "scenes"
    folder.mkdir()
    scenes = {f"scene{s}.png": scene(s) for s in (0, 3)}
    for name, sc in scenes.items():
        cv2.imwrite(str(folder / name), cv2.cvtColor(sc.rgb, cv2.COLOR_RGB2BGR))
    sc0 = next(iter(scenes.values()))
    counts = _run(folder, "A", tmp_path / "out", sc0.scale, base / "model", capsys)
    for name, sc in scenes.items():
        n = len(sc.centres_xy)
        assert 0.8 * n <= counts[name] <= n + 1, (name, counts[name], n)


def test_model_folder_round_trip_and_bad_input(setup, tmp_path, capsys):
    setup, _ = setup
    models = load_models(setup / "model")
    assert set(models) >= {"B", "C", "method_c_params"}
    bad = tmp_path / "bad"
    bad.mkdir()
    assert main(["count", str(setup / "images"), "--method", "B", "--model", str(bad),
                 "--out", str(tmp_path / "o")]) == 2
    assert "method_b.npz missing" in capsys.readouterr().err
    (tmp_path / "notes.txt").write_text("x")
    assert main(["count", str(tmp_path / "notes.txt"), "--method", "A",
                 "--out", str(tmp_path / "o")]) == 2
    assert "not an image file or folder" in capsys.readouterr().err
    assert main(["count", str(setup / "images"), "--method", "A", "--scale", "-1",
                 "--out", str(tmp_path / "o")]) == 2
    assert "--scale" in capsys.readouterr().err


def test_a_truncated_or_greyscale_image_stops_the_count_naming_it(setup, tmp_path, capsys):
    """A partly copied JPEG decodes (grey bottom rows) and a greyscale photo counts 0 fruit:
    both used to give a count; now the command stops with the file's name and writes nothing."""
    base, _ = setup
    folder = tmp_path / "imgs"
    folder.mkdir()
    good = cv2.imread(str(base / "images" / "tree0.png"))
    ok, jpg = cv2.imencode(".jpg", good)
    assert ok
    (folder / "a.jpg").write_bytes(jpg.tobytes())
    (folder / "b.jpg").write_bytes(jpg.tobytes()[: len(jpg) // 2])
    out = tmp_path / "out"
    assert main(["count", str(folder), "--method", "B", "--model", str(base / "model"),
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "b.jpg: a truncated JPEG" in err and "Traceback" not in err
    assert not out.exists()
    (folder / "b.jpg").unlink()
    cv2.imwrite(str(folder / "c.png"), cv2.cvtColor(good, cv2.COLOR_BGR2GRAY))
    assert main(["count", str(folder), "--method", "B", "--model", str(base / "model"),
                 "--out", str(out)]) == 2
    assert "c.png: a greyscale image" in capsys.readouterr().err
    assert not out.exists()


def test_skip_bad_leaves_out_and_lists_the_unreadable_images(setup, tmp_path, capsys):
    base, _ = setup
    folder = tmp_path / "imgs"
    folder.mkdir()
    good = cv2.imread(str(base / "images" / "tree0.png"))
    jpg = cv2.imencode(".jpg", good)[1].tobytes()
    (folder / "a.jpg").write_bytes(jpg)
    (folder / "b.jpg").write_bytes(jpg[: len(jpg) // 2])
    cv2.imwrite(str(folder / "c.png"), cv2.cvtColor(good, cv2.COLOR_BGR2GRAY))
    out = tmp_path / "out"
    assert main(["count", str(folder), "--method", "B", "--model", str(base / "model"),
                 "--out", str(out), "--skip-bad"]) == 0
    captured = capsys.readouterr()
    assert "1 images (2 skipped as unreadable)" in captured.out
    warnings = [ln for ln in captured.err.splitlines() if ln.startswith("testbed: warning:")]
    assert len(warnings) == 2 and "b.jpg: a truncated JPEG" in warnings[0]
    s = json.loads((out / "counts.json").read_text())
    assert [Path(r["image"]).name for r in s["images"]] == ["a.jpg"]
    assert [Path(r["image"]).name for r in s["skipped"]] == ["b.jpg", "c.png"]
    assert "greyscale" in s["skipped"][1]["reason"]
    assert [r["image"] for r in csv.DictReader((out / "counts.csv").open())] == ["a.jpg"]
    (folder / "a.jpg").unlink()
    assert main(["count", str(folder), "--method", "B", "--model", str(base / "model"),
                 "--out", str(tmp_path / "none"), "--skip-bad"]) == 2
    assert "no image could be read (2 skipped" in capsys.readouterr().err
