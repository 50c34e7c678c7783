"""Parameters of a pineapple field and of the cameras filming it (:mod:`sim.field`).

:class:`FieldParams` gives the ranges the field is drawn from (layout, stage, rows, clutter,
light); :class:`FieldCameraParams` describes a camera and how it moves: the ground robot's
monocular camera of dissertation 4.3 or the hand-held PrimeSense Carmine of 6.3.1.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from algorithms.checks import IMAGE_SIDE, NON_NEGATIVE, POSITIVE, Interval, coerce_enum, validated
from sim.depth_noise import DepthNoiseParams
from sim.errors import SceneError
from sim.pineapple import PineappleParams, PlantStage

__all__ = ["FieldCameraParams", "FieldLayout", "FieldLight", "FieldParams", "PlantStage"]


class FieldLayout(enum.StrEnum):
    """Which field (see :mod:`sim.field`)."""

    ROWS = "rows"  # parallel rows filmed by a ground robot (4.3)
    MOCK = "mock"  # the mock field of 6.3.1, filmed by a hand-held RGB-D camera


class FieldLight(enum.StrEnum):
    """The field's light."""

    AUTO = "auto"  # rows: sun or overcast (``sun_probability``); mock: evening
    SUN = "sun"
    OVERCAST = "overcast"
    EVENING = "evening"


def _check_range(name: str, value: tuple[float, float], low: float = 0.0) -> None:
    lo, hi = value
    if not low <= lo <= hi:
        raise SceneError(f"FieldParams.{name}: expected {low} <= low <= high, got {value}")


