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

**Loop closure** (DVO-SLAM's search over every keyframe, with an appearance check): each new
keyframe is also tried against up to ``loop_closure_candidates`` older keyframes outside that
window, the nearest first among those within ``loop_search_radius_m`` whose viewing direction
differs by at most ``loop_max_angle_deg``. With ``appearance`` set (default), ORB features of
the two keyframes must match and a RANSAC on their 3-D points must find a rigid motion
(:mod:`~algorithms.reconstruction.odometry.loops`), which starts the dense odometry between
them; without it the odometry starts from the graph's current relative pose. An edge is kept
when it passes the entropy-ratio and constraint tests above and a consistency check: it must
agree with the graph's current relative pose within ``loop_consistency_m`` /
``loop_consistency_deg`` plus ``loop_drift_per_m`` / ``loop_drift_deg_per_m`` per metre of path
between the two keyframes (what odometry may have drifted), and, with the appearance check,
with the RANSAC motion within ``loop_agreement_m`` / ``loop_agreement_deg``. With
``optimize_on_loop`` the keyframe graph is optimised as soon as a loop edge is accepted, so the
following frames are tracked from the corrected keyframe (DVO-SLAM optimises in a background
thread after every keyframe). Memory: only the recent window keeps its prepared pyramids;
older keyframes keep the intensity and depth of the finest level
(:class:`~algorithms.reconstruction.odometry.frames.CompactDvoFrame`, 0.6 MB at 640x480) and
their ORB features, and are expanded again when tried; frames are streamed.
:func:`track_sequence` then optimises the keyframe graph
(:func:`~algorithms.reconstruction.posegraph.optimize_pose_graph`) and re-attaches every
other frame to its keyframe.

References
----------
C. Kerl, J. Sturm, D. Cremers, "Dense visual SLAM for RGB-D cameras", IROS 2013
(tum-vision/dvo_slam: ``KeyframeTrackerConfig`` MinEntropyRatio 0.91, MaxTranslationalDistance
0.2 m, MinEquationSystemConstraintRatio 0.33; ``KeyframeGraphConfig``
NewConstraintSearchRadius 1.0 m, NewConstraintMinEntropyRatioFine 0.9,
MinEquationSystemConstraintRatio 0.2). F. Endres et al., "3-D mapping with an RGB-D camera",
IEEE T-RO 2014 (feature matches and RANSAC for loop candidates).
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
from algorithms.geometry import twist_from_transform
from algorithms.reconstruction.odometry.dvo import _orthonormalize, dvo_odometry
from algorithms.reconstruction.odometry.frames import (
    CompactDvoFrame,
    DvoFrame,
    compact_frame,
    expand_frame,
    intensity_from_rgb,
    prepare_frame,
)
from algorithms.reconstruction.odometry.loops import (
    AppearanceParams,
    KeyframeAppearance,
    describe_keyframe,
    match_keyframes,
)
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
    "MotionPrior",
    "DvoTracker",
    "KeyframeParams",
    "OdometryEngine",
    "TrackStep",
    "TrackingResult",
    "track_sequence",
]

#: Information given to a graph edge whose covariance could not be inverted (per rad^2, m^2).
_NO_INFORMATION = 1e-6


