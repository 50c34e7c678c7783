"""One tracker interface over the chapter's tracker and the field's usual trackers.

Every tracker here is created empty, started with :meth:`Tracker.init` on the first frame and
the target's box, and then given each frame by :meth:`Tracker.update`, which returns a
:class:`TrackerUpdate`: the box (None when the tracker reports the target lost) and a
confidence where the tracker has one. Frames are RGB ``uint8`` arrays, as everywhere in
``algorithms``; the OpenCV adapters convert to BGR themselves.

Trackers by name (:func:`make_tracker`, ``testbed pursue --tracker NAME``):

``camshift``
    The chapter's CAMSHIFT tracker with adaptive threshold and redetection (3.2.2,
    :class:`~algorithms.tracking.camshift.CamshiftTracker`); confidence ``1 - d`` with ``d``
    the Bhattacharyya distance of the tracked region to the colour model.
``mil``, ``csrt``, ``kcf``, ``medianflow``, ``mosse``, ``tld``, ``boosting``
    OpenCV's trackers. MIL is in every OpenCV build; the others are in OpenCV's contrib modules,
    shipped by ``opencv-contrib-python-headless`` (the ``trackers`` extra). That wheel provides
    the same ``cv2`` as the default ``opencv-python-headless`` plus the contrib modules, so it
    replaces it: ``pip uninstall -y opencv-python-headless`` first, then
    ``pip install 'vismon-testbed[trackers]'``. A tracker that is not in the installed OpenCV
    raises :class:`~algorithms.errors.MissingDependencyError` with those two lines.

OpenCV's deep trackers (DaSiamRPN, Nano, Vit) need model files and are left out: nothing is
downloaded at run time.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.errors import MissingDependencyError, ValidationError
from algorithms.tracking.camshift import CamshiftParams, CamshiftTracker, TrackResult
from algorithms.types import BoundingBox

if TYPE_CHECKING:
    from algorithms.tracking.staple import StapleParams

__all__ = ["CONTRIB_INSTALL", "TRACKER_LABELS", "TRACKER_NAMES", "CamshiftPeer", "OpenCvTracker",
           "Tracker", "TrackerName", "TrackerUpdate", "available_trackers", "make_tracker"]

#: how to get OpenCV's contrib trackers (the wheel replaces the default one)
CONTRIB_INSTALL = ("pip uninstall -y opencv-python-headless && pip install "
                   "'vismon-testbed[trackers]'")

#: OpenCV trackers: name -> (namespace, constructor); ``legacy`` is ``cv2.legacy``
_OPENCV = {
    "mil": ("cv2", "TrackerMIL_create"),
    "csrt": ("cv2", "TrackerCSRT_create"),
    "kcf": ("cv2", "TrackerKCF_create"),
    "medianflow": ("legacy", "TrackerMedianFlow_create"),
    "mosse": ("legacy", "TrackerMOSSE_create"),
    "tld": ("legacy", "TrackerTLD_create"),
    "boosting": ("legacy", "TrackerBoosting_create"),
}

class TrackerName(enum.StrEnum):
    """The trackers by name (a closed choice of the configuration)."""

    CAMSHIFT = "camshift"
    STAPLE = "staple"
    MIL = "mil"
    CSRT = "csrt"
    KCF = "kcf"
    MEDIANFLOW = "medianflow"
    MOSSE = "mosse"
    TLD = "tld"
    BOOSTING = "boosting"


#: every tracker name :func:`make_tracker` knows, the chapter's first
TRACKER_NAMES = tuple(m.value for m in TrackerName)

#: the trackers' names in reports
TRACKER_LABELS = {"camshift": "CAMSHIFT + redetection (3.2.2)", "mil": "OpenCV MIL",
                  "csrt": "OpenCV CSRT", "kcf": "OpenCV KCF", "medianflow": "OpenCV MedianFlow",
                  "mosse": "OpenCV MOSSE", "tld": "OpenCV TLD", "boosting": "OpenCV Boosting",
                  "staple": "DCF + colour (ours, Staple-like)"}


@dataclass(frozen=True)
class TrackerUpdate:
    """One frame's answer of a tracker.

    Attributes
    ----------
    box : BoundingBox or None
        The target's box, None when the tracker reports it lost.
    confidence : float or None
        In [0, 1] where the tracker has a measure (higher is surer), else None.
    """

    box: BoundingBox | None
    confidence: float | None = None


class Tracker(Protocol):
    """What every tracker offers: a name, ``init`` on the first frame, ``update`` after."""

    name: str

    def init(self, rgb: NDArray[np.uint8], box: BoundingBox) -> None:
        """Start on the first frame with the target's box."""

    def update(self, rgb: NDArray[np.uint8]) -> TrackerUpdate:
        """The target in the next frame."""