@dataclass(frozen=True, kw_only=True)
@validated(bed_size_m=POSITIVE, fruit_separation_m=NON_NEGATIVE)
class FieldParams:
    """A pineapple field; each visual property is drawn from its range with the world's seed.

    Attributes
    ----------
    layout : FieldLayout
        Rows of plants for a ground robot, or the mock field of dissertation 6.3.1.
    stage : PlantStage
        Young plants (4.3.1) are smaller and carry no fruit; mature plants (4.3.2) may.
    rows : int
        Number of rows (1-12). In the mock layout, the rows of plants in the bed (2).
    plants_per_row : int
        Plants in each row (1-30). In the mock layout they are spread over the bed's length (5).
    plant_spacing_m : (float, float)
        Rows layout: range of the in-row spacing, drawn once per row (0.6-0.9 m).
    row_spacing_m : float
        Rows layout: distance between row centres (0.5-5 m; the robot's path lies between).
        Mature rosettes reach about 0.9 m from their centre, so the default 2.5 m leaves a
        0.7 m path and keeps the next row out of the robot camera's view.
    position_jitter_m : float
        Standard deviation of each plant's offset from its grid place.
    fruit_probability : float
        Rows layout, mature stage: chance that a plant carries a fruit.
    weeds_per_m2, stones_per_m2 : float
        Density of weed clusters and stones (label ``other``) on the ground.
    mulch : bool
        Dark mulch strips under the rows (label ``soil``).
    mulch_width_m : (float, float)
        Width of a mulch strip.
    light : FieldLight
        ``auto`` draws sun or overcast (``sun_probability``) for rows and ``evening`` (the late
        afternoon recording of 6.3.1: low, weak sun) for the mock field.
    sun_probability : float
    sun_elevation_deg, evening_elevation_deg : (float, float)
        Elevation of the sun.
    shadows : bool
        Shadow mapping from the sun (costs render time; off by default).
    bed_size_m : (float, float)
        Mock layout: the bed's length (x) and width (y), 4 m x 2 m (6.3.1).
    fruit_separation_m : float
        Mock layout: distance between fruits A and B (about 2 m, 6.3.1).
    mock_fruit_semi_axes_m : tuple of (float, float, float)
        Mock layout: ``(vertical, horizontal, horizontal)`` semi-axes of fruits A and B, Table 6.1
        ground truth (8.9 x 5.1 x 5.1 cm and 7.8 x 5.2 x 5.2 cm).
    mock_fruit_bottom_height_m : (float, float)
        Mock layout: height of the fruits' lowest point; the fruits were placed on top of the
        leafy plants (6.3.1), higher than on a growing plant.
    mock_young_fraction : float
        Mock layout: chance that a plant without fruit is young rather than leaves-only mature.
    plant : PineappleParams
        Ranges of each plant.
    offscreen_size : (int, int)
        Largest image ``(width, height)`` :meth:`FieldWorld.render` may be asked for.
    """

    layout: FieldLayout = FieldLayout.ROWS
    stage: PlantStage = PlantStage.MATURE
    rows: int = 4
    plants_per_row: int = 8
    plant_spacing_m: tuple[float, float] = (0.6, 0.9)
    row_spacing_m: float = 2.5
    position_jitter_m: float = 0.04
    fruit_probability: float = 0.9
    weeds_per_m2: float = 0.6
    stones_per_m2: float = 0.4
    mulch: bool = True
    mulch_width_m: tuple[float, float] = (0.8, 1.0)
    light: FieldLight = FieldLight.AUTO
    sun_probability: float = 0.5
    sun_elevation_deg: tuple[float, float] = (35.0, 70.0)
    evening_elevation_deg: tuple[float, float] = (10.0, 25.0)
    shadows: bool = False
    bed_size_m: tuple[float, float] = (4.0, 2.0)
    fruit_separation_m: float = 2.0
    mock_fruit_semi_axes_m: tuple[tuple[float, float, float], ...] = (
        (0.089, 0.051, 0.051), (0.078, 0.052, 0.052))
    mock_fruit_bottom_height_m: tuple[float, float] = (0.38, 0.45)
    mock_young_fraction: float = 0.3
    plant: PineappleParams = field(default_factory=PineappleParams)
    offscreen_size: tuple[int, int] = (720, 480)

    @classmethod
    def mock(cls, **overrides: object) -> FieldParams:
        """The mock field of 6.3.1: two rows of five plants in a 4 m x 2 m bed, two fruits."""
        kw: dict = {"layout": FieldLayout.MOCK, "rows": 2, "plants_per_row": 5, "weeds_per_m2": 0.3}
        kw.update(overrides)
        return cls(**kw)

    def __post_init__(self) -> None:
        for name, kind in (("layout", FieldLayout), ("stage", PlantStage), ("light", FieldLight)):
            object.__setattr__(self, name, coerce_enum(f"FieldParams.{name}", getattr(self, name),
                                                       kind, error=SceneError))
        if not 1 <= self.rows <= 12:
            raise SceneError(f"FieldParams.rows: expected 1..12, got {self.rows}")
        if not 1 <= self.plants_per_row <= 30:
            raise SceneError(f"FieldParams.plants_per_row: expected 1..30, got "
                             f"{self.plants_per_row}")
        _check_range("plant_spacing_m", self.plant_spacing_m, 0.2)
        _check_range("mulch_width_m", self.mulch_width_m, 0.0)
        _check_range("sun_elevation_deg", self.sun_elevation_deg, 1.0)
        _check_range("evening_elevation_deg", self.evening_elevation_deg, 1.0)
        _check_range("mock_fruit_bottom_height_m", self.mock_fruit_bottom_height_m, 0.0)
        if not 0.5 <= self.row_spacing_m <= 5:
            raise SceneError(f"FieldParams.row_spacing_m: expected 0.5..5, got "
                             f"{self.row_spacing_m}")
        for name in ("fruit_probability", "sun_probability", "mock_young_fraction"):
            if not 0 <= getattr(self, name) <= 1:
                raise SceneError(f"FieldParams.{name}: expected a probability, got "
                                 f"{getattr(self, name)}")
        for name in ("weeds_per_m2", "stones_per_m2", "position_jitter_m"):
            if getattr(self, name) < 0:
                raise SceneError(f"FieldParams.{name}: expected >= 0, got {getattr(self, name)}")
        if self.layout is FieldLayout.MOCK:
            if self.fruit_separation_m >= self.bed_size_m[0]:
                raise SceneError(f"FieldParams.fruit_separation_m: expected less than the bed "
                                 f"length {self.bed_size_m[0]}, got {self.fruit_separation_m}")
            if len(self.mock_fruit_semi_axes_m) != 2:
                raise SceneError("FieldParams.mock_fruit_semi_axes_m: expected two fruits (A, B)")
            if self.plants_per_row < 2:
                raise SceneError("FieldParams.plants_per_row: the mock field needs >= 2 plants "
                                 "in its front row for fruits A and B")


@dataclass(frozen=True, kw_only=True)
@validated(width=IMAGE_SIDE, height=IMAGE_SIDE, fps=POSITIVE,
           hfov_deg=Interval(0.0,
           180.0, low_open=True, high_open=True),
           speed_mps=POSITIVE, shake_m=NON_NEGATIVE, shake_deg=NON_NEGATIVE,
           jitter_m=NON_NEGATIVE, jitter_deg=NON_NEGATIVE, elevation_deg=Interval(-90.0, 90.0),
           sweep_deg=Interval(0.0, 360.0))
