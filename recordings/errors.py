"""Errors of the recordings layer."""

from algorithms.errors import TestbedError


class RecordingFormatError(TestbedError, ValueError):
    """A file or folder is missing, unreadable, or not in the expected format."""


__all__ = ["RecordingFormatError"]
