"""The field_segmentation runner's choice of Table 4.1's N (cross-validation on training rows)."""

import json

import pytest

import scenarios.runners.field_segmentation as fs
from scenarios.registry import resolve
from scenarios.runner import run_scenario

SMALL = ["camera.width=240", "camera.height=160", "frames_per_row=2", "test_frames_per_row=2",
         "neighbours=[0,1]", "targets=[fruit]", "baselines=false", "overlays=1",
         "segmentation.words=20", "segmentation.dictionary_descriptors=20000",
         "segmentation.superpixels.method=slic"]


def test_config_checks_the_folds_and_the_fixed_n():
    with pytest.raises(ValueError, match="cv_folds: expected 2 to 3"):
        fs.FieldSegmentationConfig(train_rows=[0, 1, 3], cv_folds=4, select_neighbours=True)
    with pytest.raises(ValueError, match="table_neighbours 5 must be one of"):
        fs.FieldSegmentationConfig(table_neighbours=5)
    # unused while N is cross-validated
    fs.FieldSegmentationConfig(table_neighbours=5, select_neighbours=True)


def test_n_is_chosen_on_held_out_training_rows_never_on_test_rows(tmp_path, monkeypatch):
    fits, predicts = [], []

    class Spy(fs.DenseSegmenter):
        def fit(self, images, masks, **kw):
            fits.append({id(im) for im in images})
            return super().fit(images, masks, **kw)

        def predict(self, image, **kw):
            predicts.append((len(fits) - 1, id(image)))
            return super().predict(image, **kw)

    monkeypatch.setattr(fs, "DenseSegmenter", Spy)
    seen_train: list = []
    frames = fs._frames

    def spy_frames(config, world, rows, ctx, what, per_row):
        out = frames(config, world, rows, ctx, what, per_row)
        if what == "training rows":
            seen_train.extend(out)
        return out

    monkeypatch.setattr(fs, "_frames", spy_frames)
    folder, _ = run_scenario(resolve("field-mature-rows"), seed=2,
                             overrides=[*SMALL, "select_neighbours=true"], out_dir=tmp_path / "r")
    m = json.loads((folder / "metrics.json").read_text())["targets"]["fruit"]
    cv = m["cv_pixel_accuracy"]
    assert set(cv) == {"0", "1"}
    best = max(cv, key=lambda n: (cv[n], -int(n)))
    assert m["table_neighbours"] == int(best)
    proposed = dict(m["table_4_1"]["proposed"])
    missed = proposed.pop("missed")
    assert proposed == m["fig_4_6"][best]["svm_crf"]
    # every miss listed, with where it was
    assert len(missed) == proposed["fruits"] - proposed["hits"]
    assert all(0 <= x["frame"] < proposed["frames"] and x["predicted_fraction"] < 0.5
               for x in missed)
    # hits apart inside the frame and on fruit the frame cuts, adding up to the whole
    assert proposed["interior_fruits"] + proposed["edge_fruits"] == proposed["fruits"]
    assert proposed["interior_hits"] + proposed["edge_hits"] == proposed["hits"]
    assert proposed["edge_fruits"] - proposed["edge_hits"] == sum(x["at_edge"] for x in missed)
    assert "| proposed | " + f"{proposed['interior_hits']}/{proposed['interior_fruits']}" in \
        (folder / "report.md").read_text()
    # two full fits (one per N), then 2 folds per N; each fold predicts only its held-out rows
    train_ids = {id(f.rgb) for f in seen_train}
    row_of = {id(f.rgb): f.row for f in seen_train}
    assert len(fits) == 2 + 2 * 2 and all(f == train_ids for f in fits[:2])
    for k, fitted in enumerate(fits[2:], start=2):
        held = {i for j, i in predicts if j == k}
        assert held and held <= train_ids and not held & fitted
        assert {row_of[i] for i in held}.isdisjoint({row_of[i] for i in fitted})
    assert f"proposed: N = {best} with CRF, chosen by" in (folder / "report.md").read_text()

