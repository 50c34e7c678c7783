"""``testbed reconstruct``: chapter 6's pipeline on a TUM RGB-D folder.

Steps (dissertation 6.2 and 6.3.1), each from :mod:`algorithms.reconstruction`:

1. **Camera motion**: dense RGB-D odometry (DVO-style, or Open3D's as the baseline) frame to
   keyframe, keyframes as the pose uncertainty grows, pose graph over the keyframes. The path
   starts at the first ground-truth pose when the folder has ``groundtruth.txt`` (so fruit fits
   are in the truth's world frame), at the identity otherwise. ``trajectory.txt`` (TUM format).
2. **Fusion**: every ``fusion_stride``-th frame into the voxel-block TSDF at the estimated poses;
   ``mesh.ply``.
3. **Model-based frames**: the mesh rendered (Open3D ray casting) at every
   ``model_frame_stride``-th estimated pose (6.3.1 renders every 4th frame), written as a TUM
   folder ``model_frames/``.
4. **Fruit** (when masks are given, a folder of masks named after the colour images, see
   :mod:`recordings.image_masks`): fruit points of the model frames' masks, clustered into fruits
   (k-means, ``fruits`` given or chosen by BIC); per fruit two keyframes
   (:func:`~algorithms.reconstruction.fruit_cloud.choose_keyframes`), their raw (sensor depth)
   and model-based (rendered depth) clouds, the chapter's k-means cleanup (k = 2: the fruit and
   the smallest cluster, removed) and the three fits: direct least squares, MSAC and SIFT
   differences (initialised by the direct fit). ``fits.json``.

``metrics.json`` holds timings, frame counts, ATE/RPE when the folder has ground truth
(:func:`scenarios.evaluation.trajectory.trajectory_errors`) and the fits.
"""

from __future__ import annotations

import enum
import json
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from algorithms.checks import NON_NEGATIVE, coerce_enum, validated
from algorithms.errors import EstimationFailure, ValidationError
from algorithms.reconstruction.cleanup import choose_k_bic, kmeans_cleanup
from algorithms.reconstruction.ellipsoid import (
    DirectFitParams,
    FitMethod,
    MsacParams,
    fit_direct,
    fit_msac,
)
from algorithms.reconstruction.fruit_cloud import choose_keyframes, masked_points, mean_depth_m
from algorithms.reconstruction.fusion import (
    FusionParams,
    MeshRenderer,
    MultiResolutionParams,
    MultiResolutionTsdf,
    TsdfVolume,
)
from algorithms.reconstruction.odometry import CameraTrackingParams, track_sequence
from algorithms.reconstruction.sift_fit import SiftFitParams, fit_sift_differences
from algorithms.types import Ellipsoid, Pose, RGBDFrame, Trajectory
from recordings.atomic import write_text_atomic
from recordings.redwood import RedwoodSequence
from recordings.tum import TumRgbdSequence, write_tum_rgbd, write_tum_trajectory
from scenarios.outputs import output_folder

__all__ = ["FruitCleanup", "ReconstructConfig", "ReconstructResult", "reconstruct",
           "reconstruct_folder"]

Progress = Callable[[int, int, str], None]
#: The folder readers ``reconstruct`` takes (same ``pairs``, ``groundtruth``, ``frame(i)``).
RgbdSequence = TumRgbdSequence | RedwoodSequence


class FruitCleanup(enum.StrEnum):
    """k-means cleanup of each fruit's cloud before the fits (6.2.4)."""

    #: k chosen by BIC; the smallest cluster dropped only when it is small (default)
    BIC = "bic"
    #: the chapter's rule: k = 2 (the fruit plus one), the smallest cluster dropped
    FRUITS_PLUS_1 = "fruits+1"


