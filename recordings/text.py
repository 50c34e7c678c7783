"""Text files of the recording formats, read once with one set of errors.

Every text reader (TUM lists and trajectories, navdata and truth CSV, time stamps, VIA JSON,
OTB ground truth) takes its text from :func:`read_text_file`, so a missing file, a folder, a
binary or non-UTF-8 file gives one line naming the file and what was expected, never a
``UnicodeDecodeError``.
"""

from __future__ import annotations

import os
from pathlib import Path

from recordings.errors import RecordingFormatError

__all__ = ["read_text_file"]


def read_text_file(path: str | os.PathLike[str], what: str) -> str:
    """The UTF-8 text of ``path``; ``what`` names the expected file in the messages.

    Raises
    ------
    RecordingFormatError
        If the file is missing, a folder, unreadable, not UTF-8 text, or holds NUL bytes.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise RecordingFormatError(f"{path}: file not found (expected {what})") from None
    except IsADirectoryError:
        raise RecordingFormatError(f"{path}: is a folder; expected {what}") from None
    except OSError as exc:
        raise RecordingFormatError(f"{path}: cannot be read ({exc.strerror})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise RecordingFormatError(f"{path}: not a UTF-8 text file (byte {exc.start}); "
                                   f"expected {what}") from None
    if "\x00" in text:
        raise RecordingFormatError(f"{path}: holds NUL bytes, not text; expected {what}")
    return text