class FieldCameraParams:
    """A camera filming the field: image, rate, and how it moves.

    The defaults are the ground robot's monocular camera of 4.3 (:meth:`robot`); :meth:`carmine`
    gives the hand-held RGB-D sensor of 6.3.1.

    Attributes
    ----------
    width, height : int
        Image size in pixels (square pixels, principal point at the centre).
    fps : float
        Frame rate (25 fps robot video, 4.3.1; 30 fps Carmine, 6.3.1).
    hfov_deg : float
        Horizontal field of view.
    mount_height_m : float
        Robot: height of the camera above the ground (0.6-1.0 m).
    pitch_deg : float
        Robot: angle of the optical axis below the horizontal (30-50 deg). The default 50 deg at
        0.9 m keeps the next row out of view (:func:`view_reach_m`) with the default row
        spacing, for 3:2 and 4:3 images.
    aim_height_m : float
        Robot: the optical axis meets the row's centre line at this height.
    speed_mps : float
        Robot: forward speed along the row.
    shake_m, shake_deg : float
        Robot: amplitude of the smooth seeded bounce of the camera.
    standoff_m : (float, float)
        Hand-held: distance from a fruit at the path's key poses (within 0.5-1.2 m).
    elevation_deg : (float, float)
        Hand-held: elevation of the camera above a fruit, seen from the fruit.
    sweep_deg : (float, float)
        Hand-held: the path sweeps from ``-sweep`` to ``+sweep`` azimuth around each fruit.
    jitter_m, jitter_deg : float
        Hand-held: amplitude of the smooth seeded hand tremor.
    depth_noise : DepthNoiseParams or None
        Depth-sensor model of an RGB-D camera; ``None`` for a colour camera (no ``depth_m``).
    """

    width: int = 720
    height: int = 480
    fps: float = 25.0
    hfov_deg: float = 60.0
    mount_height_m: float = 0.9
    pitch_deg: float = 50.0
    aim_height_m: float = 0.3
    speed_mps: float = 0.3
    shake_m: float = 0.004
    shake_deg: float = 0.4
    standoff_m: tuple[float, float] = (0.6, 0.85)
    elevation_deg: tuple[float, float] = (30.0, 50.0)
    sweep_deg: tuple[float, float] = (35.0, 55.0)
    jitter_m: float = 0.006
    jitter_deg: float = 0.8
    depth_noise: DepthNoiseParams | None = None

    @classmethod
    def robot(cls, **overrides: object) -> FieldCameraParams:
        """Ground robot's monocular camera: 720 x 480 at 25 fps (dissertation 4.3)."""
        return cls(**overrides)  # type: ignore[arg-type]

    @classmethod
    def carmine(cls, **overrides: object) -> FieldCameraParams:
        """PrimeSense Carmine 1.09: 640 x 480, 30 fps, 57.5 deg horizontal FOV, 0.35-1.4 m."""
        kw: dict = {"width": 640, "height": 480, "fps": 30.0, "hfov_deg": 57.5,
                    "depth_noise": DepthNoiseParams()}
        kw.update(overrides)
        return cls(**kw)

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise SceneError(f"FieldCameraParams: expected a positive image size, got "
                             f"{self.width} x {self.height}")
        if self.fps <= 0:
            raise SceneError(f"FieldCameraParams.fps: expected > 0, got {self.fps}")
        if not 1 < self.hfov_deg < 170:
            raise SceneError(f"FieldCameraParams.hfov_deg: expected (1, 170), got "
                             f"{self.hfov_deg}")
        if not 5 <= self.pitch_deg <= 89:
            raise SceneError(f"FieldCameraParams.pitch_deg: expected 5..89, got "
                             f"{self.pitch_deg}")
        if self.mount_height_m <= self.aim_height_m:
            raise SceneError("FieldCameraParams: mount_height_m must exceed aim_height_m, got "
                             f"{self.mount_height_m} <= {self.aim_height_m}")
        lo, hi = self.standoff_m
        if not 0 < lo <= hi:
            raise SceneError(f"FieldCameraParams.standoff_m: expected 0 < low <= high, got "
                             f"{self.standoff_m}")

    @property
    def fovy_deg(self) -> float:
        """Vertical field of view of the square-pixel camera."""
        half = math.atan(math.tan(math.radians(self.hfov_deg) / 2) * self.height / self.width)
        return math.degrees(2 * half)