@dataclass(frozen=True, kw_only=True)
@validated(keyframe_min_baseline_m=NON_NEGATIVE)
class ReconstructConfig:
    """Configuration of :func:`reconstruct`.

    Attributes
    ----------
    tracking : CameraTrackingParams
        Odometry (``tracking.engine``: the DVO-style estimator of 6.2.1, or Open3D's RGB-D
        odometry as the baseline), keyframe rule and pose graph.
    fusion : FusionParams
        Of the TSDF (the finest level with ``multi_resolution``).
    multi_resolution : MultiResolutionParams or None
        Fuse into grids of growing voxel size by depth band, the fruit masks at the finest
        (:class:`~algorithms.reconstruction.fusion.MultiResolutionTsdf`); None (default): one
        voxel size, as the chapter.
    fusion_stride : int
        Fuse every n-th frame (1: all, as FastFusion).
    model_frame_stride : int
        Render a model-based frame every n frames (6.3.1: every fourth).
    fruits : int or None
        Number of fruits in the scene for clustering (6.2.4 sets k by hand); None chooses it by
        BIC.
    max_fruits : int
        Upper bound of the BIC search.
    cluster_points : int
        Fruit points subsampled for the clustering.
    keyframe_min_baseline_m : float
        Least camera travel between a fruit's two keyframes.
    min_mask_px : int
        A fruit must cover at least this many mask pixels with depth in a keyframe.
    cleanup : FruitCleanup
        k-means cleanup of each fruit's cloud before the fits (6.2.4). ``"fruits+1"`` is the
        chapter's rule: k = 2 (the fruit plus one) and the smallest cluster is dropped, which
        cuts a cloud without a separate false region in two (on a clean simulated fruit cloud it
        dropped 43 % of the points, a half fruit); ``"bic"`` (default) chooses k by BIC, the
        chapter's proposed automation, and drops the smallest cluster only when it is small
        (:func:`~algorithms.reconstruction.cleanup.kmeans_cleanup`).
    sift_init : FitMethod
        Initial ellipsoid of the SIFT-differences fit. 6.2.4 names the direct fit, but Table
        6.1's SIFT-differences results follow its MSAC results to within 2 mm on every axis
        (and fruit B's direct fit, 30.7 cm long, could not have led to a 7.9 cm SIFT fit), so the
        default starts from MSAC; ``"direct"`` follows the text.
    direct, msac, sift : fit parameters
    """

    tracking: CameraTrackingParams = field(default_factory=CameraTrackingParams)
    fusion: FusionParams = field(default_factory=FusionParams)
    multi_resolution: MultiResolutionParams | None = None
    fusion_stride: int = 1
    model_frame_stride: int = 4
    fruits: int | None = None
    max_fruits: int = 6
    cluster_points: int = 20000
    keyframe_min_baseline_m: float = 0.05
    min_mask_px: int = 200
    cleanup: FruitCleanup = FruitCleanup.BIC
    sift_init: FitMethod = FitMethod.MSAC
    direct: DirectFitParams = field(default_factory=DirectFitParams)
    msac: MsacParams = field(default_factory=MsacParams)
    sift: SiftFitParams = field(default_factory=SiftFitParams)

    def __post_init__(self) -> None:
        for name in ("fusion_stride", "model_frame_stride", "max_fruits", "cluster_points",
                     "min_mask_px"):
            if getattr(self, name) < 1:
                raise ValidationError(f"{name}: expected >= 1, got {getattr(self, name)}")
        object.__setattr__(self, "cleanup", coerce_enum("cleanup", self.cleanup, FruitCleanup))
        object.__setattr__(self, "sift_init", coerce_enum("sift_init", self.sift_init, FitMethod))
        if self.fruits is not None and not 1 <= self.fruits <= self.max_fruits:
            raise ValidationError(f"fruits: expected None or 1..max_fruits ({self.max_fruits}), "
                                  f"got {self.fruits}")


MaskSource = Callable[[int], "NDArray[np.bool_] | None"]


def _noop(done: int, total: int, what: str) -> None:
    return None


