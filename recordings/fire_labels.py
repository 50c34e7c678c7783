"""Labels of fire, smoke and distractor clips: one CSV row per video file.

The format (``#`` lines are comments; the header row is required)::

    clip,class,first_fire_frame,first_frame,last_frame,note
    F25_nist_corner_room_ignition.mp4,fire,14,,,room-corner ignition at frame 14
    D17_construction_cctv_falling_timber.mp4,distractor,,0,605,end card after frame 605

- ``clip``: the video file, relative to the clips folder (or absolute).
- ``class``: ``fire``, ``smoke``, ``fire+smoke`` or ``distractor`` (``none`` and ``neither`` are
  read as ``distractor``).
- ``first_fire_frame``: 0-based index of the first frame showing fire or smoke; required for
  the three fire classes, empty for a distractor. Alarms before it count as false frames.
- ``first_frame``, ``last_frame``: the usable frames (0-based, inclusive; empty: from the start,
  to the end), to leave out black frames or an end card.
- ``annotations``: optional column, a per-frame truth file for the clip (relative to the clips
  folder): a VIA polygon CSV or an OpenCV FileStorage box XML
  (:func:`recordings.fire_annotations.read_fire_annotations`).
- ``note``: free text (optional column).

Every error names the file, the line and the field.
"""

from __future__ import annotations

import csv
import enum
import io
import os
from dataclasses import dataclass
from pathlib import Path

from recordings.errors import RecordingFormatError
from recordings.text import read_text_file

__all__ = ["ClipClass", "FireClipLabel", "read_fire_labels"]

_COLUMNS = ("clip", "class", "first_fire_frame", "first_frame", "last_frame")


class ClipClass(enum.StrEnum):
    """What a labelled clip shows."""

    FIRE = "fire"
    SMOKE = "smoke"
    FIRE_SMOKE = "fire+smoke"
    DISTRACTOR = "distractor"

    @property
    def has_fire(self) -> bool:
        """Fire or smoke is in the clip (it should raise the alarm)."""
        return self is not ClipClass.DISTRACTOR


_ALIASES = {"none": ClipClass.DISTRACTOR, "neither": ClipClass.DISTRACTOR,
            "fire_smoke": ClipClass.FIRE_SMOKE, "smoke+fire": ClipClass.FIRE_SMOKE}


@dataclass(frozen=True)
class FireClipLabel:
    """One labelled clip.

    Attributes
    ----------
    path : Path
    kind : ClipClass
    first_fire_frame : int or None
        None for a distractor.
    first_frame : int
    last_frame : int or None
        Inclusive; None: to the end.
    note : str
    annotations : Path or None
        Per-frame truth regions, where the clip has them.
    """

    path: Path
    kind: ClipClass
    first_fire_frame: int | None
    first_frame: int = 0
    last_frame: int | None = None
    note: str = ""
    annotations: Path | None = None

    @property
    def name(self) -> str:
        """The clip's file name without its folder."""
        return self.path.name


def _frame(text: str, where: str, field: str) -> int | None:
    text = text.strip()
    if not text:
        return None
    try:
        v = int(text)
    except ValueError:
        raise RecordingFormatError(f"{where}: {field}: expected a 0-based frame index or "
                                   f"nothing, got {text!r}") from None
    if v < 0:
        raise RecordingFormatError(f"{where}: {field}: expected a 0-based frame index (>= 0), "
                                   f"got {v}")
    return v


def read_fire_labels(path: str | os.PathLike[str],
                     clips: str | os.PathLike[str] | None = None) -> list[FireClipLabel]:
    """The labels of ``path``; clip paths are resolved against ``clips`` (default: its folder).

    Raises
    ------
    RecordingFormatError
        A missing column, an unknown class, a frame that is not a 0-based index, a fire clip
        without a first fire frame, a distractor with one, a frame range out of order, or a
        clip listed twice.
    """
    path = Path(path)
    text = read_text_file(path, "a fire clip label CSV (clip,class,first_fire_frame,"
                                "first_frame,last_frame[,note])")
    lines = [(n, ln) for n, ln in enumerate(text.splitlines(), 1)
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise RecordingFormatError(f"{path}: no header row; expected the columns "
                                   f"{','.join(_COLUMNS)}[,note]")
    header_no, header = lines[0]
    names = [h.strip().lower() for h in next(csv.reader([header]))]
    missing = [c for c in _COLUMNS if c not in names]
    if missing:
        raise RecordingFormatError(f"{path}: line {header_no}: missing column(s) "
                                   f"{', '.join(missing)}; expected the header "
                                   f"{','.join(_COLUMNS)}[,note], got {header.strip()!r}")
    base = Path(clips) if clips is not None else path.parent
    out: list[FireClipLabel] = []
    seen: dict[str, int] = {}
    body = "\n".join(ln for _, ln in lines[1:])
    for (line_no, _), row in zip(lines[1:], csv.reader(io.StringIO(body))):
        where = f"{path}: line {line_no}"
        if len(row) < len(_COLUMNS):
            raise RecordingFormatError(f"{where}: expected at least {len(_COLUMNS)} fields "
                                       f"({','.join(_COLUMNS)}), got {len(row)}")
        rec = dict(zip(names, (v.strip() for v in row)))
        clip = rec["clip"]
        if not clip:
            raise RecordingFormatError(f"{where}: clip: expected a video file name, got nothing")
        if clip in seen:
            raise RecordingFormatError(f"{where}: clip {clip!r} is already listed on line "
                                       f"{seen[clip]}")
        seen[clip] = line_no
        raw = rec["class"].lower()
        try:
            kind = _ALIASES.get(raw) or ClipClass(raw)
        except ValueError:
            raise RecordingFormatError(
                f"{where}: class: expected one of {', '.join(c.value for c in ClipClass)}, "
                f"got {rec['class']!r}") from None
        first_fire = _frame(rec["first_fire_frame"], where, "first_fire_frame")
        if kind.has_fire and first_fire is None:
            raise RecordingFormatError(f"{where}: first_fire_frame: a {kind} clip needs the "
                                       "0-based index of its first fire frame")
        if not kind.has_fire and first_fire is not None:
            raise RecordingFormatError(f"{where}: first_fire_frame: a distractor has no fire; "
                                       f"leave it empty (got {first_fire})")
        lo = _frame(rec["first_frame"], where, "first_frame") or 0
        hi = _frame(rec["last_frame"], where, "last_frame")
        if hi is not None and hi < lo:
            raise RecordingFormatError(f"{where}: last_frame {hi} is before first_frame {lo}")
        if first_fire is not None and (first_fire < lo or (hi is not None and first_fire > hi)):
            raise RecordingFormatError(f"{where}: first_fire_frame {first_fire} is outside the "
                                       f"usable frames {lo}-{'end' if hi is None else hi}")
        p = Path(clip)
        ann = Path(rec["annotations"]) if rec.get("annotations") else None
        out.append(FireClipLabel(p if p.is_absolute() else base / p, kind, first_fire, lo, hi,
                                 rec.get("note", ""),
                                 None if ann is None else ann if ann.is_absolute()
                                 else base / ann))
    if not out:
        raise RecordingFormatError(f"{path}: no clip rows after the header")
    return out
