"""Pictures of the scenes, for the README and the docs.

``python -m sim.gallery KIND [OUT_DIR]`` writes one kind of picture into ``OUT_DIR`` (default
``docs/images``):

``pursuit``
    ``pursuit-<scene>.png`` for each pursuit scene after a few seconds of following: the chase
    view beside the drone's camera with the truth box (:func:`scene_picture`).
``field``
    ``field-rows.png`` and ``field-mock.png``: a pineapple field frame beside its labels, and
    for the mock field its sensor depth (:func:`field_picture`).
``mango``
    ``mango-canopy.png``: the first mango calibration image beside its fruit-id overlay
    (:func:`mango_picture`).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from sim.field import (
    FIELD_LABELS,
    FieldCameraParams,
    FieldLayout,
    FieldParams,
    build_field,
    handheld_poses,
    row_poses,
)
from sim.flight import fly
from sim.mango import MangoImage, MangoImagingParams, image_set
from sim.pursuers import FollowerParams, ScriptedFollower
from sim.pursuit_world import PathParams, PursuitWorldParams, build_pursuit_world

__all__ = [
    "LABEL_COLOURS",
    "field_picture",
    "fruit_overlay",
    "label_colours",
    "mango_picture",
    "scene_picture",
]

#: Display colour of each label of :data:`sim.field.FIELD_LABELS` (RGB uint8).
LABEL_COLOURS = np.array([[0, 0, 0], [230, 60, 50], [250, 200, 30], [50, 160, 60],
                          [125, 95, 70], [80, 110, 240]], np.uint8)


# --------------------------------------------------------------------------------------------
# pursuit
# --------------------------------------------------------------------------------------------


def scene_picture(scene: str, seconds: float = 4.0, seed: int = 1) -> np.ndarray:
    """Chase view | camera view with the truth box, side by side (RGB uint8)."""
    params = PursuitWorldParams(scene=scene,  # type: ignore[arg-type]
                                path=PathParams(kind="zigzag" if scene == "park" else "straight",
                                                length_m=30.0),
                                occluders=2 if scene != "park" else 0,
                                bystanders=1)
    world = build_pursuit_world(params, np.random.SeedSequence(seed))
    follower = ScriptedFollower(FollowerParams(), params.drone, np.random.default_rng(seed),
                                params.drone.control_hz)
    last = {}
    try:
        fly(world, follower, seconds, on_frame=lambda fr: last.update(frame=fr))
        chase = world.chase_view(640, 480)
    finally:
        world.close()
    fr = last["frame"]
    cam = fr.rgb.copy()
    if fr.truth.box is not None:
        x0, y0, x1, y1 = (int(round(v)) for v in fr.truth.box.xyxy)
        cv2.rectangle(cam, (x0, y0), (x1 - 1, y1 - 1), (255, 255, 0), 2)
    return np.concatenate([chase, cam], axis=1)


def _write_pursuit(out: Path) -> None:
    for scene in ("park", "room", "corridor"):
        img = scene_picture(scene)
        small = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2),
                           interpolation=cv2.INTER_AREA)
        cv2.imwrite(str(out / f"pursuit-{scene}.png"), small[:, :, ::-1])


# --------------------------------------------------------------------------------------------
# pineapple field
# --------------------------------------------------------------------------------------------


def label_colours(labels: NDArray[np.integer]) -> NDArray[np.uint8]:
    """A picture of a field label image, colours from :data:`LABEL_COLOURS`.

    Parameters
    ----------
    labels : (H, W) integer ndarray
        Label ids, indices into :data:`sim.field.FIELD_LABELS`; out-of-range ids are clipped.

    Returns
    -------
    (H, W, 3) uint8 ndarray
    """
    return LABEL_COLOURS[np.clip(labels, 0, len(LABEL_COLOURS) - 1)]


def field_picture(layout: FieldLayout, seed: int = 1) -> NDArray[np.uint8]:
    """One frame of a field layout beside its labels (and, for the mock field, its sensor depth).

    ``rows``: the frame of the robot's pass over row 1 of the default field (720 x 480, every
    10th of the first 200 video frames) that shows the most fruit;
    ``mock``: frame 60 of a 400-frame hand-held Carmine sequence (640 x 480), depth coloured
    from 0.35 m (blue) to 1.4 m (red), black where missing.

    Returns
    -------
    (H, 2 W, 3) or (H, 3 W, 3) uint8 ndarray
        The frame, its :func:`label_colours` and, for ``mock``, the coloured depth.
    """
    if layout is FieldLayout.ROWS:
        world = build_field(FieldParams(), seed)
        cam = FieldCameraParams.robot()
        try:
            poses = row_poses(world, 1, cam, 20, stride=10)
            small = dataclasses.replace(cam, width=180, height=120)
            fruit = FIELD_LABELS.index("fruit")
            best = max(poses, key=lambda p: int(np.sum(world.render(p, small).labels == fruit)))
            frame = world.render(best, cam)
        finally:
            world.close()
        return np.concatenate([frame.rgb, label_colours(frame.labels)], axis=1)
    world = build_field(FieldParams.mock(), seed)
    cam = FieldCameraParams.carmine()
    try:
        ss = np.random.SeedSequence(seed)
        pose = handheld_poses(world, cam, 400, np.random.default_rng(ss.spawn(1)[0]))[60]
        frame = world.render(pose, cam, rng=np.random.default_rng(seed))
    finally:
        world.close()
    assert frame.depth_m is not None
    scaled = np.clip((frame.depth_m - 0.35) / (1.4 - 0.35) * 255, 0, 255).astype(np.uint8)
    depth = cv2.applyColorMap(scaled, cv2.COLORMAP_JET)[:, :, ::-1]
    depth[frame.depth_m == 0] = 0
    return np.concatenate([frame.rgb, label_colours(frame.labels), depth], axis=1)


def _write_field(out: Path) -> None:
    for layout in FieldLayout:
        img = field_picture(layout)
        small = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2),
                           interpolation=cv2.INTER_AREA)
        cv2.imwrite(str(out / f"field-{layout}.png"), small[:, :, ::-1],
                    [cv2.IMWRITE_PNG_COMPRESSION, 9])


# --------------------------------------------------------------------------------------------
# mango canopy
# --------------------------------------------------------------------------------------------


def fruit_overlay(image: MangoImage) -> NDArray[np.uint8]:
    """A picture of a mango image's fruit ids.

    The image is darkened, each fruit's visible pixels take a colour of its id, and counted
    fruit are outlined by their fitted ellipse in white, uncounted ones in grey.

    Returns
    -------
    (H, W, 3) uint8 ndarray
    """
    out = (image.rgb.astype(np.float32) * 0.35).astype(np.uint8)
    rng = np.random.default_rng(0)
    palette = rng.integers(60, 256, (int(image.fruit_ids.max()) + 1, 3)).astype(np.uint8)
    mask = image.fruit_ids > 0
    out[mask] = palette[image.fruit_ids[mask]]
    for f in image.fruits:
        if f.ellipse is None:
            continue
        cx, cy, a, b, ang = f.ellipse
        colour = (255, 255, 255) if f.counted else (120, 120, 120)
        cv2.ellipse(out, (round(cx), round(cy)), (max(1, round(a)), max(1, round(b))), ang, 0,
                    360, colour, 1, cv2.LINE_AA)
    return out


def mango_picture(seed: int = 1, imaging: MangoImagingParams | None = None
                  ) -> NDArray[np.uint8]:
    """The first calibration image beside its fruit-id overlay.

    Returns
    -------
    (H, 2 W, 3) uint8 ndarray
    """
    img = image_set("calibration", seed, 1, imaging=imaging)[0]
    return np.concatenate([img.rgb, fruit_overlay(img)], axis=1)


def _write_mango(out: Path) -> None:
    pic = mango_picture()
    small = cv2.resize(pic, (pic.shape[1] // 3, pic.shape[0] // 3), interpolation=cv2.INTER_AREA)
    cv2.imwrite(str(out / "mango-canopy.png"), small[:, :, ::-1],
                [cv2.IMWRITE_PNG_COMPRESSION, 9])


# --------------------------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------------------------

_WRITERS = {"pursuit": _write_pursuit, "field": _write_field, "mango": _write_mango}


def main(argv: list[str]) -> int:
    """Write the pictures of one kind (``pursuit``, ``field`` or ``mango``) into a folder.

    ``pursuit`` pictures are half size; ``field`` pictures half size (each panel 360 x 240 or
    320 x 240); the ``mango`` picture a third (each half 396 x 264).
    """
    parser = argparse.ArgumentParser(prog="python -m sim.gallery",
                                     description="Write pictures of the scenes.")
    parser.add_argument("kind", choices=sorted(_WRITERS), help="which pictures")
    parser.add_argument("out_dir", nargs="?", default="docs/images",
                        help="folder to write them into (default: docs/images)")
    args = parser.parse_args(argv)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _WRITERS[args.kind](out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