def reconstruct(seq: RgbdSequence, out_dir: str | Path, config: ReconstructConfig = \
                ReconstructConfig(), *, masks: MaskSource | None = None,
                progress: Progress | None = None, rng: int = 0) -> dict:
    """Run the pipeline of the module docstring on an opened TUM folder.

    Parameters
    ----------
    seq : TumRgbdSequence or RedwoodSequence
        With intrinsics.
    out_dir : path
        Created; receives ``trajectory.txt``, ``mesh.ply``, ``model_frames/``, ``fits.json``,
        ``metrics.json``.
    masks : callable, optional
        ``masks(i)`` gives frame ``i``'s fruit mask (H, W) bool or None when it has none.
    progress : callable, optional
    rng : int
        Seed of the clustering and MSAC.

    Returns
    -------
    dict
        The metrics written to ``metrics.json``.
    """
    progress = progress or _noop
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if seq.intrinsics is None:
        seq.frame(0)  # raises the reader's error naming the folder
    n = len(seq)
    if n < 2:
        raise ValidationError(f"{seq.folder}: {n} associated frame(s); odometry needs >= 2")
    k = seq.intrinsics
    timings: dict[str, float] = {}
    metrics: dict = {"frames": n, "folder": str(seq.folder),
                     "engine": config.tracking.engine.value}

    # 1. camera motion ------------------------------------------------------------------
    t0 = time.perf_counter()
    start = Pose.identity()
    if seq.groundtruth is not None:
        start = seq.groundtruth.interpolate(seq.pairs[0].t_rgb)

    def frames():
        for i in range(n):
            progress(i + 1, n, "odometry")
            yield seq.frame(i)

    tracked = track_sequence(frames(), k, config.tracking, world_from_camera0=start.matrix)
    trajectory: Trajectory = tracked.trajectory
    timings["odometry_s"] = time.perf_counter() - t0
    timings["odometry_pairs_per_s"] = (n - 1) / timings["odometry_s"]
    write_tum_trajectory(out / "trajectory.txt", trajectory)
    metrics["keyframes"] = len(tracked.keyframes)
    metrics["loop_closures"] = tracked.edge_counts()["loop_closure"]
    if seq.groundtruth is not None:
        from scenarios.evaluation.trajectory import trajectory_errors

        metrics["trajectory"] = trajectory_errors(trajectory, seq.groundtruth)
    poses = [trajectory.pose(i).matrix for i in range(n)]

    # 2. fusion ---------------------------------------------------------------------------
    t0 = time.perf_counter()
    volume: TsdfVolume | MultiResolutionTsdf = (
        TsdfVolume(config.fusion) if config.multi_resolution is None
        else MultiResolutionTsdf(config.fusion, config.multi_resolution))
    fused = list(range(0, n, config.fusion_stride))
    model_idx = list(range(0, n, config.model_frame_stride))
    # masks read for fusion that the fruit step needs again are kept for it, not read twice
    kept: dict[int, NDArray[np.bool_] | None] = {}
    for j, i in enumerate(fused):
        f = seq.frame(i)
        if isinstance(volume, MultiResolutionTsdf):
            # the fruit at the finest voxel, where the frame has a mask
            fine = masks(i) if masks is not None else None
            if masks is not None and i % config.model_frame_stride == 0:
                kept[i] = fine
            if fine is not None and fine.shape != f.depth_m.shape:
                fine = None               # named by the fruit step, which checks every mask
            volume.integrate(f.depth_m, f.rgb, k, poses[i], fine_mask=fine)
        else:
            volume.integrate(f.depth_m, f.rgb, k, poses[i])
        progress(j + 1, len(fused), "fusion")
    timings["fusion_s"] = time.perf_counter() - t0
    timings["fusion_frames_per_s"] = len(fused) / timings["fusion_s"]
    t0 = time.perf_counter()
    mesh = volume.mesh()
    timings["mesh_s"] = time.perf_counter() - t0
    mesh.write_ply(out / "mesh.ply")
    metrics["mesh"] = {"vertices": len(mesh.vertices), "triangles": len(mesh.triangles),
                       "blocks": volume.blocks, "voxel_size_m": config.fusion.voxel_size_m,
                       "weighting": config.fusion.weighting}

    # 3. model-based frames -------------------------------------------------------------
    t0 = time.perf_counter()
    renderer = MeshRenderer(mesh)
    model: dict[int, RGBDFrame] = {}
    for j, i in enumerate(model_idx):
        rgb, depth = renderer.render(k, poses[i])
        model[i] = RGBDFrame(seq.pairs[i].t_rgb, rgb, depth, k)
        progress(j + 1, len(model_idx), "model frames")
    write_tum_rgbd(out / "model_frames", [model[i] for i in model_idx],
                   groundtruth=Trajectory.from_poses(
                       [seq.pairs[i].t_rgb for i in model_idx],
                       [trajectory.pose(i) for i in model_idx]))
    timings["model_frames_s"] = time.perf_counter() - t0
    metrics["model_frames"] = len(model_idx)

    # 4. fruit ----------------------------------------------------------------------------
    if masks is not None:
        t0 = time.perf_counter()
        read = masks

        def once(i: int) -> NDArray[np.bool_] | None:
            return kept.pop(i) if i in kept else read(i)

        fits = _fruit_fits(seq, model, poses, once, config, progress, rng)
        timings["fruit_s"] = time.perf_counter() - t0
        write_text_atomic(out / "fits.json", json.dumps(fits, indent=2) + "\n")
        metrics["fruit"] = fits
    metrics["timings"] = timings
    write_text_atomic(out / "metrics.json", json.dumps(metrics, indent=2) + "\n")
    return metrics