class MotionPrior(enum.StrEnum):
    """Where :class:`DvoTracker` starts each frame's odometry (a ``str`` enum)."""

    #: the previous frame's pose relative to the keyframe (DVO-SLAM's tracker)
    CONSTANT_POSITION = "constant_position"
    #: that pose moved on by the last frame-to-frame motion (a constant-velocity model)
    CONSTANT_VELOCITY = "constant_velocity"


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
    loop_closure_candidates : int
        Older keyframes, outside the window, tried per new keyframe for a loop edge, nearest
        first (DVO-SLAM tries every keyframe in the radius; 3 bounds the cost per keyframe);
        0 switches loop closure off (the window's edges only).
    loop_max_angle_deg : float
        Loop candidates must look within this angle of the new keyframe's optical axis (45,
        the testbed's choice: beyond it two Kinect views (57 x 43 degrees) share little).
    appearance : AppearanceParams or None
        ORB appearance check and RANSAC start of loop candidates; None starts dense odometry
        from the graph's relative pose with no appearance check.
    loop_consistency_m, loop_consistency_deg : float
        A loop edge must agree with the graph's current relative pose of the two keyframes
        within these (0.05 m, 5 degrees) ...
    loop_drift_per_m, loop_drift_deg_per_m : float
        ... plus these per metre of path between them (0.05 m/m, 2 deg/m: five times the drift
        of DVO on TUM fr1, about 1 cm and 0.4 degrees per metre, Kerl et al. IROS 2013 Table I).
    loop_agreement_m, loop_agreement_deg : float
        With the appearance check, the dense edge must also agree with the RANSAC motion within
        these (0.05 m, 5 degrees: the RANSAC inlier distance and a margin).
    optimize_on_loop : bool
        Optimise the keyframe graph as soon as a loop edge is accepted.
    motion_prior : MotionPrior
        Start of each frame's odometry: that pose moved on by the last frame-to-frame motion
        (``constant_velocity``, default) or the previous frame's pose (``constant_position``,
        DVO-SLAM's tracker). Chosen on ``rgbd-loop-field`` seed 2 (ATE with loop closure 15.7
        to 5.4 mm, window only 242 to 7.7 mm) and confirmed on seed 4 (10.3 to 6.0 mm, 70 to
        7.9 mm); on ``rgbd-loop`` seed 3, ICL-NUIM and TUM fr1/desk the ATE is unchanged and DVO
        needs 5-25 % fewer iterations (session note of 2026-12-24).
    """

    min_entropy_ratio: float = 0.91
    max_translation_m: float = 0.2
    min_constraint_ratio: float = 0.33
    loop_window: int = 3
    loop_search_radius_m: float = 1.0
    loop_min_entropy_ratio: float = 0.9
    loop_min_constraint_ratio: float = 0.2
    loop_closure_candidates: int = 3
    loop_max_angle_deg: float = 45.0
    appearance: AppearanceParams | None = field(default_factory=AppearanceParams)
    loop_consistency_m: float = 0.05
    loop_consistency_deg: float = 5.0
    loop_drift_per_m: float = 0.05
    loop_drift_deg_per_m: float = 2.0
    loop_agreement_m: float = 0.05
    loop_agreement_deg: float = 5.0
    optimize_on_loop: bool = True
    motion_prior: MotionPrior = MotionPrior.CONSTANT_VELOCITY

    def __post_init__(self) -> None:
        o = "KeyframeParams"
        object.__setattr__(self, "motion_prior",
                           coerce_enum(f"{o}.motion_prior", self.motion_prior, MotionPrior))
        for name in ("min_entropy_ratio", "min_constraint_ratio", "loop_min_entropy_ratio",
                     "loop_min_constraint_ratio", "loop_max_angle_deg", "loop_consistency_m",
                     "loop_consistency_deg", "loop_drift_per_m", "loop_drift_deg_per_m",
                     "loop_agreement_m", "loop_agreement_deg"):
            _check_real(o, name, getattr(self, name))
        _check_int(o, "loop_closure_candidates", self.loop_closure_candidates, 0)
        if self.appearance is not None and not isinstance(self.appearance, AppearanceParams):
            raise ValidationError(f"{o}.appearance: expected AppearanceParams or None, got "
                                  f"{type(self.appearance).__name__}")
        if not isinstance(self.optimize_on_loop, bool):
            raise ValidationError(f"{o}.optimize_on_loop: expected a bool, got "
                                  f"{self.optimize_on_loop!r}")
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
    keyframe_from_camera : (4, 4) float64 ndarray or None
        The frame's pose relative to its keyframe (identity for a keyframe); what
        :func:`track_sequence` re-attaches to the optimised keyframe.
    """

    index: int
    world_from_camera: NDArray[np.float64]
    keyframe: int
    is_keyframe: bool
    odometry: OdometryResult | None
    entropy_ratio: float
    new_edges: tuple[PoseGraphEdge, ...]
    failure: str | None = None
    keyframe_from_camera: NDArray[np.floating] | None = None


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


