"""Pictures of the pursuit scenes: chase view beside the drone's camera with the truth box.

``python -m sim.gallery OUT_DIR`` writes ``pursuit-<scene>.png`` for each scene after a few
seconds of following (used for the README).
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

from sim.flight import fly
from sim.pursuers import FollowerParams, ScriptedFollower
from sim.pursuit_world import PathParams, PursuitWorldParams, build_pursuit_world

__all__ = ["scene_picture"]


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


def main(argv: list[str]) -> int:
    """Write one picture per scene into ``argv[0]``."""
    out = Path(argv[0] if argv else "docs/images")
    out.mkdir(parents=True, exist_ok=True)
    for scene in ("park", "room", "corridor"):
        img = scene_picture(scene)
        small = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2),
                           interpolation=cv2.INTER_AREA)
        cv2.imwrite(str(out / f"pursuit-{scene}.png"), small[:, :, ::-1])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