@dataclass(frozen=True)
class ReconstructResult:
    """What ``testbed reconstruct`` made (``metrics.json`` holds :attr:`metrics`).

    Attributes
    ----------
    metrics : dict
        Frame and keyframe counts, the mesh's size, ATE/RPE (``trajectory``) when the folder
        has ground truth, the fits (``fruit``) when masks were given, and timings.
    out_dir : Path
    """

    metrics: dict[str, Any]
    out_dir: Path

    @property
    def frames(self) -> int:
        """Frames read."""
        return int(self.metrics["frames"])

    @property
    def keyframes(self) -> int:
        """Keyframes of the pose graph."""
        return int(self.metrics["keyframes"])

    @property
    def triangles(self) -> int:
        """Triangles of the fused mesh."""
        return int(self.metrics["mesh"]["triangles"])

    @property
    def trajectory(self) -> dict[str, Any] | None:
        """ATE and RPE against ``groundtruth.txt``, None without it."""
        return self.metrics.get("trajectory")

    @property
    def fruits_found(self) -> int | None:
        """Fruits the fits found, None without masks."""
        fruit = self.metrics.get("fruit")
        return None if fruit is None else int(fruit.get("fruits_found", 0))


def reconstruct_folder(folder: str | Path, out_dir: str | Path,
                       config: ReconstructConfig | None = None, *,
                       intrinsics: str | None = None, depth_scale: float | None = None,
                       masks: str | Path | None = None, skip_missing: bool = False,
                       progress: Progress | None = None, seed: int = 0,
                       groundtruth: str | Path | None = None) -> ReconstructResult:
    """:func:`reconstruct` on a folder path, the ``testbed reconstruct`` command.

    ``out_dir`` follows the output rule of :mod:`scenarios.outputs`: it is replaced as a whole,
    once the new results are complete.

    Parameters
    ----------
    folder : path
        TUM RGB-D folder (``rgb.txt``, ``depth.txt``, images; ``groundtruth.txt`` optional), or
        a Redwood / Open3D folder (``depth/`` and ``image/``, ``color/`` or ``rgb/``, paired by
        position, 30 fps; :class:`recordings.redwood.RedwoodSequence`).
    intrinsics : str, optional
        ``"fx,fy,cx,cy"`` for the folder's image size; otherwise the folder's
        ``intrinsics.txt`` (TUM) or ``camera*.json`` (Redwood).
    config : ReconstructConfig, optional
    intrinsics : str, optional
    depth_scale : float, optional
        Depth PNG units per metre; default the reader's (TUM's 5000, Redwood's 1000).
    groundtruth : path, optional
        Redwood folders: a ``.log`` trajectory to score against (TUM folders use their
        ``groundtruth.txt``).
    masks : path, optional
        Folder of fruit masks named after the colour images (``rgb/<stem>.png`` ->
        ``<masks>/<stem>.png``, also ``<stem>_mask.png``; non-zero = fruit); frames without a mask
        are not used for fruit.
    skip_missing : bool
        Drop pairs whose image files are listed but absent (a partial copy of a sequence);
        by default a missing file is an error naming it.
    """
    from recordings.errors import RecordingFormatError
    from recordings.image_masks import read_mask_for
    from recordings.redwood import open_rgbd_folder

    config = config or ReconstructConfig()
    pinhole = None if intrinsics is None else intrinsics.split(",")
    try:
        # its argument errors name the option ("intrinsics: ...", "groundtruth: ...")
        seq = open_rgbd_folder(folder, pinhole=pinhole, depth_scale=depth_scale,
                               groundtruth=groundtruth,
                               missing="skip" if skip_missing else "error")
    except ValidationError as exc:
        raise ValidationError(f"--{exc}") from None
    source = None
    if masks is not None:
        mask_dir = Path(masks)
        if not mask_dir.is_dir():
            raise RecordingFormatError(f"{mask_dir}: no such mask folder")
        shape = (seq.intrinsics.height, seq.intrinsics.width) if seq.intrinsics else None

        def source(i: int):
            return read_mask_for(mask_dir, seq.pairs[i].rgb.stem, shape)

    # the whole folder is replaced (never a stale fits.json of an earlier run left in it)
    with output_folder(out_dir, "reconstruct", inputs=[folder, masks]) as tmp:
        metrics = reconstruct(seq, tmp, config, masks=source, progress=progress, rng=seed)
    return ReconstructResult(metrics, Path(out_dir))


