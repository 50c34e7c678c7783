"""Keyframe-based camera tracking (DVO-SLAM front end) and the sequence pipeline.

**Keyframes** (:class:`DvoTracker`, DVO-SLAM, Kerl et al. IROS 2013): each frame is tracked
against the current keyframe, starting from the previous frame's estimate; a new keyframe is
started when the entropy ``H = 0.5 ln det(2 pi e Sigma)`` of the estimate relative to the
keyframe, divided by that of the first frame after the keyframe, drops below
``min_entropy_ratio`` (entropies of well-constrained estimates are negative, so the ratio falls
as the uncertainty grows), when the frame is more than ``max_translation_m`` from the keyframe,
or when the share of valid correspondences falls to ``min_constraint_ratio`` of the first
frame's. The frame that triggers the rule becomes the keyframe. Each new keyframe is also
matched against up to ``loop_window`` earlier keyframes within ``loop_search_radius_m``; a match
that converges, keeps ``loop_min_constraint_ratio`` of its points and whose entropy ratio to the
new odometry edge's is at least ``loop_min_entropy_ratio`` (it is not much more uncertain)
becomes an extra pose-graph edge.
:func:`track_sequence` then optimises the keyframe graph
(:func:`~algorithms.reconstruction.posegraph.optimize_pose_graph`) and re-attaches every
other frame to its keyframe.

References
----------
C. Kerl, J. Sturm, D. Cremers, "Dense visual SLAM for RGB-D cameras", IROS 2013
(tum-vision/dvo_slam: ``KeyframeTrackerConfig`` MinEntropyRatio 0.91, MaxTranslationalDistance
0.2 m, MinEquationSystemConstraintRatio 0.33; ``KeyframeGraphConfig``
NewConstraintSearchRadius 1.0 m, NewConstraintMinEntropyRatioFine 0.9,
MinEquationSystemConstraintRatio 0.2).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from algorithms.checks import coerce_enum
from algorithms.errors import ValidationError
from algorithms.reconstruction.odometry.dvo import _orthonormalize, dvo_odometry
from algorithms.reconstruction.odometry.frames import prepare_frame
from algorithms.reconstruction.odometry.open3d_baseline import (
    Open3dOdometryParams,
    open3d_odometry,
)
from algorithms.reconstruction.odometry.params import (
    DvoParams,
    _check_int,
    _check_real,
)
from algorithms.reconstruction.odometry.result import OdometryResult
from algorithms.reconstruction.posegraph import (
    PoseGraphEdge,
    PoseGraphParams,
    PoseGraphResult,
    optimize_pose_graph,
)
from algorithms.results import FitFailure
from algorithms.types import CameraIntrinsics, Pose, RGBDFrame, Trajectory

__all__ = [
    "CameraTrackingParams",
    "DvoTracker",
    "KeyframeParams",
    "OdometryEngine",
    "TrackStep",
    "TrackingResult",
    "track_sequence",
]

#: Information given to a graph edge whose covariance could not be inverted (per rad^2, m^2).
_NO_INFORMATION = 1e-6


class OdometryEngine(enum.StrEnum):
    """Which odometry :class:`DvoTracker` runs (a ``str`` enum)."""

    DVO = "dvo"
    OPEN3D = "open3d"


@dataclass(frozen=True, kw_only=True)
class KeyframeParams:
    """Keyframe selection and extra pose-graph edges (DVO-SLAM, Kerl et al. IROS 2013).

    Attributes
    ----------
    min_entropy_ratio : float
        A new keyframe starts when ``H(xi_kf,t) / H(xi_kf,kf+1)`` drops below this (Kerl et al.
        IROS 2013 and DVO-SLAM ``MinEntropyRatio``: 0.91; DVO-SLAM's code takes the ratio of
        ``ln det`` of the information matrices, the paper of the entropies used here).
    max_translation_m : float
        ... or when the frame is farther than this from the keyframe (DVO-SLAM
        ``MaxTranslationalDistance``: 0.2 m).
    min_constraint_ratio : float
        ... or when its share of valid correspondences falls below this fraction of the first
        frame's after the keyframe (DVO-SLAM ``MinEquationSystemConstraintRatio``: 0.33).
    loop_window : int
        Earlier keyframes, before the previous one, that a new keyframe is matched against for
        extra edges; 0 gives a plain chain. DVO-SLAM searches every keyframe within
        ``loop_search_radius_m``; a window of the most recent ones bounds the cost (3 here).
    loop_search_radius_m : float
        Only keyframes closer than this are tried (DVO-SLAM ``NewConstraintSearchRadius``:
        1.0 m).
    loop_min_entropy_ratio : float
        An extra edge is kept when ``H(edge) / H(odometry edge of the new keyframe)`` reaches
        this (DVO-SLAM ``NewConstraintMinEntropyRatioFine``: 0.9) ...
    loop_min_constraint_ratio : float
        ... and it keeps this share of the source's points (DVO-SLAM graph
        ``MinEquationSystemConstraintRatio``: 0.2).
    """

    min_entropy_ratio: float = 0.91
    max_translation_m: float = 0.2
    min_constraint_ratio: float = 0.33
    loop_window: int = 3
    loop_search_radius_m: float = 1.0
    loop_min_entropy_ratio: float = 0.9
    loop_min_constraint_ratio: float = 0.2

    def __post_init__(self) -> None:
        o = "KeyframeParams"
        for name in ("min_entropy_ratio", "min_constraint_ratio", "loop_min_entropy_ratio",
                     "loop_min_constraint_ratio"):
            _check_real(o, name, getattr(self, name))
        _check_real(o, "max_translation_m", self.max_translation_m, strict=True, allow_inf=True)
        _check_real(o, "loop_search_radius_m", self.loop_search_radius_m, allow_inf=True)
        _check_int(o, "loop_window", self.loop_window, 0)


@dataclass(frozen=True, eq=False)
class TrackStep:
    """What :meth:`DvoTracker.step` did with one frame.

    Attributes
    ----------
    index : int
        0-based frame index.
    world_from_camera : (4, 4) float64 ndarray
        Odometry estimate of the frame's pose (before any pose-graph optimisation).
    keyframe : int
        Frame index of the keyframe the frame was tracked against (its own index for the
        first frame).
    is_keyframe : bool
        The frame became a keyframe.
    odometry : OdometryResult or None
        ``target_from_source`` = frame from keyframe; None for the first frame or on failure.
    entropy_ratio : float
        ``H(xi_kf,t) / H(xi_kf,kf+1)``; NaN when not computed.
    new_edges : tuple of PoseGraphEdge
        Edges added to the keyframe graph by this frame (node indices = keyframe order).
    failure : str or None
        Why odometry failed, when it did.
    """

    index: int
    world_from_camera: NDArray[np.float64]
    keyframe: int
    is_keyframe: bool
    odometry: OdometryResult | None
    entropy_ratio: float
    new_edges: tuple[PoseGraphEdge, ...]
    failure: str | None = None


@dataclass(frozen=True, kw_only=True)
class CameraTrackingParams:
    """Everything :func:`track_sequence` uses: odometry engine, keyframes and pose graph.

    Attributes
    ----------
    engine : OdometryEngine
        DVO (default) or Open3D.
    dvo : DvoParams
    open3d : Open3dOdometryParams
    keyframes : KeyframeParams
    pose_graph : PoseGraphParams or None
        Back-end optimisation of the keyframe graph; None returns the odometry trajectory.
    """

    engine: OdometryEngine = OdometryEngine.DVO
    dvo: DvoParams = field(default_factory=DvoParams)
    open3d: Open3dOdometryParams = field(default_factory=Open3dOdometryParams)
    keyframes: KeyframeParams = field(default_factory=KeyframeParams)
    pose_graph: PoseGraphParams | None = field(default_factory=PoseGraphParams)

    def __post_init__(self) -> None:
        o = "CameraTrackingParams"
        object.__setattr__(self, "engine", coerce_enum(f"{o}.engine", self.engine, OdometryEngine))
        for name, kind in (("dvo", DvoParams), ("open3d", Open3dOdometryParams),
                           ("keyframes", KeyframeParams)):
            if not isinstance(getattr(self, name), kind):
                raise ValidationError(f"{o}.{name}: expected {kind.__name__}, got "
                                      f"{type(getattr(self, name)).__name__}")
        if self.pose_graph is not None and not isinstance(self.pose_graph, PoseGraphParams):
            raise ValidationError(f"{o}.pose_graph: expected PoseGraphParams or None, got "
                                  f"{type(self.pose_graph).__name__}")


@dataclass
class _Keyframe:
    index: int                     # frame index
    node: int                      # node in the graph
    frame: Any                     # RGBDFrame (open3d) or DvoFrame (dvo)
    world_from_camera: NDArray


class DvoTracker:
    """Keyframe-based camera tracking (DVO-SLAM front end), one frame per :meth:`step`.

    Parameters
    ----------
    params : CameraTrackingParams, optional
    intrinsics : CameraIntrinsics, optional
        Overrides the frames' own.

    Attributes
    ----------
    keyframes : list of int
        Frame indices of the keyframes, in graph-node order.
    edges : list of PoseGraphEdge
        The keyframe graph's edges so far.
    keyframe_poses : list of (4, 4) ndarray
        Odometry ``world_from_camera`` of every keyframe.
    """

    def __init__(self, params: CameraTrackingParams | None = None, *,
                 intrinsics: CameraIntrinsics | None = None) -> None:
        self.params = params or CameraTrackingParams()
        self.intrinsics = intrinsics
        self.reset()

    def reset(self, world_from_camera: NDArray | None = None) -> None:
        """Forget everything; the next frame becomes keyframe 0 at ``world_from_camera``."""
        g = np.eye(4) if world_from_camera is None else np.array(world_from_camera, float)
        Pose.from_matrix(g)  # validates
        self._start = g
        self._index = 0
        self._window: list[_Keyframe] = []
        self._kf: _Keyframe | None = None
        self._last_rel = np.eye(4)            # current frame from keyframe, previous frame
        self._prev: tuple[int, Any, NDArray, OdometryResult] | None = None
        self._first_entropy = math.nan
        self._first_valid = math.nan
        self.keyframes: list[int] = []
        self.edges: list[PoseGraphEdge] = []
        self.keyframe_poses: list[NDArray] = []

    # the engine, behind one signature
    def _prepare(self, frame: RGBDFrame) -> Any:
        if self.params.engine is OdometryEngine.DVO:
            return prepare_frame(frame, self.intrinsics, self.params.dvo)
        return frame

    def _odometry(self, source: Any, target: Any, init: NDArray) -> OdometryResult | FitFailure:
        if self.params.engine is OdometryEngine.DVO:
            return dvo_odometry(source, target, self.intrinsics, self.params.dvo, init)
        return open3d_odometry(source, target, self.intrinsics, self.params.open3d, init)

    def _new_keyframe(self, index: int, frame: Any, world_from_camera: NDArray) -> _Keyframe:
        kf = _Keyframe(index, len(self.keyframes), frame, world_from_camera)
        self.keyframes.append(index)
        self.keyframe_poses.append(world_from_camera)
        self._window.append(kf)
        del self._window[:-(self.params.keyframes.loop_window + 2)]
        self._kf = kf
        self._last_rel = np.eye(4)
        self._prev = None
        self._first_entropy = math.nan
        self._first_valid = math.nan
        return kf

    def _loop_edges(self, kf: _Keyframe, odometry_entropy: float) -> list[PoseGraphEdge]:
        kp = self.params.keyframes
        out = []
        for old in self._window[-(kp.loop_window + 2):-2][::-1]:
            dist = float(np.linalg.norm(old.world_from_camera[:3, 3] - kf.world_from_camera[:3, 3]))
            if dist > kp.loop_search_radius_m:
                continue
            init = np.linalg.inv(kf.world_from_camera) @ old.world_from_camera
            res = self._odometry(old.frame, kf.frame, init)
            if not res:
                continue
            ratio = _entropy_ratio(res.entropy, odometry_entropy)
            if (res.converged and res.valid_fraction >= kp.loop_min_constraint_ratio
                    and ratio >= kp.loop_min_entropy_ratio):
                out.append(PoseGraphEdge(old.node, kf.node, res.target_from_source,
                                         _information(res), kind="loop"))
        return out

    def step(self, frame: RGBDFrame) -> TrackStep:
        """Track one frame against the current keyframe.

        Parameters
        ----------
        frame : RGBDFrame

        Returns
        -------
        TrackStep
        """
        if not isinstance(frame, RGBDFrame):
            raise ValidationError(f"frame: expected an RGBDFrame, got {type(frame).__name__}")
        index = self._index
        self._index += 1
        prepared = self._prepare(frame)
        if self._kf is None:
            self._new_keyframe(index, prepared, self._start)
            return TrackStep(index, self._start.copy(), index, True, None, math.nan, ())
        kf = self._kf
        res = self._odometry(kf.frame, prepared, self._last_rel)
        if not res:
            pose = kf.world_from_camera @ np.linalg.inv(self._last_rel)
            return TrackStep(index, pose, kf.index, False, None, math.nan, (), res.reason)
        rel = res.target_from_source                      # frame from keyframe
        pose = kf.world_from_camera @ np.linalg.inv(rel)
        if math.isnan(self._first_entropy):
            self._first_entropy = res.entropy
            self._first_valid = res.valid_fraction
            ratio = 1.0
        else:
            ratio = _entropy_ratio(res.entropy, self._first_entropy)
        kp = self.params.keyframes
        new_kf = (ratio < kp.min_entropy_ratio
                  or float(np.linalg.norm(rel[:3, 3])) > kp.max_translation_m
                  or res.valid_fraction < kp.min_constraint_ratio * self._first_valid)
        self._last_rel = rel
        if not new_kf:
            self._prev = (index, prepared, pose, res)
            return TrackStep(index, pose, kf.index, False, res, ratio, ())
        if self._prev is not None:
            # DVO-SLAM: the criterion fired on this frame, so its estimate against the old
            # keyframe is the least certain one; the previous frame (still well constrained)
            # becomes the keyframe and this frame is tracked again against it
            return self._step_from_previous(index, prepared, kf)
        odo_entropy = res.entropy
        new = self._new_keyframe(index, prepared, pose)
        edges = [PoseGraphEdge(kf.node, new.node, rel, _information(res), kind="odometry")]
        edges += self._loop_edges(new, odo_entropy)
        self.edges.extend(edges)
        return TrackStep(index, pose, kf.index, True, res, ratio, tuple(edges))

    def _step_from_previous(self, index: int, prepared: Any, kf: _Keyframe) -> TrackStep:
        """Make the previous frame a keyframe, then track frame ``index`` against it."""
        assert self._prev is not None
        p_index, p_frame, p_pose, p_res = self._prev
        new = self._new_keyframe(p_index, p_frame, p_pose)
        edges = [PoseGraphEdge(kf.node, new.node, p_res.target_from_source,
                               _information(p_res), kind="odometry")]
        edges += self._loop_edges(new, p_res.entropy)
        self.edges.extend(edges)
        res = self._odometry(new.frame, prepared, np.eye(4))
        if not res:
            return TrackStep(index, p_pose.copy(), new.index, False, None, math.nan,
                             tuple(edges), res.reason)
        rel = res.target_from_source
        pose = new.world_from_camera @ np.linalg.inv(rel)
        self._first_entropy = res.entropy
        self._first_valid = res.valid_fraction
        self._last_rel = rel
        self._prev = (index, prepared, pose, res)
        return TrackStep(index, pose, new.index, False, res, 1.0, tuple(edges))


def _entropy_ratio(entropy: float, reference: float) -> float:
    """``H / H_ref``, the keyframe criterion.

    Entropies of well-constrained estimates are negative. A non-negative or infinite reference
    (an unconstrained first estimate) gives 0, which starts a keyframe.
    """
    if not (math.isfinite(entropy) and math.isfinite(reference)) or reference >= 0:
        return 0.0
    return entropy / reference


def _information(res: OdometryResult) -> NDArray:
    """Information matrix of an edge: the inverse covariance, made positive definite."""
    try:
        info = np.linalg.inv(res.covariance)
    except np.linalg.LinAlgError:
        info = np.full((6, 6), np.nan)
    if not np.all(np.isfinite(info)):
        # no usable uncertainty: keep the graph connected with (almost) no information
        return np.eye(6) * _NO_INFORMATION
    info = 0.5 * (info + info.T)
    # guard against round-off making a near-singular information indefinite
    w, v = np.linalg.eigh(info)
    floor = max(float(np.max(w)), 1.0) * 1e-12
    return (v * np.maximum(w, floor)) @ v.T


@dataclass(frozen=True, eq=False)
class TrackingResult:
    """Output of :func:`track_sequence`.

    Attributes
    ----------
    trajectory : Trajectory
        ``world_from_camera`` of every frame: keyframes from the optimised graph (when
        ``pose_graph`` is set), other frames re-attached to their keyframe.
    odometry_trajectory : Trajectory
        The same before graph optimisation (chained keyframe odometry).
    keyframes : tuple of int
        Frame indices of the keyframes; position = graph node.
    keyframe_of : tuple of int
        Per frame, the keyframe it was tracked against.
    odometry : tuple of (OdometryResult or None)
        Per frame, the estimate relative to its keyframe (None for frame 0 and failures).
    edges : tuple of PoseGraphEdge
        Keyframe graph (node indices into ``keyframes``).
    graph : PoseGraphResult or None
    failures : dict of int to str
        Frames whose odometry failed, with the reason.
    """

    trajectory: Trajectory
    odometry_trajectory: Trajectory
    keyframes: tuple[int, ...]
    keyframe_of: tuple[int, ...]
    odometry: tuple[OdometryResult | None, ...]
    edges: tuple[PoseGraphEdge, ...]
    graph: PoseGraphResult | None
    failures: dict[int, str]


def track_sequence(frames: Iterable[RGBDFrame],
                   intrinsics: CameraIntrinsics | None = None,
                   params: CameraTrackingParams | None = None, *,
                   engine: OdometryEngine | str | None = None,
                   world_from_camera0: NDArray | None = None) -> TrackingResult:
    """Track a sequence with keyframes and optimise the keyframe pose graph (DVO-SLAM).

    Parameters
    ----------
    frames : iterable of RGBDFrame
        In time order (strictly increasing ``t_s``).
    intrinsics : CameraIntrinsics, optional
        Overrides the frames' own.
    params : CameraTrackingParams, optional
    engine : OdometryEngine or str, optional
        Overrides ``params.engine``: ``"dvo"`` or ``"open3d"``.
    world_from_camera0 : (4, 4) array_like, optional
        Pose of the first frame (identity by default).

    Returns
    -------
    TrackingResult

    References
    ----------
    Dissertation 6.2.1 (key-frame pose SLAM); Kerl et al. IROS 2013.
    """
    params = params or CameraTrackingParams()
    if engine is not None:
        params = CameraTrackingParams(
            engine=coerce_enum("CameraTrackingParams.engine", engine, OdometryEngine),
            dvo=params.dvo, open3d=params.open3d, keyframes=params.keyframes,
            pose_graph=params.pose_graph)
    tracker = DvoTracker(params, intrinsics=intrinsics)
    tracker.reset(world_from_camera0)
    steps: list[TrackStep] = []
    stamps: list[float] = []
    for frame in frames:
        steps.append(tracker.step(frame))
        stamps.append(frame.t_s)
    if not steps:
        raise ValidationError("frames: the sequence is empty")
    odo_poses = [s.world_from_camera for s in steps]
    kf_pos = {f: n for n, f in enumerate(tracker.keyframes)}
    graph = None
    kf_poses = np.array(tracker.keyframe_poses)
    if params.pose_graph is not None and tracker.edges:
        graph = optimize_pose_graph(kf_poses, tracker.edges, params.pose_graph)
        kf_poses = graph.world_from_node
    final = []
    for s, p in zip(steps, odo_poses):
        if s.index in kf_pos:
            final.append(kf_poses[kf_pos[s.index]])
        else:
            old_kf = tracker.keyframe_poses[kf_pos[s.keyframe]]
            final.append(kf_poses[kf_pos[s.keyframe]] @ np.linalg.inv(old_kf) @ p)
    return TrackingResult(
        trajectory=Trajectory.from_poses(stamps, [Pose.from_matrix(_orthonormalize(p))
                                                  for p in final]),
        odometry_trajectory=Trajectory.from_poses(stamps, [Pose.from_matrix(_orthonormalize(p))
                                                           for p in odo_poses]),
        keyframes=tuple(tracker.keyframes),
        keyframe_of=tuple(s.keyframe for s in steps),
        odometry=tuple(s.odometry for s in steps),
        edges=tuple(tracker.edges),
        graph=graph,
        failures={s.index: s.failure for s in steps if s.failure is not None},
    )
