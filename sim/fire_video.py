"""Synthetic fire, smoke and distractor videos with truth, over rendered MuJoCo backgrounds.

A :class:`FireVideoSpec` names a background (``room``, ``warehouse``, ``yard``, ``night``: the
pursuit world's room, corridor and park scenes seen by a fixed camera, the night one with the
lights turned down), its duration and frame rate, and what happens in it: flames and smoke
(:mod:`sim.fire_effects`) and distractors (a moving orange balloon, a person in a red jacket or
a white shirt, car headlights at night, a flickering orange neon sign, a dust cloud).
:func:`generate` renders the background once, then composites each frame with seeded camera
noise; it returns the frames and the truth (per-frame flame and smoke masks and the first frame
in which fire is visible) and can write them as a recording (video + ``truth.npz``).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import IMAGE_SIDE, NON_NEGATIVE, POSITIVE, coerce_enum, validated
from algorithms.types import ImageFrame
from sim.errors import SceneError
from sim.fire_effects import FlameEffect, FlameParams, SmokeEffect, SmokeParams, composite

__all__ = ["Background", "DistractorKind", "DistractorSpec", "FireTruth", "FireVideoSpec",
           "generate", "render_background", "write_fire_video"]


class Background(enum.StrEnum):
    """The rendered scene behind a synthetic fire video."""

    ROOM = "room"
    WAREHOUSE = "warehouse"
    YARD = "yard"
    NIGHT = "night"  # the yard at night: dark, bluish, with a lit window


class DistractorKind(enum.StrEnum):
    """Non-fire objects a detector might take for fire or smoke (2.3's distractors)."""

    BALLOON = "balloon"          # a red balloon drifting across
    RED_JACKET = "red_jacket"    # a walking person in red
    WHITE_SHIRT = "white_shirt"  # a walking person in white
    HEADLIGHTS = "headlights"    # a car's headlights at night
    NEON_SIGN = "neon_sign"      # a blinking orange sign
    DUST = "dust"                # a drifting grey dust cloud


@dataclass(frozen=True, kw_only=True)
class DistractorSpec:
    """A non-fire object that a detector might mistake for fire or smoke.

    Attributes
    ----------
    kind : DistractorKind
    start_uv, end_uv : (float, float)
        Image path it moves along over the video (ignored by the neon sign).
    size_px : float
        Its size (balloon diameter, person height, sign width, headlight spacing).
    """

    kind: DistractorKind
    start_uv: tuple[float, float] = (40.0, 120.0)
    end_uv: tuple[float, float] = (280.0, 120.0)
    size_px: float = 40.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", coerce_enum("DistractorSpec.kind", self.kind,
                                                     DistractorKind, error=SceneError))


@dataclass(frozen=True, kw_only=True)
@validated(duration_s=POSITIVE, fps=POSITIVE, size=IMAGE_SIDE, noise_sigma=NON_NEGATIVE)
class FireVideoSpec:
    """One synthetic video."""

    name: str
    background: Background = Background.ROOM
    duration_s: float = 8.0
    fps: float = 15.0
    size: tuple[int, int] = (320, 240)
    flames: tuple[FlameParams, ...] = ()
    smokes: tuple[SmokeParams, ...] = ()
    distractors: tuple[DistractorSpec, ...] = ()
    noise_sigma: float = 2.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "background", coerce_enum(
            f"{self.name}: background", self.background, Background, error=SceneError))
        if self.duration_s <= 0 or self.fps <= 0:
            raise SceneError(f"{self.name}: duration_s and fps must be positive")


@dataclass(frozen=True, eq=False)
class FireTruth:
    """Per-frame truth of a synthetic video."""

    flame_masks: NDArray[np.bool_]
    smoke_masks: NDArray[np.bool_]
    first_fire_frame: int | None
    has_flame: bool
    has_smoke: bool


def render_background(kind: Background, size: tuple[int, int], seed: int) -> NDArray[np.uint8]:
    """A rendered still of one of the pursuit scenes from a fixed camera."""
    kind = coerce_enum("background", kind, Background, error=SceneError)
    from sim.orbit_scene import look_at
    from sim.pursuit_world import PathParams, PursuitWorldParams, build_pursuit_world
    from sim.render import Renderer
    from sim.sensors import SIM_CAMERA

    scene = {"room": "room", "warehouse": "corridor", "yard": "park", "night": "park"}[kind]
    world = build_pursuit_world(PursuitWorldParams(scene=scene, path=PathParams(
        kind="straight", length_m=12.0), camera=SIM_CAMERA), np.random.SeedSequence(seed),
        render=False)
    m = world.scene.model
    if kind == "night":
        m.light_diffuse[:] *= 0.12
        m.vis.headlight.ambient[:] = 0.05
        m.vis.headlight.diffuse[:] = 0.05
    # hide the drone and the person: a fixed camera looks at the empty scene
    for g in range(m.ngeom):
        if world.scene.geom_label[g] in (world.scene.label_id("drone"),
                                         world.scene.label_id("target")):
            m.geom_rgba[g, 3] = 0.0
    eye, target = {"warehouse": ([-5.0, 0.0, 1.6], [6.0, 0.0, 0.9])}.get(
        kind, ([-4.0, -1.5, 1.6], [4.0, 0.5, 0.8]))
    world.scene.place_camera_rig("chase_rig", "chase", look_at(eye, target))
    w, h = size
    with Renderer(world.scene, 640, 480) as r:
        img = r.render_rgb("chase")
    if kind == "night":
        img = (img.astype(np.float32) * 0.35).astype(np.uint8)
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)