def fit_summary(fit) -> dict:
    """A fit result (or failure) as a JSON-able dict."""
    if not hasattr(fit, "ellipsoid"):
        return {"ok": False, "reason": str(getattr(fit, "reason", fit))}
    e: Ellipsoid = fit.ellipsoid
    return {"ok": True, "centre_m": e.center.tolist(), "semi_axes_m": e.semi_axes.tolist(),
            "rotation": e.rotation.tolist(), "volume_m3": e.volume_m3,
            "axis_ratio": float(e.semi_axes[0] / e.semi_axes[-1])}


def _fruit_fits(seq: RgbdSequence, model: Mapping[int, RGBDFrame], poses: list[NDArray],
                masks: MaskSource, config: ReconstructConfig, progress: Progress,
                seed: int) -> dict:
    """Step 4 of the module docstring."""
    k = seq.intrinsics
    rng = np.random.default_rng(seed)
    frame_masks: dict[int, NDArray[np.bool_]] = {}
    clouds: dict[int, NDArray] = {}
    pixel_pts: dict[int, tuple[NDArray, NDArray]] = {}
    idx = sorted(model)
    for j, i in enumerate(idx):
        m = masks(i)
        if m is None:
            continue
        if m.shape != (k.height, k.width):
            raise ValidationError(f"mask of frame {i} ({seq.pairs[i].rgb.name}): expected "
                                  f"{k.width}x{k.height}, got {m.shape[1]}x{m.shape[0]}")
        frame_masks[i] = m
        d = model[i].depth_m
        ok = m & (d > 0)
        v, u = np.nonzero(ok)
        pts = masked_points(d, m, k, poses[i])
        clouds[i] = pts
        pixel_pts[i] = (v, u)
        progress(j + 1, len(idx), "fruit masks")
    result: dict = {"mask_frames": len(frame_masks)}
    all_pts = np.concatenate([c for c in clouds.values()]) if clouds else np.zeros((0, 3))
    if len(all_pts) < 10:
        result["error"] = "fewer than 10 fruit points in the masked model frames"
        return result
    sample = all_pts[rng.choice(len(all_pts), min(len(all_pts), config.cluster_points),
                                replace=False)]
    n_fruit = config.fruits
    if n_fruit is None:
        n_fruit = choose_k_bic(sample, k_max=config.max_fruits, rng=rng)
    from sklearn.cluster import KMeans

    km = KMeans(n_clusters=n_fruit, n_init=10, random_state=seed).fit(sample)
    centres = km.cluster_centers_
    result["fruits_found"] = int(n_fruit)
    result["fruit_centres_m"] = centres.tolist()
    areas = np.zeros((len(idx), n_fruit), np.int64)
    assign: dict[int, NDArray] = {}
    for a, i in enumerate(idx):
        if i not in clouds or len(clouds[i]) == 0:
            continue
        lab = km.predict(clouds[i])
        assign[i] = lab
        areas[a] = np.bincount(lab, minlength=n_fruit)
    cam_pos = np.array([poses[i][:3, 3] for i in idx])
    fruits = []
    for fi in range(n_fruit):
        entry: dict = {"index": fi}
        try:
            a, b = choose_keyframes(areas[:, fi], cam_pos,
                                    min_baseline_m=config.keyframe_min_baseline_m,
                                    min_area_px=config.min_mask_px)
        except EstimationFailure as exc:
            entry["error"] = str(exc)
            fruits.append(entry)
            continue
        ka, kb = idx[a], idx[b]
        entry["keyframes"] = [ka, kb]
        mask_a = np.zeros_like(frame_masks[ka])
        va, ua = pixel_pts[ka]
        mask_a[va[assign[ka] == fi], ua[assign[ka] == fi]] = True
        mask_b = np.zeros_like(frame_masks[kb])
        vb, ub = pixel_pts[kb]
        mask_b[vb[assign[kb] == fi], ub[assign[kb] == fi]] = True
        raw_a, raw_b = seq.frame(ka), seq.frame(kb)
        kinds = {
            "model": np.concatenate([clouds[ka][assign[ka] == fi],
                                     clouds[kb][assign[kb] == fi]]),
            "raw": np.concatenate([masked_points(raw_a.depth_m, mask_a, k, poses[ka]),
                                   masked_points(raw_b.depth_m, mask_b, k, poses[kb])]),
        }
        for kind, pts in kinds.items():
            fits: dict = {"points": int(len(pts))}
            if len(pts) < 20:
                fits["error"] = f"{len(pts)} points"
                entry[kind] = fits
                continue
            k_clean = 2 if config.cleanup is FruitCleanup.FRUITS_PLUS_1 else None
            clean = kmeans_cleanup(pts, k=k_clean, rng=seed)
            kept = pts[clean.kept]
            fits["points_after_cleanup"] = int(len(kept))
            fits["cleanup_k"] = int(clean.k)
            direct = fit_direct(kept, config.direct)
            msac = fit_msac(kept, config.msac, rng=seed)
            fits["direct"] = fit_summary(direct)
            fits["msac"] = fit_summary(msac)
            init = msac if config.sift_init is FitMethod.MSAC else direct
            if hasattr(init, "ellipsoid"):
                sift = fit_sift_differences(
                    raw_a.rgb, mask_a, poses[ka], raw_b.rgb, poses[kb], k, init.ellipsoid,
                    cloud_mean_depth_m=mean_depth_m(kept, poses[ka]), params=config.sift)
                fits["sift"] = fit_summary(sift)
                if hasattr(sift, "iterations"):
                    fits["sift"].update(iterations=int(sift.iterations),
                                        cost=float(sift.cost),
                                        initial_cost=float(sift.initial_cost))
            else:
                fits["sift"] = {"ok": False,
                                "reason": f"no {config.sift_init.value} fit to initialise "
                                          "from"}
            entry[kind] = fits
        fruits.append(entry)
        progress(fi + 1, n_fruit, "fruit fits")
    result["fruits"] = fruits
    return result


def config_dict(config: ReconstructConfig) -> dict:
    """The configuration as plain data (for reports)."""
    return asdict(config)
