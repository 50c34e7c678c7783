"""Synthetic fire, smoke and distractor videos with truth, over rendered MuJoCo backgrounds.

A :class:`FireVideoSpec` names a background (``room``, ``warehouse``, ``yard``, ``night``: the
pursuit world's room, corridor and park scenes seen by a fixed camera, the night one with the
lights turned down), its duration and frame rate, and what happens in it: flames and smoke
(:mod:`sim.fire_effects`) and distractors (a moving orange balloon, a person in a red jacket or
a white shirt, car headlights at night, a flickering orange neon sign, a dust cloud; and what
real CCTV shows besides: daytime traffic of grey, white and dark cars with moving shadows over
a grey road, people in grey or orange, headlights with their reflections, steam, fog, rain).
:class:`CameraEffects` adds what the camera does to all of it: auto-exposure and white-balance
swings, a light switched, shake, sensor noise and compression block artefacts.
:func:`generate` renders the background once, then composites each frame with seeded camera
noise; it returns the frames and the truth (per-frame flame and smoke masks and the first frame
in which fire is visible) and can write them as a recording (video + ``truth.npz``).
:func:`composite_over` puts the same flames and smoke, with the same exact truth, over the frames
of a real video.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import (
    IMAGE_SIDE,
    NON_NEGATIVE,
    POSITIVE,
    UNIT,
    Interval,
    coerce_enum,
    validated,
)
from algorithms.types import ImageFrame
from sim.errors import SceneError
from sim.fire_effects import FlameEffect, FlameParams, SmokeEffect, SmokeParams, composite

__all__ = ["Background", "CameraEffects", "DistractorKind", "DistractorSpec", "FireTruth",
           "FireVideoSpec", "composite_over", "generate", "render_background",
           "write_fire_video"]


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
    TRAFFIC = "traffic"          # grey, white and dark cars with shadows over a grey road
    GREY_PERSON = "grey_person"  # a walking person in grey
    ORANGE_VEST = "orange_vest"  # a walking person in a hi-vis orange vest
    HEADLIGHT_GLARE = "headlight_glare"  # headlights with their reflections on a wet road
    STEAM = "steam"              # a rising white steam plume (no fire)
    FOG = "fog"                  # drifting fog banks
    RAIN = "rain"                # rain streaks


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
@validated(exposure_swing=UNIT, exposure_period_s=POSITIVE, white_balance_swing=UNIT,
           light_switch_s=NON_NEGATIVE, light_switch_gain=POSITIVE, shake_px=NON_NEGATIVE,
           pan_px_s=NON_NEGATIVE,
           jpeg_quality=Interval(1, 100, integer=True))
class CameraEffects:
    """What a real camera adds to the scene (all off by default).

    Attributes
    ----------
    exposure_swing : float
        Relative amplitude of a slow auto-exposure gain oscillation (0.15: +-15 %).
    exposure_period_s : float
    white_balance_swing : float
        Relative amplitude of opposite red and blue gain swings (auto white balance).
    light_switch_s : float or None
        Time at which the scene's light changes at once by ``light_switch_gain``.
    light_switch_gain : float
    shake_px : float
        Standard deviation of the camera's frame-to-frame jitter (pixels; truth masks move too).
    pan_px_s : float
        A slow horizontal pan (pixels per second; the image wraps at its border).
    jpeg_quality : int or None
        Each frame is JPEG-compressed at this quality (8x8 block artefacts as CCTV encoders
        leave at low bit rates; 20-40 is typical of streamed CCTV).
    """

    exposure_swing: float = 0.0
    exposure_period_s: float = 4.0
    white_balance_swing: float = 0.0
    light_switch_s: float | None = None
    light_switch_gain: float = 0.6
    shake_px: float = 0.0
    pan_px_s: float = 0.0
    jpeg_quality: int | None = None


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
    camera: CameraEffects = CameraEffects()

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
    elif d.kind == "traffic":
        _draw_traffic(img, d, t_s, rng_phase)
    elif d.kind in ("red_jacket", "white_shirt", "grey_person", "orange_vest"):
        body = {"red_jacket": (200, 30, 30), "white_shirt": (235, 235, 235),
                "grey_person": (128, 128, 132), "orange_vest": (255, 120, 20)}[d.kind]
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
    elif d.kind in ("headlights", "headlight_glare"):
        for side in (-1, 1):
            c = (int(u + side * s / 2), int(v))
            if d.kind == "headlight_glare":  # a bloom and a streak reflected on the road
                cv2.ellipse(img, (c[0], int(v + 0.9 * s)), (max(1, int(s / 6)), int(0.8 * s)),
                            0, 0, 360, (235, 190, 120), -1, cv2.LINE_AA)
                cv2.circle(img, c, int(s / 2.5), (200, 170, 120), -1, cv2.LINE_AA)
            cv2.circle(img, c, int(s / 5), (255, 250, 220), -1, cv2.LINE_AA)
    elif d.kind == "neon_sign":
        on = (math.sin(2 * math.pi * 1.5 * t_s + rng_phase) > -0.3)
        col = (255, 120, 20) if on else (90, 50, 30)
        x0, y0 = int(d.start_uv[0]), int(d.start_uv[1])
        cv2.rectangle(img, (x0, y0), (int(x0 + s), int(y0 + s / 3)), col, 2)
        for k in range(4):
            x = int(x0 + (k + 0.5) * s / 4)
            cv2.line(img, (x, y0 + 4), (x, int(y0 + s / 3) - 4), col, 2)


_CAR_COLOURS = ((128, 130, 134), (225, 228, 230), (40, 42, 46), (170, 172, 176), (95, 98, 105))


def _draw_traffic(img: NDArray[np.float32], d: DistractorSpec, t_s: float, phase: float) -> None:
    """A grey road with traffic.

    The road runs across the image at the rows of ``start_uv`` and ``end_uv``, with lane marks,
    and cars of CCTV's usual greys pass at several speeds, each with a shadow.
    """
    h, w = img.shape[:2]
    y0 = int(min(d.start_uv[1], d.end_uv[1]))
    lane = max(8.0, d.size_px / 3)
    y1 = int(min(h, y0 + 3 * lane))
    img[y0:y1] = img[y0:y1] * 0.25 + np.array([118, 118, 121], np.float32) * 0.75
    for k in range(1, 3):
        y = int(y0 + k * lane)
        for x in range(0, w, 24):
            cv2.line(img, (x, y), (x + 10, y), (215, 215, 210), 1)
    for k in range(6):  # six cars, two per lane, entering one after the other
        speed = (60.0 + 25.0 * ((k * 7 + int(phase * 10)) % 5)) * (1 if k % 2 == 0 else -1)
        length = d.size_px * (0.8 + 0.1 * (k % 3))
        span = w + 2 * length
        x = ((k * span / 6 + speed * t_s) % span) - length
        lane_y = y0 + (k % 3) * lane + 0.15 * lane
        col = _CAR_COLOURS[k % len(_CAR_COLOURS)]
        hh = 0.7 * lane
        cv2.rectangle(img, (int(x + 3), int(lane_y + hh)), (int(x + length + 6),
                      int(lane_y + hh + 0.25 * lane)), (60, 60, 64), -1)  # shadow
        cv2.rectangle(img, (int(x), int(lane_y)), (int(x + length), int(lane_y + hh)), col, -1)
        cv2.rectangle(img, (int(x + 0.25 * length), int(lane_y + 0.1 * hh)),
                      (int(x + 0.6 * length), int(lane_y + 0.45 * hh)), (50, 60, 70), -1)


def _camera(img: NDArray[np.float64], masks: list[NDArray[np.bool_]], cam: CameraEffects,
            t_s: float, rng: np.random.Generator, shift: list[float]
            ) -> tuple[NDArray[np.float64], list[NDArray[np.bool_]]]:
    """Shake and pan (the truth masks move with the image), exposure and white balance."""
    h, w = img.shape[:2]
    if cam.shake_px > 0 or cam.pan_px_s > 0:
        shift[0] = 0.8 * shift[0] + float(rng.normal(0, cam.shake_px))
        shift[1] = 0.8 * shift[1] + float(rng.normal(0, cam.shake_px))
        dx, dy = shift[0] + cam.pan_px_s * t_s, shift[1]
        m = np.float32([[1, 0, dx], [0, 1, dy]])
        img = cv2.warpAffine(img, m, (w, h), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_WRAP if cam.pan_px_s > 0
                             else cv2.BORDER_REFLECT)
        masks = [cv2.warpAffine(k.view(np.uint8), m, (w, h), flags=cv2.INTER_NEAREST) > 0
                 for k in masks]
    gain = 1.0 + cam.exposure_swing * math.sin(2 * math.pi * t_s / cam.exposure_period_s)
    if cam.light_switch_s is not None and t_s >= cam.light_switch_s:
        gain *= cam.light_switch_gain
    wb = cam.white_balance_swing * math.sin(2 * math.pi * t_s / (1.7 * cam.exposure_period_s))
    if gain != 1.0 or wb != 0.0:
        img = img * np.array([gain * (1 + wb), gain, gain * (1 - wb)])
    return img, masks


def _weather(img: NDArray[np.float32], kinds: set[str], rng: np.random.Generator) -> None:
    if "rain" in kinds:  # streaks drawn fresh every frame
        h, w = img.shape[:2]
        for _ in range(60):
            x, y = int(rng.uniform(0, w)), int(rng.uniform(0, h))
            cv2.line(img, (x, y), (x - 2, y + 9), (200, 205, 210), 1, cv2.LINE_AA)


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
    clouds = {"dust": dict(rise_px_s=2.0, spread_px_s=6.0, max_opacity=0.3,
                           color=(150, 130, 100)),
              "steam": dict(rise_px_s=20.0, spread_px_s=5.0, max_opacity=0.45,
                            color=(238, 240, 242)),
              "fog": dict(rise_px_s=0.5, spread_px_s=14.0, max_opacity=0.35, puffs_per_s=2.0,
                          lifetime_s=12.0, color=(205, 207, 210))}
    dust = [SmokeEffect(SmokeParams(
        source_uv=d.start_uv, start_s=0.0,
        drift_px_s=(d.end_uv[0] - d.start_uv[0]) / spec.duration_s, **clouds[d.kind]), rng)
        for d in spec.distractors if d.kind in clouds]  # not smoke: no truth
    phases = rng.uniform(0, 2 * math.pi, len(spec.distractors))
    kinds = {str(d.kind) for d in spec.distractors}
    shift = [0.0, 0.0]
    masks: list[NDArray[np.bool_]] = []
    n = int(round(spec.duration_s * spec.fps))
    frames: list[ImageFrame] = []
    fm = np.zeros((n, h, w), bool)
    sm = np.zeros((n, h, w), bool)
    for k in range(n):
        t = k / spec.fps
        scene = bg.astype(np.float32)
        for d, ph in zip(spec.distractors, phases):
            if d.kind not in clouds:
                _draw_distractor(scene, d, t, spec.duration_s, float(ph))
        _weather(scene, kinds, rng)
        base = np.clip(scene, 0, 255).astype(np.uint8)
        if dust:
            base, _, _ = composite(base, t, [], dust)  # dust, steam, fog: no truth
        img, fmask, smask = composite(base, t, flames, smokes)
        frames.append(ImageFrame(t, _finish(img, [fmask, smask], spec, t, rng, shift, masks),
                                 k))
        fm[k], sm[k] = masks
    return frames, _truth(fm, sm)


def _finish(img: NDArray[np.uint8], truth: list[NDArray[np.bool_]], spec: FireVideoSpec,
            t_s: float, rng: np.random.Generator, shift: list[float],
            out_masks: list[NDArray[np.bool_]]) -> NDArray[np.uint8]:
    """Camera effects, sensor noise and compression; ``out_masks`` gets the moved truth."""
    cam = spec.camera
    f, moved = _camera(img.astype(np.float64), truth, cam, t_s, rng, shift)
    out_masks[:] = moved
    if spec.noise_sigma > 0:
        f = f + rng.normal(0, spec.noise_sigma, f.shape)
    out = np.clip(f, 0, 255).astype(np.uint8)
    if cam.jpeg_quality is not None:
        ok, buf = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, cam.jpeg_quality])
        out = np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])
    return out


def composite_over(frames: list[NDArray[np.uint8]], fps: float, flames: tuple[FlameParams, ...],
                   smokes: tuple[SmokeParams, ...], seed: int
                   ) -> tuple[list[ImageFrame], FireTruth]:
    """Synthetic flames and smoke over the frames of a real video, with exact truth.

    The effects are placed in the frames' own pixel coordinates and start when their
    ``ignition_s`` / ``start_s`` say (frame ``k`` is at ``k / fps``); nothing else of the real
    frames changes.
    """
    if not frames:
        raise SceneError("composite_over: no frames")
    h, w = frames[0].shape[:2]
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    fl = [FlameEffect(f, rng) for f in flames]
    sm_ = [SmokeEffect(s, rng) for s in smokes]
    out: list[ImageFrame] = []
    fm = np.zeros((len(frames), h, w), bool)
    sm = np.zeros((len(frames), h, w), bool)
    for k, f in enumerate(frames):
        if f.shape[:2] != (h, w):
            raise SceneError(f"composite_over: frame {k} is {f.shape[1]}x{f.shape[0]}, frame 0 "
                             f"is {w}x{h}")
        img, fm[k], sm[k] = composite(f, k / fps, fl, sm_)
        out.append(ImageFrame(k / fps, img, k))
    return out, _truth(fm, sm)


def _truth(fm: NDArray[np.bool_], sm: NDArray[np.bool_]) -> FireTruth:
    n = fm.shape[0]
    any_fire = fm.reshape(n, -1).any(axis=1) | sm.reshape(n, -1).any(axis=1)
    first = int(np.argmax(any_fire)) if any_fire.any() else None
    return FireTruth(fm, sm, first, bool(fm.any()), bool(sm.any()))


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

