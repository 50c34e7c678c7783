"""testbed segment train / predict on image + mask folders."""

import json

import cv2
import pytest

from recordings.image_masks import write_mask_png
from scenarios.cli import main
from tests.algorithms.segmentation.test_dense import textured

pytest.importorskip("maxflow")


@pytest.fixture()
def folders(tmp_path):
    for sub in ("train", "train_m", "test", "test_m"):
        (tmp_path / sub).mkdir()
    for k in range(5):
        img, m = textured(k)
        cv2.imwrite(str(tmp_path / "train" / f"f{k}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        write_mask_png(tmp_path / "train_m" / f"f{k}.png", m)
    for k in range(2):
        img, m = textured(50 + k, ((40, 40), (90, 60)))
        cv2.imwrite(str(tmp_path / "test" / f"t{k}.jpg"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        write_mask_png(tmp_path / "test_m" / f"t{k}_mask.png", m)
    return tmp_path


def test_train_then_predict_with_scores(folders, capsys):
    model = folders / "model.npz"
    assert main(["segment", "train", "--images", str(folders / "train"), "--masks",
                 str(folders / "train_m"), "--out", str(model), "--neighbours", "0"]) == 0
    assert "segment train: 5 images" in capsys.readouterr().out
    out = folders / "pred"
    assert main(["segment", "predict", str(model), str(folders / "test"), "--out", str(out),
                 "--masks", str(folders / "test_m")]) == 0
    assert "pixel accuracy" in capsys.readouterr().out
    for k in range(2):
        for kind in ("mask", "confidence", "overlay"):
            assert (out / f"t{k}_{kind}.png").is_file()
    s = json.loads((out / "summary.json").read_text())
    assert s["scores"]["pixel_accuracy"] > 0.8 and len(s["images"]) == 2
    bad = folders / "bad.npz"
    bad.write_bytes(b"not a model")
    assert main(["segment", "predict", str(bad), str(folders / "test"), "--out",
                 str(out)]) == 2
    assert "bad.npz: not a segmentation model" in capsys.readouterr().err


def test_predict_scores_only_the_named_images_and_names_a_missing_mask(folders, capsys):
    model = folders / "model.npz"
    assert main(["segment", "train", "--images", str(folders / "train"), "--masks",
                 str(folders / "train_m"), "--out", str(model), "--neighbours", "0"]) == 0
    (folders / "test_m" / "t1_mask.png").unlink()     # t1 has no mask now
    out = folders / "pred1"
    assert main(["segment", "predict", str(model), str(folders / "test" / "t0.jpg"),
                 "--out", str(out), "--masks", str(folders / "test_m")]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["scores"]["frames"] == 1 and len(s["images"]) == 1
    capsys.readouterr()
    assert main(["segment", "predict", str(model), str(folders / "test"), "--out",
                 str(folders / "pred2"), "--masks", str(folders / "test_m")]) == 2
    err = capsys.readouterr().err
    assert "t1.jpg" in err and "no mask in" in err


def test_skip_bad_in_training_and_prediction(folders, capsys):
    bad = folders / "train" / "f9.png"
    bad.write_bytes((folders / "train" / "f0.png").read_bytes()[:200])
    (folders / "train_m" / "f9.png").write_bytes((folders / "train_m" / "f0.png").read_bytes())
    model = folders / "model.npz"
    train = ["segment", "train", "--images", str(folders / "train"), "--masks",
             str(folders / "train_m"), "--out", str(model), "--neighbours", "0"]
    assert main(train) == 2
    assert "f9.png" in capsys.readouterr().err and not model.exists()
    assert main([*train, "--skip-bad"]) == 0
    captured = capsys.readouterr()
    assert "5 images (1 skipped as unreadable)" in captured.out
    assert "testbed: warning: skipped" in captured.err and "f9.png" in captured.err
    (folders / "test" / "t9.jpg").write_bytes(b"\xff\xd8 not really")
    out = folders / "pred"
    predict = ["segment", "predict", str(model), str(folders / "test"), "--out", str(out)]
    assert main(predict) == 2
    assert "t9.jpg" in capsys.readouterr().err and not out.exists()
    assert main([*predict, "--skip-bad"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert len(s["images"]) == 2 and [r["image"] for r in s["skipped"]] == [
        str(folders / "test" / "t9.jpg")]


def _boxes_from_masks(masks_dir, out_dir):
    """YOLO boxes around each mask component (one box per fruit)."""
    out_dir.mkdir()
    for p in sorted(masks_dir.glob("*.png")):
        m = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) > 0
        h, w = m.shape
        n, lab, stats, _ = cv2.connectedComponentsWithStats(m.astype("uint8"))
        lines = [f"0 {(x + bw / 2) / w:.5f} {(y + bh / 2) / h:.5f} {bw / w:.5f} {bh / h:.5f}"
                 for x, y, bw, bh, _ in stats[1:]]
        (out_dir / f"{p.stem}.txt").write_text("\n".join(lines) + "\n")


def test_train_on_box_labels_is_weak_and_still_segments(folders, capsys):
    """Boxes instead of masks: drawn as inscribed ellipses (weak labels, said on the console);
    the model still separates the textured fruit (the same bar as with masks, 0.8)."""
    _boxes_from_masks(folders / "train_m", folders / "train_yolo")
    model = folders / "model_boxes.npz"
    assert main(["segment", "train", "--images", str(folders / "train"), "--labels",
                 str(folders / "train_yolo"), "--out", str(model), "--neighbours", "0"]) == 0
    assert "weak labels" in capsys.readouterr().out
    out = folders / "pred_boxes"
    assert main(["segment", "predict", str(model), str(folders / "test"), "--out", str(out),
                 "--masks", str(folders / "test_m")]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["scores"]["pixel_accuracy"] > 0.8
    with pytest.raises(SystemExit):
        main(["segment", "train", "--images", str(folders / "train"), "--labels",
              str(folders / "train_yolo"), "--masks", str(folders / "train_m"), "--out",
              str(folders / "m2.npz")])


def test_predict_downscales_as_the_model_was_trained(folders, capsys):
    model = folders / "model.npz"
    assert main(["segment", "train", "--images", str(folders / "train"), "--masks",
                 str(folders / "train_m"), "--out", str(model), "--neighbours", "0",
                 "--max-side", "96"]) == 0
    out = folders / "pred"
    assert main(["segment", "predict", str(model), str(folders / "test" / "t0.jpg"),
                 "--out", str(out), "--masks", str(folders / "test_m")]) == 0
    mask = cv2.imread(str(out / "t0_mask.png"), cv2.IMREAD_GRAYSCALE)
    assert mask.shape == (72, 96)  # 96x128 frames at the model's 96 px
    native = folders / "pred_native"
    assert main(["segment", "predict", str(model), str(folders / "test" / "t0.jpg"),
                 "--out", str(native), "--max-side", "128"]) == 0
    assert cv2.imread(str(native / "t0_mask.png"), cv2.IMREAD_GRAYSCALE).shape == (96, 128)
    capsys.readouterr()
    assert main(["segment", "train", "--show-config", "--images", "x", "--masks", "y",
                 "--out", "z"]) == 0
    shown = capsys.readouterr().out
    assert "own_histogram: true" in shown and "max_side: 720" in shown
