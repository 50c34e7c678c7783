"""testbed reconstruct: real TUM frames, a simulated mock field with masks, and bad folders."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from recordings.image_masks import write_mask_png
from recordings.tum import read_tum_trajectory
from scenarios.cli import main

FR1 = "517.3,516.5,318.6,255.3"


@pytest.fixture(scope="module")
def mock_recording(tmp_path_factory) -> Path:
    """A short mock-field recording (320x240) with truth fruit masks beside it."""
    from scenarios.registry import resolve
    from scenarios.runner import run_scenario

    base = tmp_path_factory.mktemp("mock")
    run_dir, _ = run_scenario(resolve("field-mock-rgbd"), seed=2, out_dir=base / "run",
                              overrides=["frames=240", "camera.width=320", "camera.height=240",
                                         "reconstruction.enabled=false"])
    rec = run_dir / "recording"
    masks = base / "masks"
    masks.mkdir()
    names = [line.split()[1] for line in (rec / "rgb.txt").read_text().splitlines()
             if line and not line.startswith("#")]
    for i, name in enumerate(names):
        labels = cv2.imread(str(run_dir / "labels" / f"{i:05d}.png"), cv2.IMREAD_UNCHANGED)
        if i % 5 == 0:  # only some frames labelled, as in real data
            write_mask_png(masks / f"{Path(name).stem}.png", labels == 1)
    return run_dir


def test_real_tum_frames_give_a_trajectory_mesh_and_ate(shared_data, tmp_path, capsys):
    folder = shared_data / "rgbd" / "tum_fr1_desk_9f"
    out = tmp_path / "out"
    assert main(["reconstruct", str(folder), "--intrinsics", FR1, "--skip-missing",
                 "--depth-max", "4", "--out", str(out)]) == 0
    assert "ATE" in capsys.readouterr().out
    traj = read_tum_trajectory(out / "trajectory.txt")
    assert len(traj) == 9
    m = json.loads((out / "metrics.json").read_text())
    assert m["trajectory"]["ate_rmse_m"] < 0.01  # Open3D reaches 3.2 mm here (rgbd-notes)
    assert m["mesh"]["triangles"] > 10000 and (out / "mesh.ply").stat().st_size > 100000
    assert (out / "model_frames" / "rgb.txt").is_file()


def test_redwood_folder_with_a_log_reference(shared_data, tmp_path, capsys):
    """Eight ICL-NUIM frames copied into a Redwood layout (image/, depth/, camera json) and
    scored against the frames' rows of Open3D's trajectory.log."""
    src = (shared_data / "rgbd" / "iclnuim_aug_livingroom1_clean_211f_open3d"
           / "reconstruction_system" / "livingroom1_clean_micro")
    if not src.is_dir():
        pytest.skip(f"{src} not found")
    folder = tmp_path / "scene"
    for sub in ("image", "depth"):
        (folder / sub).mkdir(parents=True)
        for p in sorted((src / sub).iterdir())[:8]:
            shutil.copy(p, folder / sub / p.name)
    shutil.copy(src.parents[1] / "camera_primesense.json", folder / "camera.json")
    log = (src / "test_scene" / "trajectory.log").read_text().splitlines()
    (tmp_path / "ref.log").write_text("\n".join(log[:40]) + "\n")
    out = tmp_path / "out"
    assert main(["reconstruct", str(folder), "--groundtruth", str(tmp_path / "ref.log"),
                 "--voxel", "0.02", "--out", str(out)]) == 0
    assert "ATE" in capsys.readouterr().out
    m = json.loads((out / "metrics.json").read_text())
    assert m["frames"] == 8 and m["trajectory"]["ate_rmse_m"] < 0.005
    assert m["loop_closures"] == 0
    assert main(["reconstruct", str(folder), "--groundtruth", str(tmp_path / "ref.log"),
                 "--voxel", "0.02", "--multi-resolution", "--out", str(tmp_path / "o2"),
                 "--loop-closure", "0"]) == 0
    m2 = json.loads((tmp_path / "o2" / "metrics.json").read_text())
    assert len(m2["mesh"]["blocks"]) == 3 and m2["mesh"]["triangles"] > 500
    assert main(["reconstruct", str(tmp_path / "ref.log")]) == 2


def test_mock_field_with_masks_fits_both_fruits(mock_recording, tmp_path):
    """The pipeline with masks on a 320x240 copy: DVO at full resolution (``last_level=0``)
    sees what the default (``last_level=1``) sees at 640x480."""
    from algorithms.reconstruction.odometry import CameraTrackingParams, DvoParams
    from scenarios.commands.reconstruct import ReconstructConfig, reconstruct_folder

    out = tmp_path / "out"
    config = ReconstructConfig(fruits=2, tracking=CameraTrackingParams(dvo=DvoParams(last_level=0)))
    reconstruct_folder(mock_recording / "recording", out, masks=mock_recording.parent / "masks",
                       config=config)
    fits = json.loads((out / "fits.json").read_text())
    truth = json.loads((mock_recording / "fruits.json").read_text())["fruits"]
    assert fits["fruits_found"] == 2
    centres = np.array(fits["fruit_centres_m"])
    for t in truth:
        j = int(np.argmin(np.linalg.norm(centres - t["centre_m"], axis=1)))
        f = next(x for x in fits["fruits"] if x["index"] == j)
        msac = f["model"]["msac"]
        assert msac["ok"]
        assert np.linalg.norm(np.array(msac["centre_m"]) - t["centre_m"]) < 0.02
        assert abs(msac["volume_m3"] / t["volume_m3"] - 1) < 0.3
        assert set(f["raw"]) >= {"direct", "msac", "sift"}
    m = json.loads((out / "metrics.json").read_text())
    assert m["trajectory"]["ate_rmse_m"] < 0.01


def _copy(folder: Path, tmp: Path) -> Path:
    dst = tmp / "copy"
    shutil.copytree(folder, dst)
    return dst


def test_bad_folders_are_named(mock_recording, tmp_path, capsys):
    rec = mock_recording / "recording"
    bad = _copy(rec, tmp_path)
    (bad / "rgb.txt").unlink()
    assert main(["reconstruct", str(bad), "--out", str(tmp_path / "o1")]) == 2
    assert "rgb.txt" in capsys.readouterr().err
    shutil.rmtree(bad)

    bad = _copy(rec, tmp_path)
    first = sorted((bad / "depth").iterdir())[0]
    cv2.imwrite(str(first), np.zeros((240, 320), np.uint8))  # 8-bit depth
    assert main(["reconstruct", str(bad), "--out", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err
    assert first.name in err and "16-bit" in err
    shutil.rmtree(bad)

    bad = _copy(rec, tmp_path)
    victim = sorted((bad / "rgb").iterdir())[3]
    victim.unlink()
    assert main(["reconstruct", str(bad), "--out", str(tmp_path / "o3")]) == 2
    err = capsys.readouterr().err
    assert victim.name in err and "missing" in err
    shutil.rmtree(bad)

    bad = _copy(rec, tmp_path)
    lines = (bad / "depth.txt").read_text().splitlines()
    shifted = [ln if ln.startswith("#") else f"{float(ln.split()[0]) + 100:.6f} {ln.split()[1]}"
               for ln in lines]
    (bad / "depth.txt").write_text("\n".join(shifted) + "\n")
    assert main(["reconstruct", str(bad), "--out", str(tmp_path / "o4")]) == 2
    err = capsys.readouterr().err
    assert "rgb.txt" in err and "depth.txt" in err
    shutil.rmtree(bad)

    assert main(["reconstruct", str(rec), "--intrinsics", "1,2,3",
                 "--out", str(tmp_path / "o5")]) == 2
    assert "fx,fy,cx,cy" in capsys.readouterr().err


def test_multi_resolution_reads_each_mask_once(shared_data, tmp_path, monkeypatch):
    """Fusion's fine masks and the fruit step share one read of each frame's mask."""
    import recordings.image_masks as image_masks
    from scenarios.commands.reconstruct import ReconstructConfig, reconstruct_folder

    src = (shared_data / "rgbd" / "iclnuim_aug_livingroom1_clean_211f_open3d"
           / "reconstruction_system" / "livingroom1_clean_micro")
    if not src.is_dir():
        pytest.skip(f"{src} not found")
    folder, masks = tmp_path / "scene", tmp_path / "masks"
    for sub in ("image", "depth"):
        (folder / sub).mkdir(parents=True)
        for p in sorted((src / sub).iterdir())[:8]:
            shutil.copy(p, folder / sub / p.name)
    shutil.copy(src.parents[1] / "camera_primesense.json", folder / "camera.json")
    masks.mkdir()
    for p in sorted((folder / "image").iterdir()):
        shape = cv2.imread(str(p)).shape[:2]
        m = np.zeros(shape, bool)
        m[200:260, 300:380] = True
        write_mask_png(masks / f"{p.stem}.png", m)
    reads: list[str] = []
    real = image_masks.read_mask_for

    def counted(folder_, stem, shape=None):
        reads.append(stem)
        return real(folder_, stem, shape)

    monkeypatch.setattr(image_masks, "read_mask_for", counted)
    from algorithms.reconstruction.fusion import FusionParams, MultiResolutionParams

    config = ReconstructConfig(fusion=FusionParams(voxel_size_m=0.02),
                               multi_resolution=MultiResolutionParams())
    reconstruct_folder(folder, tmp_path / "out", masks=masks, config=config)
    assert reads and len(reads) == len(set(reads)), reads
    fusion = set(range(0, 8, config.fusion_stride))
    fruit = set(range(0, 8, config.model_frame_stride))
    assert len(reads) == len(fusion | fruit)