def _draw_distractor(img: NDArray[np.float32], d: DistractorSpec, t_s: float,
                     duration_s: float, rng_phase: float) -> None:
    a = min(1.0, t_s / duration_s)
    u = d.start_uv[0] + a * (d.end_uv[0] - d.start_uv[0])
    v = d.start_uv[1] + a * (d.end_uv[1] - d.start_uv[1])
    s = d.size_px
    if d.kind == "balloon":
        v += 4.0 * math.sin(2 * math.pi * 0.7 * t_s + rng_phase)
        cv2.circle(img, (int(u), int(v)), int(s / 2), (250, 120, 30), -1, cv2.LINE_AA)
        cv2.circle(img, (int(u - s / 8), int(v - s / 8)), int(s / 7), (255, 200, 150), -1,
                   cv2.LINE_AA)
        cv2.line(img, (int(u), int(v + s / 2)), (int(u), int(v + 1.5 * s)), (40, 40, 40), 1)
    elif d.kind in ("red_jacket", "white_shirt"):
        body = (200, 30, 30) if d.kind == "red_jacket" else (235, 235, 235)
        step = math.sin(2 * math.pi * 1.6 * t_s + rng_phase)
        top = v - s
        cv2.ellipse(img, (int(u), int(top + 0.1 * s)), (int(0.07 * s), int(0.09 * s)), 0, 0,
                    360, (210, 170, 140), -1, cv2.LINE_AA)
        cv2.rectangle(img, (int(u - 0.13 * s), int(top + 0.2 * s)),
                      (int(u + 0.13 * s), int(top + 0.55 * s)), body, -1)
        for side in (-1, 1):
            cv2.line(img, (int(u + side * 0.06 * s), int(top + 0.55 * s)),
                     (int(u + side * 0.06 * s + side * step * 0.08 * s), int(v)),
                     (40, 45, 80), max(2, int(0.07 * s)))
    elif d.kind == "headlights":
        for side in (-1, 1):
            c = (int(u + side * s / 2), int(v))
            cv2.circle(img, c, int(s / 5), (255, 250, 220), -1, cv2.LINE_AA)
    elif d.kind == "neon_sign":
        on = (math.sin(2 * math.pi * 1.5 * t_s + rng_phase) > -0.3)
        col = (255, 120, 20) if on else (90, 50, 30)
        x0, y0 = int(d.start_uv[0]), int(d.start_uv[1])
        cv2.rectangle(img, (x0, y0), (int(x0 + s), int(y0 + s / 3)), col, 2)
        for k in range(4):
            x = int(x0 + (k + 0.5) * s / 4)
            cv2.line(img, (x, y0 + 4), (x, int(y0 + s / 3) - 4), col, 2)


def generate(spec: FireVideoSpec, seed: int,
             background: NDArray[np.uint8] | None = None) -> tuple[list[ImageFrame], FireTruth]:
    """Frames and truth of a video; the same seed gives the same video."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    w, h = spec.size
    bg = background if background is not None else render_background(spec.background,
                                                                       spec.size, seed)
    if bg.shape[:2] != (h, w):
        raise SceneError(f"{spec.name}: background is {bg.shape[1]}x{bg.shape[0]}, the video "
                         f"is {w}x{h}")
    flames = [FlameEffect(f, rng) for f in spec.flames]
    smokes = [SmokeEffect(s, rng) for s in spec.smokes]
    dust = [SmokeEffect(SmokeParams(source_uv=d.start_uv, start_s=0.0, rise_px_s=2.0,
                                    drift_px_s=(d.end_uv[0] - d.start_uv[0]) / spec.duration_s,
                                    spread_px_s=6.0, max_opacity=0.3, color=(150, 130, 100)),
                        rng) for d in spec.distractors if d.kind == "dust"]
    phases = rng.uniform(0, 2 * math.pi, len(spec.distractors))
    n = int(round(spec.duration_s * spec.fps))
    frames: list[ImageFrame] = []
    fm = np.zeros((n, h, w), bool)
    sm = np.zeros((n, h, w), bool)
    for k in range(n):
        t = k / spec.fps
        scene = bg.astype(np.float32)
        for d, ph in zip(spec.distractors, phases):
            if d.kind != "dust":
                _draw_distractor(scene, d, t, spec.duration_s, float(ph))
        base = np.clip(scene, 0, 255).astype(np.uint8)
        if dust:
            base, _, _ = composite(base, t, [], dust)  # dust is not smoke: no truth
        img, fmask, smask = composite(base, t, flames, smokes)
        if spec.noise_sigma > 0:
            noise = rng.normal(0, spec.noise_sigma, img.shape)
            img = np.clip(img + noise, 0, 255).astype(np.uint8)
        frames.append(ImageFrame(t, img, k))
        fm[k], sm[k] = fmask, smask
    any_fire = fm.reshape(n, -1).any(axis=1) | sm.reshape(n, -1).any(axis=1)
    first = int(np.argmax(any_fire)) if any_fire.any() else None
    return frames, FireTruth(fm, sm, first, bool(fm.any()), bool(sm.any()))


def write_fire_video(folder: str | Path, spec: FireVideoSpec, frames: list[ImageFrame],
                     truth: FireTruth) -> Path:
    """Write ``<name>.mp4`` (+ time stamps) and ``<name>.truth.npz`` into ``folder``."""
    from recordings.atomic import atomic_path
    from recordings.video import VideoWriter

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    video = folder / f"{spec.name}.mp4"
    with VideoWriter(video, spec.fps) as wtr:
        wtr.write_all(frames)
    with atomic_path(folder / f"{spec.name}.truth.npz") as tmp:
        np.savez_compressed(tmp, flame=np.packbits(truth.flame_masks, axis=-1),
                            smoke=np.packbits(truth.smoke_masks, axis=-1),
                            width=spec.size[0],
                            first_fire_frame=-1 if truth.first_fire_frame is None
                            else truth.first_fire_frame)
    return video