def _check_started(tracker: object, started: bool) -> None:
    if not started:
        raise ValidationError(f"{type(tracker).__name__}: update() before init()")


class CamshiftPeer:
    """The chapter's tracker (3.2.2) behind the common interface.

    ``last`` holds the full :class:`~algorithms.tracking.camshift.TrackResult` of the latest
    update (phase, distance, threshold) for callers that report them.
    """

    name = "camshift"

    def __init__(self, params: CamshiftParams | None = None) -> None:
        self.params = params or CamshiftParams()
        self.tracker: CamshiftTracker | None = None
        self.last: TrackResult | None = None

    def init(self, rgb: NDArray[np.uint8], box: BoundingBox) -> None:
        """Build the colour model from the first frame."""
        self.tracker = CamshiftTracker(rgb, box, self.params)

    def update(self, rgb: NDArray[np.uint8]) -> TrackerUpdate:
        """CAMSHIFT on the frame (or redetection while the target is lost)."""
        _check_started(self, self.tracker is not None)
        assert self.tracker is not None
        r = self.last = self.tracker.step(rgb)
        conf = None if r.distance is None or r.box is None else float(max(0.0, 1 - r.distance))
        return TrackerUpdate(r.box, conf)


def _opencv_constructor(name: str) -> Callable[[], object] | None:
    space, attr = _OPENCV[name]
    module = getattr(cv2, "legacy", None) if space == "legacy" else cv2
    return getattr(module, attr, None) if module is not None else None


class OpenCvTracker:
    """One of OpenCV's trackers behind the common interface (see the module docstring)."""

    def __init__(self, name: str) -> None:
        if name not in _OPENCV:
            raise ValidationError(f"tracker {name!r}: expected one of {list(_OPENCV)}")
        ctor = _opencv_constructor(name)
        if ctor is None:
            raise MissingDependencyError(
                f"tracker {name!r} is not in the installed OpenCV {cv2.__version__} (it is in "
                f"OpenCV's contrib modules); install them with: {CONTRIB_INSTALL}")
        self.name = name
        self._ctor = ctor
        self._impl: object | None = None
        self._size = (0, 0)

    def init(self, rgb: NDArray[np.uint8], box: BoundingBox) -> None:
        """Start OpenCV's tracker on the first frame."""
        h, w = rgb.shape[:2]
        if box.w < 1 or box.h < 1 or box.clip(w, h).area <= 0:
            raise ValidationError(f"initial box {box}: expected a box inside the {w}x{h} image")
        self._impl = self._ctor()
        self._size = (w, h)
        rect = tuple(int(round(v)) for v in (box.x, box.y, box.w, box.h))
        self._impl.init(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), rect)  # type: ignore[attr-defined]

    def update(self, rgb: NDArray[np.uint8]) -> TrackerUpdate:
        """OpenCV's update; a failed update, or an empty or outside box, is a lost target."""
        _check_started(self, self._impl is not None)
        ok, rect = self._impl.update(  # type: ignore[union-attr]
            cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        if not ok:
            return TrackerUpdate(None)
        box = BoundingBox(*(float(v) for v in rect))
        w, h = self._size
        if box.w <= 0 or box.h <= 0 or box.clip(w, h).area <= 0:
            return TrackerUpdate(None)
        score = getattr(self._impl, "getTrackingScore", None)
        return TrackerUpdate(box, float(score()) if callable(score) else None)


def available_trackers() -> list[str]:
    """The tracker names the installed OpenCV can run, the chapter's first, ours second."""
    return ["camshift", "staple", *(n for n in _OPENCV if _opencv_constructor(n) is not None)]


def make_tracker(name: str | TrackerName, camshift: CamshiftParams | None = None,
                 staple: StapleParams | None = None) -> Tracker:
    """A tracker by name (:data:`TRACKER_NAMES`); ours take their parameters."""
    key = str(name).strip().lower()
    if key == "camshift":
        return CamshiftPeer(camshift)
    if key == "staple":
        from algorithms.tracking.staple import StapleTracker

        return StapleTracker(staple)
    if key not in _OPENCV:
        raise ValidationError(f"tracker {name!r}: expected one of {list(TRACKER_NAMES)}")
    return OpenCvTracker(key)
