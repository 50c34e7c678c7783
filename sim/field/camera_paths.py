"""Camera paths over a pineapple field (:mod:`sim.field`), as poses and as rendered frames.

The ground robot drives along a row (:func:`row_poses`, :func:`row_pass`); a hand-held RGB-D
camera sweeps past fruits A and B of the mock field (:func:`handheld_poses`,
:func:`handheld_pass`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import PchipInterpolator

from algorithms.geometry import matrix_from_rotvec
from algorithms.types import Pose
from sim.errors import SceneError
from sim.field.building import _fresh
from sim.field.params import FieldCameraParams, FieldLayout
from sim.field.records import FieldFrame
from sim.field.world import FieldWorld
from sim.orbit_scene import look_at

__all__ = ["handheld_pass", "handheld_poses", "row_pass", "row_poses", "view_reach_m"]


def _smooth_noise(rng: np.random.Generator, t: NDArray[np.float64], dims: int,
                  amplitude: float, freq_hz: tuple[float, float] = (0.3, 2.5)
                  ) -> NDArray[np.float64]:
    """A sum of three random sinusoids per dimension, (len(t), dims), peak about ``amplitude``."""
    out = np.zeros((len(t), dims))
    for _ in range(3):
        f = rng.uniform(*freq_hz, dims)
        ph = rng.uniform(0, 2 * math.pi, dims)
        a = rng.uniform(0.5, 1.0, dims) * amplitude / 3
        out += a * np.sin(2 * math.pi * f * t[:, None] + ph)
    return out


def _with_jitter(pose: Pose, dp: NDArray, dw: NDArray) -> Pose:
    """``pose`` moved by ``dp`` (world, metres) and turned by rotation vector ``dw`` (camera)."""
    return Pose(pose.rotation @ matrix_from_rotvec(dw), pose.translation + dp)


def view_reach_m(camera: FieldCameraParams) -> float:
    """How far beyond the filmed row's centre line the robot camera can see anything.

    The top edge of the image meets the ground at this distance beyond the line (allowing for
    the camera's bounce); nothing farther, at any height, is in view. ``inf`` when the top edge
    looks at or above the horizon.
    """
    top = math.radians(camera.pitch_deg - camera.fovy_deg / 2 - camera.shake_deg)
    if top <= 0:
        return math.inf
    offset = (camera.mount_height_m - camera.aim_height_m) / math.tan(
        math.radians(camera.pitch_deg))
    return (camera.mount_height_m + camera.shake_m) / math.tan(top) - offset


def row_poses(world: FieldWorld, row: int, camera: FieldCameraParams, frames: int, *,
              stride: int = 1, start_m: float = 0.0, exclusive: bool = True) -> list[Pose]:
    """Camera poses of the robot driving along ``row``.

    The robot drives along +x on the row's -y side, from 0.4 m before its first plant; the
    camera looks sideways at the row (optical axis perpendicular to the motion), ``pitch_deg``
    below the horizontal, meeting the row's centre line at ``aim_height_m``. Frame ``k`` is
    taken at ``t = k * stride / fps``; the bounce is smooth and seeded by the world and the row.

    With ``exclusive`` (default) the camera must not see the next row's plants
    (:func:`view_reach_m` less than :meth:`FieldWorld.next_row_gap_m` minus 5 cm), so that
    passes over different rows never share a plant; the row behind the camera is never in view.

    Raises
    ------
    SceneError
        When the pass would run past 0.4 m after the row's last plant, or, with ``exclusive``,
        when the camera would see the next row.
    """
    if frames < 0 or stride < 1:
        raise SceneError(f"row_poses: expected frames >= 0 and stride >= 1, got {frames}, "
                         f"{stride}")
    xa, xb, y = world.row_line(row)
    x_start, x_end = xa - 0.4 + start_m, xb + 0.4
    reach, gap = view_reach_m(camera), world.next_row_gap_m(row)
    if exclusive and world.params.layout is FieldLayout.ROWS and reach >= gap - 0.05:
        raise SceneError(
            f"row {row}: the camera sees up to {reach:.2f} m beyond the row's centre line and "
            f"row {row + 1}'s leaves begin {gap:.2f} m beyond it, so the frames would share "
            "plants with that row; raise pitch_deg, lower mount_height_m, narrow hfov_deg or "
            "use a wider image, widen FieldParams.row_spacing_m, or pass exclusive=False")
    t = np.arange(frames) * stride / camera.fps
    x = x_start + camera.speed_mps * t
    if frames and x[-1] > x_end + 1e-9:
        fit = int((x_end - x_start) / (camera.speed_mps * stride / camera.fps)) + 1
        raise SceneError(f"row {row}: {frames} frames with stride {stride} at "
                         f"{camera.speed_mps} m/s and {camera.fps} fps run {x[-1] - x_end:.2f} m "
                         f"past the row's end; at most {max(fit, 0)} frames fit")
    offset = (camera.mount_height_m - camera.aim_height_m) / math.tan(
        math.radians(camera.pitch_deg))
    rng = np.random.default_rng(np.random.SeedSequence(
        world._motion_seed.entropy, spawn_key=(*world._motion_seed.spawn_key, 1, row)))
    dp = _smooth_noise(rng, t, 3, camera.shake_m)
    dw = _smooth_noise(rng, t, 3, math.radians(camera.shake_deg))
    poses = []
    for k in range(frames):
        base = look_at([x[k], y - offset, camera.mount_height_m],
                       [x[k], y, camera.aim_height_m])
        poses.append(_with_jitter(base, dp[k], dw[k]))
    return poses


def row_pass(world: FieldWorld, row: int, camera: FieldCameraParams, frames: int, *,
             stride: int = 1, start_m: float = 0.0, exclusive: bool = True,
             seed: int | np.random.SeedSequence | None = None) -> Iterator[FieldFrame]:
    """Frames of the ground robot's camera driving along ``row`` (see :func:`row_poses`).

    Parameters
    ----------
    world : FieldWorld
    row : int
        Row to film; with the default camera only that row's plants are in view.
    camera : FieldCameraParams
        Usually :meth:`FieldCameraParams.robot`.
    frames : int
    stride : int
        Keep every ``stride``-th video frame (``index`` counts video frames).
    start_m : float
        Start this far along the row.
    exclusive : bool
        Refuse a camera that would see the next row (see :func:`row_poses`).
    seed : int or SeedSequence, optional
        Depth-noise seed, for an RGB-D camera.

    Yields
    ------
    FieldFrame
        With ``row`` set.
    """
    poses = row_poses(world, row, camera, frames, stride=stride, start_m=start_m,
                      exclusive=exclusive)
    rng = (np.random.default_rng(_fresh(seed if seed is not None else row))
           if camera.depth_noise is not None else None)
    for k, pose in enumerate(poses):
        idx = k * stride
        yield world.render(pose, camera, index=idx, t_s=idx / camera.fps, row=row, rng=rng)


def handheld_poses(world: FieldWorld, camera: FieldCameraParams, frames: int,
                   rng: np.random.Generator) -> list[Pose]:
    """A smooth hand-held path past fruits A and B of the mock field, looking at them.

    Six key poses, three around each fruit (azimuths ``-sweep``, 0, ``+sweep`` from the bed's
    front, distances ``standoff_m``, elevations ``elevation_deg``, all drawn from ``rng``), are
    joined by monotone cubic (PCHIP) interpolation of the camera position and of the point it
    looks at (fruit A, then B), with a smooth tremor of ``jitter_m`` and ``jitter_deg`` on top.
    """
    if world.params.layout is not FieldLayout.MOCK:
        raise SceneError("handheld_poses: the hand-held sequence films the mock field; build it "
                         "with FieldParams.mock()")
    keys_pos, keys_target = [], []
    for target in world.handheld_targets:
        sweep = [-float(rng.uniform(*camera.sweep_deg)), float(rng.normal(0, 5)),
                 float(rng.uniform(*camera.sweep_deg))]
        for az_deg in sweep:
            az = math.radians(az_deg)
            el = math.radians(float(rng.uniform(*camera.elevation_deg)))
            d = float(rng.uniform(*camera.standoff_m))
            keys_pos.append(target + d * np.array([math.cos(el) * math.sin(az),
                                                   -math.cos(el) * math.cos(az), math.sin(el)]))
            keys_target.append(target)
    knots = np.linspace(0.0, 1.0, len(keys_pos))
    s = np.linspace(0.0, 1.0, frames) if frames > 1 else np.zeros(frames)
    pos = PchipInterpolator(knots, np.array(keys_pos), axis=0)(s)
    tgt = PchipInterpolator(knots, np.array(keys_target), axis=0)(s)
    t = np.arange(frames) / camera.fps
    dp = _smooth_noise(rng, t, 3, camera.jitter_m)
    dw = _smooth_noise(rng, t, 3, math.radians(camera.jitter_deg))
    return [_with_jitter(look_at(pos[k], tgt[k]), dp[k], dw[k]) for k in range(frames)]


def handheld_pass(world: FieldWorld, camera: FieldCameraParams, frames: int,
                  seed: int | np.random.SeedSequence) -> Iterator[FieldFrame]:
    """The hand-held RGB-D sequence of the mock field (6.3.1; the dissertation records 400 frames).

    Parameters
    ----------
    world : FieldWorld
        A mock-layout field.
    camera : FieldCameraParams
        Usually :meth:`FieldCameraParams.carmine` (noisy depth); a camera without
        ``depth_noise`` gives frames without ``depth_m``.
    frames : int
    seed : int or SeedSequence
        Spawned into the path (key poses and tremor) and the depth noise.

    Yields
    ------
    FieldFrame
        ``row`` is None.
    """
    path_ss, noise_ss = _fresh(seed).spawn(2)
    poses = handheld_poses(world, camera, frames, np.random.default_rng(path_ss))
    noise_rng = np.random.default_rng(noise_ss)
    for k, pose in enumerate(poses):
        yield world.render(pose, camera, index=k, t_s=k / camera.fps,
                           rng=noise_rng if camera.depth_noise is not None else None)
