"""A simulated flight written as a recording like any other.

Folder layout::

    video.mp4 (+ video.mp4.timestamps.csv)   front camera (rendered mode only)
    navdata.csv                              200 Hz navdata, AR.Drone units
    flight.tlog                              the same navdata as MAVLink telemetry
    truth.csv                                ground truth per camera frame
    camera.txt                               intrinsics of the video: fx fy cx cy width height
                                             [k1 k2 p1 p2]

Reading it back goes through :mod:`recordings` only, so a real flight laid out the same way
(video + navdata CSV or MAVLink log) runs through the same code.
"""

from __future__ import annotations

import os
from pathlib import Path

from algorithms.types import ImageFrame, NavdataSample
from recordings.atomic import write_text_atomic
from recordings.mavlink import write_mavlink_log
from recordings.navdata_csv import write_navdata_csv
from recordings.pursuit_truth import TruthRow, write_pursuit_truth
from recordings.video import VideoWriter
from sim.pursuit_world import PursuitFrame
from sim.sensors import CameraPreset

__all__ = ["FlightRecorder"]


class FlightRecorder:
    """Collects navdata, frames and truth during a flight and writes them on :meth:`close`."""

    def __init__(self, folder: str | os.PathLike[str], camera: CameraPreset) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.camera = camera
        self.navdata: list[NavdataSample] = []
        self.truth: list[TruthRow] = []
        self._video: VideoWriter | None = None

    def add_navdata(self, sample: NavdataSample) -> None:
        """Record one navdata sample."""
        self.navdata.append(sample)

    def add_frame(self, frame: PursuitFrame) -> None:
        """Record one camera frame (video when rendered) and its truth."""
        if frame.rgb is not None:
            if self._video is None:
                self._video = VideoWriter(self.folder / "video.mp4", self.camera.fps)
            self._video.write(ImageFrame(frame.t_s, frame.rgb, frame.index))
        t = frame.truth
        self.truth.append(TruthRow(frame.index, frame.t_s, t.world_from_drone, t.target_world_m,
                                   t.target_velocity_world_mps, t.target_drone_m, t.box,
                                   t.visible_fraction, t.in_view))

    def close(self) -> Path:
        """Write every file; returns the folder."""
        if self._video is not None:
            self._video.close()
            self._video = None
        if self.navdata:
            write_navdata_csv(self.folder / "navdata.csv", self.navdata)
            write_mavlink_log(self.folder / "flight.tlog", self.navdata)
        if self.truth:
            write_pursuit_truth(self.folder / "truth.csv", self.truth)
        c = self.camera
        dist = " ".join(f"{d:.6f}" for d in c.distortion)
        write_text_atomic(self.folder / "camera.txt",
                          "# fx fy cx cy width height [k1 k2 p1 p2]\n"
                          f"{c.fx:.6f} {c.fy:.6f} {c.cx:.6f} {c.cy:.6f} {c.width} {c.height}"
                          f"{' ' + dist if dist else ''}\n")
        return self.folder