@dataclass(frozen=True)
class _StoredKeyframe:
    """What the tracker keeps of every keyframe for loop closure."""

    node: int
    frame: Any                     # RGBDFrame (open3d) or CompactDvoFrame (dvo)
    appearance: KeyframeAppearance | None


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
        The keyframe graph's edges so far (``kind`` "odometry", "loop" for the recent window,
        "loop_closure" for older keyframes).
    keyframe_poses : list of (4, 4) ndarray
        Current ``world_from_camera`` of every keyframe: odometry, corrected by each
        optimisation after a loop closure (``optimize_on_loop``).
    optimizations : int
        Graph optimisations run after loop closures.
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
        self._store: list[_StoredKeyframe] = []
        self._path_m: list[float] = []        # path length along the keyframe chain
        self._kf: _Keyframe | None = None
        self._last_rel = np.eye(4)            # current frame from keyframe, previous frame
        self._velocity = np.eye(4)            # camera_t from camera_t-1, last tracked pair
        self._prev: tuple[int, Any, NDArray, OdometryResult] | None = None
        self._first_entropy = math.nan
        self._first_valid = math.nan
        self.keyframes: list[int] = []
        self.edges: list[PoseGraphEdge] = []
        self.keyframe_poses: list[NDArray] = []
        self.optimizations = 0

    @property
    def stored_bytes(self) -> int:
        """Bytes of images and features the keyframe store holds for loop closure."""
        total = 0
        for st in self._store:
            f = st.frame
            total += f.nbytes if isinstance(f, CompactDvoFrame) else f.rgb.nbytes + f.depth_m.nbytes
            total += 0 if st.appearance is None else st.appearance.nbytes
        return total

    # the engine, behind one signature
    def _prepare(self, frame: RGBDFrame) -> Any:
        if self.params.engine is OdometryEngine.DVO:
            return prepare_frame(frame, self.intrinsics, self.params.dvo)
        return frame

    def _odometry(self, source: Any, target: Any, init: NDArray) -> OdometryResult | FitFailure:
        if self.params.engine is OdometryEngine.DVO:
            return dvo_odometry(source, target, self.intrinsics, self.params.dvo, init)
        return open3d_odometry(source, target, self.intrinsics, self.params.open3d, init)

    def _predicted(self, last_rel: NDArray) -> NDArray:
        """Start of the next odometry: ``last_rel``, moved on by the motion prior."""
        if self.params.keyframes.motion_prior is MotionPrior.CONSTANT_VELOCITY:
            return _orthonormalize(self._velocity @ last_rel)
        return last_rel

    def _loop_closing(self) -> bool:
        return self.params.keyframes.loop_closure_candidates > 0

    def _describe(self, frame: Any) -> KeyframeAppearance:
        """ORB features of a keyframe, from the finest prepared level (DVO) or the input."""
        app = self.params.keyframes.appearance
        assert app is not None
        if isinstance(frame, DvoFrame):
            level = min(frame.levels)
            lv = frame.levels[level]
            k = CameraIntrinsics(lv.width, lv.height, lv.fx, lv.fy, lv.cx, lv.cy)
            return describe_keyframe(lv.lookup_i[..., 0], lv.lookup_z[..., 0], k, app)
        k = self.intrinsics if self.intrinsics is not None else frame.intrinsics
        return describe_keyframe(intensity_from_rgb(frame.rgb), frame.depth_m, k, app)

    def _new_keyframe(self, index: int, frame: Any, world_from_camera: NDArray) -> _Keyframe:
        node = len(self.keyframes)
        kf = _Keyframe(index, node, frame)
        if self.keyframe_poses:
            step = np.linalg.norm(world_from_camera[:3, 3] - self.keyframe_poses[-1][:3, 3])
            self._path_m.append(self._path_m[-1] + float(step))
        else:
            self._path_m.append(0.0)
        self.keyframes.append(index)
        self.keyframe_poses.append(world_from_camera)
        self._window.append(kf)
        del self._window[:-(self.params.keyframes.loop_window + 2)]
        if self._loop_closing():
            appearance = (None if self.params.keyframes.appearance is None
                          else self._describe(frame))
            kept = compact_frame(frame) if isinstance(frame, DvoFrame) else frame
            self._store.append(_StoredKeyframe(node, kept, appearance))
        self._kf = kf
        self._last_rel = np.eye(4)
        self._prev = None
        self._first_entropy = math.nan
        self._first_valid = math.nan
        return kf

    def _loop_edges(self, kf: _Keyframe, odometry_entropy: float) -> list[PoseGraphEdge]:
        kp = self.params.keyframes
        out = []
        pose = self.keyframe_poses[kf.node]
        for old in self._window[-(kp.loop_window + 2):-2][::-1]:
            old_pose = self.keyframe_poses[old.node]
            dist = float(np.linalg.norm(old_pose[:3, 3] - pose[:3, 3]))
            if dist > kp.loop_search_radius_m:
                continue
            init = np.linalg.inv(pose) @ old_pose
            res = self._odometry(old.frame, kf.frame, init)
            if res and self._edge_accepted(res, odometry_entropy):
                out.append(PoseGraphEdge(old.node, kf.node, res.target_from_source,
                                         _information(res), kind="loop"))
        return out

    def _edge_accepted(self, res: OdometryResult, odometry_entropy: float) -> bool:
        """DVO-SLAM's tests of an extra edge: converged, constrained, entropy ratio."""
        kp = self.params.keyframes
        return bool(res.converged and res.valid_fraction >= kp.loop_min_constraint_ratio
                    and _entropy_ratio(res.entropy, odometry_entropy) >= kp.loop_min_entropy_ratio)

    def _loop_candidates(self, kf: _Keyframe) -> list[_StoredKeyframe]:
        """Older keyframes outside the window, near the new one and looking the same way."""
        kp = self.params.keyframes
        recent = {k.node for k in self._window}
        pose = self.keyframe_poses[kf.node]
        cos_max = math.cos(math.radians(min(kp.loop_max_angle_deg, 180.0)))
        found = []
        for st in self._store:
            if st.node in recent:
                continue
            old = self.keyframe_poses[st.node]
            dist = float(np.linalg.norm(old[:3, 3] - pose[:3, 3]))
            if dist <= kp.loop_search_radius_m and float(old[:3, 2] @ pose[:3, 2]) >= cos_max:
                found.append((dist, st.node, st))
        return [st for _, _, st in sorted(found, key=lambda x: (x[0], x[1]))]

    def _loop_closure_edges(self, kf: _Keyframe, odometry_entropy: float
                            ) -> list[PoseGraphEdge]:
        kp = self.params.keyframes
        if not self._loop_closing():
            return []
        pose = self.keyframe_poses[kf.node]
        new_appearance = self._store[-1].appearance
        out: list[PoseGraphEdge] = []
        tried = 0
        for st in self._loop_candidates(kf):
            if tried >= kp.loop_closure_candidates:
                break
            prior = np.linalg.inv(pose) @ self.keyframe_poses[st.node]   # new from old
            init, ransac = prior, None
            if kp.appearance is not None:
                assert st.appearance is not None and new_appearance is not None
                match = match_keyframes(st.appearance, new_appearance, kp.appearance)
                if not match:
                    continue
                init = ransac = match.target_from_source
            tried += 1
            old = st.frame
            source = expand_frame(old, self.params.dvo) if isinstance(old, CompactDvoFrame) else old
            res = self._odometry(source, kf.frame, init)
            if not res or not self._edge_accepted(res, odometry_entropy):
                continue
            path = abs(self._path_m[kf.node] - self._path_m[st.node])
            z = res.target_from_source
            if not _agrees(z, prior, kp.loop_consistency_m + kp.loop_drift_per_m * path,
                           kp.loop_consistency_deg + kp.loop_drift_deg_per_m * path):
                continue
            if ransac is not None and not _agrees(z, ransac, kp.loop_agreement_m,
                                                  kp.loop_agreement_deg):
                continue
            out.append(PoseGraphEdge(st.node, kf.node, z, _information(res),
                                     kind="loop_closure"))
        return out

    def _keyframe_edges(self, previous: _Keyframe, new: _Keyframe, res: OdometryResult
                        ) -> tuple[PoseGraphEdge, ...]:
        """The new keyframe's odometry edge, window edges and loop closures."""
        edges = [PoseGraphEdge(previous.node, new.node, res.target_from_source,
                               _information(res), kind="odometry")]
        edges += self._loop_edges(new, res.entropy)
        closures = self._loop_closure_edges(new, res.entropy)
        edges += closures
        self.edges.extend(edges)
        if (closures and self.params.keyframes.optimize_on_loop
                and self.params.pose_graph is not None):
            graph = optimize_pose_graph(np.array(self.keyframe_poses), self.edges,
                                        self.params.pose_graph)
            self.keyframe_poses = list(graph.world_from_node)
            self.optimizations += 1
        return tuple(edges)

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
            return TrackStep(index, self._start.copy(), index, True, None, math.nan, (),
                             keyframe_from_camera=np.eye(4))
        kf = self._kf
        kf_pose = self.keyframe_poses[kf.node]
        res = self._odometry(kf.frame, prepared, self._predicted(self._last_rel))
        if not res:
            rel_inv = np.linalg.inv(self._last_rel)
            self._velocity = np.eye(4)
            return TrackStep(index, kf_pose @ rel_inv, kf.index, False, None, math.nan, (),
                             res.reason, keyframe_from_camera=rel_inv)
        rel = res.target_from_source                      # frame from keyframe
        pose = kf_pose @ np.linalg.inv(rel)
        if math.isnan(self._first_entropy):
            self._first_entropy = res.entropy
            self._first_valid = res.valid_fraction
            ratio = 1.0
        else:
            ratio = _entropy_ratio(res.entropy, self._first_entropy)
        kp = self.params.keyframes
        self._velocity = rel @ np.linalg.inv(self._last_rel)
        new_kf = (ratio < kp.min_entropy_ratio
                  or float(np.linalg.norm(rel[:3, 3])) > kp.max_translation_m
                  or res.valid_fraction < kp.min_constraint_ratio * self._first_valid)
        self._last_rel = rel
        if not new_kf:
            self._prev = (index, prepared, pose, res)
            return TrackStep(index, pose, kf.index, False, res, ratio, (),
                             keyframe_from_camera=np.linalg.inv(rel))
        if self._prev is not None:
            # DVO-SLAM: the criterion fired on this frame, so its estimate against the old
            # keyframe is the least certain one; the previous frame (still well constrained)
            # becomes the keyframe and this frame is tracked again against it
            return self._step_from_previous(index, prepared, kf)
        new = self._new_keyframe(index, prepared, pose)
        edges = self._keyframe_edges(kf, new, res)
        return TrackStep(index, self.keyframe_poses[new.node].copy(), kf.index, True, res,
                         ratio, edges, keyframe_from_camera=np.eye(4))

    def _step_from_previous(self, index: int, prepared: Any, kf: _Keyframe) -> TrackStep:
        """Make the previous frame a keyframe, then track frame ``index`` against it."""
        assert self._prev is not None
        p_index, p_frame, p_pose, p_res = self._prev
        new = self._new_keyframe(p_index, p_frame, p_pose)
        edges = self._keyframe_edges(kf, new, p_res)
        new_pose = self.keyframe_poses[new.node]
        res = self._odometry(new.frame, prepared, self._predicted(np.eye(4)))
        if not res:
            return TrackStep(index, new_pose.copy(), new.index, False, None, math.nan,
                             edges, res.reason, keyframe_from_camera=np.eye(4))
        rel = res.target_from_source
        pose = new_pose @ np.linalg.inv(rel)
        self._velocity = rel
        self._first_entropy = res.entropy
        self._first_valid = res.valid_fraction
        self._last_rel = rel
        self._prev = (index, prepared, pose, res)
        return TrackStep(index, pose, new.index, False, res, 1.0, edges,
                         keyframe_from_camera=np.linalg.inv(rel))


def _chained_keyframes(tracker: DvoTracker) -> list[NDArray]:
    """Keyframe poses from the start pose and the odometry edges alone."""
    poses: list[NDArray] = [tracker._start] if tracker.keyframes else []
    for e in tracker.edges:
        if e.kind == "odometry":
            assert e.target == len(poses) and e.source < e.target
            poses.append(poses[e.source] @ np.linalg.inv(e.target_from_source))
    return poses


def _agrees(a: NDArray, b: NDArray, max_m: float, max_deg: float) -> bool:
    """Two rigid motions differ by at most ``max_m`` and ``max_deg``."""
    e = twist_from_transform(np.linalg.inv(b) @ a)
    return bool(np.linalg.norm(e[3:]) <= max_m
                and math.degrees(float(np.linalg.norm(e[:3]))) <= max_deg)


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
        The same from the keyframes' odometry edges alone, chained (no window or loop edges,
        no optimisation): the drift that the graph corrects.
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
    optimizations : int
        Graph optimisations run while tracking, after loop closures.
    keyframe_store_bytes : int
        Images and features the tracker kept of its keyframes for loop closure, at the end.
    """

    trajectory: Trajectory
    odometry_trajectory: Trajectory
    keyframes: tuple[int, ...]
    keyframe_of: tuple[int, ...]
    odometry: tuple[OdometryResult | None, ...]
    edges: tuple[PoseGraphEdge, ...]
    graph: PoseGraphResult | None
    failures: dict[int, str]
    optimizations: int = 0
    keyframe_store_bytes: int = 0

    def edge_counts(self) -> dict[str, int]:
        """Edges of the keyframe graph by kind: odometry, loop (window), loop_closure."""
        return {kind: sum(e.kind == kind for e in self.edges)
                for kind in ("odometry", "loop", "loop_closure")}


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
    kf_pos = {f: n for n, f in enumerate(tracker.keyframes)}
    graph = None
    kf_poses = np.array(tracker.keyframe_poses)
    if params.pose_graph is not None and tracker.edges:
        graph = optimize_pose_graph(kf_poses, tracker.edges, params.pose_graph)
        kf_poses = graph.world_from_node
    chained = _chained_keyframes(tracker)
    final, odo_poses = [], []
    for s in steps:
        if s.index in kf_pos:
            final.append(kf_poses[kf_pos[s.index]])
            odo_poses.append(chained[kf_pos[s.index]])
        else:
            rel = s.keyframe_from_camera
            assert rel is not None   # every step of DvoTracker sets it
            final.append(kf_poses[kf_pos[s.keyframe]] @ rel)
            odo_poses.append(chained[kf_pos[s.keyframe]] @ rel)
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
        optimizations=tracker.optimizations,
        keyframe_store_bytes=tracker.stored_bytes,
    )
